"""Piston slap of the ``piston`` preset (``mbs_pendulum.analysis.piston_slap``): side changes
per four-stroke cycle with and without the gas load, and their insensitivity to the contact
solver's tolerances."""

from __future__ import annotations

import numpy as np
import pytest

from analytic.events import EventSettings
from analytic.gas_load import FOUR_PI
from mbs_pendulum.analysis.piston_slap import (
    at_operating_point,
    quasi_static_sign_changes,
    run_slap,
    side_changes,
    slot_axis_x,
    slot_points_m,
    wall_transfers,
    with_pin_offset,
    without_gas,
)
from mbs_pendulum.config import load_config, load_yaml, resolve


@pytest.fixture(scope="module")
def piston():
    return load_config("piston")


@pytest.fixture(scope="module")
def slap(piston):
    return run_slap(piston, cycles=3, skip_cycles=1)


def test_side_change_hysteresis() -> None:
    x = np.array([0.0, -3.0, -1.0, 1.0, 3.0, 1.0, 3.0, -3.0, 0.0])
    assert side_changes(np.arange(x.size), x, 4.0) == [4, 7]


def test_without_gas_load_the_count_is_today_s(piston) -> None:
    """Without the gas load, at the speed of the unloaded preset before it had one (1500 rpm),
    the count is the inertia-loaded chain's 4 per revolution, 8 per four-stroke cycle, at the
    same crank angles in both revolutions of a cycle (no cycle phase without gas)."""
    res = run_slap(at_operating_point(without_gas(piston), rpm=1500.0), cycles=2, skip_cycles=1)
    assert res.side_changes_per_revolution == 4.0
    assert res.side_changes_per_cycle == 8.0
    ang = np.array(res.side_change_crank_angles_deg)
    assert np.abs(ang[:4] + 360.0 - ang[4:]).max() < 1.0


def test_operating_point_gives_six_side_changes(slap) -> None:
    """At the preset's documented operating point (GX160 class, 2500 rpm, full load) the piston
    changes sides six times per cycle, as in the seed paper's Fig. 2 (e = 0.5); the gas load
    takes away two of the inertia load's eight, and one side change follows the firing TDC."""
    assert slap.restitution == 0.5
    assert slap.side_changes_per_cycle == 6.0
    assert slap.side_changes_per_revolution == 3.0
    ang = np.array(slap.side_change_crank_angles_deg)
    assert np.any((ang > 360.0) & (ang < 380.0))
    assert slap.impacts_per_cycle > 0 and len(slap.impact_velocities_mps) == slap.impacts
    assert max(slap.impact_velocities_mps) > 0.0


def test_count_is_insensitive_to_the_contact_solver_tolerances(piston, slap) -> None:
    """The event-driven contact solver's tolerances (accumulation to permanent contact, the
    closing and grazing tolerances, the integration tolerance) changed by factors of 10-100:
    the same six side changes, at crank angles within 0.2 deg (sampled at 0.2 deg)."""
    loose = EventSettings(stick_flight_s=1e-5, stick_height=1e-8, close_tol=1e-8, graze_v=1e-5)
    tight = EventSettings(stick_flight_s=1e-9, stick_height=1e-12, close_tol=1e-10, graze_v=1e-7)
    ref = np.array(slap.side_change_crank_angles_deg)
    for settings, rtol in ((loose, 1e-8), (tight, 1e-11)):
        res = run_slap(piston, cycles=3, skip_cycles=1, settings=settings, rtol=rtol, atol=rtol * 1e-2)
        assert res.impacts != slap.impacts  # the settings took effect (accumulation cut earlier/later)
        assert res.side_changes_per_cycle == slap.side_changes_per_cycle
        assert np.abs(np.array(res.side_change_crank_angles_deg) - ref).max() <= 0.2 + 1e-9


def test_loads_block_errors_name_the_field() -> None:
    from mbs_pendulum.config import build_config
    from mbs_pendulum.errors import ConfigError

    doc, source, base = load_yaml(str(resolve("piston")))
    for key, value, field in (("compression_ratio", 0.9, "loads.gas.compression_ratio"),
                              ("heat_release_j", 300.0, "loads.gas.imep_pa"),
                              ("spark_deg", 10.0, "loads.gas.spark_deg"),
                              ("imep_pa", -9e5, "loads.gas.imep_pa"),
                              ("bore_m", 1e-300, "loads.gas.bore_m"),
                              ("combustion_start_deg", True, "loads.gas.combustion_start_deg"),
                              ("intake_pa", float("inf"), "loads.gas.intake_pa")):
        bad = {**doc, "loads": {"gas": {**doc["loads"]["gas"], key: value}}}
        with pytest.raises(ConfigError) as ei:
            build_config(bad, source, base)
        assert ei.value.field == field, (key, ei.value)
    c1, c1_source, c1_base = load_yaml(str(resolve("c1")))  # a lumped set: no crank and rod lengths
    with pytest.raises(ConfigError) as ei:
        build_config({**c1, "loads": {"gas": doc["loads"]["gas"]}}, c1_source, c1_base)
    assert ei.value.field == "loads.gas"


