"""A run's length and its output grid: the one rule for both, used by :func:`buccalmass.solve.simulate`.

Kept apart from :mod:`buccalmass.solve` (which compiles with numba) so that code that only
plans runs (a sweep's plan, :func:`buccalmass.sweeps.run.plan_sweep`, in the command's own
process) can check durations and build the grid without loading numba.

Examples
--------
>>> output_grid(0.0025, 1e-3)
array([0.    , 0.001 , 0.002 , 0.0025])
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .errors import InputError

if TYPE_CHECKING:
    from .stimulus import Stimulus

__all__ = ["MAX_OUTPUT_SAMPLES", "output_grid", "run_duration"]

#: Most output samples a run may have (8.5 s at 1 ms is 8,501).
MAX_OUTPUT_SAMPLES = 10_000_000


def run_duration(stimuli: Sequence[Stimulus], duration: float | None, dt: float) -> float:
    """The run's length [s]: ``duration`` or the latest end of the stimuli, validated.

    Parameters
    ----------
    stimuli : sequence of Stimulus
        The run's stimuli (their latest ``end_s`` [s] is the default duration).
    duration : float or None
        The requested length [s]; None for the stimuli's end.
    dt : float
        Output interval [s].

    Returns
    -------
    float
        The duration [s], > 0.

    Raises
    ------
    InputError
        When the stimuli end at 0 and no duration is given, when ``duration`` is not a
        positive finite number, or when duration/dt exceeds ``MAX_OUTPUT_SAMPLES``.
    """
    if duration is None:
        duration = max(s.end_s for s in stimuli)
        if duration <= 0:
            raise InputError("the stimulus ends at 0 s (one row): give a duration")
    if isinstance(duration, bool) or not (isinstance(duration, (int, float, np.floating)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    samples = duration / dt
    if samples > MAX_OUTPUT_SAMPLES:
        raise InputError(
            f"duration {duration:g} s at dt {dt:g} s is {samples:.3g} output samples "
            f"(limit {MAX_OUTPUT_SAMPLES:,}); use a larger dt or a shorter duration"
        )
    return float(duration)


def output_grid(duration: float, dt: float) -> np.ndarray:
    """Output times [s]: every ``dt`` from 0, ending exactly at ``duration`` (k dt may round past it).

    Parameters
    ----------
    duration : float
        Run length [s], > 0.
    dt : float
        Output interval [s], > 0.

    Returns
    -------
    numpy.ndarray
        Times [s], shape (n,): 0, dt, 2 dt, ... below ``duration``, then ``duration``.
    """
    n = int(math.floor(duration / dt + 1e-9))
    grid = np.arange(n + 1) * dt
    return np.append(grid[grid < duration], duration)
