"""Pseudo-arclength continuation of the closed-loop cycle in a controller threshold or the load.

The unknowns are x = (w, T, lam): the cycle's state on the section (scaled, w = u0 / scale), its
period T [s] and the parameter lam (a comparator's threshold [signal units] or the load's
magnitude [N]).  A point of the branch solves

    (P(u0; lam) - u0) / scale = 0,    T - T(u0; lam) = 0,    tau . (x - x_pred) = 0,

P the return map to the section and T(u0; lam) its return time (:func:`buccalmass.control.orbit.return_map`),
tau the unit secant of the last two points in the norm where w, T / T_0 and lam / (its range)
weigh alike, x_pred = x_k + ds tau (Keller's pseudo-arclength; Allgower & Georg 1990, ch. 2).
Newton's Jacobian: DP - I and dT/du0 from the variational equations and saltation matrices; the
derivatives in lam from the same variational run for the load (eps is a state, eps' = 0) and by
a forward difference of one more period for a threshold.  Because lam is an unknown, the branch
can turn where lam does (a fold of cycles: dlam/ds changes sign) and follows steep stretches
where lam barely moves; natural-parameter stepping (lam fixed at each point) cannot.

Along the branch each point carries its period, multipliers, stability and behaviour
(:func:`buccalmass.control.responses.behaviour`, the package's one classification), and the
rows mark where the behaviour changes, where the branch folds and where the cycle is lost (the
corrector fails at the smallest step: the orbit no longer returns to its section with the same
sequence, e.g. a grazing event or a stall).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, SolverError
from .hybrid import HybridLoop
from .orbit import is_stable, make_cycle, periodic_orbit, return_map
from .responses import behaviour

__all__ = ["continue_cycle", "branch_rows"]

#: Newton steps of one corrector before the step is halved.
CORRECTOR_STEPS = 6
#: Tolerance of the corrector in the scaled unknowns [-]: the shooting's accepted floor
#: (:func:`buccalmass.control.orbit.periodic_orbit` accepts a residual up to 1e-8 where the
#: integration's noise stops Newton at rtol 1e-10).
CORRECTOR_TOL = 1e-8
#: Largest residual [-] at which a Newton update below :data:`CORRECTOR_STEP_FLOOR` ends the
#: corrector: the residual then is the integration's noise (near a fold, where a multiplier
#: nears 1, it grows to a few 1e-8 at rtol 1e-10), not the distance to the branch.
CORRECTOR_FLOOR = 1e-6
#: Newton update [-, scaled unknowns] below which the corrector stops at the noise floor.
CORRECTOR_STEP_FLOOR = 1e-7
#: Relative step of the forward difference in a threshold (times the larger of its magnitude and
#: its range) [-]: the integration's noise (~1e-10 at rtol 1e-10) over it stays below 1e-3.
THRESHOLD_DIFFERENCE = 1e-6


class _Problem:
    """The continued family: a loop per parameter value and the scaled unknowns."""

    def __init__(self, controller, parameter, params, load, load_n, thresholds, rtol, span, thresholds_start):
        self.controller, self.parameter, self.params, self.load = controller, parameter, params, load
        self.load_n, self.thresholds, self.rtol = load_n, dict(thresholds or {}), rtol
        self.span = span
        self.difference = THRESHOLD_DIFFERENCE * max(span, abs(float(thresholds_start)))
        self._loops = {}

    def loop(self, lam: float) -> HybridLoop:
        if self.parameter == "load":
            key = "load"
            thr = self.thresholds
        else:
            key = lam
            thr = {**self.thresholds, self.parameter: float(lam)}
        if key not in self._loops:
            if len(self._loops) > 8:
                self._loops.clear()
            self._loops[key] = HybridLoop(self.controller, self.params, load=self.load, load_n=self.load_n, thresholds=thr, rtol=self.rtol)
        return self._loops[key]

    def section(self, x, base, lam):
        loop = self.loop(lam)
        u0 = base[0].copy()
        m = loop.n_phys
        u0[:m] = x[:m] * loop.scale[:m]
        if self.parameter == "load":
            u0[loop.n - 1] = lam
        return (u0,) + tuple(base[1:])

    def residual(self, x, base, T_ref):
        """(F (m+1), dF/dx (m+1 x m+2), return map) at x."""
        lam = float(x[-1])
        loop = self.loop(lam)
        n, m, sc = loop.n, loop.n_phys, loop.scale[: loop.n_phys]
        sec = self.section(x, base, lam)
        rm = return_map(loop, sec)
        F = np.empty(m + 1)
        F[:m] = (rm["u1"] - sec[0])[:m] / sc
        F[m] = (x[m] * T_ref - rm["period_s"]) / T_ref
        J = np.zeros((m + 1, m + 2))
        J[:m, :m] = (rm["DP"][:m, :m] - np.eye(m)) * sc[None, :] / sc[:, None]
        J[m, :m] = -rm["dperiod_du"][:m] * sc / T_ref
        J[m, m] = 1.0
        if self.parameter == "load":
            dP, dT = rm["DP"][:m, n - 1], rm["dperiod_du"][n - 1]
        else:
            d = self.difference
            other = return_map(self.loop(lam + d), self.section(x, base, lam + d))  # the same steps' error as rm
            dP, dT = (other["u1"] - rm["u1"])[:m] / d, (other["period_s"] - rm["period_s"]) / d
        J[:m, m + 1] = dP / sc
        J[m, m + 1] = -dT / T_ref
        return F, J, rm


def _correct(prob: _Problem, x_pred, tau, base, T_ref):
    """Newton on the extended system from the predictor; (x, return map) or None."""
    x = x_pred.copy()
    for _ in range(CORRECTOR_STEPS):
        try:
            F, J, rm = prob.residual(x, base, T_ref)
        except (SolverError, InputError):
            return None
        G = np.append(F, tau @ (x - x_pred))
        A = np.vstack([J, tau])
        if not np.all(np.isfinite(A)) or not np.all(np.isfinite(G)):
            return None
        if np.max(np.abs(G)) < CORRECTOR_TOL:
            return x, rm
        try:
            dx = np.linalg.solve(A, G)
        except np.linalg.LinAlgError:
            return None
        x = x - dx
        if np.max(np.abs(G)) < CORRECTOR_FLOOR and np.max(np.abs(dx)) < CORRECTOR_STEP_FLOOR:
            return _correct_once(prob, x, base, T_ref)  # at the integration's noise floor: the point is fixed
    return None


def _correct_once(prob: _Problem, x, base, T_ref):
    """The return map at a corrected point (its data for the row), or None."""
    try:
        return x, prob.residual(x, base, T_ref)[2]
    except (SolverError, InputError):
        return None


def _row(prob: _Problem, x, rm, base, s, T_ref) -> dict:
    """One converged point of the branch as a row (with its Cycle for the next point)."""
    lam = float(x[-1])
    loop = prob.loop(lam)
    cyc = make_cycle(loop, rm, prob.section(x, base, lam), float(prob.section(x, base, lam)[0][loop.n - 1]), [0.0])
    beh = behaviour(cyc)
    return {"value": lam, "arclength": float(s), "period_s": cyc.period_s,
            "multipliers": [[float(np.real(z)), float(np.imag(z))] for z in cyc.multipliers],
            "stable": is_stable(cyc.multipliers), "behaviour": beh["behaviour"], "peak_bml": beh["peak_bml"],
            "feeding_cycles": beh["feeding_cycles"], "status": "ok"}


def continue_cycle(controller, values, *, parameter: str, params=None, load=None, load_n=None, thresholds=None,
                   rtol: float = 1e-10, max_points: int = 200, min_step: float = 1e-4) -> list[dict]:
    """Pseudo-arclength continuation of the cycle (module docstring) over the range of ``values``.

    Parameters
    ----------
    controller : str or Controller
        The closed loop's controller (a built-in name, a TOML path or a Controller).
    values : sequence of float
        The parameter's range: the branch starts at ``values[0]`` and ends where it leaves
        [min, max]; the largest step is the spacing of ``values`` (in the norm of the module
        docstring, lam's share) [signal units, or N for the load].
    parameter : str
        A comparator's name (its threshold) or ``load`` (the load's magnitude [N]).
    params : Parameters, optional
        Model parameters.
    load : Load or str, optional
        The load family (:class:`buccalmass.control.hybrid.HybridLoop`).
    load_n : float, optional
        The load's magnitude when not continued [N].
    thresholds : dict, optional
        Other comparators' thresholds [signal units].
    rtol : float
        Relative tolerance of the integration [-].
    max_points : int
        Largest number of points.
    min_step : float
        Smallest arclength step, as a share of the largest [-]; below it the cycle is lost.

    Returns
    -------
    list of dict
        Rows in arclength order: ``value``, ``arclength`` [-], ``period_s`` [s], ``multipliers``
        (complex pairs), ``stable``, ``behaviour``, ``peak_bml`` [BML], ``feeding_cycles``,
        ``status`` ("ok", or "lost: why" for the last), and ``change`` where the behaviour
        changes, the branch folds (``fold``, with ``fold_value``) or the cycle is lost.
    """
    vals = np.asarray(values, float)
    if vals.size < 2 or not np.all(np.isfinite(vals)):
        raise InputError("continue_cycle: give at least two finite parameter values (the range and the step)")
    lo, hi = float(vals.min()), float(vals.max())
    span = hi - lo
    if span <= 0:
        raise InputError("continue_cycle: the values span no range")
    prob = _Problem(controller, parameter, params, load, load_n, thresholds, rtol, span, float(vals[0]))
    lam0 = float(vals[0])
    direction = 1.0 if vals[-1] > vals[0] else -1.0
    ds_max = float(np.min(np.abs(np.diff(vals)))) / span
    try:
        first = periodic_orbit(prob.loop(lam0), magnitude=lam0 if parameter == "load" else None)
    except SolverError as exc:
        return [{"value": lam0, "arclength": 0.0, "period_s": math.nan, "multipliers": [], "stable": False, "behaviour": "",
                 "peak_bml": math.nan, "feeding_cycles": 0, "status": f"lost: {exc}"}]
    return _trace(prob, first, lam0, direction, ds_max, lo, hi, max_points, min_step)


def _scaled(prob: _Problem, cyc, lam, T_ref):
    loop = cyc.loop
    m = loop.n_phys
    return np.concatenate([cyc.u0[:m] / loop.scale[:m], [cyc.period_s / T_ref, lam]])


def _weights(m, span):
    """Weights of the arclength norm: w and T / T_0 alike, lam by its range."""
    return np.concatenate([np.ones(m + 1), [1.0 / span]])


def _trace(prob, first, lam0, direction, ds_max, lo, hi, max_points, min_step):
    """The predictor-corrector loop of :func:`continue_cycle`."""
    t0 = first.extras["t_start"]
    base = (first.u0, first.mode0, first.last_change0 + t0, t0, first.section["event"], first.extras["key0"])
    T_ref = first.period_s
    m = first.loop.n_phys
    W = _weights(m, prob.span)
    x = _scaled(prob, first, lam0, T_ref)
    rows = [_row(prob, x, first_map(first), base, 0.0, T_ref)]
    tau = np.zeros(m + 2)
    tau[-1] = direction * prob.span  # first step along lam (unit length in the weighted norm)
    ds, s = ds_max, 0.0
    while len(rows) < max_points:
        x_pred = x + ds * tau
        out = _correct(prob, x_pred, tau * W * W, base, T_ref)
        if out is None:
            ds *= 0.5
            if ds < min_step * ds_max:
                rows.append({**_lost(x), "status": "lost: the corrector fails at the smallest step (no cycle with this section "
                             "sequence beyond)", "change": "cycle lost"})
                break
            continue
        x_new, rm = out
        step = (x_new - x) * W
        length = float(np.linalg.norm(step))
        if length == 0.0:
            break
        s += length
        tau_new = (x_new - x) / length
        rows.append(_row(prob, x_new, rm, base, s, T_ref))
        if tau_new[-1] * tau[-1] < 0.0 and len(rows) > 2:
            rows[-1]["change"] = "fold"
            rows[-1]["fold_value"] = _fold_value(rows[-3:])
        x, tau = x_new, tau_new
        ds = min(ds_max, ds * 1.5)
        if not (lo <= x[-1] <= hi):
            break
    _mark_changes(rows)
    return rows


def _fold_value(last3: list[dict]) -> float:
    """The parameter's extreme on the parabola through three points (arclength, value) around a fold."""
    s = np.array([r["arclength"] for r in last3])
    v = np.array([r["value"] for r in last3])
    a, b, c = np.polyfit(s - s[1], v, 2)
    if a == 0.0:
        return float(v[1])
    s_star = -b / (2 * a)
    return float(c - b * b / (4 * a)) if abs(s_star) <= abs(s[2] - s[0]) else float(v[1])


