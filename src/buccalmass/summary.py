"""Summary quantities of one run, shared by every solver (:mod:`buccalmass.solve`).

* ``peak_protraction_bml``: the largest displacement from rest [BML];
* ``peak_time_s``: when the sphere reaches its peak [s], read as the first sample
  at which it has come within :data:`PEAK_TOLERANCE_BML` of it, scanning forward
  (a new sample moves the peak time only if it lies more than the tolerance
  above the sample that set it).  On a plateau — the sphere stuck at its
  maximum while forces change — the plain arg-max would be decided by rounding
  errors of 1e-12;
* ``i1i3_protraction_impulse_ns``: the time integral of I1/I3's axial force on the
  sphere from the start to the peak time [N s] (trapezoidal rule on the samples);
* ``i1i3_protracts``: that impulse is positive, i.e. during protraction I1/I3
  pushed the sphere forward on balance ("I1/I3 assisted protraction") rather
  than pulling it back ("I1/I3 retracted"; paper Fig 6, Results).  A run in
  which I1/I3 never produced a force (|impulse| < 1e-12 N s) counts as not
  protracting.  This total impulse includes I1/I3's passive tension and stops
  at the peak; it is kept as the older criterion;
* ``i1i3_active_impulse_ns``, ``i1i3_active_time_s``: the active part of
  I1/I3's axial force (:func:`buccalmass.forces.i1i3_active_axial_force`, no
  passive tension) integrated over the time I1/I3 is active, and that time
  (:func:`active_summary`; the paper's criterion, "I1/I3's force is negative",
  Fig 6 a4/b4).  Its verdict ("protracts" / "retracts" / "neither") and the
  attractor the run ends in are :mod:`buccalmass.analysis.behaviours`'.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["protraction_summary", "moves_peak_time", "active_summary", "SUMMARY_UNITS", "PEAK_TOLERANCE_BML"]

#: Displacement below which a later sample does not move the peak time [BML] (1.7 um).
PEAK_TOLERANCE_BML = 1e-4

SUMMARY_UNITS = {
    "peak_protraction_bml": "BML",
    "peak_time_s": "s",
    "i1i3_protraction_impulse_ns": "N s",
    "i1i3_protracts": "1",
}


@njit(cache=True, inline="always")
def moves_peak_time(x_bml: float, anchor_bml: float) -> bool:
    """The plateau rule: does a sample at ``x_bml`` [BML] move the peak time set by the
    sample at ``anchor_bml`` [BML]?  The one definition; the compiled integrator
    (:mod:`buccalmass.dopri`) calls it on every output sample it interpolates."""
    return x_bml > anchor_bml + PEAK_TOLERANCE_BML


@njit(cache=True)
def protraction_summary(t, x_bml, f_i1i3):
    """(peak [BML], peak time [s], I1/I3 impulse up to the peak time [N s]) of sampled arrays."""
    k = 0
    peak = x_bml[0]
    for i in range(1, t.size):
        if moves_peak_time(x_bml[i], x_bml[k]):
            k = i
        peak = max(peak, x_bml[i])
    impulse = 0.0
    for i in range(k):
        impulse += 0.5 * (f_i1i3[i] + f_i1i3[i + 1]) * (t[i + 1] - t[i])
    return peak, t[k], impulse


def active_summary(t, a_above_offset, f_i1i3_active) -> tuple[float, float]:
    """(I1/I3 active impulse [N s], time I1/I3 is active [s]) of sampled arrays.

    The time integral of the active part of I1/I3's axial force on the sphere
    (``f_i1i3_active`` [N], from Act LT FV of eq 5, not the passive tension) over
    the time where Act_I1I3 > 0, i.e. where ``a_above_offset`` = a_I1I3 - a_0 > 0
    (eq 6c), and the length of that time.  Trapezoidal rule on the samples (the
    active force is 0 where I1/I3 is inactive); on an interval where I1/I3 turns
    on or off the active part of the interval is found by linear interpolation of
    a - a_0.  The compiled integrator computes the same two quantities along its
    steps (:mod:`buccalmass.dopri`).
    """
    g = np.asarray(a_above_offset, dtype=float)
    dt = np.diff(t)
    impulse = float(np.sum(0.5 * (f_i1i3_active[:-1] + f_i1i3_active[1:]) * dt))
    on0, on1 = g[:-1] > 0.0, g[1:] > 0.0
    frac = np.where(on0 & on1, 1.0, 0.0)
    cross = on0 != on1
    with np.errstate(divide="ignore", invalid="ignore"):
        zero = np.where(cross, g[:-1] / (g[:-1] - g[1:]), 0.0)  # where a - a0 = 0, fraction of the interval
    frac = np.where(cross & on1, 1.0 - zero, frac)
    frac = np.where(cross & on0, zero, frac)
    return impulse, float(np.sum(frac * dt))


def i1i3_protracts(impulse: float) -> bool:
    """Whether an I1/I3 impulse [N s] counts as assisting protraction."""
    return bool(impulse > 1e-12)
