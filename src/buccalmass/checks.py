"""Self-checks run on every member of every run; they write ``status`` and ``message``.

A run whose result cannot be trusted gets a failure ``status`` (and NaN
results) with the reason in ``message``; :func:`buccalmass.solve.simulate`
raises :class:`~buccalmass.errors.SolverError` only when asked to
(``on_failure="raise"``, the default).  The checks, in order:

1. the solver's own status (``solver_failed``, ``max_steps``, ``not_finite``,
   ``step_too_small``);
2. every output finite (``not_finite``);
3. the contact and volume constraints (eqs 1, 2) at every sample, relative
   error below :data:`CONSTRAINT_LIMIT` (``constraint_violated``);
4. for solvers that check their own accuracy (the full form's Radau: stiff
   solvers have returned wrong trajectories while reporting success on this
   model, docs/numerics.md): the largest difference of ``x_bml`` from a run of
   the same form at tolerances :data:`CHECK_FACTOR` (10) times tighter, below
   :data:`INTEGRATION_ERROR_LIMIT_BML` (``integration_error``).  Tightening
   the tolerance (``--rtol``) reduces this error.

The difference between the full and the quasi-static form is *not* a check:
near the unstable equilibrium two correct forms may part by more than 0.005 BML
(that is physics, not a numerical error).  It is reported as ``form_difference_bml`` with
the first time they part by more than :data:`FORM_DIFFERENCE_NOTICE_BML`.
"""

from __future__ import annotations

import math

import numpy as np

from . import status as outcome

__all__ = [
    "check_members",
    "first_difference",
    "CONSTRAINT_LIMIT",
    "INTEGRATION_ERROR_LIMIT_BML",
    "FORM_DIFFERENCE_NOTICE_BML",
    "CHECK_FACTOR",
]

#: Largest relative violation of the contact (eq 1) and volume (eq 2) constraints [-].
CONSTRAINT_LIMIT = 1e-9
#: Largest allowed difference from the tighter run of the same form [BML] (17 um; the
#: peaks are wanted to 1e-3 relative).
INTEGRATION_ERROR_LIMIT_BML = 1e-3
#: The tighter run's tolerances are this factor tighter [-].  Radau IIA is of order 5, so
#: the tighter run's own error is ~10^(5/6) ≈ 7 times smaller and the difference estimates
#: the run's error to ~15 %; a quietly wrong trajectory differs by far more.
CHECK_FACTOR = 10.0
#: Difference between the forms above which the CLI warns and the time they part is given [BML].
FORM_DIFFERENCE_NOTICE_BML = 0.005


def first_difference(time: np.ndarray, a: np.ndarray, b: np.ndarray, limit: float) -> tuple[float, float]:
    """(largest |a - b|, first time [s] it exceeds ``limit``, NaN if never) along each row.

    Parameters
    ----------
    time : numpy.ndarray
        Sample times [s].
    a, b : numpy.ndarray
        The two time courses, members x times [their unit].
    limit : float
        The difference that counts [their unit].

    Returns
    -------
    tuple of numpy.ndarray
        (largest difference [their unit], first time above ``limit`` [s]) per member.
    """
    diff = np.abs(np.asarray(a) - np.asarray(b))
    largest = np.max(diff, axis=-1)
    above = diff > limit
    first = np.where(above.any(axis=-1), time[np.argmax(above, axis=-1)], np.nan)
    return largest, first


def check_members(status, message, time, courses, P, integration_error=None) -> np.ndarray:
    """Run checks 2-4 on members whose status is "ok"; update ``status``/``message`` in place.

    ``courses`` the time courses (name → members x times) or None (summary only),
    ``P`` the parameter records, ``integration_error`` per member [BML] or None.
    Returns the indices of failed members.

    Parameters
    ----------
    status, message : numpy.ndarray
        Per member, updated in place.
    time : numpy.ndarray
        Sample times [s].
    courses : dict or None
        The time courses (name -> members x times) [SI units], or None (summary only).
    P : numpy.recarray
        The members' parameter records [SI units].
    integration_error : numpy.ndarray or None
        Estimated integration error per member [BML].

    Returns
    -------
    numpy.ndarray
        Indices of the members that failed.
    """
    if courses is not None:  # without samples there is nothing to check
        for b in np.flatnonzero(status == "ok"):
            reason = _check_one(b, time, courses, P[b], integration_error)
            if reason is not None:
                status[b], message[b] = reason
    ok = status == "ok"
    message[ok] = "integration succeeded and passed the self-checks"
    return (~ok).nonzero()[0]


def _check_one(b, time, courses, p, integration_error):
    for name, values in courses.items():
        bad = np.flatnonzero(~np.isfinite(values[b]))
        if bad.size:
            return outcome.name(outcome.NOT_FINITE), f"{name} is not finite at t = {time[bad[0]]:.6g} s"
    if "y_m" in courses and "r_m" in courses:  # a caller that asked for fewer time courses has no ring to check
        x, y, r = courses["x_m"][b], courses["y_m"][b], courses["r_m"][b]
        R, V = p.sphere_radius, p.ring_volume
        contact = np.max(np.abs(x**2 + y**2 - (R + r) ** 2)) / R**2  # [1] eq 1
        volume = np.max(np.abs(2 * math.pi**2 * r**2 * y - V)) / V  # [1] eq 2
        if contact > CONSTRAINT_LIMIT or volume > CONSTRAINT_LIMIT:
            return outcome.name(outcome.CONSTRAINT_VIOLATED), outcome.message(
                outcome.CONSTRAINT_VIOLATED, detail=f"contact {contact:.2g}, volume {volume:.2g} (relative)")
    if integration_error is not None and not (integration_error[b] <= INTEGRATION_ERROR_LIMIT_BML):
        return outcome.name(outcome.INTEGRATION_ERROR), outcome.message(outcome.INTEGRATION_ERROR, detail=(
            f"{integration_error[b]:.3g} BML (against a run at {CHECK_FACTOR:g}x tighter tolerance) exceeds {INTEGRATION_ERROR_LIMIT_BML:g} BML"))
    return None
