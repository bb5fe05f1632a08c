"""How well the data determine each parameter: linearised intervals from the Jacobian, profile
likelihood with its verdict (identified, in combination, not identified), and the numerical
floor that widens both (docs/fitting.md)."""

from __future__ import annotations

import math

import numpy as np

from .problem import POSITION_SCALE, _Evaluator, _residual_rows, model_positions
from .result import FLOOR_REFERENCE_DT, FLOOR_REFERENCE_RTOL, LEVEL, FitResult, ParameterEstimate
from .search import MAX_NFEV_PROFILE, _central_jacobians, _covariance, _solve_stacked, _Stacked

__all__ = ["numerical_floor", "widen_profile_interval"]

#: ``least_squares`` tolerances (ftol, xtol, gtol) of a profile round [-]: the K points' sum of
#: squares is K n s^2, so a step that changes it by less than 1e-7 of that moves a point's RSS by
#: well under 0.1 s^2, against a threshold of 3.84 s^2.
PROFILE_TOL = 1e-7
#: Step tolerance (xtol) of a profile round [-]: relative to |z| ~ 0.5, so 1e-12 stops only at
#: steps of 5e-13 in z.  On noise-free data a stderr is ~1e-6 of the bounds' width; PROFILE_TOL as
#: xtol stopped every profile point at its start (profiles 800 times narrower than the
#: linearised intervals on the README's example).
PROFILE_XTOL = 1e-12
#: Inner grid of a profile, in linearised stderr from the estimate on each side (ending at 4) [-].
PROFILE_STEPS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0)
#: Points added between the two profile points that bracket a crossing far from the estimate [-].
PROFILE_REFINE = 4
#: A partner on its bound closes a profile "only in combination" if |corr| from J exceeds this [-].
COMBINATION_CORRELATION = 0.95
# A scaled value this close to 0 or 1 is "at its bound".
_AT_BOUND = 1e-3


def _linearised(ev: _Evaluator, final: _Stacked, data_mm, start_report) -> tuple[FitResult, np.ndarray, np.ndarray]:
    """The result with the estimates, stderr, correlations and t intervals from the
    central-difference Jacobian at the estimate.  Returns (result, J (n, q) scaled, stderr of z)."""
    from scipy.stats import f as fisher_f
    from scipy.stats import t as student_t

    problem = ev.problem
    p, n = problem.n_free, data_mm.size
    dof = n - problem.n_fitted
    z_hat, off_hat, rss = final.z[0], float(final.offset_mm[0]), float(final.rss_mm2[0])
    if not final.ok[0]:
        status = "not converged: the engine failed at the best parameters found"
    elif final.status == 0:
        status = "not converged: the largest number of evaluations was reached"
    elif final.status < 0:
        status = f"not converged: {final.message}"
    else:
        status = "converged"
    Jx = _central_jacobians(ev, z_hat)[0]
    J = np.hstack([Jx, np.ones((n, 1))]) if problem.fit_offset else Jx
    cov = _covariance(J, rss, dof)
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(np.diag(cov))
        corr = cov / np.outer(sd, sd)
    corr[np.isinf(sd), :] = np.nan
    corr[:, np.isinf(sd)] = np.nan
    np.fill_diagonal(corr, 1.0)
    theta_hat = problem.physical(z_hat)
    stderr = sd[:p] * (problem.high - problem.low)
    tq = float(student_t.ppf(0.5 + LEVEL / 2, dof))
    estimates = []
    for i, free in enumerate(problem.free):
        finite = math.isfinite(stderr[i])
        ci = (theta_hat[i] - tq * stderr[i], theta_hat[i] + tq * stderr[i]) if finite else (math.nan, math.nan)
        estimates.append(
            ParameterEstimate(free.name, free.unit, (free.low, free.high), float(theta_hat[i]), float(stderr[i]), ci, (None, None),
                              "identified" if finite else "not_identified")
        )
    off_sd = float(sd[p]) if problem.fit_offset else 0.0
    result = FitResult(
        problem=problem, parameters=estimates,
        offset_m=off_hat * POSITION_SCALE,
        offset_stderr_m=off_sd * POSITION_SCALE,
        offset_ci95_m=((off_hat - tq * off_sd) * POSITION_SCALE, (off_hat + tq * off_sd) * POSITION_SCALE),
        rss_m2=rss * POSITION_SCALE**2,
        rms_residual_m=math.sqrt(rss / n) * POSITION_SCALE,
        sigma_m=math.sqrt(rss / dof) * POSITION_SCALE,
        correlations=corr,
        model_m=(data_mm + final.residual_mm[0]) * POSITION_SCALE,
        profile_threshold_m2=rss * (1.0 + float(fisher_f.ppf(LEVEL, 1, dof)) / dof) * POSITION_SCALE**2,
        n_evaluations=0, n_failed=0, converged=bool(final.ok[0]) and final.status > 0, status=status,
        message=final.message, starts=start_report,
    )
    return result, J, sd[:p]


