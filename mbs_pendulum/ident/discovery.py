"""Discovery of a missing torque term by sparse regression on the equation error.

When no library effect brings the residual near the noise floor, close-loop searches the
torque-space residual of the current fit over the dictionary of candidate terms
(``effects.dictionary``), in its weak (momentum) form: over windows of ``window_s`` of every
fitted run (full rate, whole runs)

    r_w = p(b) - p(a) + int_a^b ( C + D^T M_R + G (+ effects) - e_1 tau ) dt,

(``residuals.weak_form``: only first derivatives, so neither the second derivative's noise
nor its truncation error, ~1 N m on a fast chaotic motion at 200 Hz, buries the term), and
each dictionary term k at joint/link j gives the column g_kj = the window integral of its
torque with a unit coefficient. A missing term sum theta_kj g_kj ~ -r is sought sparse:

1. rows weighted by 1 / sigma_i, sigma_i the robust spread (1.4826 MAD) of link i's
   residual; the span of the base model's own linear parameters (inertia, gravity, eq. 3's
   friction; B_1 kept fixed, the gauge) is projected out of the residual and the columns,
   so that a term a re-fit of those parameters would absorb (sin psi_1 at joint 1 is
   gravity) is not proposed; columns then scaled to unit norm;
2. scikit-learn's ``LassoLarsIC`` (the lasso path, the step chosen by BIC) on all windows,
   and on ``n_bootstrap`` moving-block bootstrap resamples (blocks of ``block_s``): a term's
   *inclusion* is the share of resamples that select it (stability selection);
3. a term is proposed if its inclusion is >= ``min_inclusion`` and it explains at least
   ``min_explained`` of the weighted residual sum of squares (its drop when the term is
   removed from the least-squares fit of the selected set) *more than it explains on the
   model's own motion*: the fitted model is simulated from each run's initial state over the
   run's times and drive, and that motion goes through the same weak form, weighting and
   projection (``null_shares``), with white noise of the data's own spread added. The weak
   residual of a model's exact motion plus white noise is not white: the weak form's
   products of filtered angles and velocities (psi_dot^2 in the Coriolis terms) turn the
   noise's variance into a torque that follows the motion, and a dictionary term can explain
   a few per cent of it. On clean free runs of C1 from +-2.5 rad (2e-4 rad noise, seed 11 of
   the test) 'joint 1: sin(2 psi_1)' explained 2.3 % of the data's residual, and 2.5 % on
   the model's own motion with noise (0.04 % without). Proposals are ranked by the share on
   the data; the coefficient of the least-squares fit is the term's start.

Each proposal is then an effect of the registry: close-loop re-fits it in the full
output-error model and keeps it only if it lowers F_cr and the held-out error
(``closeloop``). Everything not proposed is listed with its reason.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from analytic import IntegrationError, integrate
from analytic.joint_torque import generalized_forces

from ..effects import REGISTRY
from ..effects.dictionary import DictionaryTerm
from ..residuals.equation_error import effect_lhs, motion
from ..residuals.noise import divided_differences
from ..residuals.signals import on_uniform_grid
from ..residuals.weak_form import base_columns, weak_residual, window_integrals
from .parameters import EffectTerm, ModelStructure
from .problem import IdentificationProblem, RunData


@dataclass
class DiscoverySettings:
    n_bootstrap: int = 30
    block_s: float = 1.0
    min_inclusion: float = 0.7
    min_explained: float = 0.02
    max_proposals: int = 3
    #: the weak form's integration windows [s] and its first-derivative filter
    #: (Savitzky-Golay, ``smooth_s`` [s], ``polyorder``)
    window_s: float = 0.2
    smooth_s: float = 0.05
    polyorder: int = 3
    seed: int = 0


@dataclass
class Candidate:
    """One dictionary term at one place and what the regression made of it."""

    term: EffectTerm
    coefficient_nm: float = 0.0
    inclusion: float = 0.0
    explained: float = 0.0
    #: the share it explains on the fitted model's own simulated motion (``null_shares``)
    explained_null: float = 0.0
    proposed: bool = False
    reason: str = ""

    @property
    def effect(self) -> DictionaryTerm:
        return REGISTRY[self.term.name]  # type: ignore[return-value]

    def expression(self) -> str:
        return self.effect.expression(self.term.index, self.coefficient_nm)

    def to_json(self) -> dict:
        return {**self.term.to_json(), "expression": self.expression(), "coefficient_nm": self.coefficient_nm,
                "inclusion": self.inclusion, "explained_share": self.explained,
                "explained_share_null": self.explained_null, "proposed": self.proposed,
                "reason": self.reason}


@dataclass
class DiscoveryResult:
    candidates: list[Candidate]
    n_samples: int
    weighted_rss: float
    notes: list[str] = field(default_factory=list)

    @property
    def proposals(self) -> list[Candidate]:
        return sorted([c for c in self.candidates if c.proposed], key=lambda c: -c.explained)

    def to_json(self) -> dict:
        return {"n_samples": self.n_samples, "notes": self.notes,
                "candidates": [c.to_json() for c in sorted(self.candidates, key=lambda c: -c.inclusion)]}


def dictionary_terms(n: int, exclude: list[EffectTerm] = ()) -> list[EffectTerm]:
    """Every dictionary term at every joint/link, those in ``exclude`` left out."""
    out = [EffectTerm(name, k) for name, e in REGISTRY.items() if isinstance(e, DictionaryTerm)
           for k in e.indices(n)]
    return [t for t in out if t not in exclude]


def _unit_effects(n: int, term: EffectTerm, gravity_mps2: float):
    """Effects with only ``term``'s coefficient, 1 at its index."""
    from analytic.dynamics import Effects

    (c,) = REGISTRY[term.name].kernel_coefficients()
    vec = np.zeros(n)
    vec[term.index - 1] = 1.0
    return Effects(n, gravity_mps2=gravity_mps2, **{c.kernel_field: vec})


