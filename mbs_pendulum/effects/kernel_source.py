"""The effects' part of the compiled kernels, rendered from the registry.

``analytic.codegen`` writes the kernels once (``python -m analytic.codegen``) and commits
them, so the kernels import nothing from here at run time. This module decides

- the layout of the effects' block of the kernels' parameter vector p (``kernel_layout``):

      p[oX]                                   1.0 if any effect is on (the switch)
      p[oX + 1 + e]                           1.0 if effect e (``flag_effects``) is on
      p[oX + 1 + E + k n + j]                 per-index field k at joint/link j (0-based)
      p[oX + 1 + E + K n + m]                 scalar field m (a global term: the motor lag)
      p[oX + 1 + E + K n + M]                 gravity g [m/s^2] (the reaction force)

  in registry order: each effect's kernel coefficients, then the context fields its term
  reads (the reaction force's tail masses and lengths, once);
- the source of each term (``term_sources``), traced from ``Effect.torque``
  (``terms.Source``) with the kernel's names of the local state and coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from .base import TORQUE_KINDS, Effect
from .terms import SOURCE_OPS, Coefficients, Dual, Source, State, dual_ops

#: the local state's variables a term's derivatives are taken by
VARIABLES = ("phi", "w", "psi", "psi_dot", "t")

#: a joint torque that reads a state of its own, z_j' = ``state_rate`` (presliding friction)
JOINT_STATE = "joint_state"
KINDS = TORQUE_KINDS + ("drive_lag", JOINT_STATE)


@dataclass(frozen=True)
class KernelField:
    """One field of ``analytic.dynamics.Effects`` as packed into p."""

    name: str
    per_index: bool
    default: float
    #: a non-zero value switches an effect on (``Effects.active``)
    amplitude: bool
    effect: str


@dataclass(frozen=True)
class TermSource:
    """One effect's term at one joint/link: switched on by ``guard``, adds ``expression``."""

    effect: str
    kind: str
    guard: str
    expression: str


def kernel_effects(registry: dict[str, Effect]) -> list[Effect]:
    effects = [e for e in registry.values() if e.kernel_term is not None]
    for e in effects:
        if e.kernel_term not in KINDS:
            raise ValueError(f"effect {e.name}: kernel_term {e.kernel_term!r} is not one of {KINDS}")
    if sum(e.kernel_term == "drive_lag" for e in effects) > 1:
        raise ValueError("the kernels carry one drive-lag state")
    if sum(e.kernel_term == JOINT_STATE for e in effects) > 1:
        raise ValueError("the kernels carry one term with joint states")
    return effects


def flag_effects(registry: dict[str, Effect]) -> list[str]:
    """The effects with a joint, link, bearing or joint-state term, in order: each has a switch
    in p, so the kernels skip an effect that is off with one test."""
    return [e.name for e in kernel_effects(registry) if e.kernel_term in TORQUE_KINDS + (JOINT_STATE,)]


def kernel_layout(registry: dict[str, Effect]) -> tuple[list[KernelField], list[KernelField]]:
    """(per-index fields, scalar fields) of the effects' block of p, in packing order."""
    per_index: list[KernelField] = []
    scalar: list[KernelField] = []
    seen: set[str] = set()
    for e in kernel_effects(registry):
        fields = [KernelField(c.kernel_field, not e.global_term, c.kernel_default, c.amplitude, e.name)
                  for c in e.kernel_coefficients()]
        fields += [KernelField(name, True, default, False, e.name) for name, default in e.context_fields]
        for f in fields:
            if f.name in seen:
                continue
            seen.add(f.name)
            (per_index if f.per_index else scalar).append(f)
    return per_index, scalar


def _traced(registry: dict[str, Effect], state: State, field_at: Callable[[str], str], kinds: tuple[str, ...],
            ops: Any) -> list[tuple[Effect, str, Any]]:
    """(effect, guard, torque traced with ``ops``) of every term of the given kinds."""
    out = []
    for e in kernel_effects(registry):
        if e.kernel_term not in kinds:
            continue
        coef = e.kernel_coefficients()
        c = Coefficients({k.sym: Source(field_at(k.kernel_field)) for k in coef})
        amps = [f"{field_at(k.kernel_field)} != 0.0" for k in coef if k.amplitude]
        out.append((e, " or ".join(amps) or "True", e.torque(state, c, ops)))
    return out


