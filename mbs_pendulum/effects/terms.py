"""One expression per effect term, evaluated in four forms.

An effect writes its torque once, as a Python function of the local state ``s`` and its
coefficients ``c`` with the elementary functions taken from ``ops``:

    def torque(s, c, ops):            # Stribeck, M_Rj [N m]
        v = s.w / c.vs
        return c.Ts * ops.exp(-(v * v)) * TWO_OVER_PI * ops.atan(s.eps * s.w)

and the same function gives

- the compiled kernels' source (``Source``/``SOURCE_OPS``: the function is traced into a
  Python expression string that ``analytic.codegen`` writes into the generated kernels,
  looped over j or unrolled),
- the Exudyn symbolic user function (``exudyn.symbolic`` as ``ops``, C++-evaluated),
- the Exudyn Python user function (``MATH_OPS``, floats),
- the equation-error regressor on a measured motion (``NUMPY_OPS``, arrays of samples).

The local state of a joint j / link i (``State``): relative angle ``phi`` [rad] and velocity
``w`` [rad/s] of joint j, absolute angle ``psi`` [rad] and rate ``psi_dot`` [rad/s] of link
j, the joint's regularisation ``eps`` [s/rad], the time ``t`` [s], for a bearing term the
magnitude ``load`` [N] of the reaction force in joint j, and for a term with a state of its
own (``joint_state``) that state ``z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

TWO_OVER_PI = 2.0 / math.pi


@dataclass(frozen=True)
class State:
    """The local state an effect term reads (any of floats, arrays, traced sources,
    Exudyn symbolic expressions)."""

    phi: Any
    w: Any
    psi: Any
    psi_dot: Any
    eps: Any
    t: Any = 0.0
    load: Any = None
    #: the term's own state at the joint (a ``joint_state`` term: presliding friction)
    z: Any = None


class Coefficients:
    """An effect's coefficients by symbol (``c.Ts``), as ``Effect.torque`` reads them."""

    def __init__(self, values: dict[str, Any]) -> None:
        self.__dict__.update(values)


