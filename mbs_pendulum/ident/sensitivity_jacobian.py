"""Jacobian of an ``IdentificationProblem``'s residuals by the forward sensitivity equations.

Run k's residual is e_k(t_l) = psi(t_l; z) + delta(z) - psi_meas(t_l), so

    d e_k / d z = S_psi(t_l) + d delta / d z,

with S = d x / d z from ``analytic.sensitivity.integrate_sensitivity`` (one augmented
integration per run, the parameters' and the run's own block's columns together):

* parameters: d p / d z of the kernels' parameter vector, d tau_k / d z of the drive on each
  piece (on a torque rig d (A, B) / d z of the recorded input's pieces through the motor
  model: gains, offsets, lag) and d delta / d z, by central differences of the model's
  assembly (algebra, no integration: linear or quadratic in the parameters, so exact to
  round-off; the lag filter of the record is smooth in T_lag),
* the initial state: S(t0) = diag(state scales),
* the drive shifts: each moves its group's switch instants, t_s = t_s0 + dt_g, which enters
  as the jump (f- - f+) d t_s / d z of the sensitivities at the switch.

Not covered (the problem then falls back to forward differences, ``fd_jacobian``): a
bearing term (load-dependent friction) or a drive lag (``analytic.dynamics.smooth_effects``).
"""

from __future__ import annotations

import numpy as np

from analytic import IntegrationError
from analytic.dynamics import smooth_effects
from analytic.layout import base_size, drive_offset
from analytic.sensitivity import integrate_sensitivity

from ..threads import thread_map
from .fd_jacobian import assemble, fd_jacobian
from .problem import SHIFT_SCALE_S, IdentificationProblem

#: central-difference step of the model assembly in the scaled unknowns
ASSEMBLY_STEP = 1e-6


def sensitivity_unsupported(problem: IdentificationProblem) -> str | None:
    """Why the sensitivity equations do not cover the problem's model structure (None: they
    do): a term of kind "bearing" (it reads the reaction forces) or "drive_lag" (a state)."""
    from ..effects import REGISTRY

    for term in problem.structure.terms:
        kind = getattr(REGISTRY.get(term.name), "kernel_term", None)
        if kind == "drive_lag" and problem.structure.drive != "torque":  # on a torque rig: a filter of the record
            return "the drive lag's torque state"
        if kind == "bearing":
            return f"a bearing term ({term.name})"
        if kind == "joint_state":
            return f"the states of {term.name}"
    return None


def _assembly_derivatives(problem: IdentificationProblem, values: dict[str, float], x0s: list[np.ndarray]):
    """(d p / d z of the run-independent model (p.size x m_p), the effects' switches on at
    either side of some parameter's difference (p.size; see ``integrate_sensitivity``'s
    ``packed``), per run d (q, omega, phi) / d z
    of the drive's sine terms (3 x m_p) and d tau / d z of its pieces (pieces x m_p; None:
    zero), and
    d delta / d z (n x m_p)), by central differences of the model assembly in each parameter
    (the drive's only in the parameters it reads, ``ModelStructure.forcing_parameters``)."""
    from analytic import ChainModel

    structure = problem.structure
    m_p = problem.n_model
    runs = problem.runs
    dp = None
    switches = None
    dsine = [np.zeros((3, m_p)) for _ in runs]
    dtau: list[np.ndarray | None] = [None] * len(runs)
    dinput: list[np.ndarray | None] = [None] * len(runs)
    ddelta = [np.zeros((problem.n, m_p)) for _ in runs]  # per run: its record's zero counts
    sw = _switch_slots(problem.n)
    forcing_parameters = structure.forcing_parameters()
    for i, par in enumerate(structure.free):
        h = ASSEMBLY_STEP * max(abs(values[par.name] / par.scale), 1.0)
        side = []
        for sign in (1.0, -1.0):
            v = dict(values)
            v[par.name] = (values[par.name] / par.scale + sign * h) * par.scale
            L, R, E, coupling = structure.chain_parts(v)
            side.append((v, ChainModel(L, R, effects=E, coupling_kgm2=coupling)))
        (vp, mp), (vm, mm) = side
        pp, pm = mp.packed(0.0), mm.packed(0.0)
        if dp is None:
            dp = np.zeros((pp.size, m_p))
            switches = np.zeros(pp.size)
        dp[:, i] = (pp - pm) / (2 * h)
        switches[sw] = np.maximum(switches[sw], np.maximum(pp[sw], pm[sw]))
        for k, run in enumerate(runs):
            ddelta[k][:, i] = (structure.sensor_offset(vp, run.record) - structure.sensor_offset(vm, run.record)) / (2 * h)
        if par.name not in forcing_parameters:
            continue
        for k, run in enumerate(runs):
            t0, t1 = float(run.t[0]), float(run.t[-1])
            switch_s, _ = problem.run_switches(k, x0s[k])
            torque = None if run.tau is None else (run.tau_t, run.tau)
            fp = structure.forcing(vp, run.u_t, run.u_full, switch_s, run.levels, torque)
            fm = structure.forcing(vm, run.u_t, run.u_full, switch_s, run.levels, torque)
            cuts, taup = fp.segments(t0, t1)
            taum = fm.segments(t0, t1)[1]
            if dtau[k] is None:
                dtau[k] = np.zeros((taup.size, m_p))
            dtau[k][:, i] = (taup - taum) / (2 * h)
            dsine[k][:, i] = (np.array(fp.sine_parameters()) - np.array(fm.sine_parameters())) / (2 * h)
            inp, inm = fp.input_pieces(cuts, problem.n), fm.input_pieces(cuts, problem.n)
            if inp.shape[1]:  # a recorded joint-torque input through the motor model
                if dinput[k] is None:
                    dinput[k] = np.zeros((taup.size, inp.shape[1], m_p))
                dinput[k][:, :, i] = (inp - inm) / (2 * h)
    if dp is None:  # no free parameter
        L, R, E, coupling = structure.chain_parts(values)
        dp = np.zeros((ChainModel(L, R, effects=E, coupling_kgm2=coupling).packed(0.0).size, 0))
        switches = np.zeros(dp.shape[0])
    return dp, switches, dsine, dtau, dinput, ddelta