def term_sources(registry: dict[str, Effect], state: State, field_at: Callable[[str], str],
                 kinds: tuple[str, ...] = ("joint", "link")) -> list[TermSource]:
    """The terms of the given kinds at one index, as kernel source (a bearing term reads
    ``state.load``).

    ``state`` holds the kernel's names of the local state (``Source`` objects);
    ``field_at(name)`` is the kernel's expression of a per-index field at that index.
    """
    return [TermSource(e.name, e.kernel_term, guard, Source.of(expr).text)
            for e, guard, expr in _traced(registry, state, field_at, kinds, SOURCE_OPS)]


@dataclass(frozen=True)
class TermJacobian:
    """One effect's term at one index: switched on by ``guard``, its partial derivatives by
    ``VARIABLES`` as kernel source ("0.0" where it does not depend on one)."""

    effect: str
    kind: str
    guard: str
    derivatives: dict[str, str]


def term_jacobians(registry: dict[str, Effect], state: State, field_at: Callable[[str], str],
                   kinds: tuple[str, ...] = ("joint", "link")) -> list[TermJacobian]:
    """The partial derivatives of the terms of the given kinds at one index, traced with
    forward-mode ``Dual`` numbers over ``Source`` values."""
    dual_state = State(**{v: Dual(getattr(state, v), {v: 1.0}) for v in VARIABLES}, eps=state.eps, load=state.load)
    out = []
    for e, guard, expr in _traced(registry, dual_state, field_at, kinds, dual_ops(SOURCE_OPS)):
        d = Dual.of(expr)
        derivs = {v: Source.of(d.grad[v]).text if v in d.grad else "0.0" for v in VARIABLES}
        out.append(TermJacobian(e.name, e.kernel_term, guard, derivs))
    return out


@dataclass(frozen=True)
class TermParameterJacobian:
    """One effect's term at one index: its partial derivatives by the kernel fields of its
    coefficients (name -> source) and by the joint's eps ("0.0" where it does not read it)."""

    effect: str
    kind: str
    derivatives: dict[str, str]
    d_eps: str


def term_parameter_jacobians(registry: dict[str, Effect], state: State, field_at: Callable[[str], str],
                             kinds: tuple[str, ...] = ("joint", "link")) -> list[TermParameterJacobian]:
    """The partial derivatives of the terms of the given kinds at one index by their own
    coefficients and by eps (the base section's regularisation, which a term may read), traced
    with forward-mode ``Dual`` numbers over ``Source`` values: the exact d r / d p of the
    effects' entries for the variational equations. No amplitude guard: at a zero amplitude
    the derivative by it is what a fit started from 'off' needs."""
    out = []
    dual = dual_ops(SOURCE_OPS)
    for e in kernel_effects(registry):
        if e.kernel_term not in kinds:
            continue
        coef = e.kernel_coefficients()
        c = Coefficients({k.sym: Dual(Source(field_at(k.kernel_field)), {k.kernel_field: 1.0}) for k in coef})
        s = State(phi=state.phi, w=state.w, psi=state.psi, psi_dot=state.psi_dot,
                  eps=Dual(state.eps, {"__eps__": 1.0}), t=state.t, load=state.load)
        d = Dual.of(e.torque(s, c, dual))
        derivs = {k.kernel_field: Source.of(d.grad[k.kernel_field]).text if k.kernel_field in d.grad else "0.0"
                  for k in coef}
        d_eps = Source.of(d.grad["__eps__"]).text if "__eps__" in d.grad else "0.0"
        out.append(TermParameterJacobian(e.name, e.kernel_term, derivs, d_eps))
    return out


def joint_state_sources(registry: dict[str, Effect], state: State,
                        field_at: Callable[[str], str]) -> tuple[str, str, str] | None:
    """(effect, torque, state rate) of the registry's joint-state term as kernel source (the
    state's name in ``state.z``), or None without one."""
    for e in kernel_effects(registry):
        if e.kernel_term == JOINT_STATE:
            c = Coefficients({k.sym: Source(field_at(k.kernel_field)) for k in e.kernel_coefficients()})
            return (e.name, Source.of(e.torque(state, c, SOURCE_OPS)).text,
                    Source.of(e.state_rate(state, c, SOURCE_OPS)).text)
    return None