class Source:
    """A traced Python expression: arithmetic on ``Source`` objects builds source text, so
    an effect's ``torque`` run on them yields the kernel code of its term."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text

    @staticmethod
    def of(v: Any) -> "Source":
        if isinstance(v, Source):
            return v
        return Source(repr(float(v)))

    def _bin(self, op: str, other: Any, reverse: bool = False) -> "Source":
        if isinstance(other, Dual):
            return NotImplemented  # the Dual's reflected operator takes it
        a, b = (Source.of(other), self) if reverse else (self, Source.of(other))
        return Source(f"({a.text} {op} {b.text})")

    def __add__(self, o: Any) -> "Source":
        return self._bin("+", o)

    def __radd__(self, o: Any) -> "Source":
        return self._bin("+", o, True)

    def __sub__(self, o: Any) -> "Source":
        return self._bin("-", o)

    def __rsub__(self, o: Any) -> "Source":
        return self._bin("-", o, True)

    def __mul__(self, o: Any) -> "Source":
        return self._bin("*", o)

    def __rmul__(self, o: Any) -> "Source":
        return self._bin("*", o, True)

    def __truediv__(self, o: Any) -> "Source":
        return self._bin("/", o)

    def __rtruediv__(self, o: Any) -> "Source":
        return self._bin("/", o, True)

    def __neg__(self) -> "Source":
        return Source(f"(-{self.text})")

    def __repr__(self) -> str:
        return f"Source({self.text!r})"


def _call(name: str):
    return lambda *a: Source(f"{name}({', '.join(Source.of(x).text for x in a)})")


#: elementary functions for tracing into kernel source (numba-compilable names)
SOURCE_OPS = SimpleNamespace(exp=_call("np.exp"), atan=_call("np.arctan"), abs=_call("abs"), sin=_call("np.sin"),
                             cos=_call("np.cos"), sign=_call("np.sign"), sqrt=_call("np.sqrt"),
                             tanh=_call("np.tanh"))
#: on floats (the Exudyn Python user function)
MATH_OPS = SimpleNamespace(exp=math.exp, atan=math.atan, abs=abs, sin=math.sin, cos=math.cos,
                           sign=lambda v: math.copysign(1.0, v) if v != 0 else 0.0, sqrt=math.sqrt, tanh=math.tanh)
#: on arrays of samples (the equation-error regressor)
NUMPY_OPS = SimpleNamespace(exp=np.exp, atan=np.arctan, abs=np.abs, sin=np.sin, cos=np.cos, sign=np.sign,
                            sqrt=np.sqrt, tanh=np.tanh)


def exudyn_ops(esym: Any) -> SimpleNamespace:
    """Elementary functions of ``exudyn.symbolic`` (expression trees evaluated in C++)."""
    return SimpleNamespace(exp=esym.exp, atan=esym.atan, abs=esym.abs, sin=esym.sin, cos=esym.cos,
                           sign=esym.sign, sqrt=esym.sqrt, tanh=esym.tanh)


class Dual:
    """A value with its derivatives by the local state's variables (forward mode): running
    an effect's ``torque`` on ``Dual`` objects gives the term and its partial derivatives,
    in whatever the values are (floats, or ``Source`` for the kernels' Jacobian)."""

    __slots__ = ("value", "grad")

    def __init__(self, value: Any, grad: dict[str, Any] | None = None) -> None:
        self.value = value
        self.grad = grad or {}

    @staticmethod
    def of(v: Any) -> "Dual":
        return v if isinstance(v, Dual) else Dual(v)

    def _combine(self, other: Any, fv, fa, fb) -> "Dual":
        o = Dual.of(other)
        keys = set(self.grad) | set(o.grad)
        grad = {}
        for k in keys:
            ga, gb = self.grad.get(k), o.grad.get(k)
            terms = [t for t in ((fa(ga) if ga is not None else None), (fb(gb) if gb is not None else None))
                     if t is not None]
            grad[k] = terms[0] if len(terms) == 1 else terms[0] + terms[1]
        return Dual(fv(self.value, o.value), grad)

    def __add__(self, o: Any) -> "Dual":
        return self._combine(o, lambda a, b: a + b, lambda g: g, lambda g: g)

    __radd__ = __add__

    def __sub__(self, o: Any) -> "Dual":
        return self._combine(o, lambda a, b: a - b, lambda g: g, lambda g: -g)

    def __rsub__(self, o: Any) -> "Dual":
        return Dual.of(o) - self

    def __mul__(self, o: Any) -> "Dual":
        ob = Dual.of(o)
        return self._combine(ob, lambda a, b: a * b, lambda g: g * ob.value, lambda g: self.value * g)

    __rmul__ = __mul__

    def __truediv__(self, o: Any) -> "Dual":
        ob = Dual.of(o)
        return self._combine(ob, lambda a, b: a / b, lambda g: g / ob.value,
                             lambda g: -(self.value * g) / (ob.value * ob.value))

    def __rtruediv__(self, o: Any) -> "Dual":
        return Dual.of(o) / self

    def __neg__(self) -> "Dual":
        return Dual(-self.value, {k: -g for k, g in self.grad.items()})


def dual_ops(ops: Any) -> SimpleNamespace:
    """Elementary functions on ``Dual`` values, their derivatives written with ``ops``."""

    def unary(f, df):
        def g(a: Any) -> Any:
            a = Dual.of(a)
            d = df(a.value)
            return Dual(f(a.value), {k: d * v for k, v in a.grad.items()})
        return g

    def dsqrt(v: Any) -> Any:
        return 0.5 / ops.sqrt(v)

    def dtanh(v: Any) -> Any:
        th = ops.tanh(v)
        return 1.0 - th * th

    return SimpleNamespace(exp=unary(ops.exp, ops.exp), atan=unary(ops.atan, lambda v: 1.0 / (1.0 + v * v)),
                           abs=unary(ops.abs, ops.sign), sin=unary(ops.sin, ops.cos),
                           cos=unary(ops.cos, lambda v: -ops.sin(v)), sign=unary(ops.sign, lambda v: 0.0 * v),
                           sqrt=unary(ops.sqrt, dsqrt), tanh=unary(ops.tanh, dtanh))
