"""``loads: gas: pressure_table:`` (``mbs_pendulum.config.pressure_table``): a recorded p(theta)
read relative to the YAML file, its errors as one-line ConfigErrors naming field, file and
line, and a table sampled from the law reproducing the law's piston-slap run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from mbs_pendulum.analysis.piston_slap import run_slap
from mbs_pendulum.config import load_config, load_yaml, resolve
from mbs_pendulum.errors import ConfigError

TABLE_KEYS = ("bore_m", "crankcase_pa", "firing_offset_deg", "load_torque", "pin_offset_m")


def _write_case(folder: Path, table_text: str, **gas) -> Path:
    """The piston preset with its law replaced by ``pressure_table: p.csv`` (the file's text
    ``table_text``), written to ``folder``; returns the YAML's path."""
    doc, _, _ = load_yaml(str(resolve("piston")))
    block = {k: v for k, v in doc["loads"]["gas"].items() if k in TABLE_KEYS}
    block.update({"pressure_table": "p.csv", **gas})
    (folder / "p.csv").write_text(table_text)
    path = folder / "case.yaml"
    path.write_text(yaml.safe_dump({**doc, "loads": {"gas": block}}))
    return path


def _sampled_text(step_deg: float, unit: str = "bar") -> str:
    law = load_config("piston").model.loads
    th = np.arange(0.0, 720.0 + 1e-9, step_deg)  # closed: the last row at 720 repeats 0
    p = law.pressure(np.radians(th)) / (1e5 if unit == "bar" else 1.0)
    rows = "\n".join(f"{a:.6f},{v:.15g}" for a, v in zip(th, p))
    return f"# sampled from the piston preset's law\n\ncrank_angle_deg,pressure_{unit}\n{rows}\n"


def test_a_table_sampled_from_the_law_reproduces_the_law_s_run(tmp_path) -> None:
    """The preset's law sampled every 0.25 deg (bar; the same in Pa), read relative to the YAML
    file: the indicated work to 2e-6 (interpolation error; measured 2.0e-6), the balanced load
    torque with it, and the same six side changes per cycle, the 12 crank angles of the two
    counted cycles within one output sample (0.2 deg; measured: 0.01-0.07 deg of drift, two
    samples one step apart) and the same impacts: the law reads the chain's own volume, the
    table the ideal crank-slider's (the pin's lateral play; ``test_gas_load``)."""
    ref_cfg = load_config("piston")
    ref_law = ref_cfg.model.loads
    cfg = load_config(_write_case(tmp_path, _sampled_text(0.25)))
    law = cfg.model.loads
    assert law.table is not None and law.table.size == 2880
    assert law.indicated_work() == pytest.approx(ref_law.indicated_work(), rel=3e-6)
    assert law.load_torque_nm == pytest.approx(ref_law.load_torque_nm, rel=3e-6)
    pa = load_config(_write_case(tmp_path, _sampled_text(0.25, "pa"))).model.loads
    assert np.allclose(pa.table.pressure_pa, law.table.pressure_pa, rtol=1e-14, atol=0.0)
    ref, res = run_slap(ref_cfg), run_slap(cfg)
    assert res.side_changes_per_cycle == ref.side_changes_per_cycle == 6.0
    a, b = np.array(res.side_change_crank_angles_deg), np.array(ref.side_change_crank_angles_deg)
    assert a.size == b.size == 12
    assert np.abs(a - b).max() <= 0.2 + 1e-9
    assert res.impacts == ref.impacts
    assert np.median(np.abs(a - b)) < 0.05


@pytest.mark.parametrize(("text", "line", "words"), [
    ("crank_angle_deg,pressure_psi\n0,1\n", 1, "header must be"),
    ("# c\ncrank_angle_deg\n0\n", 2, "header must be"),
    ("crank_angle_deg,pressure_bar\n0,1\n10,x\n20,1\n", 3, "'x' is not a number"),
    ("crank_angle_deg,pressure_bar\n0,1\n10,2,3\n20,1\n", 3, "3 fields"),
    ("crank_angle_deg,pressure_bar\n0,1\n10,2\n10,1\n", 4, "does not increase"),
    ("crank_angle_deg,pressure_bar\n0,1\n10,2\n730,1\n", 4, "outside the cycle"),
    ("crank_angle_deg,pressure_bar\n0,1\n10,-2\n20,1\n", 3, "absolute pressure"),
    ("crank_angle_deg,pressure_pa\n0,1e5\n10,nan\n20,1e5\n", 3, "not a finite number"),
    ("crank_angle_deg,pressure_bar\n0,1\n10,2\n720,1.5\n", 4, "periodic"),
    ("crank_angle_deg,pressure_bar\n5,1\n10,2\n720,1\n", 4, "cycle's 0 deg"),
    ("crank_angle_deg,pressure_bar\n0,1\n360,2\n720,1\n", None, "at least 3"),
])
def test_bad_tables_name_the_field_the_file_and_the_line(tmp_path, text, line, words) -> None:
    path = _write_case(tmp_path, text)
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    err = ei.value
    assert err.field == "loads.gas.pressure_table"
    msg = str(err)
    assert "\n" not in msg and words in msg, msg
    assert str(tmp_path / "p.csv") in msg
    if line is not None:
        assert f"line {line}" in msg, msg


def test_table_and_law_fields_do_not_mix(tmp_path) -> None:
    text = _sampled_text(30.0)
    for key, value in (("imep_pa", 9.4e5), ("compression_ratio", 8.5), ("wiebe_a", 5.0), ("heat_release_j", 1.0)):
        with pytest.raises(ConfigError) as ei:
            load_config(_write_case(tmp_path, text, **{key: value}))
        assert ei.value.field == f"loads.gas.{key}" and "pressure_table" in str(ei.value)
    with pytest.raises(ConfigError) as ei:
        load_config(_write_case(tmp_path, text, pressure_table="missing.csv"))
    assert ei.value.field == "loads.gas.pressure_table" and "does not exist" in str(ei.value)
    doc, source, base = load_yaml(str(resolve("piston")))
    gas = {k: v for k, v in doc["loads"]["gas"].items() if k != "compression_ratio"}
    from mbs_pendulum.config import build_config

    with pytest.raises(ConfigError) as ei:
        build_config({**doc, "loads": {"gas": gas}}, source, base)
    assert ei.value.field == "loads.gas.compression_ratio"
