"""identify cut by kill PID or Ctrl-C and continued with --resume writes the uninterrupted
run's report (issue 13): every finished fit is replayed from OUT/fits (``ident.fit_store``),
the fit that was cut is redone from its start, so F_cr and every parameter are bit-identical."""

from __future__ import annotations

import json
import re
import signal
from pathlib import Path

import pytest

from .conftest import cli_process
from .test_close_loop_resume import _numbers
from .test_interrupts import EXIT

ARGV = ["identify", "example-rig"]
#: where the run is cut: (the stderr line after which to look, the line to send the signal at)
CUTS = {"mid-fit": ("horizon stage 1", "iteration    3"),  # stage 1's fit, 3 of its 19 iterations done
        "after-fit": ("horizon stage 2", "horizon stage 2")}  # stage 1's fit stored, stage 2 deciding


def _differences(a: dict, b: dict) -> list[str]:
    """The leaves of two report.json documents that differ at all, wall times aside (the
    ``seconds`` fields, the note's "in X s")."""
    la, lb = dict(_numbers(a)), dict(_numbers(b))
    bad = [f"{k}: only in one" for k in sorted(set(la) ^ set(lb))]
    for k in sorted(set(la) & set(lb)):
        x, y = la[k], lb[k]
        if k.endswith(".seconds"):
            continue
        if isinstance(x, str) and isinstance(y, str):
            x, y = (re.sub(r" in [0-9.]+ s\.", " in <wall> s.", v) for v in (x, y))
        if x != y:
            bad.append(f"{k}: {x!r} vs {y!r}")
    return bad


def _cut(out: Path, sig: signal.Signals, after: str, at: str) -> str | None:
    """Run identify into out and send sig at the first stderr line holding ``at`` that comes
    with or after one holding ``after``; its stderr, or None if it finished first."""
    p = cli_process([*ARGV, "--out", out])
    seen, armed = [], False
    while line := p.stderr.readline():
        seen.append(line)
        armed = armed or after in line
        if armed and at in line:
            p.send_signal(sig)
            break
    err = "".join(seen) + p.stderr.read()
    p.stdout.read()
    p.wait(timeout=60)
    if p.returncode == 0:
        return None
    assert p.returncode == EXIT[sig], err
    assert "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("identify") / "whole"
    p = cli_process([*ARGV, "--out", out, "--quiet"])
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    return out


@pytest.mark.parametrize("cut", CUTS)
# ~11 s a case: Ctrl-C in the slow run (the default run keeps kill PID at both cuts)
@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGINT, marks=pytest.mark.slow)],
                         ids=["SIGTERM", "SIGINT"])
def test_identify_resumes_to_the_uninterrupted_report(sig: signal.Signals, cut: str, whole: Path,
                                                      tmp_path: Path) -> None:
    out = tmp_path / "cut"
    if _cut(out, sig, *CUTS[cut]) is None:
        pytest.skip("identify finished before it could be interrupted (machine too fast for this check)")
    assert not (out / "report.json").exists()
    fits = out / "fits"
    stored = {f.name: f.read_bytes() for f in fits.glob("*.json")}
    assert len(stored) == (0 if cut == "mid-fit" else 1)  # a cut fit stores nothing
    q = cli_process([*ARGV, "--out", out, "--resume"])
    _, err = q.communicate(timeout=600)
    assert q.returncode == 0, err
    for name, data in stored.items():  # replayed, not fitted again
        assert (fits / name).read_bytes() == data
    if cut == "after-fit":  # stage 1's fit replayed: no progress line until a kept provisional fit is continued
        before = err.split("continuing the kept stage's fit")[0]
        assert "fit replayed from" in before and "iteration " not in before, err
    else:
        assert "iteration    1 " in err and "fit replayed" not in err, err  # redone from its start
    a, b = (json.loads((d / "report.json").read_text()) for d in (whole, out))
    assert a["fcr"] == b["fcr"]  # bit-identical, as the parameters and the rest
    assert [p["value"] for p in a["parameters"]] == [p["value"] for p in b["parameters"]]
    assert _differences(a, b) == []
    assert (whole / "identified_model.yaml").read_bytes() == (out / "identified_model.yaml").read_bytes()