def _firing_side_change(res) -> float:
    return [a for a in res.side_change_crank_angles_deg if 360.0 < a < 400.0][0]


def _first_impact_on_the_major_thrust_wall(cfg, res) -> tuple[float, float]:
    """(cycle phase [deg], |v_n-| [m/s]) of the first impact on the -x wall (the contact whose
    normal points to +x) after 330 deg of the first counted cycle."""
    walls = {c.name for c in cfg.limiters if c.kind == "slot" and c.normal[0] > 0.0}
    turned = np.unwrap(res.theta, period=FOUR_PI)
    for ev in res.log.impacts:
        if ev.t >= res.counted_from and ev.name in walls:
            th = np.degrees(np.interp(ev.t, res.t, turned)) % 720.0
            if 330.0 <= th < 420.0:
                return float(th), float(abs(ev.vn_before))
    raise AssertionError("no impact on the major-thrust wall near the firing TDC")


def test_pin_offset_rocks_the_piston_across_as_the_quasi_static_forces_say(piston, slap) -> None:
    """A gudgeon-pin offset delta = -+1 mm, checked against the quasi-static wall forces of the
    ideal crank-slider (``piston_side_force``, independent of the chain's equations). The gas
    moment delta F about the pin shares the side force unequally between crown and skirt:
    towards the major-thrust wall (-x, delta < 0) the skirt changes walls 20 deg before the
    firing TDC and the crown 9 deg after it; the other way the crown leads (at 350 deg) and the
    skirt follows at 378 deg (no offset: both at 360). Each point leaves its wall 0-3 deg after
    its force's sign change (measured 1.3-2.6 deg: the start of the traverse); the pin's side
    change waits for the lagging point, later for both offsets (367.5 / 375.9 / 383.8 deg),
    shifted as the lagging point's force (quasi-static 8.8 / 17.8 deg, measured 8.3 / 16.3).
    The first slap on the major-thrust wall comes earlier and softer with the offset towards it
    (352.7 deg, 0.32 m/s) than the other way (361.4 deg, 0.36 m/s) or without (367.9 deg, 0.47 m/s)."""
    cases = {0.0: (piston, slap)}
    for d in (-1e-3, 1e-3):
        cfg = with_pin_offset("piston", d)
        cases[d] = (cfg, run_slap(cfg, cycles=3, skip_cycles=1))
    assert slot_axis_x(cases[-1e-3][0]) == pytest.approx(-1e-3, abs=1e-15)
    quasi, moved = {}, {}
    for d, (cfg, res) in cases.items():
        assert res.side_changes_per_cycle == 6.0
        assert slot_points_m(cfg) == {"crown": 0.015, "skirt": -0.020}
        quasi[d] = quasi_static_sign_changes(cfg, 300.0, 420.0)
        assert all(len(z) == 1 for z in quasi[d].values()), quasi[d]
        moved[d] = wall_transfers(cfg, res, 330.0, 420.0)
        for name in ("crown", "skirt"):
            assert 0.0 < moved[d][name][0] - quasi[d][name][0] < 3.0, (d, name, moved[d], quasi[d])
            assert moved[d][name][0] < moved[d][name][1]  # it reaches the other wall
    q = {d: {k: float(v[0]) for k, v in z.items()} for d, z in quasi.items()}
    assert q[0.0]["crown"] == pytest.approx(360.0, abs=0.01) and q[0.0]["skirt"] == pytest.approx(360.0, abs=0.01)
    assert q[-1e-3]["skirt"] < 345.0 < 365.0 < q[-1e-3]["crown"]
    assert q[1e-3]["crown"] < 355.0 < 375.0 < q[1e-3]["skirt"]
    ref = _firing_side_change(slap)
    firing = {d: _firing_side_change(cases[d][1]) for d in (-1e-3, 1e-3)}
    assert ref < firing[-1e-3] < firing[1e-3]
    for d, lagging in ((-1e-3, "crown"), (1e-3, "skirt")):
        assert abs((firing[d] - ref) - (q[d][lagging] - 360.0)) < 2.0, (d, firing, ref, q[d])
    slaps = {d: _first_impact_on_the_major_thrust_wall(*cases[d]) for d in cases}
    assert slaps[-1e-3][0] < 360.0 < slaps[1e-3][0] < slaps[0.0][0]
    assert slaps[-1e-3][1] < slaps[1e-3][1] < slaps[0.0][1]


def test_pin_offset_needs_the_slots_on_the_pin_line() -> None:
    from mbs_pendulum.errors import ConfigError

    with pytest.raises(ConfigError) as ei:
        load_config("piston", {"loads.gas.pin_offset_m": 1e-3})
    assert ei.value.field == "loads.gas.pin_offset_m"
