"""An experiment folder from a generator that shares nothing with the project's model code.

A double pendulum written from scratch in its own conventions — angles theta_1 (link 1
from the *upward* vertical) and the *relative* angle phi = theta_2 - theta_1, each link a
uniform rod with a point mass at its end, joint friction mu tanh(w / w_s) + b w (a tanh
law, not eq. 3's arctan) — integrated by ``scipy.integrate.solve_ivp`` (LSODA), then
sampled like a bench rig: 400 Hz, 12-bit encoders (quantisation 2 pi / 4096) with
white noise, and velocity columns from a Savitzky–Golay filter of the quantised angles (as
real rigs provide filtered velocities). Each release from large angles is chaotic for a
while, then decays. The folder is in the data format (psi from the downward vertical,
absolute), cut into pieces, with no model attached.

    python comparisons/independent_rig.py --out DIR [--releases 15] [--release-s 50] [--piece-s 10]

Then ``mbs-pendulum close-loop DIR --out OUT`` (no --model: the start comes from the data).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.integrate import solve_ivp
from scipy.signal import savgol_filter

G = 9.81
#: the rig: rod masses and lengths [kg, m], tip masses [kg], joint friction (mu [N m], w_s [rad/s], b [N m s])
ROD_KG = (0.08, 0.06)
ROD_M = (0.18, 0.22)
TIP_KG = (0.05, 0.03)
MU_NM = (1.2e-3, 4e-4)
W_S = (0.05, 0.05)
B_NMS = (1.5e-4, 3e-5)


def _mass_and_forces(th1: float, ph: float, w1: float, wp: float) -> tuple[np.ndarray, np.ndarray]:
    """Mass matrix and generalised forces in (theta_1, phi), Lagrange's equations of the two
    rods with tip masses; theta from the upward vertical, so gravity destabilises theta = 0."""
    m1, m2 = ROD_KG
    l1, l2 = ROD_M
    p1, p2 = TIP_KG
    # link 1: rod (COM at l1/2, I = m l^2/12) + tip mass p1 at l1; link 2 hangs at the tip of link 1
    I1 = m1 * l1**2 / 3 + p1 * l1**2
    mass2 = m2 + p2
    s2 = (m2 * l2 / 2 + p2 * l2) / mass2  # COM of link 2 from its joint
    I2c = m2 * l2**2 / 12 + m2 * (l2 / 2 - s2) ** 2 + p2 * (l2 - s2) ** 2  # about its COM
    th2 = th1 + ph
    c = math.cos(ph)
    # kinetic energy in absolute angle rates (th1', th2'), then to (th1', phi')
    A11 = I1 + mass2 * l1**2
    A22 = I2c + mass2 * s2**2
    A12 = mass2 * l1 * s2 * c
    Tm = np.array([[1.0, 0.0], [1.0, 1.0]])  # (th1', th2') = Tm (th1', phi')
    Mabs = np.array([[A11, A12], [A12, A22]])
    M = Tm.T @ Mabs @ Tm
    w2 = w1 + wp
    h = mass2 * l1 * s2 * math.sin(ph)  # velocity-product terms in absolute rates
    cor_abs = np.array([-h * w2**2, h * w1**2])
    a1 = (m1 * l1 / 2 + p1 * l1 + mass2 * l1) * G
    a2 = mass2 * s2 * G
    grav_abs = np.array([a1 * math.sin(th1), a2 * math.sin(th2)])  # upward vertical: destabilising
    fric = np.array([-(MU_NM[0] * math.tanh(w1 / W_S[0]) + B_NMS[0] * w1),
                     -(MU_NM[1] * math.tanh(wp / W_S[1]) + B_NMS[1] * wp)])  # on (theta_1, phi)
    Q = Tm.T @ (grav_abs - cor_abs) + fric
    return M, Q


def rhs(_t: float, y: np.ndarray) -> np.ndarray:
    th1, ph, w1, wp = y
    M, Q = _mass_and_forces(th1, ph, w1, wp)
    acc = np.linalg.solve(M, Q)
    return np.array([w1, wp, acc[0], acc[1]])


def record(out: Path, releases: int, release_s: float, piece_s: float, rate_hz: float = 400.0,
           noise_rad: float = 2e-4, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    q = 2 * math.pi / 4096
    entries = []
    for r in range(releases):
        # released at rest from large angles (measured from the top: near pi is hanging)
        y0 = [math.pi + rng.uniform(-2.4, 2.4), rng.uniform(-2.5, 2.5), 0.0, 0.0]  # theta_1 from the top
        t = np.arange(0.0, release_s, 1.0 / rate_hz)
        sol = solve_ivp(rhs, (0.0, t[-1]), y0, t_eval=t, method="LSODA", rtol=1e-10, atol=1e-12)
        th1, ph = sol.y[0], sol.y[1]
        psi1 = th1 - math.pi  # from the downward vertical
        psi2 = th1 + ph - math.pi
        psi = np.column_stack([psi1, psi2]) + rng.normal(0.0, noise_rad, (t.size, 2))
        psi = np.round(psi / q) * q
        omega = savgol_filter(psi, 21, 3, deriv=1, delta=1.0 / rate_hz, axis=0)
        n_per = int(round(piece_s * rate_hz))
        for k in range(t.size // n_per):
            sl = slice(k * n_per, (k + 1) * n_per)
            name = f"release{r:02d}_piece{k}"
            cols = np.column_stack([t[sl] - t[sl][0], psi[sl], omega[sl]])
            np.savetxt(out / f"{name}.csv", cols, delimiter=",", header="t,psi1,psi2,omega1,omega2", comments="",
                       fmt=["%.5f", "%.6f", "%.6f", "%.5f", "%.5f"])
            entries.append({"name": name, "file": f"{name}.csv", "kind": "free"})
    manifest = {"rig": "double pendulum, independent generator (comparisons/independent_rig.py), free swing",
                "links": 2, "sample_rate_hz": rate_hz, "forcing": None,
                "source": "generated; rods with tip masses, tanh joint friction, 12-bit encoders",
                "experiments": entries}
    (out / "experiments.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--releases", type=int, default=15)
    ap.add_argument("--release-s", type=float, default=50.0)
    ap.add_argument("--piece-s", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    out = record(Path(args.out), args.releases, args.release_s, args.piece_s, seed=args.seed)
    print(f"wrote {out}/experiments.yaml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