def _switch_slots(n: int) -> slice:
    """The effects' on/off entries of p: the effects switch and one flag per flagged effect."""
    from analytic._effect_terms import FLAG_EFFECTS

    return slice(base_size(n), base_size(n) + 1 + len(FLAG_EFFECTS))


def _switch_columns(problem: IdentificationProblem, cuts: np.ndarray, switch_s, group, col0: int):
    """(cut_col, cut_dt) for ``integrate_sensitivity``: the column of the drive shift that moves
    each inner cut (its switch group's) and d t_s / d z = the shift's scale."""
    cut_col = np.full(cuts.size, -1, dtype=np.int64)
    cut_dt = np.zeros(cuts.size)
    if not problem.n_shift or switch_s is None or not problem.estimate_initial_conditions:
        return cut_col, cut_dt
    for c in range(1, cuts.size - 1):
        j = int(np.argmin(np.abs(switch_s - cuts[c])))
        cut_col[c] = col0 + 2 * problem.n + int(group[j])
        cut_dt[c] = SHIFT_SCALE_S
    return cut_col, cut_dt


def sensitivity_jacobian(problem: IdentificationProblem, z: np.ndarray, sparse: bool = False):
    """d residuals / d z at z by the sensitivity equations (see the module docstring); the
    rows of samples where the model failed (residual FAILED_RESIDUAL_RAD) are zero."""
    values, x0s = problem.unpack(z)
    m = problem.n_residuals
    m_p = problem.n_model
    dense = np.zeros((m, m_p))
    blocks: list[tuple[int, int, int, np.ndarray]] = []
    if not problem._valid(values):
        return assemble(m, z.size, dense, blocks, sparse)
    if not smooth_effects(problem.run_model(0, values, x0s[0])[0].packed(0.0)):
        # a model the structure check let through
        return fd_jacobian(problem, z, sparse=sparse)
    dp, switches, dsine, dtau, dinput, ddelta = _assembly_derivatives(problem, values, x0s)
    i_sine = drive_offset(problem.n) + 1  # (q, omega, phi) of the drive in p
    sw = _switch_slots(problem.n)
    ns = 2 * problem.n
    n_block = ns + problem.n_shift if problem.estimate_initial_conditions else 0
    scale = problem.ic_scale()
    # the parameters that move the motion; a measurement-only one (a sensor or record offset)
    # has a zero sensitivity column: it is not integrated
    dyn = np.any(dp != 0.0, axis=0)
    for k in range(len(problem.runs)):
        dyn |= np.any(dsine[k] != 0.0, axis=0)
        for d in (dtau[k], dinput[k]):
            if d is not None:
                dyn |= np.any(d.reshape(-1, m_p) != 0.0, axis=0)
    m_d = int(dyn.sum())
    jobs = []  # the models here (run_model keeps a cache), the integrations in threads
    for k, run in enumerate(problem.runs):
        model, x0, switch_s, group = problem.run_model(k, values, x0s[k])
        dp_k = dp
        if np.any(dsine[k]):
            dp_k = dp.copy()
            dp_k[i_sine:i_sine + 3] = dsine[k]
        S0 = np.zeros((ns, m_d + n_block))
        for j in range(ns if n_block else 0):
            S0[j, m_d + j] = scale[j]
        cuts, _ = model.forcing.segments(float(run.t[0]), float(run.t[-1]))
        cut_col, cut_dt = _switch_columns(problem, cuts, switch_s, group, m_d)
        steps = int(problem.max_steps_per_s * max(run.duration_s, 1.0))
        problem.evaluations += run.duration_s / problem.total_duration_s
        p_on = model.packed(0.0).copy()  # an effect whose coefficient is 0 evaluated, adding 0
        p_on[sw] = np.maximum(p_on[sw], switches[sw])
        jobs.append((model, x0, S0, run.t, dp_k[:, dyn], None if dtau[k] is None else dtau[k][:, dyn], cut_col,
                     cut_dt, steps, p_on, None if dinput[k] is None else dinput[k][:, :, dyn]))

    def angles(job) -> np.ndarray:
        model, x0, S0, t, dp_k, dtau_k, cut_col, cut_dt, steps, p_on, dinput_k = job
        try:
            _, S = integrate_sensitivity(model, x0, S0, t, dp_k, dtau_k, cut_col, cut_dt,
                                         rtol=problem.rtol, atol=problem.atol, max_steps=steps, packed=p_on,
                                         dinput_dz=dinput_k)
        except IntegrationError:
            S = np.zeros((t.size, ns, S0.shape[1]))
        Sp = S[:, :problem.n, :]  # the angles' rows
        return np.where(np.isfinite(Sp), Sp, 0.0)

    row = 0
    for k, (run, Sp) in enumerate(zip(problem.runs, thread_map(angles, jobs))):
        rows = run.n_samples * problem.n
        Sm = np.zeros((run.n_samples, problem.n, m_p))
        Sm[:, :, dyn] = Sp[:, :, :m_d]
        dense[row:row + rows] = (Sm + ddelta[k][None, :, :]).reshape(rows, m_p)
        if n_block:
            blocks.append((row, row + rows, m_p + k * problem.n_ic, Sp[:, :, m_d:].reshape(rows, n_block)))
        row += rows
    return assemble(m, z.size, dense, blocks, sparse)
