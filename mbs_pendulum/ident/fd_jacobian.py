"""Forward-difference Jacobian of an ``IdentificationProblem``'s residuals.

    J[:, i] = (r(z + h_i e_i) - r(z)) / h_i,   h_i = rel_step max(|z_i|, 1) (scaled units)

or a parameter's own absolute ``fd_step``. A run's initial state (block of z) touches only
that run's rows, so a full Jacobian costs p_model + 2n + 1 simulations of the whole data set;
a sensor's offset (group "sensor": ``sensor_offset``, ``record_zero``) moves no motion, and
its column is the offset's own change, without a simulation.
The path kept beside the sensitivity equations (``sensitivity_jacobian``): for models they do
not cover, for subsets of columns, and as their check in the tests.
"""

from __future__ import annotations

import numpy as np

from .problem import SHIFT_FD_S, SHIFT_SCALE_S, IdentificationProblem


def assemble(m: int, n_unknowns: int, dense, blocks: list[tuple[int, int, int, np.ndarray]], sparse: bool):
    """The Jacobian from its model columns ``dense`` (m x n_model) and the run blocks
    (row0, row1, col0, values (row1 - row0) x width): a dense array, or with ``sparse`` a
    ``scipy.sparse.csr_matrix`` holding only the nonzero model entries and the blocks."""
    n_model = dense.shape[1]
    if not sparse:
        J = np.zeros((m, n_unknowns))
        J[:, :n_model] = dense
        for r0, r1, c0, vals in blocks:
            J[r0:r1, c0:c0 + vals.shape[1]] = vals
        return J
    from scipy.sparse import coo_matrix

    r_d, c_d = np.nonzero(dense)
    rows, cols, vals = [r_d], [c_d], [dense[r_d, c_d]]
    for r0, r1, c0, v in blocks:
        rr, cc = np.meshgrid(np.arange(r0, r1), np.arange(c0, c0 + v.shape[1]), indexing="ij")
        rows.append(rr.ravel())
        cols.append(cc.ravel())
        vals.append(v.ravel())
    return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(m, n_unknowns)).tocsr()


def fd_steps(problem: IdentificationProblem, rel_step: float) -> np.ndarray:
    """Per-unknown step: relative (x max(|z|, 1)) or a parameter's absolute fd_step (scaled).
    A drive shift steps by SHIFT_FD_S: the integrator restarts at every switch, so a
    nanosecond's change is lost in its error (~ rtol), while 10 us moves the angles by
    ~1e-5 rad, far above it, and the response is smooth in the switch time."""
    h = np.full(problem.n_unknowns, rel_step)
    for i, p in enumerate(problem.structure.free):
        if p.fd_step is not None:
            h[i] = p.fd_step / p.scale
    if problem.estimate_initial_conditions and problem.n_shift:
        for k in range(len(problem.runs)):
            i = problem.n_model + k * problem.n_ic + 2 * problem.n
            h[i:i + problem.n_shift] = SHIFT_FD_S / SHIFT_SCALE_S
    return h


def fd_jacobian(problem: IdentificationProblem, z: np.ndarray, rel_step: float = 1e-6,
                columns: list[int] | None = None, sparse: bool = False):
    """Forward differences at z (only ``columns`` if given; the others stay zero), see the
    module docstring; dense, or sparse as ``assemble`` builds it."""
    r0 = problem.residuals(z)
    values, x0s = problem.unpack(z)
    m = r0.size
    dense = np.zeros((m, problem.n_model))
    blocks: list[tuple[int, int, int, np.ndarray]] = []
    lo, hi = problem.bounds()
    offsets = np.cumsum([0] + [r.n_samples * problem.n for r in problem.runs])
    steps = fd_steps(problem, rel_step)
    runs = range(len(problem.runs))
    for i in range(z.size) if columns is None else columns:
        h = steps[i] * max(abs(z[i]), 1.0) if i >= problem.n_model or problem.structure.free[i].fd_step is None \
            else steps[i]
        if z[i] + h > hi[i]:
            h = -h
        zp = z.copy()
        zp[i] += h
        if i < problem.n_model:
            vp, _ = problem.unpack(zp)
            if not problem._valid(vp):
                continue
            if problem.structure.parameter(problem.free_names[i]).group == "sensor":
                # a sensor's offset moves no motion: its column is d delta / d z, no simulation
                dense[:, i] = np.concatenate([np.tile(problem.structure.sensor_offset(vp, run.record)
                                                      - problem.structure.sensor_offset(values, run.record),
                                                      run.n_samples) for run in problem.runs]) / h
                continue
            rp = np.concatenate([problem.run_residual(k, vp, x0s[k]) for k in runs])
            dense[:, i] = (rp - r0) / h
        else:
            k, j = divmod(i - problem.n_model, problem.n_ic)
            x0p = x0s[k].copy()  # only run k's block moves: no need to unpack all of z
            x0p[j] = zp[i] * problem.ic_scale()[j]
            rk = problem.run_residual(k, values, x0p)
            col = (rk - r0[offsets[k]:offsets[k + 1]]) / h
            blocks.append((int(offsets[k]), int(offsets[k + 1]), i, col[:, None]))
    return assemble(m, z.size, dense, blocks, sparse)
