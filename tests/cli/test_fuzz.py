"""Fuzz the command line with generated invalid input: YAML configs, --set values, option
values, manifests and CSV files. Every case must end in exit 2 with one line on stderr and
no exception out of ``main`` (a traceback). 1000+ cases by default, more with ``-m slow``."""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import pytest
import yaml

from mbs_pendulum.cli import main

from .conftest import ROOT

C1 = yaml.safe_load((ROOT / "mbs_pendulum/presets/c1.yaml").read_text())
RIG = ROOT / "mbs_pendulum/examples/example_rig"
BAD_VALUES = ["abc", {"x": 1}, [[1, "a"]], "", "1e999x", -1e300, True, [None]]
BAD_NUMBERS = ["-1", "0", "abc", "nan", "inf", "-inf", "", "1e999", "0x10", "--", "1,2", "٣", "-0", "1e-400"]
NUMERIC_OPTIONS = {
    "simulate c1": [],
    "crosscheck c1": ["--states"],
    "lyapunov c1": ["--periods", "--h-max"],
    "floquet c1": ["--max-period", "--tol", "--period"],
    "virtual-rig c1 --out {out}": ["--record-s", "--sample-rate-hz", "--frequencies"],
    "bifurcation c1 --param forcing.frequency_hz --range 0.1 0.2 --out {out}": ["--steps"],
    "identify example-rig --out {out}": ["--starts", "--horizon", "--holdout", "--workers"],
    "close-loop example-rig --out {out}": ["--validation", "--horizon", "--holdout"],
}


