"""The DFKI double pendulum's published model, read in the authors' parameterisation, against
their equations written out here independently (joint coordinates, ``model/plant.py`` of
dfki-ric-underactuated-lab/double_pendulum as ``published_model.yaml`` describes it):

    M11 = I1 + I2 + m2 l1^2 + 2 m2 l1 r2 cos q2 + gr^2 Ir + Ir,  M12 = I2 + m2 l1 r2 cos q2 - gr Ir,
    M22 = I2 + gr^2 Ir,  C = m2 l1 r2 sin q2 [[-2 qd2, -qd2], [qd1, 0]],
    G = [-g m1 r1 sin q1 - g m2 (l1 sin q1 + r2 sin(q1 + q2)), -g m2 r2 sin(q1 + q2)],
    F_i = b_i qd_i + cf_i atan(100 qd_i),   M qdd + C qd - G + F = tau,

integrated by scipy with the measured torques interpolated linearly between samples, and
compared with ``predict`` (absolute angles psi1 = q1, psi2 = q1 + q2).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from mbs_pendulum.data import Run, read_experiments
from mbs_pendulum.prediction import load_model, predict_run
from tests.conftest import SHARED_DATA

DFKI = SHARED_DATA / "dfki" / "design_C.1"
#: a made-up set in the same format (so the check runs where the shared data are absent)
SYNTHETIC = {"I1": 0.04, "I2": 0.045, "Ir": 7e-5, "b1": 0.002, "b2": 0.0015, "cf1": 0.1, "cf2": 0.08, "g": 9.81,
             "gr": 6.0, "l1": 0.2, "l2": 0.3, "m1": 0.6, "m2": 0.55, "r1": 0.18, "r2": 0.24}


def authors_rhs(p: dict[str, float], t_rec: np.ndarray, tau_rec: np.ndarray):
    """d/dt (q1, q2, qd1, qd2) of the authors' model, tau(t) interpolated linearly."""
    I1, I2, Ir, gr, g = p["I1"], p["I2"], p["Ir"], p["gr"], p["g"]
    m1, m2, l1, r1, r2 = p["m1"], p["m2"], p["l1"], p["r1"], p["r2"]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q1, q2, qd1, qd2 = y
        c2, s2 = np.cos(q2), np.sin(q2)
        M = np.array([[I1 + I2 + m2 * l1**2 + 2 * m2 * l1 * r2 * c2 + gr**2 * Ir + Ir, I2 + m2 * l1 * r2 * c2 - gr * Ir],
                      [I2 + m2 * l1 * r2 * c2 - gr * Ir, I2 + gr**2 * Ir]])
        C = m2 * l1 * r2 * s2 * np.array([[-2 * qd2, -qd2], [qd1, 0.0]])
        G = np.array([-g * m1 * r1 * np.sin(q1) - g * m2 * (l1 * np.sin(q1) + r2 * np.sin(q1 + q2)),
                      -g * m2 * r2 * np.sin(q1 + q2)])
        qd = np.array([qd1, qd2])
        F = np.array([p["b1"], p["b2"]]) * qd + np.array([p["cf1"], p["cf2"]]) * np.arctan(100.0 * qd)
        tau = np.array([np.interp(t, t_rec, tau_rec[:, 0]), np.interp(t, t_rec, tau_rec[:, 1])])
        return np.concatenate([qd, np.linalg.solve(M, tau - C @ qd + G - F)])

    return rhs


def authors_angles(p: dict[str, float], run: Run) -> np.ndarray:
    """psi (samples, 2) of the authors' model from run's first sample, piece by piece between
    the record's samples (the interpolant's kinks)."""
    rhs = authors_rhs(p, run.t, run.tau)
    y = np.array([run.psi[0, 0], run.psi[0, 1] - run.psi[0, 0], run.omega[0, 0], run.omega[0, 1] - run.omega[0, 0]])
    q = [y[:2]]
    for a, b in zip(run.t[:-1], run.t[1:]):
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
        q.append(y[:2])
    q = np.array(q)
    return np.column_stack([q[:, 0], q[:, 0] + q[:, 1]])


def write_published(folder: Path, values: dict[str, float]) -> Path:
    doc = {"description": "synthetic", "dfki_parameters": {k: {"value": v} for k, v in values.items()},
           "parameters": {"m1": values["m1"]}}
    path = folder / "published_model.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def synthetic_run() -> Run:
    rng = np.random.default_rng(0)
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.0018, 0.0035, 399)]))
    tau = np.column_stack([0.5 * np.sin(10 * t), 0.6 * np.sin(5 * t + 1.0)]) + 0.01 * rng.normal(size=(t.size, 2))
    psi0, omega0 = np.array([0.1, -0.2]), np.array([0.5, 1.0])
    psi = np.tile(psi0, (t.size, 1))
    return Run("synthetic", t, psi, np.tile(omega0, (t.size, 1)), tau=tau, tau_joints=(1, 2))


def test_predict_reads_the_authors_parameterisation(tmp_path: Path) -> None:
    """A synthetic set of their parameters: predict's model follows their equations to 1e-8 rad
    over 1 s of a jittered torque record (and differs from them by far more with the rotor
    inertia left out, so the check sees it)."""
    path = write_published(tmp_path, SYNTHETIC)
    cfg = load_model(path, 2)
    run = synthetic_run()
    ours = predict_run(cfg, run, None).psi_model
    theirs = authors_angles(SYNTHETIC, run)
    assert float(np.max(np.abs(ours - theirs))) < 1e-8
    no_rotor = authors_angles({**SYNTHETIC, "Ir": 0.0}, run)
    assert float(np.max(np.abs(no_rotor - theirs))) > 1e-3


@pytest.mark.skipif(not (DFKI / "published_model.yaml").is_file(),
                    reason=f"the DFKI design_C.1 set is not at {DFKI} (set MBS_PENDULUM_DATA)")
def test_the_shared_published_model_against_the_authors_equations() -> None:
    """The real published_model.yaml on the first second of a real run (its own late samples)."""
    doc = yaml.safe_load((DFKI / "published_model.yaml").read_text())
    values = {k: float(v["value"]) for k, v in doc["dfki_parameters"].items()}
    cfg = load_model(DFKI / "published_model.yaml", 2)
    data = read_experiments(DFKI)
    run = data.runs[2]
    k = int(np.searchsorted(run.t, run.t[0] + 1.0))
    part = Run(run.name, run.t[:k], run.psi[:k], run.omega[:k], tau=run.tau[:k], tau_joints=run.tau_joints)
    ours = predict_run(cfg, part, None).psi_model
    theirs = authors_angles(values, part)
    assert float(np.max(np.abs(ours - theirs))) < 1e-8
