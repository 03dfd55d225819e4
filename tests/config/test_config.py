"""Config schema: presets load in SI, bad input names its field, fuzzed input never crashes."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mbs_pendulum.config import PRESETS, build_config, load_config, load_yaml
from mbs_pendulum.errors import ConfigError, DataError
from tests.conftest import c1_lumped


def c1_doc() -> dict:
    return load_yaml("c1")[0]


def test_presets_convert_paper_units_to_si() -> None:
    cfg = load_config("c1")
    L = cfg.model.lumped
    np.testing.assert_allclose(L.K, c1_lumped().K, rtol=1e-14)
    np.testing.assert_allclose(L.M, c1_lumped().M, rtol=1e-14)
    r = cfg.model.resistance
    np.testing.assert_allclose(r.dry_torque_nm, [0.09753, 0.01377, 0.00661])
    np.testing.assert_allclose(r.viscous_nms, [2 * 0.532e-3, 0.532e-3, 0.532e-3])  # joint 1 has 2c
    np.testing.assert_allclose(r.eps_s, 6.77)
    assert cfg.model.forcing.amplitude_nm == 1.718
    a1 = load_config("a1").model
    assert np.all(a1.resistance.viscous_nms == 0) and np.all(a1.resistance.eps_s == 1000)
    b1 = load_config("b1").model
    np.testing.assert_allclose(b1.resistance.viscous_nms, [2.114e-3, 1.057e-3, 1.057e-3])


def test_physical_links_and_lumped_agree(tmp_path: Path) -> None:
    from analytic import physical_from_lumped

    phys = physical_from_lumped(c1_lumped())
    doc = c1_doc()
    doc["chain"] = {"links": [
        {"mass_kg": float(m), "com_m": float(s), "inertia_com_kgm2": float(J), "length_m": float(l)}
        for m, s, J, l in zip(phys.mass_kg, phys.com_m, phys.inertia_com_kgm2, phys.length_m)]}
    cfg = build_config(doc)
    np.testing.assert_allclose(cfg.model.lumped.K, c1_lumped().K, rtol=1e-12)
    assert cfg.physical is not None


def _mutated(path: str, value, delete: bool = False) -> dict:
    doc = copy.deepcopy(c1_doc())
    node = doc
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if delete:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return doc


BAD = [
    ("unknown top-level key", _mutated("colour", "red"), "colour", "unknown key"),
    ("unknown nested key", _mutated("forcing.amplitude", 1.0), "forcing.amplitude", "unknown key"),
    ("missing chain", _mutated("chain", None, delete=True), "chain", "missing"),
    ("negative B", _mutated("chain.lumped.B.1", -3.0), "chain.lumped.B[1]", "greater than 0"),
    ("wrong B length", _mutated("chain.lumped.B", [1.0, 2.0]), "chain.lumped.N.13", "no such pair"),
    ("non-positive-definite", _mutated("chain.lumped.N", {"12": 5000.0, "13": 199.92, "23": 257.15}),
     "chain.lumped", "positive definite"),
    ("bad N key", _mutated("chain.lumped.N", {"21": 1.0, "13": 1.0, "23": 1.0}), "chain.lumped.N", "pair"),
    ("wrong friction length", _mutated("resistance.dry_torque", [1.0, 2.0]), "resistance.dry_torque", "3 entries"),
    ("negative dry torque", _mutated("resistance.dry_torque.0", -1.0), "resistance.dry_torque[0]", "greater than or equal"),
    ("unknown forcing type", _mutated("forcing.type", "triangle"), "forcing", "triangle"),
    ("frequency and omega", _mutated("forcing.omega_rad_s", 3.0), "forcing", "exactly one"),
    ("duty out of range", _mutated("forcing.duty", 1.5), "forcing.duty", "less than 1"),
    ("wrong initial length", _mutated("initial.psi_rad", [0.1]), "initial.psi_rad", "3 entries"),
    ("string for number", _mutated("gravity_mps2", "lots"), "gravity_mps2", "number"),
    ("bad backend", _mutated("simulation.backend", "siconos"), "simulation.backend", "analytic"),
    ("empty time span", _mutated("simulation.t_end_s", -1.0), "simulation.t_end_s", "greater than 0"),
    ("span below one sample", _mutated("simulation.sample_rate_hz", 0.01), "simulation.sample_rate_hz", "two output"),
    ("negative physical mass", {"chain": {"links": [{"mass_kg": -1, "com_m": 0.1, "inertia_com_kgm2": 0.01,
                                                       "length_m": 0.2}]}}, "chain.links[0].mass_kg", "greater than 0"),
    ("both chain forms", _mutated("chain.links", []), "chain", "exactly one"),
    ("missing forcing file", _mutated("forcing", {"type": "recorded", "file": "nope.csv", "amplitude_nm": 1.7}),
     "forcing.file", "does not exist"),
    ("NaN value", _mutated("chain.lumped.M.0", float("nan")), "chain.lumped.M[0]", ""),
]


@pytest.mark.parametrize("label,doc,field,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_config_names_field(label: str, doc: dict, field: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        build_config(doc, source="test.yaml")
    assert info.value.field == field, str(info.value)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_malformed_forcing_file(tmp_path: Path) -> None:
    (tmp_path / "u.csv").write_text("t,u,psi1\n0,1,0\n0.01,2,0\n")
    doc = _mutated("forcing", {"type": "recorded", "file": "u.csv", "amplitude_nm": 1.7})
    with pytest.raises(ConfigError) as info:
        build_config(doc, base=tmp_path)
    assert info.value.field == "forcing.file" and "line 3" in str(info.value) and "'u'" in str(info.value)


def test_yaml_syntax_error_names_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nchain: [1, 2\n")
    with pytest.raises(ConfigError, match="line"):
        load_config(p)


def test_every_preset_loads() -> None:
    for name in PRESETS:
        assert load_config(name).n_links == 3


# --- property-based fuzz: mutate valid configs; every rejection is a ConfigError naming a field
def _paths(doc, prefix=""):
    if isinstance(doc, dict):
        for k, v in doc.items():
            p = f"{prefix}.{k}" if prefix else str(k)
            yield p
            yield from _paths(v, p)
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            p = f"{prefix}.{i}"
            yield p
            yield from _paths(v, p)


PATHS = sorted(set(_paths(c1_doc())))
VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.floats(-1e4, 1e4), max_size=5),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=3),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutations=st.lists(st.tuples(st.sampled_from(PATHS), VALUES, st.booleans()), min_size=1, max_size=3))
@example(mutations=[("chain.lumped.N", {"\n": 0}, False)])  # a key holding a newline (CI, 2026-12-22)
def test_fuzzed_configs_fail_cleanly(mutations) -> None:
    doc = copy.deepcopy(c1_doc())
    for path, value, delete in mutations:
        node = doc
        keys = path.split(".")
        try:
            for k in keys[:-1]:
                node = node[int(k)] if isinstance(node, list) else node[k]
            last = keys[-1]
            if isinstance(node, list):
                if delete:
                    node.pop(int(last))
                else:
                    node[int(last)] = value
            elif isinstance(node, dict):
                if delete:
                    node.pop(last, None)
                else:
                    node[last] = value
        except (KeyError, IndexError, TypeError, ValueError):
            continue  # an earlier mutation removed this path
    try:
        cfg = build_config(doc, source="fuzz.yaml")
    except ConfigError as exc:
        assert exc.field and exc.field != "(top level)" or isinstance(doc, dict)
        assert "\n" not in str(exc)
    else:
        assert np.all(np.isfinite(cfg.x0)) and cfg.t_eval.size >= 2


def test_quoted_values_with_line_breaks_stay_on_one_line() -> None:
    doc = c1_doc()
    doc["chain"]["lumped"]["N"] = {"1\r\n2": 0.0}
    with pytest.raises(ConfigError) as info:
        build_config(doc, source="f.yaml")
    assert str(info.value).startswith("f.yaml: chain.lumped.N: key '1\\r\\n2'")
    err = DataError("run.csv", "unknown column", line=1, column="th\n1")
    assert str(err) == "run.csv, line 1, column 'th\\n1': unknown column"


def test_yaml_roundtrip_of_preset_doc(tmp_path: Path) -> None:
    p = tmp_path / "c1.yaml"
    p.write_text(yaml.safe_dump(c1_doc()))
    assert load_config(p).name == "C1"


def test_overrides_index_lists():
    from mbs_pendulum.config import apply_overrides

    doc = {"limiters": [{"restitution": 0.0}], "chain": {"lumped": {"B": [1.0, 2.0, 3.0]}}}
    out = apply_overrides(doc, {"limiters[0].restitution": 0.5, "chain.lumped.B[2]": 9.0, "limiters.0.name": "x"})
    assert out["limiters"][0] == {"restitution": 0.5, "name": "x"} and out["chain"]["lumped"]["B"] == [1.0, 2.0, 9.0]
    assert doc["limiters"][0] == {"restitution": 0.0}  # the input is not changed
    for bad, field in (("limiters[3].restitution", "limiters[3]"), ("chain.lumped[0]", "chain.lumped[0]"),
                       ("limiters[x]", "limiters[x]")):
        with pytest.raises(ConfigError) as ei:
            apply_overrides(doc, {bad: 1.0})
        assert ei.value.field == field
    assert load_config("fig3_periodic", {"limiters[0].restitution": 0.3}).limiters[0].restitution == 0.3


def test_derived_m3_needs_n12():
    """M3 = M2 N13 / N12 is derived when M has n - 1 entries: N12 = 0 is a field-named error
    (found by the fuzz test as a division by zero)."""
    with pytest.raises(ConfigError) as ei:
        load_config("c1", {"chain.lumped.N": {"12": 0.0, "13": 199.92, "23": 257.15}})
    assert ei.value.field == "chain.lumped.M" and "N12 = 0" in str(ei.value)


def test_a_folder_named_like_a_preset_does_not_hide_it(tmp_path, monkeypatch):
    """A preset name is the preset unless a *file* of that name exists."""
    from mbs_pendulum.config import load_config

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c1").mkdir()  # e.g. the output folder of `simulate c1 --out c1`
    assert load_config("c1").name == "C1"
    (tmp_path / "mine").write_text("name: mine\nchain:\n  lumped:\n    B: [0.01]\n    M: [0.5]\n")
    assert load_config("mine").name == "mine"