def _profile_grid(z: float, se: float, side: int, inner: bool, steps=None) -> np.ndarray:
    """Scaled values on one side (+1/-1) of the estimate z: out to 4 stderr (inner), then to the bound."""
    room = (1.0 - z) if side > 0 else z
    if room <= _AT_BOUND:
        return np.empty(0)
    reach = 4.0 * se if math.isfinite(se) else math.inf
    if inner:
        if reach >= room:
            d = np.linspace(room / 6, room, 6)
        else:
            d = se * np.asarray(PROFILE_STEPS if steps is None else steps, dtype=float)
    else:
        if reach >= room:
            return np.empty(0)
        d = np.linspace(reach, room, 6)[1:]
    return z + side * d


def _profile(ev, result: FitResult, i: int, z_hat, off_hat, rss_min, threshold, sd_z, data_mm, J, steps=None) -> None:
    """Fill the profile, its interval and the verdict of parameter i (in place).

    The grid (scaled units) runs out from the estimate to 4 linearised stderr on each side (or
    to the bound if nearer); a side that has not crossed the threshold by then is extended to
    its bound.  All points of one round are one stacked problem.  Each point starts where the
    linearised model puts the others' optimum (``-pinv(J_others) J_i dz_i``), so a ridge is
    followed from the first iteration.
    """
    problem = ev.problem
    est = result.parameters[i]
    line = _ProfileLine(ev, i, z_hat, off_hat, J, data_mm)
    line.walk(sd_z[i], threshold, steps)
    line.refine_crossings(rss_min, threshold, sd_z[i])
    ends, bound_partners, probes = line.interval(result, rss_min, threshold)
    est.profile_ci95 = (ends[-1], ends[1])

    # the profile as a curve, ascending, with the estimate
    Z_all = np.vstack([line.Z[-1][::-1], z_hat[None, :], line.Z[1]])
    r_all = np.concatenate([line.rss[-1][::-1], [rss_min], line.rss[1]])
    O_all = np.concatenate([line.offset[-1][::-1], [off_hat], line.offset[1]])
    order = np.argsort(Z_all[:, i], kind="stable")
    Z_all, r_all, O_all = Z_all[order], r_all[order], O_all[order]
    est.profile_others = problem.physical(Z_all)
    est.profile_offset_m = O_all * POSITION_SCALE
    est.profile_values = est.profile_others[:, i].copy()
    est.profile_rss_m2 = r_all * POSITION_SCALE**2

    if ends[-1] is not None and ends[1] is not None and not bound_partners:
        est.identified, est.partner = "identified", None
        return
    _verdict(ev, est, i, z_hat, off_hat, probes, Z_all, r_all, threshold, data_mm)


