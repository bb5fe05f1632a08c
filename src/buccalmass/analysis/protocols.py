"""The paper's dynamic protocols (Results, Figs 4-5) and the I1/I3 activation checks.

* **I2 alone**: I2 at 20 Hz for 8 s ("8 s of maximal stimulation", Fig 4c).
* **I2 + I1/I3**: the same, with I1/I3 at 20 Hz from the moment the I2-only run
  reaches the point where I1/I3's mechanical advantage changes sign (Fig 4f:
  "after the radula/odontophore has protracted by 0.25 BML"; we take the model's
  own transition point, not the number) until 8 s.
* **Neuromodulation A**: I2 alone with F_oI2 tripled (Fig 5 A).
* **Neuromodulation B**: I2 alone with faster activation only, tau / 3 (Fig 5 B;
  the paper gives no factor, see :mod:`buccalmass.analysis.static`).

Each returns a run of :func:`buccalmass.solve.simulate` (full form, SciPy Radau, checked).
The runs continue :data:`AFTER_STIMULATION_S` past the end of the stimulation: the sphere
keeps moving while the activation decays (eq 6b), so an 8-s run's largest displacement
comes after 8 s; the runs' ``peak_protraction_bml`` is that true maximum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..errors import SolverError
from ..params import Parameters
from ..solve import simulate
from ..stimulus import square_pulses
from .static import (
    MAXIMAL_STIMULATION_HZ,
    MAXIMAL_STIMULATION_S,
    activation_after,
    fast_activation_parameters,
    fo_x3_parameters,
)

__all__ = ["LATENCY_ACT_THRESHOLD", "MAX_STIMULATION_HZ", "STIMULATION_S", "AFTER_STIMULATION_S", "transition_bml", "dynamic_checks",
           "i1i3_activation_properties"]

#: "Maximal" stimulation of the paper's protocols [Hz] and its length [s] (as the static analysis).
MAX_STIMULATION_HZ = MAXIMAL_STIMULATION_HZ
STIMULATION_S = MAXIMAL_STIMULATION_S
#: How long the protocol runs continue after the stimulation ends [s]: the peak comes within
#: 0.2 s of the end of stimulation (I2's activation falls with tau = 2.45 s and the sphere stops
#: when I2's force no longer exceeds the hinge's); :func:`dynamic_checks` checks that it came
#: before the end of the run.
AFTER_STIMULATION_S = 1.0


def transition_bml(params: Parameters) -> float:
    """Displacement from rest where I1/I3's mechanical advantage X/Y changes sign [BML]
    (Fig 4e, "Trans."): where the sphere's centre crosses the ring plane.

    Parameters
    ----------
    params : Parameters
        The parameters.

    Returns
    -------
    float
        -X_rest / BML [BML].
    """
    return -params["rest_position"] / params["buccal_mass_length"]


def _run(stimulus, params: Parameters, form: str) -> xr.Dataset:
    """The one call to the solve layer of the protocols (the form's default solver)."""
    run = simulate(stimulus, params, form=form, duration=STIMULATION_S + AFTER_STIMULATION_S)
    if float(run.peak_time_s) >= STIMULATION_S + AFTER_STIMULATION_S - 1e-3:
        raise SolverError(f"protocol run: the peak came at the end of the run ({float(run.peak_time_s):.2f} s); "
                          "raise AFTER_STIMULATION_S in analysis/protocols.py")
    return run


def _i2_only(params: Parameters, form: str) -> xr.Dataset:
    return _run(square_pulses(i2=[(MAX_STIMULATION_HZ, 0.0, STIMULATION_S)]), params, form)


def onset_time(run: xr.Dataset, x_bml: float) -> float:
    """First time [s] a run reaches displacement ``x_bml`` [BML] (linear interpolation); NaN if never.

    Parameters
    ----------
    run : xarray.Dataset
        A run with ``x_bml`` [BML] over ``time`` [s].
    x_bml : float
        The displacement [BML].

    Returns
    -------
    float
        The time [s], or NaN.
    """
    x = run["x_bml"].values
    t = run["time"].values
    idx = np.flatnonzero((x[:-1] < x_bml) & (x[1:] >= x_bml))
    if idx.size == 0:
        return math.nan
    i = idx[0]
    return float(t[i] + (t[i + 1] - t[i]) * (x_bml - x[i]) / (x[i + 1] - x[i]))


@dataclass(frozen=True)
class DynamicChecks:
    """The four protocol runs and the I1/I3 onset time of the co-contraction [s]."""

    i2_only: xr.Dataset
    i2_i1i3: xr.Dataset
    fo_x3: xr.Dataset
    fast_activation: xr.Dataset
    i1i3_onset_s: float


def dynamic_checks(params: Parameters | None = None, form: str = "full") -> DynamicChecks:
    """Run the four protocols of the module docstring in ``form`` ("full" or "quasi-static").

    Parameters
    ----------
    params : Parameters, optional
        The parameters; the defaults when None.
    form : {"full", "quasi-static"}
        The model's form.

    Returns
    -------
    DynamicChecks
        The four runs and the I1/I3 onset of the co-contraction [s] (the I2-only run's time at
        the transition; 8 s when it never gets there).
    """
    params = params or Parameters.default()
    i2_only = _i2_only(params, form)
    onset = onset_time(i2_only, transition_bml(params))
    if not math.isfinite(onset):
        onset = STIMULATION_S  # never reached: I1/I3 is not added
    both = _run(
        square_pulses(i2=[(MAX_STIMULATION_HZ, 0.0, STIMULATION_S)], i1i3=[(MAX_STIMULATION_HZ, onset, STIMULATION_S)])
        if onset < STIMULATION_S
        else square_pulses(i2=[(MAX_STIMULATION_HZ, 0.0, STIMULATION_S)]),
        params,
        form,
    )
    return DynamicChecks(
        i2_only=i2_only,
        i2_i1i3=both,
        fo_x3=_i2_only(fo_x3_parameters(params), form),
        fast_activation=_i2_only(fast_activation_parameters(params), form),
        i1i3_onset_s=onset,
    )


#: "Latency" of a muscle's activation: the time from the onset of a constant stimulation
#: until Act (eq 6c) first exceeds this value [-] (Act > 0 up to rounding).
LATENCY_ACT_THRESHOLD = 1e-9


def _first_true(predicate, n: int) -> int:
    """The first index i < n with ``predicate(i)`` for a predicate false then true as i grows
    (bisection, ~log2(n) calls); 0 if it is never true (as ``np.argmax`` of all-False)."""
    lo, hi = 0, n - 1
    if not predicate(hi):
        return 0
    while lo < hi:
        mid = (lo + hi) // 2
        if predicate(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


def i1i3_activation_properties(params: Parameters | None = None) -> dict[str, float]:
    """Latency, threshold and relaxation of I1/I3's activation (paper §2.6).

    * ``latency_s``: **latency**, the time from the onset of 20 Hz stimulation (the
      paper's maximal stimulation), with I1/I3 at its rest state (the bound
      ``i1i3_activation_floor`` of a, docs/model.md), until Act > 0 (eq 6c;
      Act > :data:`LATENCY_ACT_THRESHOLD`) [s]; ``latency_from_zero_s`` the same
      from a = 0 and ``latency_from_eq6b_bound_s`` from eq 6b's bound a = -a_0.
    * ``threshold_hz``: lowest frequency with a positive steady-state Act [Hz], on a 0.001-Hz
      grid (steady-state Act grows with the frequency: found by bisection).
    * ``relaxation_time_s``: after 8 s at 20 Hz, the time Act takes to fall to
      1/e of its value once stimulation stops [s]; ``i2_relaxation_time_s`` the same
      for an unstimulated I2 after the same stimulation (paper: I1/I3 relaxes "as
      quickly as an unstimulated I2").

    Parameters
    ----------
    params : Parameters, optional
        The parameters; the defaults when None.

    Returns
    -------
    dict of str to float
        The entries above, and ``act_after_8s_20hz`` (I1/I3's Act after 8 s at 20 Hz) [-].
    """
    params = params or Parameters.default()
    p = params.record
    from scipy.optimize import brentq

    def act(freq, t, start=None):
        return activation_after(freq, t, p, "i1i3", start_state=start)

    def latency_from(start):
        if act(MAX_STIMULATION_HZ, 1e-9, start) > LATENCY_ACT_THRESHOLD:
            return 0.0
        return brentq(lambda t: act(MAX_STIMULATION_HZ, t, start) - LATENCY_ACT_THRESHOLD, 1e-9, 10.0)

    a0 = params["activation_offset"]
    latency = latency_from(None)
    latency0 = latency_from(0.0)
    latency_bound = latency_from(-a0)
    freqs = np.linspace(0.0, 20.0, 20001)
    threshold = float(freqs[_first_true(lambda i: act(freqs[i], 1e3) > 0, freqs.size)])
    act8 = act(MAX_STIMULATION_HZ, STIMULATION_S)
    a8 = act8 + a0
    # relaxation with u = u_min integrated in closed form (eq 6b), Act = a - a0
    relax = brentq(lambda t: activation_after(0.0, t, p, "i1i3", start_state=a8) - act8 / math.e, 1e-6, 60.0)
    # the same for I2 after the same stimulation, unstimulated afterwards (u = A - B_I2 < u_min)
    act8_i2 = activation_after(MAX_STIMULATION_HZ, STIMULATION_S, p, "i2")
    relax_i2 = brentq(lambda t: activation_after(0.0, t, p, "i2", start_state=act8_i2 + a0) - act8_i2 / math.e, 1e-6, 60.0)
    return {
        "latency_s": float(latency),
        "latency_from_zero_s": float(latency0),
        "latency_from_eq6b_bound_s": float(latency_bound),
        "threshold_hz": threshold,
        "relaxation_time_s": float(relax),
        "i2_relaxation_time_s": float(relax_i2),
        "act_after_8s_20hz": float(act8),
    }
