"""Finished fits kept on disk, so that an interrupted sequence of fits resumes to the
answer of the uninterrupted one.

``close-loop`` runs dozens of fits (horizon stages, screening re-fits in worker processes,
re-fits from several starts, backward steps, discovery); its decisions depend on all of
them. ``identify`` runs one fit per horizon stage (and the polish of a multistart), and
its later stages decide on the earlier fits. Both keep the store in ``OUT/fits``
(``FOLDER``). Inside ``using(folder)``, ``fit_structure`` looks up every fit by the
digest of its inputs (``fit_key``: the structure's parameters and terms, every run's
samples and state guess, the starting point, the optimizer and its settings) in
``folder/<digest>.json`` and returns the stored ``FitResult`` instead of fitting again; a
fit that finishes is stored (written atomically). The search is deterministic, so a
resumed run replays the finished fits from the store and computes the rest exactly as the
uninterrupted run did: the same answer, bit for bit. A fit interrupted part way is redone
from its start (a least-squares fit resumed from its last iterate takes other steps, and a
decision downstream of it could change).

The folder is a process-wide setting; worker processes started by fork
(``executors.map_tasks``) inherit it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .optimizers import FitResult

#: the store's folder inside a command's output folder
FOLDER = "fits"
#: the folder fits are stored in (None: not stored), and the fits replayed from it so far
_STORE: dict[str, Any] = {"dir": None, "replayed": 0}
#: the names of the store's files (``save``: the digest's first 32 hex digits; a write in progress)
_NAME = re.compile(r"[0-9a-f]{32}\.json(\.\d+\.tmp)?")


@contextmanager
def using(folder: str | Path | None) -> Iterator[None]:
    """Store and replay finished fits in ``folder`` (created) while the block runs."""
    previous = dict(_STORE)
    if folder is not None:
        Path(folder).mkdir(parents=True, exist_ok=True)
    _STORE.update(dir=None if folder is None else Path(folder), replayed=0)
    try:
        yield
    finally:
        _STORE.update(previous)


def active() -> Path | None:
    """The store's folder, or None."""
    return _STORE["dir"]


def replayed() -> int:
    """How many fits the active store has replayed since ``using`` began (0 without a store)."""
    return int(_STORE["replayed"]) if _STORE["dir"] is not None else 0


def clear(folder: str | Path) -> int:
    """Remove the stored fits from ``folder`` (only the store's own files; a missing folder
    is empty): a run that does not resume starts from no fits. Returns how many were removed."""
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    gone = 0
    for p in folder.iterdir():
        if p.is_file() and _NAME.fullmatch(p.name):
            p.unlink()
            gone += 1
    return gone


def _feed(h: "hashlib._Hash", obj: Any) -> None:
    """Canonical bytes of ``obj`` into ``h`` (dataclasses by their public fields, dicts by
    sorted keys, arrays by dtype, shape and bytes): the same inputs give the same digest in
    every process (no ``hash()`` of strings, which Python randomises per process)."""
    if obj is None or isinstance(obj, (bool, int, str)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, float):
        h.update(f"f:{obj.hex()};".encode())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"a:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    elif isinstance(obj, np.generic):
        _feed(h, obj.item())
    elif isinstance(obj, dict):
        h.update(b"{")
        for k in sorted(obj, key=repr):
            _feed(h, k)
            _feed(h, obj[k])
        h.update(b"}")
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__}[".encode())
        for v in obj:
            _feed(h, v)
        h.update(b"]")
    elif isinstance(obj, (set, frozenset)):
        _feed(h, sorted(obj, key=repr))
    elif dataclasses.is_dataclass(obj):
        h.update(f"{type(obj).__qualname__}(".encode())
        for f in dataclasses.fields(obj):
            if not f.name.startswith("_"):  # caches
                _feed(h, f.name)
                _feed(h, getattr(obj, f.name))
        h.update(b")")
    else:
        raise TypeError(f"fit_store: cannot digest a {type(obj).__name__}")


def fit_key(**inputs: Any) -> str:
    """sha256 (hex) of a fit's inputs (keyword arguments, digested canonically)."""
    h = hashlib.sha256(b"fit_store v1;")
    _feed(h, inputs)
    return h.hexdigest()


def load(key: str) -> FitResult | None:
    """The stored fit of ``key``, or None (no store, not stored, unreadable)."""
    folder = _STORE["dir"]
    if folder is None:
        return None
    try:
        doc = json.loads((folder / f"{key[:32]}.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if doc.get("key") != key:
        return None
    _STORE["replayed"] += 1
    return FitResult(np.array(doc["z"], float), float(doc["fcr"]), doc["method"], float(doc["evaluations"]),
                     float(doc["seconds"]), int(doc["iterations"]), list(doc["history"]), str(doc["message"]),
                     bool(doc.get("provisional", False)))


def save(key: str, fit: FitResult) -> None:
    """Store ``fit`` under ``key`` (nothing without a store)."""
    folder = _STORE["dir"]
    if folder is None:
        return
    doc = {"key": key, "z": [float(v) for v in np.asarray(fit.z, float)], "fcr": float(fit.fcr),
           "method": fit.method, "evaluations": float(fit.evaluations), "seconds": float(fit.seconds),
           "iterations": int(fit.iterations), "history": fit.history, "message": str(fit.message),
           "provisional": bool(fit.provisional)}
    path = folder / f"{key[:32]}.json"
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, path)
