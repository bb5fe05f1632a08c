"""Metrics of a feeding cycle, each defined once (pure functions of sampled arrays).

A **cycle** runs from one onset of the protractor's drive (I2's stimulation frequency rising
from 0) to the next, as animals' cycles are timed from one onset of protractor (B31/32, I2)
activity to the next (Cullins et al. 2015); the onsets are :func:`cycle_onsets`.  Positions
are the odontophore's displacement ``x`` in any length unit (the result is in the same unit).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["METRICS", "cycle_onsets", "cycle_period", "protraction_fraction", "range_of_motion", "peak_protraction",
           "peak_phase", "loaded_lengthening", "normalised_cycle"]

#: Each metric: (SI unit of its value, unit shown, factor from SI to the shown unit, what it is).
METRICS = {
    "cycle_period": ("s", "s", 1.0, "duration of one cycle, onset to onset of the protractor drive"),
    "protraction_fraction": ("1", "1", 1.0, "fraction of the cycle during which the protractor (I2) is driven"),
    "range_of_motion": ("m", "mm", 1e3, "most anterior minus most posterior odontophore position over the cycle"),
    "peak_protraction": ("BML", "BML", 1.0, "largest displacement from rest over the cycle, in buccal-mass lengths"),
    "peak_phase": ("1", "1", 1.0, "time of the largest displacement from the cycle's start, over the period"),
    "loaded_lengthening": ("1", "%", 100.0, "relative lengthening of the cycle by a load: loaded period / unloaded − 1"),
}


def cycle_onsets(t: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """Times [s] at which ``drive`` (the protractor's stimulation [Hz], or any signal that is 0
    when off) rises from 0, and ``t[0]`` if it is on from the start.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], shape (n,).
    drive : numpy.ndarray
        The protractor's drive, shape (n,) (NaN counts as off).

    Returns
    -------
    numpy.ndarray
        Onset times [s], increasing.

    Examples
    --------
    >>> cycle_onsets(np.arange(6.0), np.array([1, 0, 0, 2, 0, 3]))
    array([0., 3., 5.])
    """
    on = np.nan_to_num(np.asarray(drive, dtype=float)) > 0.0
    idx = list(np.flatnonzero(on[1:] & ~on[:-1]) + 1)
    if on.size and on[0]:
        idx.insert(0, 0)
    return np.asarray(t, dtype=float)[idx]


def cycle_period(onsets: np.ndarray) -> float:
    """Period of the last complete cycle [s]: the difference of the last two onsets; NaN with fewer than two.

    Parameters
    ----------
    onsets : numpy.ndarray
        Cycle onsets [s], increasing (:func:`cycle_onsets`).

    Returns
    -------
    float
        The period [s], or NaN.
    """
    onsets = np.asarray(onsets, dtype=float)
    return float(onsets[-1] - onsets[-2]) if onsets.size >= 2 else math.nan


def _cycle(t, start, end):
    t = np.asarray(t, dtype=float)
    return (t >= start) & (t <= end)


def protraction_fraction(t: np.ndarray, drive: np.ndarray, start: float, end: float) -> float:
    """Fraction [-] of the cycle [``start``, ``end``] [s] during which ``drive`` > 0 (time-weighted,
    each sample holding until the next, as a piecewise-constant drive does).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], shape (n,).
    drive : numpy.ndarray
        The protractor's drive, shape (n,).
    start, end : float
        The cycle [s].

    Returns
    -------
    float
        The fraction [-], in [0, 1].
    """
    t = np.asarray(t, dtype=float)
    on = np.nan_to_num(np.asarray(drive, dtype=float)) > 0.0
    dt = np.diff(t)
    inside = (t[:-1] >= start) & (t[1:] <= end)
    return float(np.sum(dt[inside & on[:-1]]) / (end - start))


def range_of_motion(t: np.ndarray, x: np.ndarray, start: float, end: float) -> float:
    """Most anterior minus most posterior position over the cycle [unit of ``x``].

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], shape (n,).
    x : numpy.ndarray
        Position, shape (n,) ([m] or [BML]).
    start, end : float
        The cycle [s].

    Returns
    -------
    float
        max - min of ``x`` over the cycle [unit of ``x``].
    """
    xs = np.asarray(x, dtype=float)[_cycle(t, start, end)]
    return float(xs.max() - xs.min())


def peak_protraction(t: np.ndarray, x: np.ndarray, start: float, end: float) -> float:
    """Largest ``x`` over the cycle [unit of ``x``; BML when ``x`` is the displacement from rest in BML].

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], shape (n,).
    x : numpy.ndarray
        Position, shape (n,).
    start, end : float
        The cycle [s].

    Returns
    -------
    float
        The largest ``x`` [unit of ``x``].
    """
    return float(np.asarray(x, dtype=float)[_cycle(t, start, end)].max())


def peak_phase(t: np.ndarray, x: np.ndarray, start: float, end: float) -> float:
    """(time of the largest ``x`` − ``start``) / (``end`` − ``start``) [-]: where in the cycle the peak comes.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], shape (n,).
    x : numpy.ndarray
        Position, shape (n,).
    start, end : float
        The cycle [s].

    Returns
    -------
    float
        The peak's phase [-], in [0, 1].
    """
    t = np.asarray(t, dtype=float)
    sel = _cycle(t, start, end)
    k = int(np.argmax(np.asarray(x, dtype=float)[sel]))
    return float((t[sel][k] - start) / (end - start))


def loaded_lengthening(loaded_period_s: float, unloaded_period_s: float) -> float:
    """Relative lengthening of a cycle by a load [-]: loaded / unloaded period − 1.

    Parameters
    ----------
    loaded_period_s : float
        Period with the load [s].
    unloaded_period_s : float
        Period without it [s].

    Returns
    -------
    float
        loaded / unloaded - 1 [-].
    """
    return float(loaded_period_s / unloaded_period_s - 1.0)


def normalised_cycle(t: np.ndarray, x: np.ndarray, start: float, end: float, phase: np.ndarray) -> np.ndarray:
    """``x`` over the cycle at ``phase`` [-] (0 at ``start``, 1 at ``end``; linear interpolation),
    relative to its value at phase 0 [unit of ``x``]: the normalisation applied to every translation
    curve compared (a user's curve is shifted the same way, :func:`buccalmass.validation.animals.load_data`).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], shape (n,).
    x : numpy.ndarray
        Position, shape (n,).
    start, end : float
        The cycle [s].
    phase : numpy.ndarray
        Phases to sample [-], shape (m,).

    Returns
    -------
    numpy.ndarray
        Shape (m,), 0 at phase 0 [unit of ``x``].
    """
    t = np.asarray(t, dtype=float)
    sel = _cycle(t, start, end)
    tc, xc = t[sel], np.asarray(x, dtype=float)[sel]
    y = np.interp(start + np.asarray(phase, dtype=float) * (end - start), tc, xc)
    return y - np.interp(start, tc, xc)