@pytest.mark.slow
def test_multistart_resumes_to_the_uninterrupted_report(tmp_path: Path) -> None:
    """Cut after start 0 of two: start 0 comes from multistart.jsonl, start 1 is fitted from
    its start, the polish of the best start as in the uninterrupted run."""
    argv = [*ARGV, "--starts", "2", "--workers", "1"]
    whole = tmp_path / "whole"
    p = cli_process([*argv, "--out", whole, "--quiet"])
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    out = tmp_path / "cut"
    p = cli_process([*argv, "--out", out])
    while line := p.stderr.readline():
        if "multistart: start   0" in line:
            p.send_signal(signal.SIGTERM)
            break
    err = p.stderr.read()
    p.stdout.read()
    if p.wait(timeout=60) == 0:
        pytest.skip("identify finished before it could be interrupted")
    assert p.returncode == EXIT[signal.SIGTERM] and "Traceback" not in err, err
    assert [json.loads(s)["start"] for s in (out / "multistart.jsonl").read_text().splitlines()] == [0]
    q = cli_process([*argv, "--out", out, "--resume"])
    _, err = q.communicate(timeout=600)
    assert q.returncode == 0, err
    assert "1 of 2 starts to fit (1 done)" in err, err
    a, b = (json.loads((d / "report.json").read_text()) for d in (whole, out))
    assert a["fcr"] == b["fcr"] and _differences(a, b) == []
    assert (whole / "identified_model.yaml").read_bytes() == (out / "identified_model.yaml").read_bytes()


@pytest.mark.slow
def test_a_later_stage_cut_replays_the_earlier_one(tmp_path: Path) -> None:
    """A virtual rig whose second horizon stage fits again: cut at that fit's iteration 2,
    stage 1's fit is replayed, stage 2's (and every later fit) redone from its start, the
    report as uninterrupted."""
    from mbs_pendulum.config import load_config
    from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig

    d = RigDesign(periodic_hz=(0.35, 0.6), record_s=6.0, transient_s=100.0, decaying_record_s=8.0,
                  sample_rate_hz=50.0, max_shift_hz=0.0, seed=3)
    rig = write_virtual_rig(load_config("c1"), tmp_path / "rig", d)
    argv = ["identify", rig, "--set", "identification.sample_rate_hz=50"]
    whole = tmp_path / "whole"
    p = cli_process([*argv, "--out", whole])
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    # stage 1 and stage 2 fitted, and, where a later stage steps back to a shorter horizon
    # for some runs, the kept stage's fit continued to its stopping test (a fit of its own)
    n_fits = err.count("iteration    1 ")
    assert n_fits == 2 + err.count("continuing the kept stage's fit"), err
    out = tmp_path / "cut"
    p = cli_process([*argv, "--out", out])
    armed = False
    while line := p.stderr.readline():
        armed = armed or "horizon stage 2" in line
        if armed and "iteration    2 " in line:
            p.send_signal(signal.SIGTERM)
            break
    err = p.stderr.read()
    p.stdout.read()
    if p.wait(timeout=60) == 0:
        pytest.skip("identify finished before it could be interrupted")
    assert p.returncode == EXIT[signal.SIGTERM] and "Traceback" not in err, err
    assert len(list((out / "fits").glob("*.json"))) == 1  # stage 1's
    q = cli_process([*argv, "--out", out, "--resume"])
    _, err = q.communicate(timeout=600)
    assert q.returncode == 0, err
    assert err.count("fit replayed from") == 1 and err.count("iteration    1 ") == n_fits - 1, err
    a, b = (json.loads((d / "report.json").read_text()) for d in (whole, out))
    assert a["fcr"] == b["fcr"] and _differences(a, b) == []
    assert (whole / "identified_model.yaml").read_bytes() == (out / "identified_model.yaml").read_bytes()