def first_map(cyc) -> dict:
    """The return map's data of a converged :class:`~buccalmass.control.orbit.Cycle` (as :func:`return_map` gives it).

    Parameters
    ----------
    cyc : Cycle
        A converged cycle.

    Returns
    -------
    dict
        ``u1``, ``period_s``, ``DP``, ``dperiod_du``, ``run``.
    """
    run = {"phi": cyc.phi_full, "events": cyc.events, "segments": cyc.segments}
    return {"u1": cyc.u0, "period_s": cyc.period_s, "DP": cyc.return_jacobian, "dperiod_du": cyc.extras["dperiod_du"], "run": run}


def _lost(x) -> dict:
    return {"value": float(x[-1]), "arclength": math.nan, "period_s": math.nan, "multipliers": [], "stable": False, "behaviour": "",
            "peak_bml": math.nan, "feeding_cycles": 0}


def branch_rows(rows: list[dict]) -> list[dict]:
    """The rows where something changes along a branch.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`continue_cycle`.

    Returns
    -------
    list of dict
        Those with a ``change``.
    """
    return [r for r in rows if "change" in r]


def _mark_changes(rows: list[dict]) -> None:
    """``change`` where the behaviour or the stability changes between two converged points (after a fold's mark)."""
    for a, b in zip(rows, rows[1:]):
        if a["status"] != "ok" or b["status"] != "ok":
            continue
        notes = [b["change"]] if "change" in b else []
        if a["behaviour"] != b["behaviour"]:
            notes.append(f"{a['behaviour']} -> {b['behaviour']}")
        if a["stable"] != b["stable"]:
            notes.append("stability lost" if a["stable"] else "stability gained")
        if notes:
            b["change"] = ", ".join(notes)
