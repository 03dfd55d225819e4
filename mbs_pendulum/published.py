"""Models published with measured data (``published_model.yaml`` in an experiment folder).

Two parameterisations are read, each as its authors define it:

* ``dfki_parameters`` (DFKI RIC Underactuated Lab's double pendulum, ``model/plant.py`` of
  their ``double_pendulum`` repository): in joint coordinates q (q_1 from hanging down, q_j
  the relative angle of joint j), per link the mass m_i [kg], the joint-to-COM distance r_i
  [m], the joint-to-joint length l_i [m], the inertia I_i about the JOINT axis [kg m^2]; the
  rotor inertia Ir [kg m^2] of every motor through the gear ratio gr [-]; viscous b_i
  [N m s/rad] and Coulomb friction cf_i atan(100 q_dot_i) [N m] on the joint velocities;
  g [m/s^2]. Their equations (the double pendulum)

      M11 = I1 + I2 + m2 l1^2 + 2 m2 l1 r2 cos q2 + gr^2 Ir + Ir,
      M12 = I2 + m2 l1 r2 cos q2 - gr Ir,   M22 = I2 + gr^2 Ir,
      G = [-g m1 r1 sin q1 - g m2 (l1 sin q1 + r2 sin(q1 + q2)), -g m2 r2 sin(q1 + q2)],
      M q'' + C q' - G + F = tau,   F_i = b_i q'_i + cf_i atan(100 q'_i),

  are the chain's on the absolute angles psi_i = q_1 + ... + q_i with the lumped set
  (a_i = m_i r_i + t_i l_i, t_i = sum_{k>i} m_k)

      B_i = I_i + t_i l_i^2,   N_ij = l_i a_j,   M_i = g a_i,

  eq. 3 with T_i = cf_i pi / 2, eps_i = 100 s/rad, c_i = b_i, and the rotors of
  ``effects.rotor_inertia`` with J_j = Ir and signed ratios r_1 = gr, r_j = -gr (their
  - gr Ir in M12: the elbow rotor turns against its joint), i.e. the constant
  Ir [[2 gr^2 + 2 gr + 1, -(gr^2 + gr)], [-(gr^2 + gr), gr^2]] on the absolute angles. The
  motors' measured torques drive it (forcing ``joint_torque``).
* ``parameters`` (the Multi-Arm pendulum sets, Kaheman et al. 2022): per link m [kg], a
  (pivot->COM) [m], L (joint->joint) [m], I (about the COM) [kg m^2], a viscous coefficient
  k [N m s] on the relative joint velocity, and g [m/s^2]; angles from the upward vertical
  (the CSVs here already use psi = theta - pi). This maps them onto the chain config: a
  physical chain, per-joint viscous damping, no dry friction, no forcing.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from .errors import DataError

#: the regularisation of the authors' Coulomb law cf atan(100 q_dot) [s/rad]
DFKI_EPS_S = 100.0


def published_config(folder: str | Path, links: int, filename: str = "published_model.yaml") -> dict[str, Any]:
    """Config document (for ``config.build_config``) of a folder's published model."""
    path = Path(folder) / filename
    if not path.is_file():
        raise DataError(str(path), "no published model in this folder")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise DataError(str(path), f"not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if isinstance(doc, dict) and isinstance(doc.get("dfki_parameters"), dict):
        return dfki_config(doc, links, str(path), Path(folder).name)
    par = (doc or {}).get("parameters") if isinstance(doc, dict) else None
    if not isinstance(par, dict):
        raise DataError(str(path), "expected a 'parameters' (or 'dfki_parameters') mapping")

    def get(key: str) -> float:
        if key not in par:
            raise DataError(str(path), f"missing parameter '{key}'")
        return float(par[key])

    link_list = []
    for i in range(1, links + 1):
        a = get(f"a{i}")
        L = float(par.get(f"L{i}", 2 * a))  # the last link's length does not enter the dynamics
        link_list.append({"mass_kg": get(f"m{i}"), "com_m": a, "inertia_com_kgm2": get(f"I{i}"), "length_m": L})
    return {
        "name": f"published-{Path(folder).name}",
        "description": str(doc.get("description", "published model"))[:200],
        "gravity_mps2": get("g"),
        "chain": {"links": link_list},
        "resistance": {"units": "si", "convention": "per_joint", "dry_torque": [0.0] * links,
                       "eps_s": [1000.0] * links, "viscous": [get(f"k{i}") for i in range(1, links + 1)]},
        "forcing": {"type": "none"},
    }


def dfki_config(doc: dict[str, Any], links: int, file: str, name: str) -> dict[str, Any]:
    """The config document of the ``dfki_parameters`` block (module docstring)."""
    par = doc["dfki_parameters"]

    def get(key: str) -> float:
        entry = par.get(key)
        value = entry.get("value") if isinstance(entry, dict) else entry
        if value is None:
            raise DataError(file, f"dfki_parameters: missing '{key}'")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise DataError(file, f"dfki_parameters.{key}: '{value}' is not a number") from None
        if not math.isfinite(v):
            raise DataError(file, f"dfki_parameters.{key}: not a finite number")
        return v

    g = get("g")
    m = [get(f"m{i}") for i in range(1, links + 1)]
    r = [get(f"r{i}") for i in range(1, links + 1)]
    ell = [get(f"l{i}") for i in range(1, links + 1)]
    inertia = [get(f"I{i}") for i in range(1, links + 1)]
    tail = [sum(m[i + 1:]) for i in range(links)]
    a = [m[i] * r[i] + tail[i] * ell[i] for i in range(links)]
    B = [inertia[i] + tail[i] * ell[i] ** 2 for i in range(links)]
    N = {f"{i + 1}{j + 1}": ell[i] * a[j] for i in range(links) for j in range(i + 1, links)}
    out: dict[str, Any] = {
        "name": f"published-{name}",
        "description": (f"the authors' model ({file}, dfki_parameters) in their parameterisation: inertias about "
                        "the joint axes, rotor inertia Ir through the gear ratio gr, Coulomb cf atan(100 q_dot)"),
        "gravity_mps2": g,
        "chain": {"lumped": {"units": "si", "B": B, "N": N, "M": [g * x for x in a]}},
        "resistance": {"units": "si", "convention": "per_joint",
                       "dry_torque": [get(f"cf{i}") * math.pi / 2.0 for i in range(1, links + 1)],
                       "eps_s": [DFKI_EPS_S] * links, "viscous": [get(f"b{i}") for i in range(1, links + 1)]},
        "forcing": {"type": "joint_torque"},
    }
    if "Ir" in par and get("Ir") > 0.0:
        gr = get("gr")
        out["effects"] = {"rotor_inertia": {"inertia_kgm2": [get("Ir")] * links,
                                            "gear_ratio": [gr] + [-gr] * (links - 1)}}
    return out
