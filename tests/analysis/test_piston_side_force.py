"""The quasi-static wall forces of the ideal crank-slider (``analysis.piston_side_force``)
against a second derivation: Newton-Euler of rod and piston as a 6 x 6 linear system with the
accelerations by finite differences of the positions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbs_pendulum.analysis.piston_side_force import side_forces, sign_changes
from mbs_pendulum.analysis.piston_slap import with_pin_offset

ZC, ZS = 0.015, -0.020


def _newton_euler(cfg, psi1: float, delta: float) -> tuple[float, float]:
    """(N_crown, N_skirt) [N]: unknowns R (rod on piston at O3), B (crank on rod at O2), N_c,
    N_s; piston and rod momentum and moment equations; accelerations by central differences
    in time at the constant crank speed."""
    ph, law = cfg.physical, cfg.model.loads
    r, L = ph.length_m[:2]
    m2, m3, s2, s3, J2 = ph.mass_kg[1], ph.mass_kg[2], ph.com_m[1], ph.com_m[2], ph.inertia_com_kgm2[1]
    g, w = ph.gravity_mps2, float(cfg.x0[cfg.n_links])

    def pos(t):
        p1 = w * t
        p2 = math.asin((delta - r * math.sin(p1)) / L)
        o2 = np.array([r * math.sin(p1), -r * math.cos(p1)])
        e2 = np.array([math.sin(p2), -math.cos(p2)])
        return p2, o2, o2 + L * e2, o2 + s2 * e2

    t, h = psi1 / w, 1e-6
    (_, o2, o3, g2), lo, hi = pos(t), pos(t - h), pos(t + h)
    acc = [(hi[k] - 2 * np.asarray(pos(t)[k]) + lo[k]) / h ** 2 for k in range(4)]
    F = (law.pressure(psi1)[0] - law.crankcase_pa) * law.area_m2
    g3 = o3 + np.array([0.0, -s3])
    A, b = np.zeros((6, 6)), np.zeros(6)  # x = (Rx, Ry, Bx, By, Nc, Ns)
    A[0, [0, 4, 5]] = 1.0
    A[1, 1], b[1] = 1.0, m3 * acc[2][1] - F + m3 * g
    rel = {"R": o3 - g3, "c": o3 + np.array([0.0, -ZC]) - g3, "s": o3 + np.array([0.0, -ZS]) - g3,
           "P": o3 + np.array([-delta, 0.0]) - g3}
    A[2, 0], A[2, 1], A[2, 4], A[2, 5] = -rel["R"][1], rel["R"][0], -rel["c"][1], -rel["s"][1]
    b[2] = -rel["P"][0] * F  # the piston does not turn
    A[3, 2], A[3, 0], b[3] = 1.0, -1.0, m2 * acc[3][0]
    A[4, 3], A[4, 1], b[4] = 1.0, -1.0, m2 * acc[3][1] + m2 * g
    q2, q3 = o2 - g2, o3 - g2
    A[5, 2], A[5, 3], A[5, 0], A[5, 1] = -q2[1], q2[0], q3[1], -q3[0]
    b[5] = J2 * acc[0]
    x = np.linalg.solve(A, b)
    return float(x[4]), float(x[5])


@pytest.mark.parametrize("delta", [-1e-3, 0.0, 1e-3])
def test_closed_form_equals_newton_euler(delta: float) -> None:
    """Crown and skirt forces over the compression and power strokes: the two derivations agree
    to 1e-6 of the side force's scale (measured 7e-10: the finite differences' error), the
    sign changes of the closed form bracketed by the system's."""
    cfg = with_pin_offset("piston", delta)
    law = cfg.model.loads
    psi = np.radians(np.arange(300.3, 420.0, 2.5))  # not through 360: a zero there
    sf = side_forces(cfg.physical, law, cfg.x0[cfg.n_links], psi, ZC, ZS, delta)
    ne = np.array([_newton_euler(cfg, p, delta) for p in psi])
    scale = np.abs(sf.total_n).max()
    assert scale > 500.0
    assert np.abs(sf.crown_n - ne[:, 0]).max() <= 1e-6 * scale
    assert np.abs(sf.skirt_n - ne[:, 1]).max() <= 1e-6 * scale
    for k, col in (("crown_n", 0), ("skirt_n", 1)):
        (z,) = sign_changes(lambda p: getattr(side_forces(cfg.physical, law, cfg.x0[cfg.n_links], p, ZC, ZS, delta), k),
                            psi[0], psi[-1])
        i = int(np.searchsorted(psi, z))
        assert np.sign(ne[i - 1, col]) != np.sign(ne[i, col])