def weak_regression(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                    terms: list[EffectTerm], st: "DiscoverySettings") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y, Theta, Phi): the weak-form residual r of every run (``residuals.weak_form``: the
    equations integrated over windows of ``st.window_s``), as y = -r stacked over windows
    and links; the unit-coefficient columns of ``terms``; and the base model's own linear
    parameters' columns (inertia, gravity, eq. 3's friction), whose span a discovered term
    must leave. Sensor offsets are removed from the angles first."""
    ys, thetas, phis = [], [], []
    for run in runs:
        offset = structure.sensor_offset(values, run.record)
        model = structure.model_for(values, run)
        t, psi = run.t, run.psi
        if run.tau is not None:  # measured torques: the model's generalized forces, on equal steps
            t, psi = on_uniform_grid(run.t, run.psi)
            drive = generalized_forces(model.forcing.joint_torques(t))
        else:
            drive = None if run.u is None else np.array([model.forcing.value(float(tk)) for tk in run.t])
        try:
            wr = weak_residual(model, t, psi - offset, drive, st.window_s, st.smooth_s, st.polyorder)
        except ValueError:
            continue
        ps, pd, tt, win = wr["psi"], wr["psi_dot"], wr["t"], wr["windows"]
        if win.shape[0] < 2:
            continue
        m = motion(model, ps, pd, np.zeros_like(ps), tt)  # the dictionary's terms do not read psi_ddot
        g = model.effects.gravity_mps2
        cols = [window_integrals(effect_lhs(_unit_effects(model.n_links, term, g), m, [REGISTRY[term.name]]),
                                 tt, win).reshape(-1) for term in terms]
        ys.append(-wr["residual"].reshape(-1))
        thetas.append(np.column_stack(cols) if cols else np.zeros((win.shape[0] * model.n_links, 0)))
        phis.append(base_columns(ps, pd, tt, win, model.resistance.eps_s))
    if not ys:
        raise ValueError("no run is long enough for the weak form")
    return np.concatenate(ys), np.vstack(thetas), np.vstack(phis)


def _select(Theta: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Support of the lasso step chosen by BIC (columns of unit norm)."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import LassoLarsIC

    if Theta.shape[1] == 0:
        return np.zeros(0, dtype=bool)
    with warnings.catch_warnings():  # near-collinear columns end the path early: that is the answer
        warnings.simplefilter("ignore", ConvergenceWarning)
        fit = LassoLarsIC(criterion="bic", fit_intercept=False).fit(Theta, y)
    return np.abs(fit.coef_) > 0


def _rss(Theta: np.ndarray, y: np.ndarray, cols: np.ndarray) -> tuple[float, np.ndarray]:
    if not cols.any():
        return float(y @ y), np.zeros(0)
    coef, *_ = np.linalg.lstsq(Theta[:, cols], y, rcond=None)
    r = y - Theta[:, cols] @ coef
    return float(r @ r), coef


def link_spread(y: np.ndarray, n: int) -> np.ndarray:
    """sigma_i: the robust spread (1.4826 MAD) of link i's weak residual [N m s]."""
    Y = y.reshape(-1, n)
    sigma = 1.4826 * np.median(np.abs(Y - np.median(Y, axis=0)), axis=0)
    return np.where(sigma > 0, sigma, max(float(np.max(sigma)), 1e-12))


