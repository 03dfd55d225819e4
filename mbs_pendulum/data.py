"""Reader and writer of experiment folders (see shared/data-format.md).

A folder holds ``experiments.yaml`` (the manifest) and one CSV per run with columns
``t`` [s], optional ``u`` (control signal in {-1, 0, 1}), ``psi1..psiN`` [rad],
optional ``omega1..omegaN`` [rad/s], and on rigs driven by motors the measured joint torques
``tau1..tauN`` [N m] of the joints that have a motor (``tau_j`` acts between link j-1 and
link j, +tau_j on link j) and optionally the commanded ones ``tau_cmd1..tau_cmdN``; ``#``
comment lines may precede the header. Every defect is reported as a ``DataError`` naming
the file, line and column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import strict_yaml
from .errors import DataError

Array = np.ndarray


@dataclass
class Run:
    """One recorded run: t [s], psi [rad] (n_samples, n), optional omega [rad/s], u, and the
    measured joint torques ``tau`` [N m] (n_samples, n; 0 in the columns of joints without a
    motor, ``tau_joints`` lists the 1-based joints that have one) and commanded ``tau_cmd``."""

    name: str
    t: Array
    psi: Array
    omega: Array | None = None
    u: Array | None = None
    kind: str = "free"
    frequency_hz: float | None = None
    file: str = ""
    tau: Array | None = None
    tau_joints: tuple[int, ...] = ()
    tau_cmd: Array | None = None
    #: the record the run was cut from (the manifest's ``record``; default its file): runs of
    #: one record share the sensors' zero (``effects.record_zero``)
    record: str = ""

    def __post_init__(self) -> None:
        self.record = self.record or self.file or self.name

    @property
    def n_links(self) -> int:
        return int(self.psi.shape[1])

    @property
    def torque_driven(self) -> bool:
        """The run carries measured joint torques (``tau`` columns)."""
        return self.tau is not None

    def uniform(self, rtol: float = 0.01) -> "Run":
        """This run on a uniform time grid at its median step (itself if no step differs from
        it by more than rtol): angles by a cubic spline, velocities and torques linearly, u held
        from each sample. For the methods that need equal steps (the equation-error start, the
        weak form, filters); fits and predictions keep the recorded times."""
        d = np.diff(self.t)
        dt = float(np.median(d))
        if np.max(np.abs(d - dt)) <= rtol * dt:
            return self
        from scipy.interpolate import CubicSpline

        k = int(np.floor((self.t[-1] - self.t[0]) / dt + 1e-9))
        t = self.t[0] + dt * np.arange(k + 1)

        def lin(x: Array | None) -> Array | None:
            return None if x is None else np.column_stack([np.interp(t, self.t, x[:, j]) for j in range(x.shape[1])])

        u = None if self.u is None else self.u[np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, None)]
        return replace(self, t=t, psi=CubicSpline(self.t, self.psi, axis=0)(t), omega=lin(self.omega), u=u,
                       tau=lin(self.tau), tau_cmd=lin(self.tau_cmd))


@dataclass
class ExperimentSet:
    """An experiment folder: manifest fields and its runs."""

    folder: Path
    links: int
    runs: list[Run]
    sample_rate_hz: float | None = None
    amplitude_nm: float | None = None
    alpha: float | None = None
    rig: str = ""
    manifest: dict[str, Any] = field(default_factory=dict)

    @property
    def torque_driven(self) -> bool:
        """Some run carries measured joint torques: they drive the model (``tau`` columns)."""
        return any(r.torque_driven for r in self.runs)

    @property
    def records(self) -> dict[str, str]:
        """record -> its label (the name of its first run), in the order of the runs."""
        out: dict[str, str] = {}
        for r in self.runs:
            out.setdefault(r.record, r.name)
        return out

    @property
    def torque_joints(self) -> tuple[int, ...]:
        """The 1-based joints with a measured torque in some run."""
        return tuple(sorted({j for r in self.runs for j in r.tau_joints}))

    @property
    def input_description(self) -> str:
        """Which recorded input drives the model (for reports): the joint torques where the
        runs carry them (also beside a ``u`` column), else the square-wave control, else none."""
        if self.torque_driven:
            cols = ", ".join(f"tau{j}" for j in self.torque_joints)
            also = " (the u column is recorded too and not used)" if any(r.u is not None for r in self.runs) else ""
            return f"measured joint torques {cols} on joints {', '.join(map(str, self.torque_joints))}{also}"
        if self.amplitude_nm is not None:
            return f"the recorded control u x q = {self.amplitude_nm:g} N m on link 1"
        return "none (free swing)"


def _parse_float(text: str, file: str, line: int, column: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise DataError(file, f"'{text.strip()}' is not a number", line, column) from None
    if not math.isfinite(v):
        raise DataError(file, f"'{text.strip()}' is not a finite number", line, column)
    return v


def read_run_csv(path: str | Path, links: int | None = None, require_u: bool = False) -> dict[str, Array]:
    """Read one run CSV into {column: array}, validating it as data-format.md requires."""
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise DataError(file, "file does not exist")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(file, f"cannot be read ({exc})") from None
    lines = text.splitlines()
    header_line = None
    for k, raw in enumerate(lines, start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        header_line = k
        break
    if header_line is None:
        raise DataError(file, "no header row")
    header = [h.strip() for h in lines[header_line - 1].split(",")]
    if len(set(header)) != len(header):
        raise DataError(file, "duplicate column names in the header", header_line)
    if "t" not in header:
        raise DataError(file, "missing required column", header_line, "t")
    psi_cols = sorted((h for h in header if h.startswith("psi") and h[3:].isdigit()), key=lambda h: int(h[3:]))
    if not psi_cols:
        raise DataError(file, "missing required column", header_line, "psi1")
    n = len(psi_cols)
    for k in range(1, n + 1):
        if f"psi{k}" not in header:
            raise DataError(file, "missing required column", header_line, f"psi{k}")
    if links is not None and n != links:
        raise DataError(file, f"has {n} psi columns but the manifest says links: {links}", header_line)
    if require_u and "u" not in header:
        raise DataError(file, "missing required column (the rig is forced)", header_line, "u")
    omega_cols = [f"omega{k}" for k in range(1, n + 1)]
    has_omega = any(c in header for c in omega_cols)
    if has_omega:
        for c in omega_cols:
            if c not in header:
                raise DataError(file, "missing column (omega columns must come for every link)", header_line, c)
    for prefix in ("tau", "tau_cmd"):  # a joint torque names a joint of the chain
        for h in header:
            if h.startswith(prefix) and h[len(prefix):].isdigit() and not 1 <= int(h[len(prefix):]) <= n:
                raise DataError(file, f"names joint {int(h[len(prefix):])}, the chain has {n} (joints 1..{n})",
                                header_line, h)
    rows: list[list[float]] = []
    line_numbers: list[int] = []
    for k in range(header_line + 1, len(lines) + 1):
        raw = lines[k - 1]
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        cells = raw.split(",")
        if len(cells) != len(header):
            raise DataError(file, f"has {len(cells)} fields, the header has {len(header)}", k)
        rows.append([_parse_float(v, file, k, header[j]) for j, v in enumerate(cells)])
        line_numbers.append(k)
    if len(rows) < 2:
        raise DataError(file, "fewer than two samples")
    table = np.array(rows)
    cols = {h: table[:, j] for j, h in enumerate(header)}
    dt = np.diff(cols["t"])
    bad = np.nonzero(dt <= 0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        raise DataError(file, f"t = {cols['t'][i]:g} does not increase (previous {cols['t'][i - 1]:g})", line_numbers[i], "t")
    if "u" in cols:
        badu = np.nonzero(~np.isin(cols["u"], (-1.0, 0.0, 1.0)))[0]
        if badu.size:
            i = int(badu[0])
            raise DataError(file, f"u = {cols['u'][i]:g} is not one of -1, 0, 1", line_numbers[i], "u")
    return cols


def joint_columns(cols: dict[str, Array], prefix: str, n: int) -> tuple[Array | None, tuple[int, ...]]:
    """The columns ``<prefix>1..<prefix>n`` of a run as (samples, n) with 0 where a joint has
    none, and the 1-based joints that have one; (None, ()) without any."""
    joints = tuple(j for j in range(1, n + 1) if f"{prefix}{j}" in cols)
    if not joints:
        return None, ()
    size = next(iter(cols.values())).size
    out = np.zeros((size, n))
    for j in joints:
        out[:, j - 1] = cols[f"{prefix}{j}"]
    return out, joints


def run_from_columns(name: str, cols: dict[str, Array], **meta: Any) -> Run:
    n = sum(1 for h in cols if h.startswith("psi") and h[3:].isdigit())
    psi = np.column_stack([cols[f"psi{k}"] for k in range(1, n + 1)])
    omega = np.column_stack([cols[f"omega{k}"] for k in range(1, n + 1)]) if "omega1" in cols else None
    tau, joints = joint_columns(cols, "tau", n)
    tau_cmd, _ = joint_columns(cols, "tau_cmd", n)
    return Run(name=name, t=cols["t"], psi=psi, omega=omega, u=cols.get("u"), tau=tau, tau_joints=joints,
               tau_cmd=tau_cmd, **meta)


#: the kinds of run a manifest may list
RUN_KINDS = ("periodic", "decaying", "free")


def read_experiments(folder: str | Path) -> ExperimentSet:
    """Read an experiment folder (manifest and every run it lists)."""
    folder = Path(folder)
    manifest_path = folder / "experiments.yaml"
    mfile = str(manifest_path)
    if not manifest_path.is_file():
        raise DataError(mfile, "manifest does not exist")
    try:
        manifest = strict_yaml.load(manifest_path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise DataError(mfile, f"not valid YAML ({getattr(exc, 'problem', exc)})", mark.line + 1 if mark else None) from None
    if not isinstance(manifest, dict):
        raise DataError(mfile, "must be a mapping")
    links = manifest.get("links")
    if not isinstance(links, int) or links < 1:
        raise DataError(mfile, f"links: expected a positive integer, got {links!r}")
    forcing = manifest.get("forcing") or None
    amplitude = alpha = None
    if forcing is not None:
        if not isinstance(forcing, dict) or "amplitude_nm" not in forcing:
            raise DataError(mfile, "forcing: expected null or a mapping with amplitude_nm")
        amplitude = float(forcing["amplitude_nm"])
        alpha = float(forcing.get("alpha", 0.5))
    entries = manifest.get("experiments")
    if not isinstance(entries, list) or not entries:
        raise DataError(mfile, "experiments: expected a non-empty list")
    runs = []
    for k, e in enumerate(entries):
        if not isinstance(e, dict) or "file" not in e:
            raise DataError(mfile, f"experiments[{k}]: expected a mapping with 'file'")
        if str(e.get("kind", "free")) not in RUN_KINDS:
            raise DataError(mfile, f"experiments[{k}].kind: {e.get('kind')!r} is not one of {', '.join(RUN_KINDS)}")
        cols = read_run_csv(folder / str(e["file"]), links=links, require_u=forcing is not None)
        runs.append(
            run_from_columns(
                str(e.get("name", Path(str(e["file"])).stem)), cols,
                kind=str(e.get("kind", "free")), frequency_hz=e.get("frequency_hz"), file=str(e["file"]),
                record=str(e.get("record") or e["file"]),
            )
        )
    sr = manifest.get("sample_rate_hz")
    return ExperimentSet(folder, links, runs, float(sr) if sr is not None else None, amplitude, alpha,
                         str(manifest.get("rig", "")), manifest)


def write_run_csv(path: str | Path, t: Array, psi: Array, omega: Array | None = None, u: Array | None = None,
                  comment: str | None = None, tau: dict[str, Array] | None = None) -> None:
    """Write one run in the data format (t, u, psi1..N, omega1..N, then the ``tau`` columns by
    name, e.g. {"tau1": ..., "tau_cmd1": ...} [N m]), 10 significant digits."""
    n = psi.shape[1]
    header = ["t"] + (["u"] if u is not None else []) + [f"psi{k}" for k in range(1, n + 1)]
    cols = [t] + ([u] if u is not None else []) + [psi[:, k] for k in range(n)]
    if omega is not None:
        header += [f"omega{k}" for k in range(1, n + 1)]
        cols += [omega[:, k] for k in range(n)]
    for name, values in (tau or {}).items():
        header.append(name)
        cols.append(np.asarray(values, float))
    data = np.column_stack(cols)
    fmt = ["%.10g"] * data.shape[1]
    if u is not None:
        fmt[1] = "%d"
    hdr = (("\n".join(f"# {c}" for c in comment.splitlines()) + "\n") if comment else "") + ",".join(header)
    np.savetxt(path, data, delimiter=",", header=hdr, comments="", fmt=fmt)


def write_manifest(folder: str | Path, links: int, experiments: list[dict[str, Any]], *, rig: str,
                   sample_rate_hz: float | None, amplitude_nm: float | None, alpha: float = 0.5,
                   source: str | None = None) -> Path:
    """Write experiments.yaml for a folder of runs."""
    doc: dict[str, Any] = {"rig": rig, "links": links}
    if sample_rate_hz is not None:
        doc["sample_rate_hz"] = float(sample_rate_hz)
    doc["forcing"] = None if amplitude_nm is None else {"amplitude_nm": float(amplitude_nm), "alpha": float(alpha)}
    if source:
        doc["source"] = source
    doc["experiments"] = experiments
    path = Path(folder) / "experiments.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
