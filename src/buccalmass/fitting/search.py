"""Bounded least squares for many problems at once, and the multistart that finds a fit.

K independent problems are stacked into one ``least_squares`` call so that every evaluation and
every finite-difference Jacobian of all of them is one batch of the engine; the multistart
(:func:`_search`) evaluates Sobol starts in one batch and refines some of them stacked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from .problem import POSITION_SCALE, FitProblem, _Evaluator, _residual_rows
from .result import LEVEL

__all__ = ["fit_replicates", "FD_STEP"]

#: Finite-difference step in scaled parameters (fraction of the bounds' width) [-].
FD_STEP = 3e-3
#: Largest numbers of residual evaluations of ``least_squares``: the stacked refinement of the
#: best starts, the polish of the best one, each profile round [-].  The polish may need more
#: than the refinement: it starts where the stacked refinement (one trust region for all
#: starts) left the best one, which can be the floor of a narrow valley (the two-trace
#: ``infer`` test, tests/test_inference.py, took 40-200 evaluations depending on the model's
#: last bits); a polish that converges stops earlier, so only a fit that needs it pays.
MAX_NFEV_LOCAL, MAX_NFEV_POLISH, MAX_NFEV_PROFILE = 60, 100, 40


# --------------------------------------------------------------------------- stacked least squares


@dataclass
class _Stacked:
    """Result of K independent problems solved as one."""

    z: np.ndarray  # (K, n_free) scaled, fixed entries included
    offset_mm: np.ndarray  # (K,)
    residual_mm: np.ndarray  # (K, n)
    rss_mm2: np.ndarray  # (K,)
    ok: np.ndarray  # (K,) last evaluation of each succeeded
    status: int  # least_squares status
    message: str
    nfev: int


def _solve_stacked(
    ev: _Evaluator,
    data_mm: np.ndarray,
    z0: np.ndarray,
    offset0_mm: np.ndarray,
    fixed: int | None = None,
    max_nfev: int = 60,
    tol: float = 1e-10,
    xtol: float | None = None,
) -> _Stacked:
    """Minimise K independent sums of squares at once with ``least_squares`` (trf, bounds).

    Problem k has data ``data_mm[k]`` and starts at ``z0[k]`` (scaled) and ``offset0_mm[k]``;
    with ``fixed`` = i, parameter i stays at ``z0[k, i]`` (a profile).  Every evaluation and
    every finite-difference Jacobian of all K problems is one batch of the engine.  The stacked
    Jacobian is block diagonal: for K > 1 it is passed sparse and the trust-region steps are
    solved by LSMR (the dense SVD of a 14 x 8,501-row Jacobian took 0.7 s a step, more than the
    simulations).
    """
    from scipy.optimize import least_squares
    from scipy.sparse import block_diag

    problem = ev.problem
    data_mm = np.atleast_2d(data_mm)
    K, n = data_mm.shape
    p = problem.n_free
    vary = [i for i in range(p) if i != fixed]
    q_sim = len(vary)
    use_offset = problem.fit_offset
    q = q_sim + int(use_offset)
    base_z = np.array(z0, dtype=float, copy=True)
    if q == 0:  # nothing left to optimise (a one-parameter profile without offset)
        x, ok = ev.model_mm(base_z)
        r = _residual_rows(x, ok, data_mm, np.zeros(K))
        return _Stacked(base_z, np.zeros(K), r, (r**2).sum(axis=1), ok, 1, "nothing to optimise", 1)

    def unpack(u):
        U = u.reshape(K, q)
        Z = base_z.copy()
        Z[:, vary] = U[:, :q_sim]
        off = U[:, q_sim] if use_offset else np.zeros(K)
        return Z, off

    cache: dict[bytes, tuple] = {}

    def evaluate(u):
        key = u.tobytes()
        if key not in cache:
            Z, off = unpack(u)
            x, ok = ev.model_mm(Z)
            if len(cache) > 4:
                cache.pop(next(iter(cache)))
            cache[key] = (x, ok, _residual_rows(x, ok, data_mm, off))
        return cache[key]

    def fun(u):
        return evaluate(u)[2].ravel()

    def jac(u):
        x0, ok0, r0 = evaluate(u)
        Z, off = unpack(u)
        blocks = np.empty((K, n, q))
        if q_sim:
            steps = np.where(Z[:, vary] + FD_STEP <= 1.0, FD_STEP, -FD_STEP)  # (K, q_sim), inward at the upper bound
            Zp = np.repeat(Z, q_sim, axis=0)
            Zp[np.arange(K * q_sim), np.tile(np.array(vary, dtype=int), K)] += steps.ravel()
            xp, okp = ev.model_mm(Zp)
            dx = (xp.reshape(K, q_sim, n) - x0[:, None, :]) / steps[:, :, None]  # (K, q_sim, n)
            dx[~(okp.reshape(K, q_sim) & ok0[:, None])] = 0.0
            blocks[:, :, :q_sim] = np.transpose(dx, (0, 2, 1))
        if use_offset:
            blocks[:, :, q_sim] = 1.0
        if K == 1:
            return blocks[0]
        return block_diag(list(blocks), format="csr")

    u0 = np.empty((K, q))
    u0[:, :q_sim] = np.clip(base_z[:, vary], 0.0, 1.0)
    if use_offset:
        u0[:, q_sim] = offset0_mm
    lower = np.tile(np.r_[np.zeros(q_sim), [-np.inf] * int(use_offset)], K)
    upper = np.tile(np.r_[np.ones(q_sim), [np.inf] * int(use_offset)], K)
    sol = least_squares(
        fun, u0.ravel(), jac=jac, bounds=(lower, upper), method="trf", x_scale=1.0,
        ftol=tol, xtol=tol if xtol is None else xtol, gtol=tol, max_nfev=max_nfev,
        tr_solver="lsmr" if K > 1 else "exact",
    )
    Z, off = unpack(sol.x)
    x, ok, r = evaluate(sol.x)
    return _Stacked(Z, off, r, (r**2).sum(axis=1), ok, int(sol.status), str(sol.message), int(sol.nfev))


def _central_jacobians(ev: _Evaluator, Z: np.ndarray) -> np.ndarray:
    """d(model x [mm]) / dz at each row of Z (scaled), central differences (one-sided at a
    bound), all rows in one batch; (K, n, n_free)."""
    Z = np.atleast_2d(Z)
    K, p = Z.shape
    up = np.minimum(Z + FD_STEP, 1.0)
    down = np.maximum(Z - FD_STEP, 0.0)
    rows = np.repeat(Z, 2 * p, axis=0).reshape(K, 2 * p, p)
    for i in range(p):
        rows[:, 2 * i, i] = up[:, i]
        rows[:, 2 * i + 1, i] = down[:, i]
    x, ok = ev.model_mm(rows.reshape(K * 2 * p, p))
    if not ok.all():
        raise SolverError("fit: the engine failed next to the estimate while computing the Jacobian")
    x = x.reshape(K, 2 * p, -1)
    return np.stack([(x[:, 2 * i] - x[:, 2 * i + 1]) / (up[:, i] - down[:, i])[:, None] for i in range(p)], axis=2)


def _covariance(J: np.ndarray, rss: float, dof: int) -> np.ndarray:
    """s^2 (J^T J)^-1 by SVD; directions J cannot see get infinite variance."""
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    s2 = rss / dof
    tol = S.max() * 1e-9 if S.size else 0.0
    with np.errstate(divide="ignore"):
        inv = np.where(S > tol, 1.0 / np.maximum(S, tol) ** 2, np.inf)
    finite = np.isfinite(inv)
    cov = (Vt[finite].T * inv[finite]) @ Vt[finite] * s2
    if not finite.all():  # a null direction: infinite variance along it
        null = Vt[~finite]
        touched = np.any(np.abs(null) > 1e-6, axis=0)
        cov[touched, :] = np.nan
        cov[:, touched] = np.nan
        cov[touched, touched] = np.inf
    return cov


def _best_offsets(model_mm: np.ndarray, data_mm: np.ndarray) -> np.ndarray:
    """Least-squares offset per row: mean(data - model) [mm] (the offset enters linearly)."""
    return np.mean(data_mm - model_mm, axis=1)


def _search(ev: _Evaluator, data_mm, n_starts: int, n_local: int, seed: int, say) -> tuple[_Stacked, list[dict]]:
    """Sobol starts (+ the base values) in one batch; the best ``n_local`` refined as one
    stacked problem; the best of those polished alone.  Returns (polished fit, start report)."""
    from scipy.stats import qmc

    problem = ev.problem
    say(f"evaluating {n_starts} starts")
    sobol = qmc.Sobol(d=problem.n_free, scramble=True, seed=seed).random_base2(int(math.ceil(math.log2(max(n_starts, 2)))))
    base_z = np.clip(problem.scaled(problem.start_values()), 0.0, 1.0)
    starts = np.vstack([base_z[None, :], sobol])
    x, ok = ev.model_mm(starts)
    off = _best_offsets(np.nan_to_num(x), data_mm[None, :]) if problem.fit_offset else np.zeros(len(starts))
    rss0 = (_residual_rows(x, ok, data_mm[None, :], off) ** 2).sum(axis=1)
    order = np.argsort(rss0)[: min(n_local, len(starts))]
    say(f"refining the best {len(order)} starts")
    local = _solve_stacked(ev, np.repeat(data_mm[None, :], len(order), axis=0), starts[order], off[order], max_nfev=MAX_NFEV_LOCAL)
    best = int(np.argmin(local.rss_mm2))
    say("polishing the best fit")
    final = _solve_stacked(ev, data_mm[None, :], local.z[best : best + 1], local.offset_mm[best : best + 1], max_nfev=MAX_NFEV_POLISH)
    report = [
        {
            "start": problem.physical(starts[i]).tolist(),
            "rss_start_m2": float(rss0[i]) * POSITION_SCALE**2,
            "estimate": problem.physical(local.z[k]).tolist(),
            "rss_m2": float(local.rss_mm2[k]) * POSITION_SCALE**2,
        }
        for k, i in enumerate(order)
    ]
    return final, report


# --------------------------------------------------------------------------- replicates (coverage)


def fit_replicates(problem: FitProblem, data_m: np.ndarray, theta_start) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit many data sets of the same design at once (no multistart, no profiles).

    Every data set (a row of ``data_m``, concatenated like :attr:`FitProblem.data`) is fitted
    from ``theta_start`` as one problem of a stacked ``least_squares`` (one batch per
    evaluation).  For coverage studies.

    Parameters
    ----------
    problem : FitProblem
        The design (traces' times, stimuli, free parameters).
    data_m : numpy.ndarray
        Data sets, one a row, concatenated like :attr:`FitProblem.data` [m].
    theta_start : array_like
        The start of every fit [the parameters' SI units].

    Returns
    -------
    (estimates (K, n_free) [SI], stderr (K, n_free) [SI], ci half-width factor t(0.975, n - q))
    """
    from scipy.stats import t as student_t

    data_mm = np.atleast_2d(data_m) / POSITION_SCALE
    K, n = data_mm.shape
    ev = _Evaluator(problem)
    z0 = np.repeat(np.clip(problem.scaled(theta_start), 0, 1)[None, :], K, axis=0)
    x0, _ = ev.model_mm(z0[:1])
    off0 = _best_offsets(np.repeat(x0, K, axis=0), data_mm) if problem.fit_offset else np.zeros(K)
    sol = _solve_stacked(ev, data_mm, z0, off0, max_nfev=MAX_NFEV_LOCAL)
    dof = n - problem.n_fitted
    width = problem.high - problem.low
    theta = problem.physical(sol.z)
    se = np.empty_like(theta)
    jacobians = _central_jacobians(ev, sol.z)
    for k in range(K):
        Jx = jacobians[k]
        J = np.hstack([Jx, np.ones((n, 1))]) if problem.fit_offset else Jx
        se[k] = np.sqrt(np.diag(_covariance(J, float(sol.rss_mm2[k]), dof)))[: problem.n_free] * width
    return theta, se, np.full(K, float(student_t.ppf(0.5 + LEVEL / 2, dof)))
