"""Presliding friction (``effects.presliding_friction``, the joint-state term) in Exudyn: its
states z_j as ODE1 coordinates beside the kinematic tree.

A ``NodeGenericODE1`` holds z_1..z_n; an ``ObjectGenericODE1`` gives their rates through a
Python ``rhsUserFunction`` that reads the tree's joint rates w_j = q_dot_j at the solver's
stage (``mbs.GetNodeOutput(..., Coordinates_t, Current)``: the explicit solvers evaluate ODE1
and ODE2 right-hand sides at one stage state), and the tree's Python force function adds the
term's joint torque -M_Rj(z_j) to Q_j (``python_forces``). The equations are the effect's own
``state_rate`` and ``torque``, evaluated on floats. A segment restart carries z as it carries
the tree's coordinates (``ExudynChain._continue_from_end``).
"""

from __future__ import annotations

from typing import Any, Callable

import exudyn as exu
import numpy as np
from exudyn.itemInterface import NodeGenericODE1, ObjectGenericODE1

from ...effects.kernel_source import JOINT_STATE
from ...effects.terms import MATH_OPS, State
from .forces import EffectParameters, EffectTerm


def state_term(e: EffectParameters | None) -> EffectTerm | None:
    """The joint-state term of the effects in use (None: none)."""
    if e is None:
        return None
    return next((t for t in e.terms if t.kind == JOINT_STATE), None)


def add_state_items(mbs: Any, tree_node: int, n: int, effects: Callable[[], EffectParameters | None]) -> tuple[int, int]:
    """(node, object) of the states z_1..z_n [rad] and their rates; ``effects()`` gives the
    EffectParameters in use (changed in place by ``set_model``)."""
    node = mbs.AddNode(NodeGenericODE1(referenceCoordinates=[0.0] * n, initialCoordinates=[0.0] * n,
                                       numberOfODE1Coordinates=n))
    rates = exu.OutputVariableType.Coordinates_t
    current = exu.ConfigurationType.Current

    def rhs(mbs: Any, t: float, itemNumber: int, z: Any) -> list[float]:
        term = state_term(effects())
        qt = np.atleast_1d(mbs.GetNodeOutput(tree_node, rates, configuration=current))
        return [float(term.effect.state_rate(State(phi=0.0, w=float(qt[j]), psi=0.0, psi_dot=0.0, eps=0.0, t=t,
                                                   z=float(z[j])), term.at[j], MATH_OPS)) for j in range(n)]

    obj = mbs.AddObject(ObjectGenericODE1(nodeNumbers=[node], rhsUserFunction=rhs))
    return node, obj


def state_reader(mbs: Any, node: int) -> Callable[[], np.ndarray]:
    """z (n,) [rad] at the solver's current stage."""
    coords, current = exu.OutputVariableType.Coordinates, exu.ConfigurationType.Current
    return lambda: np.atleast_1d(mbs.GetNodeOutput(node, coords, configuration=current))