class _ProfileLine:
    """The profile of parameter ``i`` on both sides (-1, +1) of the estimate, as it is computed:
    per side the scaled values ``z``, the profile's RSS [mm^2], the re-optimised scaled
    parameters ``Z`` and offset [mm], ordered outward from the estimate."""

    def __init__(self, ev: _Evaluator, i: int, z_hat, off_hat: float, J: np.ndarray, data_mm):
        self.ev, self.i, self.z_hat, self.off_hat, self.data_mm = ev, i, z_hat, off_hat, data_mm
        self.others_cols = [j for j in range(J.shape[1]) if j != i]
        # d(others)/dz_i (offset last); directions 1e3 times weaker than the strongest are left out
        # (they are finite-difference noise on a ridge, and would throw the starts to the bounds)
        self.follow = -np.linalg.lstsq(J[:, self.others_cols], J[:, i], rcond=1e-3)[0]
        n_free = ev.problem.n_free
        self.z = {side: np.empty(0) for side in (-1, 1)}
        self.rss = {side: np.empty(0) for side in (-1, 1)}
        self.Z = {side: np.empty((0, n_free)) for side in (-1, 1)}
        self.offset = {side: np.empty(0) for side in (-1, 1)}

    def _starts(self, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Starts of the points ``grid`` (scaled values of i): the others where the linearised model puts them."""
        z_hat, off_hat = self.z_hat, self.off_hat
        Z0 = np.repeat(z_hat[None, :], grid.size, axis=0)
        off0 = np.full(grid.size, off_hat)
        dz = grid - z_hat[self.i]
        for col, j in enumerate(self.others_cols):
            if j < self.ev.problem.n_free:
                Z0[:, j] = np.clip(z_hat[j] + self.follow[col] * dz, 0.0, 1.0)
            else:
                off0 = off_hat + self.follow[col] * dz
        Z0[:, self.i] = grid
        return Z0, off0

    def _solve(self, todo: dict) -> _Stacked | None:
        """The points ``todo[-1]`` and ``todo[1]`` re-optimised as one stacked problem (None if none)."""
        grid = np.concatenate([todo[-1], todo[1]])
        if not grid.size:
            return None
        Z0, off0 = self._starts(grid)
        data = np.repeat(self.data_mm[None, :], grid.size, axis=0)
        return _solve_stacked(self.ev, data, Z0, off0, fixed=self.i, max_nfev=MAX_NFEV_PROFILE, tol=PROFILE_TOL, xtol=PROFILE_XTOL)

    def walk(self, se: float, threshold: float, steps) -> None:
        """The inner grid to 4 stderr ``se`` on each side; a side still below ``threshold`` is extended to its bound."""
        i, z_hat = self.i, self.z_hat
        self.z = {side: _profile_grid(z_hat[i], se, side, True, steps) for side in (-1, 1)}
        for _round in range(2):
            todo = {side: self.z[side][self.rss[side].size :] for side in (-1, 1)}
            sol = self._solve(todo)
            if sol is not None:
                split = todo[-1].size
                for side, sl in ((-1, slice(0, split)), (1, slice(split, None))):
                    self.rss[side] = np.concatenate([self.rss[side], sol.rss_mm2[sl]])
                    self.Z[side] = np.vstack([self.Z[side], sol.z[sl]])
                    self.offset[side] = np.concatenate([self.offset[side], sol.offset_mm[sl]])
            extended = False
            for side in (-1, 1):
                if self.z[side].size and self.rss[side].max() <= threshold:
                    more = _profile_grid(z_hat[i], se, side, False)
                    if more.size:
                        self.z[side] = np.concatenate([self.z[side], more])
                        extended = True
            if not extended:
                break

    def refine_crossings(self, rss_min: float, threshold: float, se: float) -> None:
        """A crossing bracketed by two points farther apart than one stderr ``se`` (or with ``se``
        infinite) is located by PROFILE_REFINE more points between them, one stacked round."""
        i, z_hat = self.i, self.z_hat
        todo = {side: np.empty(0) for side in (-1, 1)}
        for side in (-1, 1):
            z_line = np.concatenate([[z_hat[i]], self.z[side]])
            r_line = np.concatenate([[rss_min], self.rss[side]])
            above = np.flatnonzero(r_line > threshold)
            if above.size:
                a, b = z_line[above[0] - 1], z_line[above[0]]
                if not abs(b - a) <= se:
                    todo[side] = a + (b - a) * np.arange(1, PROFILE_REFINE + 1) / (PROFILE_REFINE + 1)
        sol = self._solve(todo)
        if sol is None:
            return
        split = todo[-1].size
        for side, sl in ((-1, slice(0, split)), (1, slice(split, None))):
            zz = np.concatenate([self.z[side], todo[side]])
            order = np.argsort(np.abs(zz - z_hat[i]), kind="stable")
            self.z[side] = zz[order]
            self.rss[side] = np.concatenate([self.rss[side], sol.rss_mm2[sl]])[order]
            self.Z[side] = np.vstack([self.Z[side], sol.z[sl]])[order]
            self.offset[side] = np.concatenate([self.offset[side], sol.offset_mm[sl]])[order]

    def interval(self, result: FitResult, rss_min: float, threshold: float) -> tuple[dict, list, list]:
        """The first crossing of ``threshold`` walking out from the estimate on each side.

        Returns ({side: end (SI) or None if open}, partners on a bound where the profile crosses,
        probes: the farthest points (Z, offset) below the threshold on open or bound-closed sides).
        """
        problem, i, z_hat = self.ev.problem, self.i, self.z_hat
        ends: dict[int, float | None] = {}
        bound_partners: list[int] = []
        probes: list = []
        for side in (-1, 1):
            z_line = np.concatenate([[z_hat[i]], self.z[side]])
            r_line = np.concatenate([[rss_min], self.rss[side]])
            Z_line = np.vstack([z_hat[None, :], self.Z[side]])
            O_line = np.concatenate([[self.off_hat], self.offset[side]])
            above = np.flatnonzero(r_line > threshold)
            if not above.size:
                ends[side] = None
                probes.append((Z_line[-1], O_line[-1]))
                continue
            k = above[0]
            frac = (threshold - r_line[k - 1]) / (r_line[k] - r_line[k - 1])
            z_end = z_line[k - 1] + frac * (z_line[k] - z_line[k - 1])
            ends[side] = float(problem.low[i] + z_end * (problem.high[i] - problem.low[i]))
            # a partner that reached its bound there, and that J says trades off with i
            hits = [
                j for j in range(problem.n_free)
                if j != i and ((Z_line[k, j] <= _AT_BOUND < z_hat[j]) or (Z_line[k, j] >= 1 - _AT_BOUND > z_hat[j]))
                and not abs(result.correlations[i, j]) <= COMBINATION_CORRELATION
            ]
            if hits:
                bound_partners.extend(hits)
                probes.append((Z_line[k - 1], O_line[k - 1]))
        return ends, bound_partners, probes


def _verdict(ev, est: ParameterEstimate, i: int, z_hat, off_hat, probes, Z_all, r_all, threshold, data_mm) -> None:
    """``in_combination`` or ``not_identified`` for a profile that is open or closed by a bound.

    Move parameter i alone to the farthest probed point (the others and the offset at the
    estimate); if the fit stays within the threshold the data do not see i.  Otherwise the
    partner is the one (another free parameter, or the offset) whose move to its profile value
    there restores the fit best.
    """
    problem = ev.problem
    probe = max(probes, key=lambda pt: abs(pt[0][i] - z_hat[i])) if probes else None
    if probe is None or abs(probe[0][i] - z_hat[i]) <= 0.0:
        est.identified, est.partner = "not_identified", None  # estimate on the bound, nothing probed
        return
    probe_z, probe_off = probe
    others = [j for j in range(problem.n_free) if j != i]
    alone = z_hat.copy()
    alone[i] = probe_z[i]
    rows = [alone] + [np.where(np.arange(problem.n_free) == j, probe_z, alone) for j in others]
    x, ok = ev.model_mm(np.array(rows))
    offsets = np.full(len(rows), off_hat)
    names = [problem.names[j] for j in others]
    if problem.fit_offset:  # the offset as a partner: i alone, the offset at its profile value
        x, ok = np.vstack([x, x[:1]]), np.append(ok, ok[0])
        offsets = np.append(offsets, probe_off)
        names.append("offset")
    rr = (_residual_rows(x, ok, data_mm[None, :], offsets) ** 2).sum(axis=1)
    if rr[0] <= threshold or not names:
        est.identified, est.partner = "not_identified", None
        return
    k = int(np.argmin(rr[1:]))  # the partner whose move alone restores the fit best
    est.identified, est.partner = "in_combination", names[k]
    if names[k] == "offset":
        partner_values, free_j = est.profile_offset_m, np.ones(r_all.size, dtype=bool)
    else:
        j = others[k]
        partner_values = est.profile_others[:, j]
        free_j = (Z_all[:, j] > _AT_BOUND) & (Z_all[:, j] < 1 - _AT_BOUND)
    below = (r_all <= threshold) & free_j  # where the partner could follow
    if below.sum() >= 2 and np.ptp(est.profile_values[below]) > 0:
        est.slope = float(np.polyfit(est.profile_values[below], partner_values[below], 1)[0])


# --------------------------------------------------------------------------- the numerical floor


def numerical_floor(ev: _Evaluator, result: FitResult, z_hat: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Widen the linearised intervals of ``result`` by the forward model's own error (in place).

    The residual model is ``x_data = x_model + c + b + e``: besides the noise e, a systematic
    error b that no parameter explains, of the size of the engine's numerical error.  It is
    measured at the estimate against a reference run (rtol :data:`FLOOR_REFERENCE_RTOL` on a
    :data:`FLOOR_REFERENCE_DT` grid, interpolated to the data times): ``b_fit`` is the error of
    the model as the fit evaluates it (its tolerance and grid), ``b_default`` the error of the
    engine at its default tolerance and output grid (how ``simulate`` writes data, so what
    noise-free data made by this package carry).  The floor at sample j is
    ``delta_j = max(|b_fit_j|, |b_default_j|)``; the floor of an unknown is the largest shift of
    the least-squares solution that any error pattern within it can cause,
    ``sum_j |pinv(J)_ij| delta_j`` (the error's pattern changes with the parameters: the adaptive
    steps do), and each interval is widened by it on both sides.  With noisy data it is
    negligible (a few % of the stderr at 0.1 mm of noise).

    Returns the floor of every fitted quantity in scaled units (offset last, in mm).

    Parameters
    ----------
    ev : _Evaluator
        The problem's evaluator (counts the runs).
    result : FitResult
        The fit, widened in place.
    z_hat : numpy.ndarray
        The estimate, scaled [-].
    J : numpy.ndarray
        The Jacobian at the estimate (scaled parameters, offset last) [mm].

    Returns
    -------
    numpy.ndarray
        The floor of every fitted quantity, scaled [-] (offset last, [mm]).
    """
    from ..solve import SaveAt, Tolerances

    problem = ev.problem
    theta = problem.physical(z_hat)[None, :]
    runs = [model_positions(problem, theta)]
    runs.append(model_positions(problem, theta, rtol=FLOOR_REFERENCE_RTOL, dt=FLOOR_REFERENCE_DT))
    runs.append(model_positions(problem, theta, rtol=Tolerances().rtol, dt=SaveAt().dt))
    ev.n_evaluations += 3
    if not all(ok.all() for _, ok in runs):
        result.notes.append("the numerical floor could not be measured: a reference run failed at the estimate; intervals exclude it")
        return np.zeros(J.shape[1])
    (x_fit, _), (x_ref, _), (x_def, _) = runs
    errors = np.vstack([x_fit[0] - x_ref[0], x_def[0] - x_ref[0]]) / POSITION_SCALE  # (2, n) [mm]
    delta_mm = np.abs(errors).max(axis=0)  # the floor at each sample [mm]
    floor_z = np.abs(np.linalg.pinv(J, rcond=1e-9)) @ delta_mm  # the largest shift of any error within it
    floor_m = delta_mm * POSITION_SCALE
    result.floor_rms_m = float(np.sqrt(np.mean(floor_m**2)))
    result.floor_max_m = float(floor_m.max())
    width = problem.high - problem.low
    for i, est in enumerate(result.parameters):
        est.floor = float(floor_z[i] * width[i])
        est.ci95 = (est.ci95[0] - est.floor, est.ci95[1] + est.floor)
    if problem.fit_offset:
        result.offset_floor_m = float(floor_z[-1]) * POSITION_SCALE
        lo, hi = result.offset_ci95_m
        result.offset_ci95_m = (lo - result.offset_floor_m, hi + result.offset_floor_m)
    return floor_z


def widen_profile_interval(est: ParameterEstimate) -> None:
    """The profile interval widened by the numerical floor on each closed side, and never
    narrower there than the linearised interval (which includes the floor), within the bounds.

    Where the solver's jitter makes the profile's RSS rise faster than the curvature of the
    model allows (noise-free data: every profile point sits ~10^3 s^2 up), the crossing says
    nothing and the linearised interval stands; with noisy data the two agree (docs/fitting.md).

    Parameters
    ----------
    est : ParameterEstimate
        The estimate whose ``profile_ci95`` is widened in place [the parameter's SI unit].
    """
    lo, hi = est.profile_ci95
    if lo is not None:
        lo = lo - est.floor
        if math.isfinite(est.ci95[0]):
            lo = min(lo, est.ci95[0])
        lo = max(lo, est.bounds[0])
    if hi is not None:
        hi = hi + est.floor
        if math.isfinite(est.ci95[1]):
            hi = max(hi, est.ci95[1])
        hi = min(hi, est.bounds[1])
    est.profile_ci95 = (lo, hi)
