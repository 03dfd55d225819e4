"""The symbolic (C++-evaluated) ``forceUserFunction`` of the Exudyn chain: the equations of
``forces`` as an ``exudyn.symbolic`` expression tree with named parameters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import exudyn as exu

from ...effects.terms import Coefficients, State, exudyn_ops
from .forces import DRIVE_LAG, TWO_OVER_PI, EffectParameters, ForceParameters
from .gas_symbolic import symbolic_gas_torques


@dataclass
class SymbolicForce:
    """The symbolic ``forceUserFunction``: the expression tree and its named parameters.

    Exudyn's ``CreateSymbolicUserFunction`` gives the tree's vector arguments length 0
    (evaluation then fails with an index error), so the arguments are built here with
    length n and the function is set from the dictionary. The objects must outlive the
    user function: they are kept in this instance.
    """

    n: int
    variables: dict[str, Any] = field(default_factory=dict)
    function: Any = None
    _keep: list[Any] = field(default_factory=list, repr=False)

    #: effect groups in the expression (EffectParameters.signature), None: no effect terms
    signature: tuple[bool, ...] | None = None

    @classmethod
    def build(cls, mbs: Any, p: ForceParameters, e: EffectParameters | None = None) -> "SymbolicForce":
        """The expression of Q; with e, the terms of its groups that are on (not load friction)."""
        esym = exu.symbolic
        n = len(p.dry_torque_nm)
        self = cls(n)
        stored = esym.GetRecording()
        esym.SetRecording(True)
        try:
            t = esym.Real("t", 0.0)
            item = esym.Real("itemNumber", 0)
            q = esym.Vector("q", [0.0] * n)
            q_t = esym.Vector("q_t", [0.0] * n)
            v = {k: esym.Real(k, val) for k, val in p.values().items()}
            k2p = esym.Real(TWO_OVER_PI)
            terms = [
                -(v[f"T{j}"] * k2p * esym.atan(v[f"eps{j}"] * q_t[j]) + v[f"c{j}"] * q_t[j]) for j in range(n)
            ]
            terms[0] = terms[0] + v["qs"] * esym.sin(v["ws"] * t + v["phis"])
            terms = [terms[j] + v[f"inB{j}"] * (t - v["inT"]) for j in range(n)]  # the input's slope (``forces``)
            if e is not None:
                if e.load:
                    raise ValueError("load-dependent friction needs the Python user function")
                if e.gas_table:
                    raise ValueError("a recorded pressure table is a term of the Python user function")
                self.signature = e.signature
                v.update({k: esym.Real(k, val) for k, val in e.values().items()})
                terms = _symbolic_effect_terms(esym, terms, v, e, t, q, q_t, k2p)
            ret = esym.Vector(terms)
            fn_dict = {
                "functionName": "chainJointForce",
                "argList": [mbs, t, item, q, q_t],
                "argTypeList": ["MainSystem", "Real", "Index", "StdVector", "StdVector"],
                "returnValue": ret,
                "returnType": "StdVector",
            }
            uf = esym.UserFunction()
            uf.SetUserFunctionFromDict(mbs, fn_dict, "forceUserFunction", None, "ObjectKinematicTree")
        finally:
            esym.SetRecording(stored)
        self.variables = v
        self.function = uf
        self._keep = [t, item, q, q_t, k2p, terms, ret, fn_dict]
        return self

    def update(self, p: ForceParameters, e: EffectParameters | None = None) -> None:
        """Change the parameters in place (named variables of the expression tree)."""
        for k, val in p.values().items():
            self.variables[k].SetValue(float(val))
        if e is not None:
            for k, val in e.values().items():
                self.variables[k].SetValue(float(val))


def _symbolic_effect_terms(
    esym: Any, terms: list[Any], v: dict[str, Any], e: EffectParameters, t: Any, q: Any, q_t: Any, k2p: Any
) -> list[Any]:
    """Add the joint and link terms of the effects that are on, the gas load and the motor-lag
    transient to Q (``forces``): each effect's ``torque`` on Exudyn symbolic expressions, the
    gas law of ``gas_symbolic``."""
    n = len(terms)
    terms = list(terms)
    ops = exudyn_ops(esym)
    tau: list[Any] = [None] * n
    psis: list[Any] = []
    psi, pd = q[0], q_t[0]
    for j in range(n):
        if j > 0:
            psi, pd = psi + q[j], pd + q_t[j]
        psis.append(psi)
        s = State(phi=q[j], w=q_t[j], psi=psi, psi_dot=pd, eps=v[f"eps{j}"], t=t)
        for term in e.terms:
            c = Coefficients({k: v[name] for k, name in term.variable_names(j).items()})
            val = term.effect.torque(s, c, ops)
            if term.kind == "joint":
                terms[j] = terms[j] - val
            else:
                tau[j] = val if tau[j] is None else tau[j] + val
    if e.gas is not None:  # the gas law on the absolute angles (gas_symbolic)
        for i, qi in enumerate(symbolic_gas_torques(esym, v, psis, n)):
            if qi is not None:
                tau[i] = qi if tau[i] is None else tau[i] + qi
    acc = None
    for j in range(n - 1, -1, -1):  # Q_j += sum_{i>=j} tau_i
        if tau[j] is not None:
            acc = tau[j] if acc is None else acc + tau[j]
        if acc is not None:
            terms[j] = terms[j] + acc
    if e.lag:
        terms[0] = terms[0] + DRIVE_LAG.transient(v["lagc"], v["laga"], v["laginv"], t, ops)
    return terms

