"""Progress from inside an Exudyn run: its pre-step user function reports the simulated time.

``StepHook(report)`` is installed with ``mbs.SetPreStepUserFunction`` for the length of a
run (``ExudynChain.simulate(..., progress=report)``). Exudyn calls it before every step it
tries (rejected ones too) with the time the step aims at; it only calls ``report(t)`` and
reads nothing of the system,
so the solver takes the same steps and the samples are bit-identical to a run without it
(tested). An exception in ``report`` (Ctrl-C arrives in the first Python code the solver
calls: this one) makes the hook return False, which ends the solver's run; the exception
is raised again when the solver returns (``reraise``), so an interrupt is not reported as
a failed integration.
"""

from __future__ import annotations

from typing import Any, Callable


class StepHook:
    """Exudyn pre-step user function ``(mbs, t) -> bool`` calling ``report(t)`` [s]."""

    def __init__(self, report: Callable[[float], None]) -> None:
        self.report = report
        self.error: BaseException | None = None

    def __call__(self, mbs: Any, t: float) -> bool:
        try:
            self.report(float(t))
        except BaseException as exc:  # noqa: BLE001 - re-raised by reraise() after the solver returns
            self.error = exc
            return False
        return True

    def reraise(self) -> None:
        """Raise the exception ``report`` raised during the last solver run, if any."""
        if self.error is not None:
            exc, self.error = self.error, None
            raise exc