def weighted_projection(y: np.ndarray, Theta: np.ndarray, Phi: np.ndarray, n: int,
                        sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(yw, Tn, norm, live): the rows of link i weighted by 1 / sigma_i [1 / (N m s)], the
    span of the base model's linear parameters projected out of the residual and the
    columns, the columns then scaled to unit norm (``norm``: their norms before; ``live``:
    columns left with more than 1e-3 of their norm)."""
    w = np.tile(1.0 / sigma, y.size // n)
    yw, Tw = y * w, Theta * w[:, None]
    # what the base model's own parameters can absorb is no discovery: project it out
    # (B_1, the first column, stays fixed: the left-hand side is linear in the parameters, so
    # with all of them free the whole equation, a zero-torque model, would be in the span)
    Q, _ = np.linalg.qr(Phi[:, 1:] * w[:, None])
    raw = np.linalg.norm(Tw, axis=0)
    yw = yw - Q @ (Q.T @ yw)
    Tw = Tw - Q @ (Q.T @ Tw)
    norm = np.linalg.norm(Tw, axis=0)
    live = norm > 1e-3 * np.maximum(raw, 1e-300)
    return yw, np.where(live, Tw / np.where(live, norm, 1.0), 0.0), norm, live


def _share(Tn: np.ndarray, yw: np.ndarray, stable: np.ndarray, k: int, rss_all: float, rss0: float) -> float:
    """The share of the weighted residual sum of squares rss0 that term k explains: the rise
    of the least-squares fit's RSS over the stable set when k is left out."""
    without = stable.copy()
    without[k] = False
    rss_k, _ = _rss(Tn, yw, without)
    return float((rss_k - rss_all) / max(rss0, 1e-300))


def noise_spread(psi: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Each link's angle noise [rad] from the samples' fourth differences,

        sigma_i = 1.4826 MAD(d4 psi_i) / sqrt(70)

    (d4 = (1, -4, 6, -4, 1): white noise of spread sigma gives d4 a spread of sqrt(70) sigma;
    a motion's own fourth difference, ~psi^(4) dt^4, adds little: on clean free runs of C1
    at 200 Hz this estimate is 4e-7 to 6e-5 rad, against 2e-4 rad of added noise). With the
    sample times t of an irregular record, the fourth divided differences at those times
    scaled to unit weight norm (``residuals.noise.divided_differences``: spread sigma)."""
    if t is not None and t.size > 5:
        d = np.diff(t)
        if np.max(np.abs(d - np.median(d))) > 0.01 * np.median(d):
            d4 = divided_differences(np.asarray(t, float), psi, 4)
            return 1.4826 * np.median(np.abs(d4 - np.median(d4, axis=0)), axis=0)
    d4 = np.diff(psi, 4, axis=0)
    if d4.shape[0] == 0:
        return np.zeros(psi.shape[1])
    return 1.4826 * np.median(np.abs(d4 - np.median(d4, axis=0)), axis=0) / np.sqrt(70.0)


def model_motion(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                 seed: int = 0) -> list[RunData]:
    """The runs as the fitted model moves them: simulated from each run's initial state (its
    ``x0``, the sensor offsets taken off the angles) over its times and drive, the offsets put
    back, and white noise of each run's own spread (``noise_spread``) added: the noise is not
    neutral, the weak form's products of filtered angles and velocities (psi_dot^2 in the
    Coriolis terms) turn its variance into a torque that follows the motion. A run the model
    cannot integrate within the fit's own step budget (``IdentificationProblem.max_steps_per_s``)
    is left out."""
    rng = np.random.default_rng(seed)
    out = []
    for run in runs:
        offset = structure.sensor_offset(values, run.record)
        model = structure.model_for(values, run)
        x0 = np.array(run.x0, dtype=float)
        x0[:structure.n] -= offset
        try:
            steps = int(IdentificationProblem.max_steps_per_s * max(run.duration_s, 1.0))
            psi = integrate(model, x0, run.t, rtol=1e-10, atol=1e-12, max_steps=steps).psi
        except (IntegrationError, ValueError):
            continue
        noise = rng.normal(0.0, 1.0, psi.shape) * noise_spread(run.psi, run.t)
        out.append(replace(run, psi=psi + offset + noise))
    return out


def null_shares(structure: ModelStructure, values: dict[str, float], runs: list[RunData], terms: list[EffectTerm],
                stable: np.ndarray, sigma: np.ndarray, rss0: float, st: "DiscoverySettings") -> np.ndarray | None:
    """Each stable term's share on the model's own motion (``model_motion``, through the same
    weak form and projection, rows weighted by the data's sigma): the drop in the RSS of the
    stable set's fit when the term is left out, over the data's weighted RSS ``rss0``. It is
    what the processing alone makes the term explain, in the data's units. 0 for the terms
    not stable; None when no run could be simulated."""
    sim = model_motion(structure, values, runs, st.seed)
    if not sim:
        return None
    try:
        y, Theta, Phi = weak_regression(structure, values, sim, terms, st)
    except ValueError:
        return None
    yw, Tn, _, _ = weighted_projection(y, Theta, Phi, structure.n, sigma)
    rss_all, _ = _rss(Tn, yw, stable)
    return np.array([_share(Tn, yw, stable, k, rss_all, rss0) if stable[k] else 0.0 for k in range(len(terms))])


def discover(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
             exclude: list[EffectTerm] = (), settings: DiscoverySettings | None = None) -> DiscoveryResult:
    """Sparse regression of the weak-form residual on the dictionary (module docstring)."""
    st = settings or DiscoverySettings()
    n = structure.n
    terms = dictionary_terms(n, list(exclude) + list(structure.terms))
    y, Theta, Phi = weak_regression(structure, values, runs, terms, st)
    sigma = link_spread(y, n)
    yw, Tn, norm, live = weighted_projection(y, Theta, Phi, n, sigma)
    n_s = yw.size // n
    chosen = _select(Tn, yw)
    # stability: moving-block bootstrap over samples (rows come in groups of n links)
    rng = np.random.default_rng(st.seed)
    block = max(int(round(st.block_s / st.window_s)), 1)  # one row block per window
    hits = np.zeros(len(terms))
    for _ in range(st.n_bootstrap):
        starts = rng.integers(0, max(n_s - block, 1), size=max(n_s // block, 1))
        idx = (starts[:, None] + np.arange(block)[None, :]).reshape(-1)
        idx = idx[idx < n_s]
        rows = (idx[:, None] * n + np.arange(n)[None, :]).reshape(-1)
        hits += _select(Tn[rows], yw[rows])
    inclusion = hits / max(st.n_bootstrap, 1)
    rss0 = float(yw @ yw)
    stable = chosen & (inclusion >= st.min_inclusion) & live
    rss_all, coef = _rss(Tn, yw, stable)
    full_coef = np.zeros(len(terms))
    full_coef[stable] = coef / norm[stable]
    cands = []
    for k, term in enumerate(terms):
        c = Candidate(term, float(full_coef[k]), float(inclusion[k]))
        if not live[k]:
            c.reason = "the base model's parameters already span it (or it does not vary on these runs)"
        elif not chosen[k] or inclusion[k] < st.min_inclusion:
            c.reason = (f"selected in {100 * inclusion[k]:.0f} % of {st.n_bootstrap} bootstrap fits "
                        f"(< {100 * st.min_inclusion:.0f} %)" + ("" if chosen[k] else "; not selected on all data"))
        else:
            c.explained = _share(Tn, yw, stable, k, rss_all, rss0)
            if c.explained < st.min_explained:
                c.reason = f"explains {100 * c.explained:.1f} % of the torque residual (< {100 * st.min_explained:.0f} %)"
            else:
                c.proposed = True
                c.reason = "proposed"
        cands.append(c)
    notes = []
    if any(c.proposed for c in cands):
        null = null_shares(structure, values, runs, terms, stable, sigma, rss0, st)
        if null is None:
            notes.append("no run could be simulated for the model's own motion: shares not compared with it")
        for k, c in enumerate(cands):
            if c.proposed and null is not None:
                c.explained_null = float(null[k])
                if c.explained - c.explained_null < st.min_explained:
                    c.proposed = False
                    c.reason = (f"explains {100 * c.explained:.1f} % of the torque residual, "
                                f"{100 * c.explained_null:.1f} % on the model's own motion "
                                f"(the excess < {100 * st.min_explained:.0f} %)")
    ranked = sorted([c for c in cands if c.proposed], key=lambda c: -c.explained)
    for c in ranked[st.max_proposals:]:
        c.proposed = False
        c.reason = f"ranked below the first {st.max_proposals} proposals"
    notes.insert(0, f"{len(terms)} dictionary terms, {n_s} windows of {st.window_s:g} s (weak form), "
                    f"{int(stable.sum())} stable; residual explained by them "
                    f"{100 * (1 - rss_all / max(rss0, 1e-300)):.1f} %")
    return DiscoveryResult(cands, int(n_s), rss0, notes)
