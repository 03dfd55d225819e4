"""The periodic orbit a forced chain settles on, and its Floquet multipliers.

Policy of the ``floquet`` command and of ``mbs_pendulum.floquet``: integrate
``transient_periods`` forcing periods from the config's initial state (moved off any
contact, ``poincare.off_contact_start``), read the orbit's period k from 2 ``max_period``
stroboscopic samples (``sweep_events.attractor_period``) unless it is given, then refine
the fixed point of the k-th stroboscopic map P^k by Newton shooting
(``poincare.refine_periodic_orbit``: the monodromy from the variational equations,
through impacts with the saltation matrices). The multipliers mu_i are the eigenvalues of
that monodromy; the orbit's Lyapunov exponents are log|mu_i| / (k T) [1/s].
"""

from __future__ import annotations

import numpy as np

from ..config import ChainConfig
from ..errors import MbsPendulumError
from .poincare import (
    PeriodicOrbit,
    off_contact_start,
    refine_periodic_orbit,
    stroboscopic_map,
)
from .sweep_events import attractor_period


def floquet(config: ChainConfig, period: int | None = None, transient_periods: int = 100,
            max_period: int = 12, tol: float = 1e-10) -> PeriodicOrbit:
    """The periodic orbit the config settles on, by shooting, with its Floquet multipliers.

    Parameters
    ----------
    config : ChainConfig
        A forced chain (square or sine forcing of period T [s]), with or without limiters.
    period : int, optional
        The orbit's period k in forcing periods; default: read from the stroboscopic samples.
    transient_periods : int
        Forcing periods integrated before looking for the orbit.
    max_period : int
        Longest period looked for when ``period`` is not given.
    tol : float
        Shooting tolerance on |P^k(x) - x| [rad, rad/s].

    Returns
    -------
    PeriodicOrbit
        State x at t0 [s], period k, multipliers (by modulus, descending), residual.

    Raises
    ------
    MbsPendulumError
        Forcing not periodic, no periodic attractor of period <= ``max_period``, or the
        Newton shooting did not converge.
    """
    T = config.forcing_period_s()
    contacts = config.limiters or None
    t0, x = off_contact_start(config.model, contacts or [], config.x0, transient_periods)
    k = period
    if k is None:
        samples, y = [x], x
        for _ in range(2 * max_period):
            y = stroboscopic_map(config.model, y, t0, 1, 1e-10, 1e-12, contacts)
            samples.append(y)
            t0 += T
        x = y
        k = attractor_period(np.array(samples), tol=1e-5)
        if k is None:
            raise MbsPendulumError(f"{config.source}: no periodic attractor of period <= {max_period} "
                                   f"after {transient_periods} transient periods; give --period K or a longer "
                                   "--transient (the attractor may be quasi-periodic or chaotic)")
    orbit = refine_periodic_orbit(config.model, x, k, t0, contacts, tol=tol)
    if orbit is None:
        raise MbsPendulumError(f"{config.source}: Newton shooting on the {k}-periodic map did not converge")
    return orbit
