"""The outcome of a run: one enumeration and one message per outcome, for every solver.

The compiled integrator (:mod:`buccalmass.dopri`), the open loop's solvers
(:mod:`buccalmass.solvers`) and the closed loop (:mod:`buccalmass.control.kernel`)
report a member's outcome as one of these codes; its name is the ``status`` of the output
schema (:mod:`buccalmass.schema`) and :func:`message` its ``message``.  Plain Python (no
numba): the codes are integer globals that compiled code reads as constants.

Every message that advises a remedy names the argument that applies it, and that argument
is honoured by every entry point that can produce the outcome (``simulate(...,
solver=DormandPrince(max_steps=...))`` for the open and the closed loop alike).
"""

from __future__ import annotations

import math

__all__ = ["OK", "MAX_STEPS", "NOT_FINITE", "STEP_TOO_SMALL", "CHATTERING", "MAX_EVENTS", "STALLED", "SOLVER_FAILED",
           "CONSTRAINT_VIOLATED", "INTEGRATION_ERROR", "NAMES", "FAILURES", "name", "message"]

OK, MAX_STEPS, NOT_FINITE, STEP_TOO_SMALL, CHATTERING, MAX_EVENTS, STALLED, SOLVER_FAILED, CONSTRAINT_VIOLATED, INTEGRATION_ERROR = range(10)

#: ``status`` of each code (index = code).
NAMES = ("ok", "max_steps", "not_finite", "step_too_small", "chattering", "max_events", "stalled", "solver_failed",
         "constraint_violated", "integration_error")

#: Codes whose members carry no results (NaN): everything but ``ok`` and ``stalled`` (a
#: closed loop that stopped switching ran to its end; the outcome says it is stuck).
FAILURES = frozenset(set(range(len(NAMES))) - {OK, STALLED})

_MESSAGES = (
    "integration succeeded",
    "the integrator reached its limit of {max_steps} steps at t = {t:.6g} s: raise max_steps "
    "(simulate(..., solver=DormandPrince(max_steps=...)))",
    "the state or the velocity became non-finite at t = {t:.6g} s (no force balance within 10 m/s)",
    "step size underflow at t = {t:.6g} s: the right-hand side is discontinuous or the tolerance too tight",
    "chattering at t = {t:.6g} s: the controller switched without settling (add hysteresis to the comparators)",
    "event log full at t = {t:.6g} s: raise max_events (buccalmass.control.simulate_closed_loop(..., max_events=...))",
    "stalled: no neuron changed for {gap:.6g} s (longer than stall_time_s); stuck in a stick zone or at an equilibrium?",
    "{detail}",
    "constraint violated: {detail}",
    "integration error {detail}; tighten the tolerance (--rtol, or Tolerances(rtol=...))",
)


def name(code: int) -> str:
    """The ``status`` of outcome ``code``.

    Parameters
    ----------
    code : int
        An outcome code (``OK``, ``MAX_STEPS``, ...).

    Returns
    -------
    str
        Its entry of :data:`NAMES`.
    """
    return NAMES[int(code)]


def message(code: int, *, t: float = math.nan, max_steps: int | None = None, gap: float = math.nan, detail: str = "") -> str:
    """The one message of outcome ``code``: ``t`` the time of the failure [s], ``max_steps`` the
    step limit in force, ``gap`` the longest time without a neuron change [s], ``detail`` the
    text of a ``solver_failed`` (a SciPy solver's own reason).

    Parameters
    ----------
    code : int
        An outcome code.
    t : float
        Time of the failure [s].
    max_steps : int, optional
        The step limit in force [-]; printed as ``?`` when None.
    gap : float
        Longest time without a neuron change [s] (``stalled``).
    detail : str
        The solver's own reason (``solver_failed``).

    Returns
    -------
    str
        The message, one line.
    """
    limit = "?" if max_steps is None else f"{int(max_steps):,}"
    return _MESSAGES[int(code)].format(t=t, max_steps=limit, gap=gap, detail=detail)
