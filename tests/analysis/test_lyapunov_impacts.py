"""Lyapunov spectra, monodromy and saltation matrices through impacts and permanent contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analytic import ChainModel, SquareWave
from analytic.events import integrate_events
from analytic.limiters import angle_stop, pack
from mbs_pendulum.analysis.benettin import basis_with_first, rank_loss
from mbs_pendulum.analysis.bouncing_ball import BouncingBall
from mbs_pendulum.analysis.hybrid import hybrid_monodromy
from mbs_pendulum.analysis.lyapunov import lyapunov_spectrum
from mbs_pendulum.analysis.poincare import off_contact_start
from mbs_pendulum.analysis.saltation import event_saltation
from mbs_pendulum.config import load_config
from tests.conftest import c1_model

# ---------------------------------------------------------------------------- textbook


def _stable_orbit(ball: BouncingBall) -> dict:
    return next(o for o in ball.period_one_orbits() if o["stable"])



def _switch_time_column(model, contacts, x, t0, T, dt=1e-6):
    """d x(t0 + T) / d(time shift of the square wave's switches), by central differences
    of two event-driven runs (the column the propagator's 7th row gives in closed form)."""
    f = model.forcing

    def end(shift):
        m = ChainModel(model.lumped, model.resistance,
                       SquareWave(f.amplitude_nm, f.omega_rad_s, f.phase_rad + f.omega_rad_s * shift, f.duty))
        return integrate_events(m, contacts, x, np.array([t0, t0 + T]), 1e-12, 1e-14)[0].x[-1]

    return (end(dt) - end(-dt)) / (2 * dt)

def test_bouncing_ball_period_one_orbit_real_multipliers():
    """Exact bouncing ball, stable period-1 orbit with two real multipliers (-0.30, -0.83):
    the exponents log|mu| / T by the saltation/QR machinery, the phase exponent exactly 0,
    the sum 2 log(e) / T (det S = e^2 per impact). Finite-time error ~0.8 / N impacts."""
    ball = BouncingBall(0.37, 2 * math.pi, 0.5)
    orbit = _stable_orbit(ball)
    assert np.all(np.isreal(orbit["multipliers"]))
    lam = ball.lyapunov_spectrum(orbit["t_star"] + 1e-3, 1.01 * orbit["v_plus"], impacts=2000, transient=200)
    assert lam[0] == 0.0
    np.testing.assert_allclose(lam[1:], orbit["exponents"][:2], atol=1e-3)
    assert abs(lam[1] - lam[2]) > 0.9  # two distinct exponents, not a complex pair
    assert lam.sum() == pytest.approx(2 * math.log(0.5) / ball.period_s, rel=1e-9)


def test_bouncing_ball_complex_pair_and_unstable_branch():
    ball = BouncingBall(0.3, 2 * math.pi, 0.5)
    orbit = _stable_orbit(ball)
    assert np.iscomplexobj(orbit["multipliers"]) and abs(orbit["multipliers"][0].imag) > 0.1
    lam = ball.lyapunov_spectrum(orbit["t_star"], 0.99 * orbit["v_plus"], impacts=2000, transient=200)
    np.testing.assert_allclose(lam[1:], math.log(0.5) / ball.period_s, atol=2e-3)
    unstable = [o for o in ball.period_one_orbits() if not o["stable"]]
    assert unstable and unstable[0]["exponents"][0] > 0.5


# ---------------------------------------------------------------------------- chain


def _impacting_c1(e: float = 0.8):
    """C1 at 0.5 Hz with a stop on link 1 at 0.2 rad: repeated impacts, no sticking."""
    return c1_model(0.5), [angle_stop(3, "max", 0.2, e, link=1, name="stop")]


def test_saltation_determinant_is_e_squared():
    model, contacts = _impacting_c1(0.6)
    T = model.forcing.period_s
    recs = []
    integrate_events(model, contacts, np.zeros(6), np.array([0.0, 10 * T]), record=recs)
    impacts = [r for r in recs if r.kind == "impact"]
    assert len(impacts) >= 5
    p, G = model.packed(0.0), pack(contacts, 3)
    for r in impacts:
        S = event_saltation(p, G, np.array([0.6]), r)
        assert np.linalg.det(S) == pytest.approx(0.36, rel=1e-6)
        assert rank_loss(S) == 0


def test_plastic_impacts_and_contact_onsets_lose_one_and_two_directions():
    for name, loss in (("fig3_quasiperiodic_impacts", 1), ("fig3_periodic", 2)):
        cfg = load_config(name)
        contacts = cfg.limiters
        T = cfg.model.forcing.period_s
        recs = []
        integrate_events(cfg.model, contacts, cfg.x0, np.array([0.0, 70 * T]), record=recs)
        p, G = cfg.model.packed(0.0), pack(contacts, 3)
        losses = {rank_loss(event_saltation(p, G, np.array([0.0]), r)) for r in recs
                  if r.kind == "impact" and r.t > 50 * T}  # on the attractor
        assert max(losses) == loss, name


def test_sum_rule_through_impacts():
    """sum lambda = <tr J> + (1/t) sum log det S, and log det S = 2 log e per impact."""
    model, contacts = _impacting_c1(0.8)
    r = lyapunov_spectrum(model, np.zeros(6), periods=20, transient_periods=10, contacts=contacts)
    span = 20 * model.forcing.period_s
    assert r.impacts > 20 and r.sticks == 0
    assert r.mean_log_det_saltation == pytest.approx(r.impacts * 2 * math.log(0.8) / span, rel=1e-9)
    assert r.exponents.sum() == pytest.approx(r.mean_divergence + r.mean_log_det_saltation, rel=1e-5)
    assert np.min(np.abs(r.exponents)) < 1e-12  # the phase direction


def _free_state_on_attractor(cfg, contacts, periods: int = 60):
    """A state on the attractor where the contact is open (start of a monodromy)."""
    return off_contact_start(cfg.model, contacts, cfg.x0, periods)


@pytest.mark.parametrize("case", ["fig3_periodic", "impacting_c1"])
def test_monodromy_through_impacts_matches_finite_differences(case):
    """The saltation-built monodromy against central differences of the event-driven
    stroboscopic map (independent: no tangent equations, no saltation matrices)."""
    if case == "impacting_c1":
        model, contacts = _impacting_c1(0.8)

        class _C:  # the helper's view of a config
            pass

        cfg = _C()
        cfg.model, cfg.x0 = model, np.zeros(6)
    else:
        cfg = load_config(case)
        contacts = cfg.limiters
        model = cfg.model
    t0, x = _free_state_on_attractor(cfg, contacts)
    T = model.forcing.period_s
    _, M = hybrid_monodromy(model, contacts, x, t0, 1, h_max=0.001)

    def P(y):
        return integrate_events(model, contacts, y, np.array([t0, t0 + T]), 1e-12, 1e-14)[0].x[-1]

    d = 1e-5  # below ~1e-6 the event-location and tolerance noise of P dominates
    Mfd = np.column_stack([(P(x + d * np.eye(6)[j]) - P(x - d * np.eye(6)[j])) / (2 * d) for j in range(6)])
    assert np.abs(M - Mfd).max() <= 2e-5 * max(1.0, np.abs(M).max())


def test_fig3_spectra_signatures():
    """Periodic: 0 (phase) and negatives, two -inf (sliding); chaotic: one positive, two
    -inf; quasi-periodic with sliding: a second near-zero exponent, two -inf; the
    quasi-periodic torus with plastic impacts only: a second near-zero exponent, one -inf."""
    out = {}
    for name, periods in (("fig3_periodic", 30), ("fig3_chaotic", 100), ("fig3_quasiperiodic", 200),
                          ("fig3_quasiperiodic_impacts", 200)):
        cfg = load_config(name)
        contacts = cfg.limiters
        r = lyapunov_spectrum(cfg.model, cfg.x0, periods=periods, transient_periods=50, contacts=contacts)
        assert r.exponents.size == 7
        out[name] = r.exponents
    per, cha = out["fig3_periodic"], out["fig3_chaotic"]
    qp, qpi = out["fig3_quasiperiodic"], out["fig3_quasiperiodic_impacts"]
    zero = 1e-12  # the phase exponent: round-off only
    assert abs(per[0]) < zero and np.all(per[1:5] < -0.1) and np.all(np.isneginf(per[5:]))
    assert cha[0] > 0.2 and abs(cha[1]) < zero and cha[2] < -0.1 and np.all(np.isneginf(cha[5:]))
    assert abs(qp[0]) < 0.02 and abs(qp[1]) < zero and qp[2] < -0.01 and np.all(np.isneginf(qp[5:]))
    assert abs(qpi[0]) < 0.02 and abs(qpi[1]) < zero and qpi[2] < -0.03 and np.isneginf(qpi[6])
    assert np.isfinite(qpi[5])


def test_periodic_orbit_lyapunov_sum_matches_floquet():
    """On the period-1 sliding orbit the finite exponents sum to the sum of log|mu| / T of
    the non-zero Floquet multipliers of the monodromy through the impacts."""
    cfg = load_config("fig3_periodic")
    contacts = cfg.limiters
    T = cfg.model.forcing.period_s
    t0, x = _free_state_on_attractor(cfg, contacts)
    _, M = hybrid_monodromy(cfg.model, contacts, x, t0, 1, h_max=0.002)
    mu = np.linalg.eigvals(M)
    live = mu[np.abs(mu) > 1e-8]
    assert live.size == 4  # two multipliers are 0: the -inf pair
    r = lyapunov_spectrum(cfg.model, cfg.x0, periods=60, transient_periods=60, contacts=contacts)
    finite = r.exponents[np.isfinite(r.exponents)]
    assert finite.sum() == pytest.approx(float(np.sum(np.log(np.abs(live)))) / T, rel=1e-2)


def test_phase_column_through_impacts_and_switches():
    """The forcing-phase column of the tangent map over one period with impacts and
    square-wave switches, against central differences of the phase-shifted forcing."""
    from mbs_pendulum.analysis.hybrid import propagate

    cfg = load_config("c1_stop")
    contacts = cfg.limiters
    model = cfg.model
    T = model.forcing.period_s
    t0, x = _free_state_on_attractor(cfg, contacts, 30)
    Phi = np.eye(7)
    span = propagate(model, contacts, x, t0, 1, Phi, h_max=0.0005)
    assert span.impacts >= 1
    col = _switch_time_column(model, contacts, x, t0, T)
    np.testing.assert_allclose(Phi[:6, 6], col, atol=1e-5 * np.abs(col).max())
    np.testing.assert_array_equal(Phi[6], [0, 0, 0, 0, 0, 0, 1])


def test_cli_lyapunov_with_limiters(capsys):
    import json

    from mbs_pendulum.cli import main

    assert main(["lyapunov", "fig3_periodic", "--periods", "5", "--transient", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["exponents"]) == 7 and out["exponents"][-2:] == ["-inf", "-inf"]
    assert out["periods"] == 5 and out["events"]["singular_saltations"] >= 5


def test_window_starting_on_a_sliding_contact():
    """The chain rests on the barrier for good (q = 1.5 N m, 0.5 Hz): the span starts in
    permanent contact, so the off-manifold directions are removed at once (two -inf, no
    Baumgarte rates near -10 1/s among the finite ones) and the finite exponents sum to the
    sum of log|mu| / T of the non-zero multipliers of the projected monodromy."""
    from analytic import ChainModel, SineForcing
    from analytic.limiters import point_line

    cfg = load_config("fig3_periodic")
    bar = point_line(cfg.physical.length_m, 3, 0.2, [0, 1], -0.57, 0.0, "barrier")
    model = ChainModel(cfg.model.lumped, cfg.model.resistance, SineForcing(1.5, 2 * np.pi * 0.5))
    T = model.forcing.period_s
    r = lyapunov_spectrum(model, cfg.x0, periods=40, transient_periods=100, contacts=[bar])
    assert r.impacts == 0 and np.sum(np.isneginf(r.exponents)) == 2
    finite = r.exponents[np.isfinite(r.exponents)]
    assert finite.size == 5 and finite.min() > -2.0 and np.min(np.abs(finite)) < 1e-12
    x = integrate_events(model, [bar], cfg.x0, np.array([0.0, 100 * T]))[0].x[-1]
    _, M = hybrid_monodromy(model, [bar], x, 100 * T, 1)
    mu = np.linalg.eigvals(M)
    live = mu[np.abs(mu) > 1e-8]
    assert live.size == 4
    assert finite.sum() == pytest.approx(float(np.sum(np.log(np.abs(live)))) / T, rel=2e-2)


@pytest.mark.parametrize("name", ["c1_stop", "fig3_chaotic", "fig3_periodic"])
def test_largest_exponent_against_finite_differences_along_the_trajectory(name):
    """The growth of one perturbation through impacts (and sliding) by the variational
    equations + saltation matrices against central differences of the event-driven
    one-period map along the same reference trajectory, from a start off the obstacle
    (on a sliding contact the map is only one-sided differentiable)."""
    import math

    from mbs_pendulum.analysis.lyapunov import finite_difference_largest

    cfg = load_config(name)
    contacts = cfg.limiters
    t0, x = off_contact_start(cfg.model, contacts, cfg.x0, 50)
    v0 = np.ones(6) / math.sqrt(6)
    basis = basis_with_first(v0, 7)
    # the differences a decade tighter than the function's default (its perturbed flows at
    # 1e-13): a perturbation that moves the step sequence jumps the end state by ~rtol, and
    # at the default that jump over d0 put c1_stop's estimate at 0.02566 against 0.02579-0.02580
    # at 1e-11 and 1e-12 (the variational 0.02580)
    fd = finite_difference_largest(cfg.model, x, 20, 0, v0, t0=t0, contacts=contacts, rtol=1e-11, atol=1e-13)
    r = lyapunov_spectrum(cfg.model, x, periods=20, t0=t0, contacts=contacts, basis=basis, h_max=0.001)
    assert r.column_exponents[0] == pytest.approx(fd, rel=3e-3, abs=1e-4)


def test_saltation_determinant_for_random_impacts():
    """det S = e^2 for a single-contact Newton impact at any state of the triple pendulum,
    for angle stops and point-on-line contacts alike (the velocity map has det -e, the
    rank-one term multiplies it by v_n+ / v_n- = -e); e = 0 loses exactly one direction."""
    from analytic import physical_from_lumped
    from analytic.events import EventRecord, impact_map, mass_matrix_p
    from analytic.limiters import point_line
    from tests.conftest import c1_lumped

    model = c1_model(0.5)
    ell = physical_from_lumped(c1_lumped(), last_length_m=0.2).length_m
    rng = np.random.default_rng(3)
    p = model.packed(0.7)
    for trial in range(40):
        e = float(rng.uniform(0.0, 1.0)) if trial % 5 else 0.0
        c = (angle_stop(3, "max", 0.3, e, joint=2) if trial % 2 else
             point_line(ell, 3, 0.2, [0.3, 1.0], -0.5, e))
        psi = rng.uniform(-1.0, 1.0, 3)
        v = rng.uniform(-2.0, 2.0, 3)
        J = c.jacobian(psi)
        if J @ v > -0.05:
            v -= (J @ v + 0.5) * J / (J @ J)  # approach the obstacle
        M = mass_matrix_p(p, psi)
        vp, L = impact_map(M, J[None, :], v, np.array([e]))
        rec = EventRecord(0.3, "impact", 0, np.concatenate([psi, v]), np.concatenate([psi, vp]), (), (), (0,), 0.7)
        S = event_saltation(p, pack([c], 3), np.array([e]), rec)
        if e > 0:
            assert np.linalg.det(S) == pytest.approx(e * e, rel=1e-6, abs=1e-12)
        else:
            assert rank_loss(S) == 1


def test_square_wave_switches_while_sliding():
    """The chain slides on the barrier for good under a 0.3 Hz square wave: every switch of
    the torque falls in permanent contact. From a tangent initial vector the growth (the
    constrained tangent dynamics; the switch saltation acts on the phase column only, see
    the next test) matches central differences of the one-period map."""

    from mbs_pendulum.analysis.lyapunov import finite_difference_largest
    from mbs_pendulum.analysis.saltation import constraint_projector

    cfg = load_config("fig3_periodic", {"forcing": {"type": "square", "amplitude_nm": 1.2,
                                                                          "frequency_hz": 0.3}})
    contacts = cfg.limiters
    T = cfg.model.forcing.period_s
    t0 = 40.1 * T
    tr, log = integrate_events(cfg.model, contacts, cfg.x0, np.array([0.0, t0, t0 + 10 * T]))
    assert not [e for e in log.events if e.t > t0 and e.kind in ("impact", "detach")]  # sliding throughout
    x = tr.x[1]
    P = constraint_projector(cfg.model.packed(0.0), pack(contacts, 3), [0], x, phase=False)
    v0 = P @ np.ones(6)
    v0 /= np.linalg.norm(v0)
    basis = basis_with_first(v0, 7)
    fd = finite_difference_largest(cfg.model, x, 10, 0, v0, t0=t0, contacts=contacts)
    r = lyapunov_spectrum(cfg.model, x, periods=10, t0=t0, contacts=contacts, basis=basis)
    assert r.column_exponents[0] == pytest.approx(fd, rel=1e-3)
    assert np.sum(np.isneginf(r.exponents)) == 2


def test_phase_column_while_sliding_through_switches():
    """The forcing-phase column over one period of permanent sliding with two square-wave
    switches (the switch saltation of the constrained field) against central differences
    of the phase-shifted forcing."""
    from mbs_pendulum.analysis.hybrid import propagate

    cfg = load_config("fig3_periodic", {"forcing": {"type": "square", "amplitude_nm": 1.2,
                                                                          "frequency_hz": 0.3}})
    contacts = cfg.limiters
    model = cfg.model
    T = model.forcing.period_s
    t0 = 40.1 * T
    x = integrate_events(model, contacts, cfg.x0, np.array([0.0, t0]))[0].x[-1]
    Phi = np.eye(7)
    span = propagate(model, contacts, x, t0, 1, Phi, h_max=0.0005)
    assert span.impacts == 0 and span.detachments == 0
    col = _switch_time_column(model, contacts, x, t0, T)
    assert np.abs(col).max() > 0.1  # the switches matter
    np.testing.assert_allclose(Phi[:6, 6], col, atol=1e-4 * np.abs(col).max())


@pytest.mark.parametrize("name", ["fig3_chaotic", "fig3_periodic"])
def test_phase_column_through_plastic_impacts_and_sliding(name):
    """Sine forcing (f_t from the closed form), plastic impacts, contact onsets and
    detachments over two periods: the phase column against the phase-shifted forcing."""
    from analytic.dynamics import ChainModel
    from analytic.forcing import SineForcing
    from mbs_pendulum.analysis.hybrid import propagate

    cfg = load_config(name)
    contacts = cfg.limiters
    model = cfg.model
    T = model.forcing.period_s
    t0, x = off_contact_start(model, contacts, cfg.x0, 30)
    Phi = np.eye(7)
    span = propagate(model, contacts, x, t0, 2, Phi, h_max=0.0005)
    assert span.impacts >= 1 and span.sticks >= 1
    f = model.forcing

    def end(shift):
        m = ChainModel(model.lumped, model.resistance,
                       SineForcing(f.amplitude_nm, f.omega_rad_s, f.phase_rad + f.omega_rad_s * shift))
        return integrate_events(m, contacts, x, np.array([t0, t0 + 2 * T]), 1e-12, 1e-14)[0].x[-1]

    dt = 1e-6
    col = (end(dt) - end(-dt)) / (2 * dt)
    np.testing.assert_allclose(Phi[:6, 6], col, atol=1e-4 * np.abs(col).max())


@pytest.mark.parametrize("name", ["fig3_periodic", "c1"])
def test_lyapunov_checkpoint_and_resume(name, tmp_path):
    """Chunks of periods with a checkpoint after each: an interrupted run resumed from the
    checkpoint gives the uninterrupted run's spectrum; the chunk size does not change it."""
    from mbs_pendulum.config import load_config

    cfg = load_config(name)
    contacts = cfg.limiters or None
    kw = dict(periods=12, transient_periods=5, contacts=contacts, chunk_periods=4)
    ref = lyapunov_spectrum(cfg.model, cfg.x0, **kw)
    ck = tmp_path / "ly.npz"

    def stop_at_9(k, running):
        if k == 9:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        lyapunov_spectrum(cfg.model, cfg.x0, checkpoint=ck, progress=stop_at_9, **kw)
    seen = []
    res = lyapunov_spectrum(cfg.model, cfg.x0, checkpoint=ck, resume=True, progress=lambda k, r: seen.append(k), **kw)
    assert seen[0] == 9  # continued from the checkpoint after period 8, not restarted
    np.testing.assert_allclose(res.exponents, ref.exponents, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(res.running, ref.running, rtol=1e-12, atol=1e-14)
    one = lyapunov_spectrum(cfg.model, cfg.x0, **{**kw, "chunk_periods": 100})
    np.testing.assert_allclose(one.exponents, ref.exponents, rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="another run"):
        lyapunov_spectrum(cfg.model, cfg.x0, checkpoint=ck, resume=True, **{**kw, "periods": 13})
