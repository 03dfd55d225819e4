"""Limiter geometry (gap, Jacobian, velocity term) and the `limiters:` YAML list."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import physical_from_lumped
from analytic.limiters import LimiterError, angle_stop, point_line, point_position, slot
from mbs_pendulum.config import build_limiters, load_config, parse_limiters, resolve
from mbs_pendulum.errors import ConfigError
from tests.conftest import c1_lumped

ELL = np.array([0.17, 0.22, 0.24])


def _contacts():
    return [
        angle_stop(3, "max", 0.4, 0.5, link=2, name="abs"),
        angle_stop(3, "min", -0.3, 0.5, joint=3, name="rel"),
        point_line(ELL, 3, 0.24, [0.3, 1.0], -0.5, 0.0, name="line"),
        *slot(ELL, 2, -0.05, [0.2, 1.0], 0.01, 0.002, 1.0, name="slot"),
    ]


def test_gap_jacobian_and_velocity_term_match_finite_differences() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        psi, om = rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
        for c in _contacts():
            h = 1e-6
            fd = np.array([(c.gap(psi + h * e) - c.gap(psi - h * e)) / (2 * h) for e in np.eye(3)])
            assert np.allclose(c.jacobian(psi), fd, atol=1e-8), c.name
            # d/dt (J psi_dot) at fixed psi_ddot = 0 is Jdot psi_dot
            jd = (c.jacobian(psi + h * om) @ om - c.jacobian(psi - h * om) @ om) / (2 * h)
            assert abs(c.jdot_psidot(psi, om) - jd) < 1e-6, c.name


def test_gap_values_are_the_geometry() -> None:
    psi = np.array([0.1, -0.2, 0.35])
    stop_abs, stop_rel, line, lo, hi = _contacts()
    assert stop_abs.gap(psi) == pytest.approx(0.4 - psi[1])
    assert stop_rel.gap(psi) == pytest.approx((psi[2] - psi[1]) + 0.3)
    P = point_position(ELL, 3, 0.24, psi)
    n = np.array([0.3, 1.0]) / np.hypot(0.3, 1.0)
    assert line.gap(psi) == pytest.approx(n @ P + 0.5)
    Q = point_position(ELL, 2, -0.05, psi)
    m = np.array([-1.0, 0.2]) / np.hypot(0.2, 1.0)
    u = m @ Q
    assert lo.gap(psi) == pytest.approx(u - (0.01 - 0.002))
    assert hi.gap(psi) == pytest.approx((0.01 + 0.002) - u)
    assert lo.gap(psi) + hi.gap(psi) == pytest.approx(0.004)


def test_point_position_is_the_chain_geometry() -> None:
    psi = np.array([np.pi / 2, 0.0, np.pi])
    # link 1 horizontal to +x, link 2 hanging, link 3 pointing up
    assert np.allclose(point_position(ELL, 3, 0.1, psi), [0.17, -0.22 + 0.1], atol=1e-15)


@pytest.mark.parametrize("e", [-0.1, 1.2, float("nan")])
def test_restitution_outside_unit_interval_is_rejected(e: float) -> None:
    with pytest.raises(LimiterError, match="restitution"):
        angle_stop(2, "max", 0.1, e, link=1)


def test_spec_errors_name_the_field() -> None:
    ph = physical_from_lumped(c1_lumped())
    with pytest.raises(ConfigError) as ei:
        parse_limiters([{"type": "line", "link": 3, "point_m": 0.2, "normal": [0, 1], "offset_m": -1,
                         "restitution": 1.5}])
    assert ei.value.field == "limiters[0].restitution"
    with pytest.raises(ConfigError) as ei:
        parse_limiters([{"type": "slot", "link": 1, "point_m": 0.1, "half_width_m": 0.0, "restitution": 0.5}])
    assert ei.value.field == "limiters[0].half_width_m"
    with pytest.raises(ConfigError) as ei:
        parse_limiters([{"type": "angle_stop", "link": 1, "joint": 2, "side": "max", "angle_rad": 1,
                         "restitution": 0.5}])
    assert ei.value.field == "limiters[0].link"
    specs = parse_limiters([
        {"type": "angle_stop", "link": 1, "side": "max", "angle_deg": 30, "restitution": 0.5},
        {"type": "line", "link": 3, "point_m": 0.2, "normal": [0, 1], "offset_m": -0.55, "restitution": 0.0},
    ])
    x_inside = np.zeros(6)  # hanging: the end of link 3 is below y = -0.55
    with pytest.raises(ConfigError) as ei:
        build_limiters(specs, ph, x_inside)
    assert ei.value.field == "limiters[1].offset_m" and "inside" in ei.value.message
    with pytest.raises(ConfigError) as ei:
        build_limiters(specs, ph, np.array([0.6, 0.0, 0.0, 0, 0, 0]))
    assert ei.value.field == "limiters[0].angle_deg"
    ok = build_limiters(specs, ph, np.array([0.2, 0.5, 0.5, 0, 0, 0]))
    assert [c.name for c in ok] == ["limiters[0]", "limiters[1]"]
    with pytest.raises(ConfigError) as ei:
        build_limiters(parse_limiters([{"type": "line", "link": 4, "point_m": 0.2, "normal": [0, 1],
                                        "offset_m": -1, "restitution": 0.0}]), ph)
    assert ei.value.field == "limiters[0].link"


@pytest.mark.parametrize("name", ["piston", "fig3_periodic", "fig3_quasiperiodic", "fig3_chaotic",
                                  "fig3_quasiperiodic_impacts", "c1_stop"])
def test_presets_load_with_their_limiters(name: str) -> None:
    cfg = load_config(name)
    contacts, cm = cfg.limiters, cfg.contact_model
    assert contacts and cm.stiffness > 0
    assert all(c.gap(cfg.x0[:cfg.n_links]) >= 0 for c in contacts)


def _wired() -> bool:
    from mbs_pendulum.config import ConfigSpec

    return "limiters" in ConfigSpec.model_fields


@pytest.mark.skipif(not _wired(), reason="ConfigSpec has no `limiters` field yet")
def test_build_config_reads_limiters() -> None:
    from mbs_pendulum.config import build_config, load_yaml

    doc, source, base = load_yaml(str(resolve("piston")))
    cfg = build_config(doc, source, base)
    assert [c.name for c in cfg.limiters] == ["crown:lo", "crown:hi", "skirt:lo", "skirt:hi"]
    doc["limiters"][0]["restitution"] = 2.0
    with pytest.raises(ConfigError) as ei:
        build_config(doc, source, base)
    assert ei.value.field == "limiters[0].restitution"
    doc["limiters"][0]["restitution"] = 0.5
    doc["initial"]["psi_rad"] = [0.0, 0.0, 0.1]
    with pytest.raises(ConfigError) as ei:
        build_config(doc, source, base)
    assert ei.value.field == "limiters[0].half_width_m"


@pytest.mark.skipif(not _wired(), reason="ConfigSpec has no `limiters` field yet")
def test_cli_simulate_writes_the_event_log(tmp_path) -> None:
    from mbs_pendulum.cli import main

    rc = main(["simulate", "fig3_periodic", "--out", str(tmp_path), "--set", "simulation.t_end_s=10"])
    assert rc == 0
    lines = (tmp_path / "fig3_periodic_events.csv").read_text().splitlines()
    assert lines[0].startswith("t_s,contact,name,kind")
    kinds = [ln.split(",")[3] for ln in lines[1:]]
    assert "impact" in kinds and "stick" in kinds and "detach" in kinds
    assert (tmp_path / "angles.png").stat().st_size > 1000


@pytest.mark.skipif(not _wired(), reason="ConfigSpec has no `limiters` field yet")
def test_crosscheck_compares_penalty_contact_with_the_reference() -> None:
    from mbs_pendulum.agreement import crosscheck
    from mbs_pendulum.config import load_config

    cfg = load_config("fig3_periodic", {"simulation.t_end_s": 3.0})
    res = crosscheck(cfg, n_states=10)
    doc = res.to_json()
    assert doc["contact"]["impacts"] >= 1 and doc["contact"]["stiffness"] == 1e6
    assert res.exudyn_vs_analytic_max_abs_rad < 0.02
