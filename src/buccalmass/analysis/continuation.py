"""Pseudo-arclength continuation of equilibria, stick-zone edges and their folds (docs/cycles.md, part 1).

At constant activation the quasi-static model rests where f+(X) <= 0 <= f-(X)
(:mod:`buccalmass.analysis.equilibria`): f+ and f- are the net axial force at rest (V = 0,
F_M = 0) on the hinge's protraction and retraction branch.  Every edge of an equilibrium set,
point or stick zone, is a root of one of them, and each of the two is a smooth function of the
position X and of any parameter lambda (an activation or a parameter of
:mod:`buccalmass.params`) away from the kinks of the model's clipped curves (docs/model.md,
"Departures").  So the equilibria form curves

    F_b(X, lambda) = 0,      b = + (protraction branch) or - (retraction branch),

in the (X, lambda) plane, traced here by pseudo-arclength continuation (Keller 1977; Allgower &
Georg 1990, ch. 2): an Euler predictor along the tangent of the curve and a Newton corrector on
F_b = 0 plus the arclength condition, so the curve is followed through its turning points.  A
point of a curve is an *edge* of an equilibrium set where the other branch allows rest too (a
root of f+ with f- >= 0, or of f- with f+ <= 0); elsewhere it is a root of one branch's force
that the Filippov switch does not realise (``edge = False``).

**Stability** along a curve is that of the edge (docs/equilibria.md): outside it the sphere moves
on branch b, linearised there (:func:`buccalmass.analysis.equilibria.linearise`); the edge
attracts iff dF_b/dX < 0 (stable node of the quasi-static form), repels iff dF_b/dX > 0 (saddle).

**Folds** (saddle-nodes) are the turning points of a curve in lambda: F_b = 0 and
dF_b/dX = 0.  Detected where the tangent's lambda component changes sign, located to a
tolerance by solving the fold condition on the curve, g(X) = dF_b/dX(X, lambda(X)) = 0, with
lambda(X) the root of F_b(X, .) = 0 (Brent's method on both, the bordered system reduced to
one unknown since dF_b/dlambda != 0 at a regular fold).  A turning point at a kink of F_b, where
dF_b/dX jumps through zero without vanishing, is reported as a ``corner`` fold (non-smooth).

**Two-parameter continuation of folds**: the curve {F_b = 0, dF_b/dX = 0} in (X, lambda1,
lambda2), traced by the same pseudo-arclength method from a located fold.

Why our own code: continuation packages (AUTO, MatCont, PyDSTool, BifurcationKit) need a
smooth right-hand side; here the equilibria are the roots of two branch forces of a Filippov
system with clipped curves, which is two scalar equations - a small pseudo-arclength code on
the model's own functions (:func:`buccalmass.dynamics.net_force`) is shorter than adapting them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..params import PARAMETER_NAMES, SPECS, Parameters
from .equilibria import DEFAULT_RANGE_BML, _check_activation, _rest_force_at, _row, _values, linearise

__all__ = [
    "ACTIVATIONS",
    "ContinuationProblem",
    "Branch",
    "Fold",
    "FoldCurve",
    "pseudo_arclength",
    "continue_equilibria",
    "locate_fold",
    "continue_fold",
    "fold_curves",
    "continuation_report",
]

#: The two continuation parameters that are not model parameters: the held activations [-].
ACTIVATIONS = ("act_i2", "act_i1i3")
BRANCHES = ("protraction", "retraction")
#: Force scale of the residuals [N] (forces on the sphere are ~0.01-1 N).
FORCE_SCALE = 1.0
#: Norm of the residual's Jacobian below which a point is degenerate [N per unit]: an exactly-zero
#: plateau of a branch force (the clipped hinge springs with the muscles silent), not a curve.
DEGENERATE_JACOBIAN = 1e-9
#: Step of the central differences in X [BML] and in the scaled parameter [-].
FD_STEP = 1e-6


@dataclass(frozen=True)
class ContinuationProblem:
    """The equilibria as a function of one parameter.

    ``parameter``: ``act_i2``, ``act_i1i3`` (the held activations [-]) or any name of
    :data:`buccalmass.params.PARAMETER_NAMES` [its SI unit]; ``act_i2``, ``act_i1i3``: the
    activations held [-] (the continued one starts from its value here); ``params``: the
    other parameters.  The continued parameter is scaled internally by ``scale`` (1 for an
    activation, the parameter's value otherwise) so that X [BML] and lambda are of one order.
    """

    parameter: str
    act_i2: float = 0.0
    act_i1i3: float = 0.0
    params: Parameters | None = None
    scale: float = field(default=1.0)

    def __post_init__(self) -> None:
        if self.parameter not in ACTIVATIONS and self.parameter not in SPECS:
            import difflib

            close = difflib.get_close_matches(str(self.parameter), list(ACTIVATIONS) + list(PARAMETER_NAMES), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise InputError(f"continuation parameter {self.parameter!r}: not act_i2, act_i1i3 nor a parameter name{hint}")
        _check_activation(self.act_i2, "I2 activation")
        _check_activation(self.act_i1i3, "I1/I3 activation")
        object.__setattr__(self, "_record", _values(self.params))
        object.__setattr__(self, "_row", _row(self._record))
        if self.parameter not in ACTIVATIONS:
            value = (self.params or Parameters.default())[self.parameter]
            object.__setattr__(self, "scale", abs(value) if value != 0.0 else 1.0)

    @property
    def base(self) -> np.record:
        """The parameter record of ``params``.

        Returns
        -------
        numpy.record
            [SI].
        """
        return self._record

    def value(self) -> float:
        """The starting value of the continued parameter.

        Returns
        -------
        float
            [its unit].
        """
        if self.parameter == "act_i2":
            return float(self.act_i2)
        if self.parameter == "act_i1i3":
            return float(self.act_i1i3)
        return float(self.base[self.parameter])

    def evaluate(self, lam: float, other: tuple[str, float] | None = None):
        """The model's inputs with the parameter at a value.

        Parameters
        ----------
        lam : float
            The continued parameter's value [its unit].
        other : tuple, optional
            (name, value) of a second parameter (fold curves) [its unit].

        Returns
        -------
        tuple
            (parameter record [SI], Act_I2 [-], Act_I1I3 [-]).
        """
        rows, a2, a13 = self._evaluate_row(lam, other)
        return (self.base if rows is self._row else rows[0]), a2, a13

    def _evaluate_row(self, lam: float, other: tuple[str, float] | None = None):
        """:meth:`evaluate` with the parameters as a one-element array (:func:`_force`'s compiled call)."""
        a2, a13 = float(self.act_i2), float(self.act_i1i3)
        rows = None
        for name, v in ((self.parameter, lam),) + ((other,) if other else ()):
            if name == "act_i2":
                a2 = v
            elif name == "act_i1i3":
                a13 = v
            else:
                if rows is None:
                    rows = self._row.copy()
                rows[name][0] = v
        return (self._row if rows is None else rows), a2, a13


def _force(prob: ContinuationProblem, branch: str, x_bml: float, lam: float, other=None) -> float:
    """F_b(X, lambda) [N]: net force at rest, F_M = 0, on branch ``branch``.

    The continuation evaluates it hundreds of thousands of times, so the parameters go to the
    compiled force as a one-element array (:func:`buccalmass.analysis.equilibria._rest_force_at`):
    a NumPy record's fields cost microseconds each to read from Python."""
    rows, a2, a13 = prob._evaluate_row(lam, other)
    if not (-0.01 <= a2 <= 1.01 and -0.01 <= a13 <= 1.01):
        return math.nan  # the finite differences may step just outside [0, 1]: the forces are linear in Act there
    return _rest_force_at(x_bml, a2, a13, 1.0 if branch == "protraction" else 0.0, rows)


def _dfdx(prob, branch, x_bml, lam, other=None, h=FD_STEP) -> float:
    """dF_b/dX [N/BML], central difference."""
    return (_force(prob, branch, x_bml + h, lam, other) - _force(prob, branch, x_bml - h, lam, other)) / (2 * h)


# --------------------------------------------------------------------------- generic pseudo-arclength


def _jacobian(G, u, h=FD_STEP):
    g0 = np.atleast_1d(G(u))
    J = np.empty((g0.size, u.size))
    for j in range(u.size):
        e = np.zeros(u.size)
        e[j] = h
        J[:, j] = (np.atleast_1d(G(u + e)) - np.atleast_1d(G(u - e))) / (2 * h)
    return g0, J


def _tangent(J, previous=None):
    """Unit null vector of the n x (n+1) Jacobian, oriented along ``previous``."""
    _, _, vt = np.linalg.svd(J)
    t = vt[-1]
    if previous is not None and float(t @ previous) < 0:
        t = -t
    return t / np.linalg.norm(t)


def _correct(G, u_pred, t, tol=1e-11, max_iter=12):
    """Newton on [G(u) = 0, t.(u - u_pred) = 0] (Keller's arclength corrector)."""
    u = u_pred.copy()
    for it in range(max_iter):
        g, J = _jacobian(G, u)
        if not np.all(np.isfinite(g)) or not np.all(np.isfinite(J)):
            return None, it
        A = np.vstack([J, t])
        r = np.concatenate([g, [t @ (u - u_pred)]])
        try:
            du = np.linalg.solve(A, -r)
        except np.linalg.LinAlgError:
            return None, it
        u = u + du
        if np.linalg.norm(du) < tol and np.max(np.abs(g)) < 1e-9:
            return u, it + 1
    g = np.atleast_1d(G(u))
    return (u, max_iter) if np.all(np.isfinite(g)) and np.max(np.abs(g)) < 1e-9 else (None, max_iter)


def pseudo_arclength(G, u0, direction, *, inside, ds=0.01, ds_min=1e-7, ds_max=0.02, max_points=5000):
    """Trace the curve G(u) = 0 (G: R^(n+1) -> R^n) from ``u0`` along ``direction``.

    Euler predictor along the unit tangent (null vector of the finite-difference Jacobian,
    oriented to continue the previous one), Newton corrector on G = 0 with the arclength
    condition; the step ``ds`` (in the scaled unknowns) is halved when the corrector fails and
    grown by 1.3 when it converges in <= 3 iterations, within [ds_min, ds_max].  Stops when
    ``inside(u)`` is False (the point where it left is kept), when the curve closes on itself, or
    after ``max_points``.

    Parameters
    ----------
    G : callable
        G(u) -> (n) residual of the scaled unknowns u (n+1).
    u0 : array_like
        A point on the curve (n+1).
    direction : array_like
        The direction to start along (n+1).
    inside : callable
        ``inside(u) -> bool``: the region to trace in.
    ds : float
        First step [-, scaled].
    ds_min : float
        Smallest step [-].
    ds_max : float
        Largest step [-].
    max_points : int
        Largest number of points.

    Returns
    -------
    (points, tangents) : arrays (m, n+1)
        The curve's points and unit tangents [-, scaled].
    """
    u = np.asarray(u0, dtype=float)
    _, J = _jacobian(G, u)
    if not np.all(np.isfinite(J)) or np.linalg.norm(J) < DEGENERATE_JACOBIAN:
        return u[None, :], np.asarray(direction, float)[None, :]
    t = _tangent(J, np.asarray(direction, float))
    pts, tans = [u.copy()], [t.copy()]
    step = ds
    while len(pts) < max_points:
        u_new, iters = _correct(G, u + step * t, t)
        if u_new is None or np.linalg.norm(u_new - u) > 3 * step:
            step *= 0.5
            if step < ds_min:
                break
            continue
        _, J = _jacobian(G, u_new)
        if not np.all(np.isfinite(J)) or np.linalg.norm(J) < DEGENERATE_JACOBIAN:
            break  # G vanishes identically around here (an exactly-zero plateau): no curve to follow
        t_new = _tangent(J, t)
        u, t = u_new, t_new
        pts.append(u.copy())
        tans.append(t.copy())
        if not inside(u):
            break
        if len(pts) > 10 and np.linalg.norm(u - pts[0]) < 0.5 * step:
            break  # a closed curve (an isola) is back at its start
        if iters <= 3:
            step = min(step * 1.3, ds_max)
    return np.array(pts), np.array(tans)


# --------------------------------------------------------------------------- one-parameter continuation


@dataclass(frozen=True)
class Fold:
    """A turning point of a curve F_b = 0 in lambda (a saddle-node of the equilibria).

    ``x_bml`` [BML], ``value`` (the parameter there) [its unit], ``branch``, ``kind``
    ("smooth": dF_b/dX = 0 located to ``tolerance``; "corner": dF_b/dX jumps through 0 at a
    kink of the model's curves), ``edge`` (it is an edge of an equilibrium set, i.e. a real
    saddle-node of the Filippov system), ``second_derivative`` d2F_b/dX2 [N/BML^2] and
    ``parameter_derivative`` dF_b/dlambda [N per unit] (the fold's nondegeneracy conditions),
    ``residual_n`` |F_b| [N] and ``slope_n_per_bml`` dF_b/dX [N/BML] at the located point.
    """

    parameter: str
    branch: str
    x_bml: float
    value: float
    kind: str
    edge: bool
    second_derivative: float
    parameter_derivative: float
    residual_n: float
    slope_n_per_bml: float


@dataclass(frozen=True)
class Branch:
    """One traced curve F_b(X, lambda) = 0.

    Arrays over its points: ``x_bml`` [BML], ``value`` [the parameter's unit], ``slope`` dF_b/dX
    [N/BML], ``edge`` (bool: an edge of an equilibrium set), ``attracting`` (bool: dF_b/dX < 0),
    ``side`` ("posterior"/"anterior" edge of its set), and ``folds`` located on it.
    """

    parameter: str
    branch: str
    x_bml: np.ndarray
    value: np.ndarray
    slope: np.ndarray
    edge: np.ndarray
    attracting: np.ndarray
    side: np.ndarray
    folds: tuple = ()


def _other_allows_rest(prob, branch, x, lam, other=None) -> bool:
    if branch == "protraction":
        return _force(prob, "retraction", x, lam, other) >= -1e-12
    return _force(prob, "protraction", x, lam, other) <= 1e-12


def _roots_in_x(prob, branch, lam, x_range, resolution=1201):
    from scipy.optimize import brentq

    from .equilibria import _branch_forces

    xs = np.linspace(x_range[0], x_range[1], resolution)
    rec, a2, a13 = prob.evaluate(lam)
    f = _branch_forces(rec.rest_position + xs * rec.buccal_mass_length, a2, a13, rec)[:, 0 if branch == "protraction" else 1]
    out = []
    for i in range(xs.size - 1):
        if f[i] != 0.0 and f[i + 1] != 0.0 and np.sign(f[i]) != np.sign(f[i + 1]) and np.isfinite(f[i] + f[i + 1]):
            out.append(brentq(lambda x: _force(prob, branch, x, lam), xs[i], xs[i + 1], xtol=1e-14, rtol=1e-13))
    return out


def locate_fold(prob: ContinuationProblem, branch: str, a, b, *, xtol: float = 1e-10) -> Fold:
    """Locate the fold between two continuation points ``a``, ``b`` = (x_bml, value) whose
    tangents' lambda components have opposite signs.

    Solves g(X) = dF_b/dX(X, lambda(X)) = 0 by Brent's method in X, with lambda(X) the root of
    F_b(X, .) = 0 near the points (Brent, 1e-14 relative), so the fold is located to ``xtol``
    [BML] in X and to second order better in lambda.  If g does not change sign over the
    bracket (the turning point is a kink, where g jumps), the point of the bracket where
    |lambda - lambda(a)| is extreme is returned as a ``corner`` fold.

    Parameters
    ----------
    prob : ContinuationProblem
        The continued family.
    branch : str
        The hinge branch (``protraction`` or ``retraction``).
    a, b : tuple
        (X [BML], value [its unit]) of the two points.
    xtol : float
        Tolerance in X [BML].

    Returns
    -------
    Fold
        The fold.
    """
    from scipy.optimize import brentq, minimize_scalar

    s = prob.scale
    xa, xb = sorted((float(a[0]), float(b[0])))
    lam_guess = 0.5 * (a[1] + b[1]) / s
    pad = max(abs(xb - xa), 1e-6)
    xa -= 0.5 * pad
    xb += 0.5 * pad

    def lam_of(x):
        f = lambda q: _force(prob, branch, x, q * s)  # noqa: E731
        lo, hi = lam_guess - 1e-3, lam_guess + 1e-3
        for _ in range(40):
            flo, fhi = f(lo), f(hi)
            if np.isfinite(flo) and np.isfinite(fhi) and flo * fhi <= 0:
                return brentq(f, lo, hi, xtol=1e-15, rtol=1e-14) * s
            lo, hi = lam_guess - 2 * (lam_guess - lo), lam_guess + 2 * (hi - lam_guess)
        return math.nan

    def g(x):
        lam = lam_of(x)
        return _dfdx(prob, branch, x, lam) if math.isfinite(lam) else math.nan

    ga, gb = g(xa), g(xb)
    kind = "smooth"
    if np.isfinite(ga) and np.isfinite(gb) and ga * gb < 0:
        x = brentq(g, xa, xb, xtol=xtol, rtol=1e-12)
    else:
        # no sign change of dF/dX at a regular point: the extreme of lambda(X) over the bracket
        sign = 1.0 if (lam_of(0.5 * (xa + xb)) - lam_of(xa)) > 0 else -1.0
        res = minimize_scalar(lambda x: -sign * lam_of(x), bounds=(xa, xb), method="bounded", options={"xatol": xtol})
        x = float(res.x)
        kind = "corner"
    lam = lam_of(x)
    slope = _dfdx(prob, branch, x, lam)
    h2 = 1e-4
    fxx = (_force(prob, branch, x + h2, lam) - 2 * _force(prob, branch, x, lam) + _force(prob, branch, x - h2, lam)) / h2**2
    hl = 1e-6 * s
    fl = (_force(prob, branch, x, lam + hl) - _force(prob, branch, x, lam - hl)) / (2 * hl)
    if kind == "smooth" and abs(slope) > 1e-6 * max(1.0, abs(fxx) * 1e-3):
        kind = "corner"
    return Fold(prob.parameter, branch, float(x), float(lam), kind, _other_allows_rest(prob, branch, x, lam), float(fxx), float(fl),
                abs(_force(prob, branch, x, lam)), float(slope))


def _trace(prob, branch, x0, lam0, lam_range, x_range, ds, max_points):
    s = prob.scale

    def G(u):
        return np.array([_force(prob, branch, u[0], u[1] * s) / FORCE_SCALE])

    lo, hi = lam_range[0] / s, lam_range[1] / s
    margin = 1e-9

    def inside(u):
        return lo - margin <= u[1] <= hi + margin and x_range[0] <= u[0] <= x_range[1]

    halves = []
    for sgn in (1.0, -1.0):
        pts, tans = pseudo_arclength(G, np.array([x0, lam0 / s]), np.array([0.0, sgn]), inside=inside, ds=ds, ds_max=ds,
                                     max_points=max_points)
        halves.append((pts, tans))
    (p1, t1), (p2, t2) = halves
    p1, t1 = _clip_end(prob, branch, p1, t1, lo, hi)
    p2, t2 = _clip_end(prob, branch, p2, t2, lo, hi)
    pts = np.concatenate([p2[::-1], p1[1:]])
    tans = np.concatenate([-t2[::-1], t1[1:]])
    keep = (pts[:, 1] >= lo - margin) & (pts[:, 1] <= hi + margin) & (pts[:, 0] >= x_range[0]) & (pts[:, 0] <= x_range[1])
    return pts[keep], tans[keep]


def _clip_end(prob, branch, pts, tans, lo, hi):
    """Replace a last point beyond the parameter range by the curve's point on the range's end
    (Newton in X at lambda = the end), so a curve ends exactly on the range."""
    if len(pts) < 2:
        return pts, tans
    q = pts[-1, 1]
    end = hi if q > hi else lo if q < lo else None
    if end is None:
        return pts, tans
    a, b = pts[-2], pts[-1]
    if abs(a[1] - end) <= 1e-12 * max(1.0, abs(end)):  # the curve already ends on the range (a start there)
        return pts[:-1], tans[:-1]
    w = (end - a[1]) / (b[1] - a[1]) if b[1] != a[1] else 1.0
    x = a[0] + w * (b[0] - a[0])
    for _ in range(30):
        d = _dfdx(prob, branch, x, end * prob.scale)
        if d == 0 or not math.isfinite(d):
            return pts[:-1], tans[:-1]
        step = _force(prob, branch, x, end * prob.scale) / d
        x -= step
        if abs(step) < 1e-14:
            break
    out = pts.copy()
    out[-1] = (x, end)
    return out, tans


def continue_equilibria(prob: ContinuationProblem, value_range, *, x_range_bml=DEFAULT_RANGE_BML, ds: float = 0.005,
                        seeds: int = 5, max_points: int = 4000, fold_xtol: float = 1e-10) -> list[Branch]:
    """Every curve F_b(X, lambda) = 0 of both branches over ``value_range`` of the parameter.

    Seeds: the roots in X of f+ and f- at ``seeds`` values spread over the range (so a curve
    that does not reach the starting value, e.g. an isola, is found too); each seed not on a
    curve already traced is continued both ways until it leaves the range.  Exactly-zero
    plateaus of a branch force (the clipped hinge springs at zero activation) are not curves and
    are not continued.

    Parameters
    ----------
    prob : ContinuationProblem
        The continued family.
    value_range : tuple of float
        (LO, HI) of the parameter [its unit].
    x_range_bml : tuple of float
        The range of X traced [BML].
    ds : float
        Largest step in (X [BML], lambda/scale) [-].
    seeds : int
        Parameter values at which curves are seeded.
    max_points : int
        Largest number of points per curve.
    fold_xtol : float
        Tolerance of the folds in X [BML].

    Returns
    -------
    list of Branch
        With their folds located (:func:`locate_fold`).
    """
    lo, hi = (float(v) for v in value_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"continuation range must be two increasing numbers, got {value_range!r}")
    if prob.parameter in ACTIVATIONS:
        _check_activation(lo, prob.parameter)
        _check_activation(hi, prob.parameter)
    else:
        SPECS[prob.parameter].check(lo, "continuation range: ")
        SPECS[prob.parameter].check(hi, "continuation range: ")
    s = prob.scale
    out = []
    for branch in BRANCHES:
        traced = []
        for lam in np.linspace(lo, hi, seeds):
            for x0 in _roots_in_x(prob, branch, lam, x_range_bml):
                if any(_on_curve(prob, branch, pts, x0, lam / s) for pts, _ in traced):
                    continue
                pts, tans = _trace(prob, branch, x0, lam, (lo, hi), x_range_bml, ds, max_points)
                if len(pts) < 2:
                    continue
                traced.append((pts, tans))
        for pts, tans in traced:
            out.append(_branch_result(prob, branch, pts, tans, fold_xtol))
    return out


def _on_curve(prob, branch, pts, x0, q0, tol=1e-8) -> bool:
    """Whether the root (x0, q0) of F_b (q scaled) lies on the traced curve ``pts``: at every
    crossing of the polyline with q = q0, the root of F_b(., q0) found by Newton from the
    interpolated X is compared with x0 [BML]."""
    q = pts[:, 1] - q0
    s = prob.scale
    for i in np.flatnonzero((q[:-1] == 0) | (q[1:] == 0) | (np.sign(q[:-1]) != np.sign(q[1:]))):
        w = 0.0 if q[i] == q[i + 1] else q[i] / (q[i] - q[i + 1])
        x = pts[i, 0] + w * (pts[i + 1, 0] - pts[i, 0])
        for _ in range(30):
            d = _dfdx(prob, branch, x, q0 * s)
            if d == 0 or not math.isfinite(d):
                break
            step = _force(prob, branch, x, q0 * s) / d
            x -= step
            if abs(step) < 1e-13:
                break
        if abs(x - x0) < max(tol, 1e-6 * abs(pts[i + 1, 0] - pts[i, 0])):
            return True
    return False


def _branch_result(prob, branch, pts, tans, fold_xtol) -> Branch:
    s = prob.scale
    x, lam = pts[:, 0], pts[:, 1] * s
    slope = np.array([_dfdx(prob, branch, xi, li) for xi, li in zip(x, lam)])
    edge = np.array([_other_allows_rest(prob, branch, xi, li) for xi, li in zip(x, lam)])
    attracting = slope < 0
    if branch == "protraction":
        side = np.where(slope < 0, "posterior", "anterior")  # f+ > 0 behind a decreasing root: it bounds a set from behind
    else:
        side = np.where(slope < 0, "anterior", "posterior")
    folds = []
    for i in np.flatnonzero(np.sign(tans[:-1, 1]) * np.sign(tans[1:, 1]) < 0):
        folds.append(locate_fold(prob, branch, (x[i], lam[i]), (x[i + 1], lam[i + 1]), xtol=fold_xtol))
    return Branch(prob.parameter, branch, x, lam, slope, edge, attracting, side.astype(object), tuple(folds))


def edge_eigenvalues(prob: ContinuationProblem, branch: Branch, index: int) -> dict:
    """Eigenvalues of the linearised equation of motion at one point of a branch
    (:func:`buccalmass.analysis.equilibria.linearise`, full and quasi-static forms).

    Parameters
    ----------
    prob : ContinuationProblem
        The continued family.
    branch : Branch
        The curve.
    index : int
        The point.

    Returns
    -------
    dict
        ``full``, ``quasi_static`` [1/s], ``attracting``.
    """
    p, a2, a13 = prob.evaluate(float(branch.value[index]))
    x = p.rest_position + branch.x_bml[index] * p.buccal_mass_length
    lin = linearise(x, a2, a13, branch.branch, p)
    return {"full": lin.eigenvalues, "quasi_static": lin.eigenvalues_quasi_static, "attracting": lin.attracting}


# --------------------------------------------------------------------------- two-parameter continuation of folds


@dataclass(frozen=True)
class FoldCurve:
    """A curve of folds in (lambda1, lambda2): arrays ``x_bml`` [BML], ``value`` (lambda1),
    ``second_value`` (lambda2) [their units], ``edge`` (the fold is an edge of an equilibrium set)."""

    parameter: str
    second_parameter: str
    branch: str
    x_bml: np.ndarray
    value: np.ndarray
    second_value: np.ndarray
    edge: np.ndarray


def _second_scale(prob, name):
    if name in ACTIVATIONS:
        return 1.0
    v = (prob.params or Parameters.default())[name]
    return abs(v) if v != 0 else 1.0


def continue_fold(prob: ContinuationProblem, fold: Fold, second: str, second_range, *, ds: float = 0.005,
                  max_points: int = 4000) -> FoldCurve:
    """Continue ``fold`` (of ``prob``'s parameter lambda1) in a second parameter ``second`` over
    ``second_range``: the curve {F_b = 0, dF_b/dX = 0} in (X, lambda1, lambda2), pseudo-arclength.

    Parameters
    ----------
    prob : ContinuationProblem
        The continued family (lambda1).
    fold : Fold
        The fold to continue.
    second : str
        The second parameter's name.
    second_range : tuple of float
        (LO, HI) of it [its unit].
    ds : float
        Largest step [-, scaled].
    max_points : int
        Largest number of points.

    Returns
    -------
    FoldCurve
        The curve.
    """
    if second == prob.parameter:
        raise InputError(f"fold continuation: the second parameter must differ from {prob.parameter}")
    ContinuationProblem(second, prob.act_i2, prob.act_i1i3, prob.params)  # checks the name
    s1, s2 = prob.scale, _second_scale(prob, second)
    lo, hi = (float(v) / s2 for v in second_range)
    start2 = ContinuationProblem(second, prob.act_i2, prob.act_i1i3, prob.params).value()
    branch = fold.branch

    def G(u):
        other = (second, u[2] * s2)
        f = _force(prob, branch, u[0], u[1] * s1, other)
        fx = _dfdx(prob, branch, u[0], u[1] * s1, other, h=1e-5)
        return np.array([f / FORCE_SCALE, fx / FORCE_SCALE])

    def inside(u):
        ok_act = True
        for name, v in ((prob.parameter, u[1] * s1), (second, u[2] * s2)):
            if name in ACTIVATIONS and not (0.0 <= v <= 1.0):
                ok_act = False
        return ok_act and lo <= u[2] <= hi and DEFAULT_RANGE_BML[0] <= u[0] <= DEFAULT_RANGE_BML[1]

    u0 = np.array([fold.x_bml, fold.value / s1, start2 / s2])
    parts = []
    for sgn in (1.0, -1.0):
        pts, _ = pseudo_arclength(G, u0, np.array([0.0, 0.0, sgn]), inside=inside, ds=ds, ds_max=ds, max_points=max_points)
        parts.append(pts)
    pts = np.concatenate([parts[1][::-1], parts[0][1:]])
    keep = np.array([inside(u) for u in pts])
    pts = pts[keep]
    edge = np.array([_other_allows_rest(prob, branch, u[0], u[1] * s1, (second, u[2] * s2)) for u in pts])
    return FoldCurve(prob.parameter, second, branch, pts[:, 0], pts[:, 1] * s1, pts[:, 2] * s2, edge)


def fold_curves(prob: ContinuationProblem, value_range, second: str, second_range, *, ds: float = 0.005) -> list[FoldCurve]:
    """Every fold of a one-parameter continuation (:func:`continue_equilibria`) continued in
    ``second``; folds of one curve already traced are skipped.  Corner folds (kinks) are not
    continued (the fold condition dF/dX = 0 has no solution there).

    Parameters
    ----------
    prob : ContinuationProblem
        The continued family (lambda1).
    value_range : tuple of float
        (LO, HI) of lambda1 [its unit].
    second : str
        The second parameter's name.
    second_range : tuple of float
        (LO, HI) of it [its unit].
    ds : float
        Largest step [-, scaled].

    Returns
    -------
    list of FoldCurve
        One per smooth fold.
    """
    curves = []
    for br in continue_equilibria(prob, value_range, ds=ds):
        for f in br.folds:
            if f.kind != "smooth":
                continue
            if any(c.branch == f.branch and _near_curve(c, f) for c in curves):
                continue
            curves.append(continue_fold(prob, f, second, second_range, ds=ds))
    return curves


def _near_curve(c: FoldCurve, f: Fold, tol=1e-4) -> bool:
    d = np.hypot(c.x_bml - f.x_bml, c.value - f.value)
    return bool(d.size and d.min() < tol)


# --------------------------------------------------------------------------- JSON-ready report


def _fold_dict(f: Fold) -> dict:
    return {"parameter": f.parameter, "branch": f.branch, "x_bml": f.x_bml, "value": f.value, "kind": f.kind,
            "edge_of_equilibrium_set": f.edge, "d2f_dx2_n_per_bml2": f.second_derivative,
            "df_dparameter_n_per_unit": f.parameter_derivative, "residual_n": f.residual_n, "slope_n_per_bml": f.slope_n_per_bml}


def continuation_report(prob: ContinuationProblem, branches: list[Branch], fold_curves_: list[FoldCurve] = ()) -> dict:
    """Branches, folds and fold curves as JSON-ready data (``buccalmass continue``'s continuation.json).

    Parameters
    ----------
    prob : ContinuationProblem
        The continued family.
    branches : list of Branch
        :func:`continue_equilibria`'s curves.
    fold_curves_ : list of FoldCurve
        Fold curves.

    Returns
    -------
    dict
        The report.
    """
    unit = "1" if prob.parameter in ACTIVATIONS else SPECS[prob.parameter].unit
    return {
        "parameter": prob.parameter,
        "parameter_unit": unit,
        "act_i2": prob.act_i2,
        "act_i1i3": prob.act_i1i3,
        "branches": [
            {"branch": b.branch, "x_bml": b.x_bml.tolist(), "value": b.value.tolist(), "slope_n_per_bml": b.slope.tolist(),
             "edge_of_equilibrium_set": b.edge.tolist(), "attracting": b.attracting.tolist(), "side": list(b.side)}
            for b in branches
        ],
        "folds": [_fold_dict(f) for b in branches for f in b.folds],
        "fold_curves": [
            {"branch": c.branch, "parameter": c.parameter, "second_parameter": c.second_parameter, "x_bml": c.x_bml.tolist(),
             "value": c.value.tolist(), "second_value": c.second_value.tolist(), "edge_of_equilibrium_set": c.edge.tolist()}
            for c in fold_curves_
        ],
    }



