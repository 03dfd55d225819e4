"""Numba's on-disk cache kept consistent with the project's sources.

Numba checks a cached function against its own file only, and a compiled caller carries
the code of the callees it calls (numba links them into it). So after an update of some
files, a caller whose file did not change keeps the old code of a callee that did. A
``git pull`` into an editable install, or a kernel written again by ``analytic.codegen``,
would then run the old kernel inside an unchanged integrator, with no error: measured on
a two-module package, the caller went on returning the old callee's value.

``clear_stale`` runs when ``analytic`` is imported, before anything compiled is loaded
(numba reads its cache at a function's first call). It hashes every source file of the
project's packages (``PACKAGES``) that mentions numba. Each cache directory of those
packages holds a stamp of the hash (``STAMP``). Where the stamp is missing or differs, the
directory's numba index and data files (``*.nbi``, ``*.nbc``) are removed and the stamp is
written, so that the next calls compile once and cache again. Editing a file without numba
(the command line, the plots) keeps the caches. The hash covers the contents, not the times:
a checkout that restores the same files clears nothing. It costs ~6 ms per import (reading
the 164 source files to find the 32 that mention numba, measured on this checkout).

Cache directories, as numba's locators choose them: ``__pycache__`` beside the sources;
``$NUMBA_CACHE_DIR/<dir>_<sha1 of the dir's path>`` where that variable is set; numba's
user-wide directory where ``__pycache__`` is not writable. Files that cannot be removed or
written are left as they are (a read-only install keeps its caches).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

#: the project's packages whose compiled functions call each other (mbs_pendulum's call analytic's)
PACKAGES = ("analytic", "mbs_pendulum")
#: directories of a source checkout beside the packages whose scripts compile callers of
#: analytic's kernels (comparisons/simulate_peers.py times the kernel in a cached loop)
CHECKOUT_DIRS = ("comparisons",)
#: the stamp's file name in each cache directory: the hash of the sources it was made from
STAMP = "mbs-pendulum-sources.sha256"


def package_dirs(names: Iterable[str] = PACKAGES) -> list[Path]:
    """The source directories of the installed packages ``names`` (found without importing
    them; a package that is not installed is left out), and the ``CHECKOUT_DIRS`` beside
    this package where it runs from a source checkout."""
    out = []
    for name in names:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            continue
        if spec is not None and spec.submodule_search_locations:
            out.append(Path(list(spec.submodule_search_locations)[0]))
    here = Path(__file__).resolve().parent.parent
    return out + [here / d for d in CHECKOUT_DIRS if (here / d).is_dir()]


def numba_sources(roots: Iterable[Path]) -> dict[Path, bytes]:
    """{file: contents} of the .py files under ``roots`` whose text mentions numba."""
    out = {}
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            try:
                text = path.read_bytes()
            except OSError:
                continue
            if b"numba" in text:
                out[path] = text
    return out


def sources_digest(sources: dict[Path, bytes]) -> str:
    """SHA-256 over the files' names (within their package's parent) and contents."""
    h = hashlib.sha256()
    for path in sorted(sources):
        h.update(f"{path.parent.name}/{path.name}".encode() + b"\0" + sources[path] + b"\0")
    return h.hexdigest()


def cache_dirs(source_dir: Path) -> list[Path]:
    """Where numba caches the functions of the files in ``source_dir``: ``__pycache__``,
    ``$NUMBA_CACHE_DIR``'s subdirectory for it, and numba's user-wide one where
    ``__pycache__`` is not writable (numba's locators, same names)."""
    path = os.path.abspath(source_dir)
    sub = f"{os.path.basename(path)}_{hashlib.sha1(path.encode()).hexdigest()}"
    out = [Path(path) / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        out.append(Path(os.environ["NUMBA_CACHE_DIR"]) / sub)
    if not os.access(out[0] if out[0].is_dir() else path, os.W_OK):
        from numba.misc.appdirs import AppDirs

        out.append(Path(AppDirs(appname="numba", appauthor=False).user_cache_dir) / sub)
    return out


def clear_stale(roots: Sequence[Path | str] | None = None) -> list[Path]:
    """Remove the numba cache files made from other sources than the current ones (module
    docstring) under ``roots`` (default: ``package_dirs()``); returns the files removed."""
    roots = package_dirs() if roots is None else [Path(r) for r in roots]
    sources = numba_sources(roots)
    digest = sources_digest(sources)
    removed: list[Path] = []
    for source_dir in sorted({p.parent for p in sources}):
        for cache in cache_dirs(source_dir):
            stamp = cache / STAMP
            try:
                if stamp.read_text() == digest:
                    continue
            except OSError:
                pass
            try:
                cache.mkdir(parents=True, exist_ok=True)
                for f in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
                    f.unlink()
                    removed.append(f)
                tmp = cache / f"{STAMP}.{os.getpid()}"
                tmp.write_text(digest)
                os.replace(tmp, stamp)
            except OSError:
                continue
    return removed
