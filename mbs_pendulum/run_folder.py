"""One output-folder policy for every command, and the identity of the run a folder holds.

A command that writes into ``--out DIR``:

* creates DIR when it does not exist, or uses it when it is empty;
* refuses a DIR that holds anything unless ``--resume`` (continue the run DIR holds) or
  ``--overwrite`` (empty DIR first; only a folder an earlier run of ``mbs-pendulum``
  wrote, recognised by its ``run.json``, is emptied);
* writes ``DIR/run.json``: the command, its options and the fingerprints of its inputs
  (config document after ``--set``, data files), with ``"finished": false`` before the
  command runs; ``finish(DIR)`` sets it true once every output is written. A folder whose
  run did not finish (interrupted, failed) says so: a new run without ``--overwrite`` or
  ``--resume`` names it an interrupted run, and readers (``animate``) refuse it
  (``unfinished``). A ``run.json`` without the field (older versions) counts as finished.
  ``--resume`` refuses a folder whose ``run.json`` names other inputs or options, and a
  folder with nothing to resume.

Every refusal is one ``RunFolderError`` line naming the option and the folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any, Iterable

from .errors import MbsPendulumError

IDENTITY = "run.json"
#: run.json's field saying whether the run wrote all its outputs (not part of the identity)
FINISHED = "finished"


class RunFolderError(MbsPendulumError):
    """An output folder that cannot be used as asked (message names option and folder)."""


def file_digest(path: Path) -> str:
    """sha256 of a file's bytes (hex, first 16 characters)."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def data_fingerprint(folder: str | Path) -> dict[str, str]:
    """{file name: digest} of an experiment folder's manifest and CSV files."""
    folder = Path(folder)
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix in (".yaml", ".yml", ".csv"))
    return {p.name: file_digest(p) for p in files}


def config_document(cfg: Any) -> Any:
    """A config's validated document (JSON types) as its identity: ``cfg.spec`` dumped."""
    spec = getattr(cfg, "spec", None)
    return json.loads(spec.model_dump_json()) if spec is not None else None


def _differences(old: Any, new: Any, where: str = "") -> Iterable[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new), key=str):
            yield from _differences(old.get(k), new.get(k), f"{where}.{k}" if where else str(k))
    elif old != new:
        yield f"{where or '(all)'} {json.dumps(old)[:40]} there, {json.dumps(new)[:40]} now"


def _check_writable(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"--out {out}: is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise RunFolderError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None


def prepare(out: str | Path, identity: dict[str, Any], resume: bool = False, overwrite: bool = False,
            resumable: bool = True) -> Path:
    """Apply the module's policy to ``out`` and record ``identity`` in ``out/run.json``.

    Parameters
    ----------
    out : str or Path
        The output folder (``--out``).
    identity : dict
        JSON-serialisable: ``command``, ``options`` and input fingerprints.
    resume, overwrite : bool
        ``--resume`` / ``--overwrite``.
    resumable : bool
        Whether the command can resume (else ``--resume`` is an error).

    Returns
    -------
    Path
        The folder, existing and writable.
    """
    out = Path(out)
    if resume and overwrite:
        raise RunFolderError("--resume and --overwrite exclude each other")
    if resume and not resumable:
        raise RunFolderError(f"--resume: {identity.get('command')} has nothing to resume")
    _check_writable(out)
    marker = out / IDENTITY
    entries = [p for p in out.iterdir()]
    identity = json.loads(json.dumps(identity))
    if resume:
        if not marker.is_file():
            raise RunFolderError(f"--resume: {out} holds no run to resume (no {IDENTITY}); run without --resume")
        try:
            old = json.loads(marker.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise RunFolderError(f"--resume: {marker} cannot be read ({exc})") from None
        if isinstance(old, dict):
            old.pop(FINISHED, None)
        diff = list(_differences(old, identity))
        if diff:
            more = f" (and {len(diff) - 1} more)" if len(diff) > 1 else ""
            raise RunFolderError(f"--resume: {out} holds another run ({diff[0]}{more}); use another --out "
                                 "or --overwrite")
        _write_marker(marker, identity, finished=False)
        return out
    if entries:
        if not overwrite:
            what = "the folder is not empty"
            if unfinished(out):
                earlier = (_read_marker(out) or {}).get("command") or "mbs-pendulum"
                what = f"holds a {earlier} run that did not finish (interrupted or failed; {IDENTITY} says so)"
            raise RunFolderError(f"--out {out}: {what}; give --overwrite to replace it"
                                 f"{', --resume to continue it' if resumable else ''}, or another folder")
        if not marker.is_file():
            raise RunFolderError(f"--overwrite: {out} was not written by mbs-pendulum (no {IDENTITY}); "
                                 "not emptying it")
        for p in entries:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
    _write_marker(marker, identity, finished=False)
    return out


def _write_marker(marker: Path, identity: dict[str, Any], finished: bool) -> None:
    tmp = marker.with_name(IDENTITY + ".tmp")
    tmp.write_text(json.dumps({**identity, FINISHED: bool(finished)}, indent=1) + "\n")
    os.replace(tmp, marker)


def _read_marker(out: Path) -> dict[str, Any] | None:
    try:
        doc = json.loads((Path(out) / IDENTITY).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return doc if isinstance(doc, dict) else None


def finish(out: str | Path) -> None:
    """Mark the run in ``out`` finished (every output written): ``run.json`` ``finished``."""
    doc = _read_marker(Path(out))
    if doc is not None:
        _write_marker(Path(out) / IDENTITY, doc, finished=True)


def unfinished(out: str | Path) -> bool:
    """True when ``out/run.json`` says its run did not finish (interrupted or failed)."""
    doc = _read_marker(Path(out))
    return doc is not None and doc.get(FINISHED, True) is False
