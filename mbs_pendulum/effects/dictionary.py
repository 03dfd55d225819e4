"""The dictionary of candidate torque terms that discovery searches (``ident.discovery``).

Beyond the named library, a missing torque is sought as a sparse combination of the terms
below, each a coefficient theta [N m] times a shape of the local state (``terms.State``):
relative angle phi_j [rad] and velocity w_j [rad/s] of joint j, absolute angle psi_i [rad]
and rate psi_dot_i [rad/s] of link i, sg_j = (2/pi) arctan(eps_j w_j) (eq. 3's regularised
sign) and the run's time t [s]. Joint terms add to the joint resistance M_Rj (a positive
theta resists the motion for a dissipative shape); link terms are torques tau_i on the
absolute angle i.

=============  =====  ======================  =========================================
term           where  shape                   what it can stand for
=============  =====  ======================  =========================================
w_abs_w        joint  |w| w [rad^2/s^2]       quadratic damping in the bearing
w3             joint  w^3 [rad^3/s^3]         a stiffening viscous law
cos_phi_sgn    joint  cos(phi) sg             dry torque varying with the angle (eccentric
sin_phi_sgn    joint  sin(phi) sg             bearing, a preload that turns with the link)
cos2phi_sgn    joint  cos(2 phi) sg           ... twice per turn (oval race)
sin2phi_sgn    joint  sin(2 phi) sg
sin_phi        joint  sin(phi)                a nonlinear spring, a cable
cos_phi        joint  cos(phi)
sin2phi        joint  sin(2 phi)              a detent (cogging) torque
cos_psi        link   cos(psi)                a centre of mass off the link's axis
sin2psi        link   sin(2 psi)
psi_dot        link   psi_dot [rad/s]         linear damping of the absolute motion
const          link   1                       a constant torque (a tilted frame, a cable)
drift          link   t / 100 s               a slow drift over the run
=============  =====  ======================  =========================================

Every term is an effect of the registry (``discovered_<term>``, one coefficient per
joint/link, YAML block ``coefficient_nm``), so a discovered term is compiled into the
kernels, evaluated by Exudyn and re-fitted in the output-error model like any library
effect; it is not offered by the library's forward step (``offered = False``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ..spec_types import PerJoint, Strict
from .base import Coefficient, Effect
from .terms import TWO_OVER_PI, State


class DictionarySpec(Strict):
    """A dictionary term's coefficient per joint/link [N m] (its shape is dimensionless or in
    the unit the dictionary's table gives)."""

    coefficient_nm: PerJoint


@dataclass(frozen=True)
class Feature:
    """A shape of the dictionary: ``key`` (the term's name), ``kind`` "joint" or "link",
    ``text`` its readable form at index j (``{j}``), ``shape(s, ops)``."""

    key: str
    kind: str
    text: str
    shape: Callable[[State, Any], Any]


def _sg(s: State, ops: Any) -> Any:
    return TWO_OVER_PI * ops.atan(s.eps * s.w)


FEATURES: tuple[Feature, ...] = (
    Feature("w_abs_w", "joint", "|w{j}| w{j}", lambda s, ops: ops.abs(s.w) * s.w),
    Feature("w3", "joint", "w{j}^3", lambda s, ops: s.w * s.w * s.w),
    Feature("cos_phi_sgn", "joint", "cos(φ{j}) sgn(w{j})", lambda s, ops: ops.cos(s.phi) * _sg(s, ops)),
    Feature("sin_phi_sgn", "joint", "sin(φ{j}) sgn(w{j})", lambda s, ops: ops.sin(s.phi) * _sg(s, ops)),
    Feature("cos2phi_sgn", "joint", "cos(2 φ{j}) sgn(w{j})", lambda s, ops: ops.cos(2.0 * s.phi) * _sg(s, ops)),
    Feature("sin2phi_sgn", "joint", "sin(2 φ{j}) sgn(w{j})", lambda s, ops: ops.sin(2.0 * s.phi) * _sg(s, ops)),
    Feature("sin_phi", "joint", "sin(φ{j})", lambda s, ops: ops.sin(s.phi)),
    Feature("cos_phi", "joint", "cos(φ{j})", lambda s, ops: ops.cos(s.phi)),
    Feature("sin2phi", "joint", "sin(2 φ{j})", lambda s, ops: ops.sin(2.0 * s.phi)),
    Feature("cos_psi", "link", "cos(ψ{j})", lambda s, ops: ops.cos(s.psi)),
    Feature("sin2psi", "link", "sin(2 ψ{j})", lambda s, ops: ops.sin(2.0 * s.psi)),
    Feature("psi_dot", "link", "ψ'{j}", lambda s, ops: s.psi_dot),
    Feature("const", "link", "1", lambda s, ops: 1.0),
    Feature("drift", "link", "t/100s", lambda s, ops: 0.01 * s.t),
)


class DictionaryTerm(Effect):
    """One term of the dictionary as an effect: M_Rj (joint) or tau_i (link) += theta_j shape."""

    key = "joint"
    spec = DictionarySpec
    offered = False
    offer_order = 1000

    def __init__(self, feature: Feature) -> None:
        self.feature = feature
        self.name = f"discovered_{feature.key}"
        self.key = feature.kind
        self.kernel_term = feature.kind
        self.equation = (f"M_Rj += theta_j {feature.text.format(j='_j')}" if feature.kind == "joint"
                         else f"tau_i += theta_i {feature.text.format(j='_i')}")
        self.coefficients = (Coefficient(f"d{feature.key}_", "N m", "coefficient_nm", f"discovered_{feature.key}_nm",
                                         lower=lambda t: -20.0 * t, upper=lambda t: 20.0 * t,
                                         scale=lambda t: 0.05 * t, symbol="theta"),)

    def torque(self, s, c, ops):
        return c.theta * self.feature.shape(s, ops)

    def expression(self, index: int, value: float) -> str:
        """The term in readable form, e.g. ``joint 2: +0.0031 sin(2 φ2) sgn(w2) N m``."""
        return f"{self.key} {index}: {value:+.3g} {self.feature.text.format(j=index)} N m"


#: the registry picks these up (``effects._discover``)
EFFECTS: list[Effect] = [DictionaryTerm(f) for f in FEATURES]
