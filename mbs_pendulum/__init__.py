"""mbs-pendulum: physical pendulum chains with dry friction and impacts.

The Python API (numpydoc in each function; SI units inside):

- ``load_config(source, overrides=None)``: a YAML path or preset name -> ``ChainConfig``
- ``simulate(config, backend=None)`` -> ``RunResult``
- ``crosscheck(config, n_states=1000)`` -> ``CrossCheck`` (Exudyn, closed form, Pinocchio)
- ``identify(data, model=None, out=None)``, ``close_loop(data, model=None, out=None)``,
  ``predict(model, data)``: closing the loop with measured runs
- ``lyapunov_spectrum(config, periods)``, ``floquet(config)``, ``sweep(config, param, ...)``

The names resolve on first use, so ``import mbs_pendulum`` does not load the engines.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("mbs-pendulum")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

#: exported name -> (module, attribute)
_EXPORTS = {
    "load_config": (".config", "load_config"),
    "ChainConfig": (".config", "ChainConfig"),
    "RunResult": (".simulation", "RunResult"),
    "simulate": (".api", "simulate"),
    "crosscheck": (".api", "crosscheck"),
    "identify": (".api", "identify"),
    "close_loop": (".api", "close_loop"),
    "predict": (".api", "predict"),
    "lyapunov_spectrum": (".api", "lyapunov_spectrum"),
    "floquet": (".api", "floquet"),
    "sweep": (".api", "sweep"),
    "CloseLoopSettings": (".ident.closeloop", "CloseLoopSettings"),
    "MbsPendulumError": (".errors", "MbsPendulumError"),
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module, attr = _EXPORTS[name]
        value = getattr(import_module(module, __name__), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mbs_pendulum' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