def _leaves(doc, path=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(doc, list) and doc and not isinstance(doc[0], (int, float)):
        for i, v in enumerate(doc):
            yield from _leaves(v, path + (i,))
    else:
        yield path


def _set_in(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def yaml_cases(rng: random.Random, n: int, tmp: Path) -> list[list[str]]:
    """Configs with one field given a value of the wrong type or shape."""
    leaves = [p for p in _leaves(C1) if p[-1] not in ("name", "description")]
    out = []
    for k in range(n):
        doc = yaml.safe_load(yaml.safe_dump(C1))
        path = rng.choice(leaves)
        _set_in(doc, path, rng.choice(BAD_VALUES))
        f = tmp / f"cfg{k}.yaml"
        f.write_text(yaml.safe_dump(doc))
        out.append(["simulate", str(f), "--out", str(tmp / "never"), "--no-plots"])
    return out


def raw_yaml_cases(rng: random.Random, n: int, tmp: Path) -> list[list[str]]:
    """Broken YAML text: a cut file, a tab indent, a duplicated key, stray brackets."""
    text = (ROOT / "mbs_pendulum/presets/c1.yaml").read_text()
    lines = text.splitlines()
    out = []
    for k in range(n):
        kind = k % 4
        if kind == 0:
            body = text + "\n" + rng.choice([ln for ln in lines if ln and not ln.startswith((" ", "#"))]) + "\n"
        elif kind == 1:
            i = rng.randrange(1, len(lines))
            body = "\n".join(lines[:i] + ["\t" + lines[i]] + lines[i + 1:])
        elif kind == 2:  # an unclosed flow collection on a key line
            i = rng.choice([j for j, ln in enumerate(lines) if ":" in ln and not ln.lstrip().startswith("#")])
            broken = lines[i].replace(":", rng.choice([": [", ": {", ": [1, {"]), 1)
            body = "\n".join(lines[:i] + [broken] + lines[i + 1:])
        else:
            body = rng.choice(["- 1\n- 2\n", "just a string\n", "42\n", "null\n", "[\n"])
        f = tmp / f"raw{k}.yaml"
        f.write_text(body)
        out.append(["simulate", str(f), "--out", str(tmp / "never"), "--no-plots"])
    return out


def set_cases(rng: random.Random, n: int, tmp: Path) -> list[list[str]]:
    """--set of a bad value, an unknown path, a bad index or no '='."""
    leaves = [".".join(str(x) for x in p) for p in _leaves(C1) if p[-1] not in ("name", "description")]
    out = []
    for k in range(n):
        kind = k % 4
        if kind == 0:
            item = f"{rng.choice(leaves)}={rng.choice(['abc', '{x: 1}', '[[1]]', '-1e999x', '[a, b]'])}"
        elif kind == 1:
            item = f"{rng.choice(leaves)}.nothing_here{k}=1"
        elif kind == 2:
            item = rng.choice(["limiters[0].restitution=0.5", "chain.lumped.B[9]=1", "chain.lumped.B[x]=1",
                               "forcing[0]=1", "initial.psi_rad[-9]=0"])
        else:
            item = rng.choice(["forcing.frequency_hz", "=1", "forcing.duty=[", "a..b=1"])
        out.append(["simulate", "c1", "--out", str(tmp / "never"), "--no-plots", "--set", item])
    return out


def _valid(opt: str, value: str) -> bool:
    """Whether ``value`` is a valid value of the numeric option ``opt``: a positive finite
    number (a fraction in [0, 1) for --holdout and --validation; for --frequencies, a comma
    list of positive finite numbers, as "1,2")."""
    parts = value.split(",") if opt == "--frequencies" else [value]
    try:
        vs = [float(v) for v in parts]
    except ValueError:
        return False
    if opt in ("--holdout", "--validation"):
        return all(0 <= v < 1 for v in vs)
    return all(0 < v < float("inf") for v in vs)


def option_cases(rng: random.Random, n: int, tmp: Path) -> list[list[str]]:
    """Numeric options given out-of-range or non-numeric values."""
    pairs = [(c, o) for c, opts in NUMERIC_OPTIONS.items() for o in opts]
    out = []
    for k in range(n):
        cmd, opt = rng.choice(pairs)
        bad = rng.choice(BAD_NUMBERS + ["".join(rng.choice("0123456789.-eE+x,") for _ in range(rng.randint(1, 6)))])
        if opt == "--frequencies":
            bad = rng.choice(["0.2,", ",", "0.2,-1", "0.2,abc", "0,0.3", bad])
        value = bad
        if _valid(opt, value):  # a generated string that happens to be a valid value is skipped
            continue
        argv = cmd.format(out=tmp / "never").split() + [f"{opt}={value}"]
        out.append(argv)
    return out


def data_cases(rng: random.Random, n: int, tmp: Path) -> list[list[str]]:
    """Experiment folders with a corrupt manifest or a corrupt CSV."""
    out = []
    csvs = sorted(p.name for p in RIG.glob("*.csv"))
    for k in range(n):
        d = tmp / f"rig{k}"
        shutil.copytree(RIG, d)
        kind = k % 6
        m = d / "experiments.yaml"
        if kind == 0:
            m.write_text(m.read_text().replace("links: 3", rng.choice(["links: -1", "links: abc", "links: 0"])))
        elif kind == 1:
            m.write_text(m.read_text().replace(csvs[0], "missing.csv"))
        elif kind == 2:
            m.write_text(m.read_text() + rng.choice(["links: 3\n", "experiments: []\n", "forcing: 3\n"]))
        else:
            f = d / rng.choice(csvs)
            lines = f.read_text().splitlines()
            data_rows = [i for i, ln in enumerate(lines) if ln and ln[0] in "0123456789-"]
            i = rng.choice(data_rows)
            cells = lines[i].split(",")
            if kind == 3:
                cells[rng.randrange(len(cells))] = rng.choice(["abc", "", "nan", "1e999x"])
            elif kind == 4:
                cells = cells[:-1]
            else:
                cells = cells + ["1"]
            lines[i] = ",".join(cells)
            f.write_text("\n".join(lines) + "\n")
        out.append(["predict", "c1", str(d)])
    return out


def _cases(seed: int, tmp: Path, scale: int) -> list[list[str]]:
    rng = random.Random(seed)
    return (yaml_cases(rng, 60 * scale, tmp) + raw_yaml_cases(rng, 40 * scale, tmp) + set_cases(rng, 60 * scale, tmp)
            + option_cases(rng, 80 * scale, tmp) + data_cases(rng, 30 * scale, tmp))


def _check(cases: list[list[str]], capsys: pytest.CaptureFixture[str]) -> None:
    failures = []
    for argv in cases:
        try:
            rc = main(argv)
        except BaseException as exc:  # noqa: BLE001 - a traceback is what we are looking for
            failures.append((argv, f"{type(exc).__name__}: {exc}"))
            capsys.readouterr()
            continue
        err = capsys.readouterr().err
        if rc != 2 or err.count("\n") != 1 or "Traceback" in err:
            failures.append((argv, f"rc {rc}: {err[-300:]}"))
    assert not failures, f"{len(failures)} of {len(cases)}: " + "\n".join(f"{a}: {e}" for a, e in failures[:10])


@pytest.mark.parametrize("batch", range(4))
def test_fuzz_cli_batch(batch: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = _cases(batch, tmp_path, 1)
    assert len(cases) >= 250
    _check(cases, capsys)


@pytest.mark.slow
@pytest.mark.parametrize("batch", range(4, 12))
def test_fuzz_cli_large(batch: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _check(_cases(batch, tmp_path, 3), capsys)
