"""Bifurcations located along a parameter sweep (``bifurcation.sweep`` records).

Per step (``step_summary``, stored in the JSONL record): the attractor's period p in
forcing periods (the smallest p with |x_{j+p} - x_j| <= tol over the stroboscopic samples;
None: not periodic within the samples), with limiters the impacts per period and the
smallest impact speed |v_n-| in the sampled window, and optionally the Floquet
multipliers of the p-periodic orbit (monodromy over p periods from the last sample,
through impacts with limiters).

Between consecutive steps of a branch (``detect_along_branch``):

* period doubling: p -> 2p, or a real multiplier leaving the unit circle through -1
  (reverse direction: 2p -> p, "period halving");
* fold: a real multiplier through +1, or a jump of the attractor (the last sample of one
  step is farther than ``jump_tol`` from every sample of the next while both are
  periodic, and more than ``JUMP_RATIO`` times the change over the neighbouring steps,
  so a steep but smooth drift is not one): the end of a branch of coexisting attractors,
  where up and down sweeps part;
* Neimark-Sacker: a complex pair through |mu| = 1;
* loss of periodicity / periodic window: p -> None / None -> p (chaos, quasi-periodicity,
  or a transient longer than the settling time); a single non-periodic step between two
  steps of the same period is taken as unsettled, not reported;
* grazing: the impacts per period change, or an impact speed falls below
  ``graze_speed`` [rad/s or m/s]: an impact with ~0 normal velocity.
"""

from __future__ import annotations

import numpy as np


def attractor_period(samples: np.ndarray, tol: float = 1e-5) -> int | None:
    """Smallest p <= len/2 with max |x_{j+p} - x_j| <= tol (1 + max |x|), else None."""
    S = np.asarray(samples, float)
    if S.ndim != 2 or S.shape[0] < 2:
        return None
    scale = tol * (1.0 + float(np.abs(S).max()))
    for p in range(1, S.shape[0] // 2 + 1):
        if float(np.abs(S[p:] - S[:-p]).max()) <= scale:
            return p
    return None


def step_summary(samples: np.ndarray, log=None, t_from: float = 0.0, periods: int = 1,
                 tol: float = 1e-5) -> dict:
    """The per-step fields of a sweep record (module docstring), without multipliers."""
    out: dict = {"period": attractor_period(samples, tol)}
    if log is not None:
        imp = [e for e in log.impacts if e.t >= t_from]
        out["impacts_per_period"] = len(imp) / max(periods, 1)
        out["min_impact_speed"] = min((abs(e.vn_before) for e in imp), default=None)
    return out


def _multipliers(rec: dict) -> np.ndarray | None:
    m = rec.get("multipliers")
    if not m:
        return None
    return np.array([complex(a, b) for a, b in m])


def _crossing(ma: np.ndarray, mb: np.ndarray) -> str | None:
    ra, rb = float(np.max(np.abs(ma))), float(np.max(np.abs(mb)))
    if (ra - 1.0) * (rb - 1.0) >= 0.0:
        return None
    mu = mb[np.argmax(np.abs(mb))] if rb > ra else ma[np.argmax(np.abs(ma))]
    if abs(mu.imag) > 1e-6 * max(1.0, abs(mu)):
        return "Neimark-Sacker"
    return "period doubling" if mu.real < 0 else "fold"


#: a jump counts as a fold when it is this many times the neighbouring steps' changes
JUMP_RATIO = 4.0


def _jump(a: dict, b: dict) -> float:
    """Distance [state units, max norm] from a's last sample to the nearest sample of b."""
    last = np.array(a["samples"][-1])
    return float(np.min(np.max(np.abs(np.array(b["samples"]) - last), axis=1)))


def detect_along_branch(records: list[dict], jump_tol: float = 0.05, graze_speed: float = 1e-3) -> list[dict]:
    """Bifurcations between consecutive finished steps of one branch (module docstring):
    [{"branch", "kind", "value" (midpoint), "between": [a, b], "detail"}]."""
    out = []
    recs = [dict(r) for r in records if not r.get("failed") and r.get("samples")]
    for i in range(1, len(recs) - 1):  # one unsettled step between two of the same period
        p_prev, p_next = recs[i - 1].get("period"), recs[i + 1].get("period")
        if recs[i].get("period") is None and p_prev and p_prev == p_next:
            recs[i]["period"] = p_prev
    jumps = [_jump(a, b) for a, b in zip(recs[:-1], recs[1:])]
    for i, (a, b) in enumerate(zip(recs[:-1], recs[1:])):
        found = []
        pa, pb = a.get("period"), b.get("period")
        if pa and pb and pb == 2 * pa:
            found.append(("period doubling", f"period {pa} -> {pb}"))
        elif pa and pb and pa == 2 * pb:
            found.append(("period halving", f"period {pa} -> {pb}"))
        elif pa and pb is None:
            found.append(("loss of periodicity", f"period {pa} -> none"))
        elif pa is None and pb:
            found.append(("periodic window", f"none -> period {pb}"))
        ma, mb = _multipliers(a), _multipliers(b)
        if ma is not None and mb is not None:
            kind = _crossing(ma, mb)
            if kind and not any(k == kind for k, _ in found):
                found.append((kind, f"max |mu| {np.max(np.abs(ma)):.4g} -> {np.max(np.abs(mb)):.4g}"))
        dist = jumps[i]
        neighbours = [jumps[j] for j in (i - 1, i + 1) if 0 <= j < len(jumps) and np.isfinite(jumps[j])]
        if (pa and pb and not found and dist > jump_tol
                and dist > JUMP_RATIO * max(neighbours, default=0.0)):
            found.append(("fold", f"attractor jumps by {dist:.3g} (end of a coexisting branch)"))
        ia, ib = a.get("impacts_per_period"), b.get("impacts_per_period")
        if ia is not None and ib is not None and abs(ia - ib) > 1e-9:
            found.append(("grazing", f"impacts per period {ia:g} -> {ib:g}"))
        elif b.get("min_impact_speed") is not None and b["min_impact_speed"] < graze_speed:
            found.append(("grazing", f"impact speed {b['min_impact_speed']:.3g}"))
        for kind, detail in found:
            out.append({"branch": b.get("branch"), "kind": kind, "value": 0.5 * (a["value"] + b["value"]),
                        "between": [a["value"], b["value"]], "detail": detail})
    return out
