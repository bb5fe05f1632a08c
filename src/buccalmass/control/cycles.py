"""Cycles of a closed-loop run: onsets, periods, peaks and what I1/I3 did in each.

A cycle runs from one onset of I2's drive (the controller's I2 frequency rising from 0) to
the next; the first starts at t = 0 if I2 is driven from the start.  For each cycle:
period [s], peak displacement [BML] and its time [s], and the impulse of I1/I3's *active*
axial force (Act LT FV, the passive tension left out) up to the peak and over the cycle
[N s], the latter while Act_I1I3 > 0, and where the grasper closed: X [BML] when the grasp
state g first rises through :data:`GRASP_CLOSED` between the cycle's start and its peak (NaN if
it does not).

Behaviour, from the mechanics (not from the controller's inputs):

* ``rejection`` when the grasper closes while the odontophore protracts, before X has reached
  :data:`REJECTION_CLOSING_FRACTION` of the cycle's peak: in rejection (egestion) the grasper
  closes on the object during protraction and opens during retraction, in ingestion (bites,
  swallows) it closes near the peak of protraction and retracts closed (Morton & Chiel 1993,
  J Comp Physiol A 172; Webster-Wood et al. 2020 Fig 2);
* else a ``bite`` when the impulse up to the peak is positive (I1/I3 assisted protraction, the
  paper's criterion, §3.2), a ``swallow`` when it is negative (I1/I3 retracted).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from ..errors import InputError

__all__ = ["cycle_table", "classify_cycle", "settled_cycle", "i2_onsets_from_events", "periods_from_events", "BEHAVIOURS"]

BEHAVIOURS = ("bite", "swallow", "rejection")

#: The grasp state [-] above which the grasper counts as closed (half way; g runs from 0 open to 1 closed).
GRASP_CLOSED = 0.5
#: A cycle is a rejection when its grasper closes before X reaches this fraction [-] of the
#: cycle's peak.  Fixed between the values measured with the built-in controllers (60-s runs,
#: commit of this change): boolean-reject closes at -0.03-0.00 of its peak (at the start of
#: protraction), boolean-bite and reduced-bite at 0.59, the swallows at 0.96-1.00.
REJECTION_CLOSING_FRACTION = 0.3


def _trapz(y, x):
    return float(np.trapezoid(y, x)) if hasattr(np, "trapezoid") else float(np.trapz(y, x))


def classify_cycle(impulse_to_peak_ns: float, grasp_close_x_bml: float, peak_bml: float) -> str:
    """What one feeding cycle is (module docstring): ``rejection``, ``bite`` or ``swallow``.

    Parameters
    ----------
    impulse_to_peak_ns : float
        Impulse of I1/I3's active axial force from the cycle's start to its peak [N s].
    grasp_close_x_bml : float
        X where the grasper first closed between the start and the peak, NaN if it did not [BML].
    peak_bml : float
        The cycle's peak X [BML].

    Returns
    -------
    str
        One of :data:`BEHAVIOURS`.
    """
    if np.isfinite(grasp_close_x_bml) and grasp_close_x_bml < REJECTION_CLOSING_FRACTION * peak_bml:
        return "rejection"
    return "bite" if impulse_to_peak_ns > 0 else "swallow"


def cycle_table(run: xr.Dataset) -> pd.DataFrame:
    """One row per complete cycle of a single closed-loop run (full output needed).

    Columns: ``start_s``, ``period_s``, ``peak_bml``, ``peak_time_s``,
    ``i1i3_active_impulse_to_peak_ns``, ``i1i3_active_impulse_ns``, ``grasp_close_x_bml``,
    ``behaviour`` (module docstring).

    Parameters
    ----------
    run : xarray.Dataset
        One member's closed-loop run with time courses (``i2_hz`` [Hz], ``x_bml`` [BML],
        ``f_i1i3_active_n`` [N], ``act_i1i3`` [-], ``grasp`` [-] over ``time`` [s]).

    Returns
    -------
    pandas.DataFrame
        One row per cycle (onset of the I2 drive to the next); times [s], positions [BML],
        impulses [N s].

    Raises
    ------
    InputError
        For a batch (a ``member`` dimension) or a run without time courses.
    """
    if "member" in run.dims:
        raise InputError("cycle_table: select one member first (ds.isel(member=k))")
    if "time" not in run.dims:
        raise InputError("cycle_table: the run has no time courses (summary_only)")
    t = run["time"].values
    f2 = np.nan_to_num(run["i2_hz"].values)
    on = f2 > 0
    starts = list(np.flatnonzero(on[1:] & ~on[:-1]) + 1)
    if on[0]:
        starts.insert(0, 0)
    x = run["x_bml"].values
    fa = run["f_i1i3_active_n"].values
    acting = run["act_i1i3"].values > 0
    closed = run["grasp"].values >= GRASP_CLOSED
    rows = []
    for a, b in zip(starts, starts[1:]):
        sl = slice(a, b + 1)
        k = a + int(np.argmax(x[sl]))
        imp_peak = _trapz(np.where(acting[a : k + 1], fa[a : k + 1], 0.0), t[a : k + 1])
        imp = _trapz(np.where(acting[sl], fa[sl], 0.0), t[sl])
        lo = max(a, 1)
        closes = np.flatnonzero(closed[lo : k + 1] & ~closed[lo - 1 : k]) + lo
        x_close = x[closes[0]] if closes.size else np.nan
        behaviour = classify_cycle(imp_peak, x_close, x[k])
        rows.append({
            "start_s": t[a], "period_s": t[b] - t[a], "peak_bml": x[k], "peak_time_s": t[k],
            "i1i3_active_impulse_to_peak_ns": imp_peak, "i1i3_active_impulse_ns": imp, "grasp_close_x_bml": x_close,
            "behaviour": behaviour,
        })
    columns = ["start_s", "period_s", "peak_bml", "peak_time_s", "i1i3_active_impulse_to_peak_ns", "i1i3_active_impulse_ns",
               "grasp_close_x_bml", "behaviour"]
    return pd.DataFrame(rows, columns=columns)


def settled_cycle(table: pd.DataFrame, rel_tol: float = 0.01) -> int | None:
    """Index of the first cycle from which period and peak change by less than ``rel_tol`` [-]
    from one cycle to the next until the end; None if never.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`cycle_table`'s result.
    rel_tol : float
        Relative tolerance [-].

    Returns
    -------
    int or None
        The row index, or None (also with fewer than two cycles).
    """
    p = table["period_s"].to_numpy()
    x = table["peak_bml"].to_numpy()
    if p.size < 2:
        return None
    close = (np.abs(np.diff(p)) <= rel_tol * p[1:]) & (np.abs(np.diff(x)) <= rel_tol * np.abs(x[1:]))
    for i in range(close.size):
        if close[i:].all():
            return i
    return None


def i2_onsets_from_events(neuron_init: np.ndarray, motor_i2_hz: np.ndarray, times: np.ndarray, neurons: np.ndarray,
                          values: np.ndarray) -> np.ndarray:
    """Onsets of the controller's I2 drive [s] from a run's event log alone (no time courses).

    The drive is the sum of the I2 frequencies [Hz] of the neurons that are on (the motor
    map, :func:`buccalmass.control.logic.motor_outputs`); it starts from ``neuron_init`` (0/1
    per neuron) and changes only at the logged neuron changes (``times`` [s], neuron index,
    new value; changes at one time are taken together, as the controller settles at one
    instant).  An onset is a rise of the drive from 0, as in :func:`cycle_table`, whose
    first cycle also starts at t = 0 when I2 is driven from the start.

    Parameters
    ----------
    neuron_init : numpy.ndarray
        Initial value of each neuron (0/1), shape (n_neurons,).
    motor_i2_hz : numpy.ndarray
        Each neuron's I2 frequency when on [Hz], shape (n_neurons,).
    times : numpy.ndarray
        Event times [s], shape (n_events,), in the log's order.
    neurons : numpy.ndarray
        Index of the neuron of each event, shape (n_events,).
    values : numpy.ndarray
        Its new value (0/1), shape (n_events,).

    Returns
    -------
    numpy.ndarray
        Onset times [s], increasing.
    """
    on = np.asarray(neuron_init, dtype=bool).copy()
    motor = np.asarray(motor_i2_hz, dtype=float)
    times = np.asarray(times, dtype=float)
    onsets = []
    driven = False
    for t in np.unique(np.append(times, 0.0)):  # the controller settled at t = 0, then each event time
        for j in np.flatnonzero(times == t):  # in the log's order
            on[int(neurons[j])] = bool(values[j])
        now = bool(motor[on].sum() > 0.0)
        if now and not driven:
            onsets.append(float(t))
        driven = now
    return np.array(onsets)


def periods_from_events(cc, event_time_s, event_neuron, event_value, n_events, duration: float) -> list[np.ndarray]:
    """Per member the periods of its complete cycles [s] (onset to next onset of the I2 drive,
    :func:`i2_onsets_from_events`) from a batch's event log (the Dataset of
    :func:`buccalmass.control.simulate_closed_loop`: ``event_time_s`` [s], ``event_neuron``
    names, ``event_value``, ``n_events``; ``cc`` the compiled controller, for the neurons'
    order, initial values and motor map).  Onsets after ``duration`` [s] cannot occur.

    Parameters
    ----------
    cc : CompiledController
        The compiled controller (``neuron_names``, ``neuron_init``, ``motor``).
    event_time_s : array_like
        Event times [s], shape (members, max_events) (or (max_events,) for one member).
    event_neuron : array_like
        Neuron names of the events, same shape.
    event_value : array_like
        New values of the events (0/1), same shape.
    n_events : array_like
        Number of logged events per member, shape (members,) (or a scalar).
    duration : float
        Run length [s].

    Returns
    -------
    list of numpy.ndarray
        Per member the periods [s] of its complete cycles.
    """
    index = {name: k for k, name in enumerate(cc.neuron_names)}
    t_all = np.atleast_2d(event_time_s)
    n_all = np.atleast_2d(event_neuron)
    v_all = np.atleast_2d(event_value)
    out = []
    for b, m in enumerate(np.atleast_1d(n_events)):
        m = max(int(m), 0)
        neurons = np.array([index[str(x)] for x in n_all[b, :m]], dtype=np.int64)
        onsets = i2_onsets_from_events(cc.neuron_init, cc.motor[:, 0], t_all[b, :m], neurons, v_all[b, :m])
        out.append(np.diff(onsets[onsets <= duration]))
    return out
