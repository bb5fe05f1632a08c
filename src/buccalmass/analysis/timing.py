"""The I1/I3 timing map: peak protraction over I1/I3 onset delay x frequency.

The paper (Results, Fig 6; Discussion) explains biting and swallowing by when
I1/I3 switches on relative to I2: activated while the sphere is anterior of
I1/I3's unstable equilibrium, I1/I3 carries it on to the protracted stable state
(a bite); activated while the sphere is posterior of it, I1/I3 retracts it (a
swallow).  The map tests that over a grid of onsets and frequencies.

Protocol (:class:`TimingProtocol`, defaults):

* I2 at 20 Hz from 0 to 4 s ("I2 only receiving stimulation for between half to
  two thirds" of a < 7 s behaviour, Discussion; 4 s alone protracts to 0.34 BML,
  swallowing-sized);
* I1/I3 at frequency f in [0, 30] Hz for a 4-s burst starting at delay d in
  [0, 8] s after I2's onset;
* 12-s runs, from rest; peak protraction over the whole run.

The delays reach past I2's end so that late onsets, after the sphere has started
falling back below the unstable equilibrium, are included.

Classification (the boundary rule): a protraction is *bite-sized* if its peak is
at least :data:`BITE_SWALLOW_THRESHOLD_BML` = 0.445 BML, the midpoint between the
top of the in vivo swallowing range (0.28 + 0.07 BML, Neustadter et al. 2002) and
the bottom of the biting range (0.56 - 0.02 BML, Sutton et al. 2004), and
*swallow-sized or smaller* otherwise.  The bite/swallow boundary is the 0.445-BML
contour of the peak.

Basin-boundary prediction (:func:`predicted_bite`): until I1/I3's activation
state passes its offset a0 (eq 6c; ~0.5 s after onset, the paper's latency) its
active force is exactly zero, so the sphere follows the I2-only trajectory
x_2(t).  At that instant t_on the prediction compares x_2(t_on) with the
basin boundary of I1/I3 at the activation its burst reaches (4 s at f), with I2
held at its activation at t_on (:func:`buccalmass.analysis.settling.basin_boundary`):
anterior means a bite-sized protraction (the protracted stable state, 0.58 BML, is
bite-sized), posterior means I1/I3 retracts.  Frequencies below I1/I3's 5-Hz
threshold never activate it: I2 alone, swallow-sized.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..errors import InputError
from ..params import Parameters
from ..reference import IN_VIVO_PEAK_BML
from ..solve import SaveAt, simulate
from ..solvers import Tolerances
from ..stimulus import Stimulus, square_pulses
from .settling import basin_boundary
from .static import _activation_at, _activation_law, activation_curve

__all__ = [
    "TimingProtocol",
    "BITE_SIZE_BML",
    "SWALLOW_SIZE_BML",
    "BITE_SWALLOW_THRESHOLD_BML",
    "timing_stimulus",
    "timing_map",
    "predicted_bite",
    "i1i3_activation_delay",
    "boundary_agreement",
    "boundary_bracketed",
]

#: In vivo biting and swallowing protraction, (mean, SD) [BML] (buccalmass.reference).
BITE_SIZE_BML = IN_VIVO_PEAK_BML["bite"]
SWALLOW_SIZE_BML = IN_VIVO_PEAK_BML["swallow"]
#: Bite-sized if peak >= this [BML]: midway between 0.28 + 0.07 and 0.56 - 0.02.
BITE_SWALLOW_THRESHOLD_BML = 0.5 * ((SWALLOW_SIZE_BML[0] + SWALLOW_SIZE_BML[1]) + (BITE_SIZE_BML[0] - BITE_SIZE_BML[1]))


@dataclass(frozen=True)
class TimingProtocol:
    """Stimulation protocol of the timing map (module docstring) [Hz, s]."""

    i2_hz: float = 20.0
    i2_duration_s: float = 4.0
    i1i3_burst_s: float = 4.0
    delay_range_s: tuple = (0.0, 8.0)
    frequency_range_hz: tuple = (0.0, 30.0)

    @property
    def duration_s(self) -> float:
        """Run length: the latest burst's end [s]."""
        return max(self.i2_duration_s, self.delay_range_s[1] + self.i1i3_burst_s)

    def describe(self) -> str:
        """The protocol in one line (stored with the map).

        Returns
        -------
        str
            The I2 pulse [Hz, s], the I1/I3 burst [s], the ranges of delay [s] and frequency [Hz]
            and the run length [s].
        """
        return (f"I2 {self.i2_hz:g} Hz from 0 to {self.i2_duration_s:g} s; I1/I3 at f for {self.i1i3_burst_s:g} s "
                f"from delay d; d {self.delay_range_s[0]:g}-{self.delay_range_s[1]:g} s, "
                f"f {self.frequency_range_hz[0]:g}-{self.frequency_range_hz[1]:g} Hz; runs of {self.duration_s:g} s "
                "from rest")


def timing_stimulus(delay_s: float, i1i3_hz: float, protocol: TimingProtocol = TimingProtocol()) -> Stimulus:
    """The stimulus of one cell of the map.

    Parameters
    ----------
    delay_s : float
        I1/I3 onset delay [s].
    i1i3_hz : float
        I1/I3 frequency [Hz]; no I1/I3 pulse when <= 0.
    protocol : TimingProtocol
        The protocol.

    Returns
    -------
    Stimulus
        I2 from 0 for the protocol's I2 duration, I1/I3 from ``delay_s`` for its burst.
    """
    i1i3 = [(float(i1i3_hz), float(delay_s), float(delay_s) + protocol.i1i3_burst_s)] if i1i3_hz > 0 else []
    return square_pulses(i2=[(protocol.i2_hz, 0.0, protocol.i2_duration_s)], i1i3=i1i3)


def _check_grid(grid) -> tuple[int, int]:
    if isinstance(grid, bool):
        raise InputError(f"grid must be a positive integer (or two), got {grid!r}")
    if isinstance(grid, numbers.Integral):
        grid = (grid, grid)
    try:
        n_d, n_f = grid
    except (TypeError, ValueError):
        raise InputError(f"grid must be a positive integer (or two), got {grid!r}") from None
    for n in (n_d, n_f):
        if isinstance(n, bool) or not isinstance(n, numbers.Integral):
            raise InputError(f"grid must be a positive integer (or two), got {grid!r}")
        if n < 2:
            raise InputError(f"grid must have at least 2 points per axis, got {n}")
    if n_d * n_f > 1_000_000:
        raise InputError(f"grid {n_d}x{n_f} is too large (at most 10^6 runs)")
    return int(n_d), int(n_f)


def i1i3_activation_delay(i1i3_hz: float, params=None, *, horizon_s: float = 4.0) -> float:
    """Time after onset at which I1/I3's Act first exceeds 0 at ``i1i3_hz`` [s].

    Eq 6b from rest; NaN if it stays 0 for ``horizon_s`` (below the threshold).

    Parameters
    ----------
    i1i3_hz : float
        I1/I3 frequency [Hz].
    params : Parameters or numpy.record, optional
        The parameters; the defaults when None.
    horizon_s : float
        Longest delay searched [s].

    Returns
    -------
    float
        The delay [s] (bisection, 60 halvings), or NaN.
    """
    p = (params or Parameters.default()).record if isinstance(params, (Parameters, type(None))) else params
    law = _activation_law(i1i3_hz, p, "i1i3", None)  # activation_after's constants, read once
    if _activation_at(law, horizon_s) <= 0.0:
        return math.nan
    lo, hi = 0.0, horizon_s
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _activation_at(law, mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return hi


def _basin_table(p, n: int = 41):
    """Basin boundary [BML] over (Act_I2, Act_I1I3) on an n x n grid, bilinear lookup.

    Returns a function (act_i2 array, act_i1i3 array) -> x_u array, NaN where there
    is no unstable equilibrium between two attracting sets (at any of the 4 corners).
    A grid node is computed (:func:`basin_boundary`) the first time a lookup needs it:
    a map touches fewer than half of the 41 x 41 nodes (I2's activation never comes
    near 1 in the protocol's 4-s burst), and each node costs a :func:`find_equilibria`.
    """
    acts = np.linspace(0.0, 1.0, n)
    tab = np.full((n, n), np.nan)
    done = np.zeros((n, n), dtype=bool)

    def lookup(a2, a13):
        u = np.clip(np.asarray(a2) * (n - 1), 0, n - 1 - 1e-9)
        v = np.clip(np.asarray(a13) * (n - 1), 0, n - 1 - 1e-9)
        i, j = u.astype(int), v.astype(int)
        need = np.zeros((n, n), dtype=bool)
        for di, dj in ((0, 0), (1, 0), (0, 1), (1, 1)):
            need[i + di, j + dj] = True
        for r, c in zip(*np.nonzero(need & ~done)):
            tab[r, c] = basin_boundary(acts[c], p, act_i2=acts[r])
            done[r, c] = True
        fu, fv = u - i, v - j
        return ((1 - fu) * (1 - fv) * tab[i, j] + fu * (1 - fv) * tab[i + 1, j]
                + (1 - fu) * fv * tab[i, j + 1] + fu * fv * tab[i + 1, j + 1])

    return lookup


#: Tolerances of the I2-only run that :func:`predicted_bite` reads x_2(t) and Act_I2(t) from.
I2_ONLY_TOLERANCES = Tolerances(1e-9, 1e-9)


def predicted_bite(delays_s, freqs_hz, params=None, protocol: TimingProtocol = TimingProtocol()) -> xr.Dataset:
    """The basin-boundary prediction of the map (module docstring).

    Parameters
    ----------
    delays_s : array_like
        I1/I3 onset delays [s], shape (n_delays,).
    freqs_hz : array_like
        I1/I3 frequencies [Hz], shape (n_freqs,).
    params : Parameters, optional
        The parameters; the defaults when None.
    protocol : TimingProtocol
        The protocol.

    Returns
    -------
    xarray.Dataset
        Over (``i1i3_hz``, ``delay_s``): ``predicted_bite_sized`` (1/0),
        ``i1i3_active_time_s`` [s] (t_on), ``onset_position_bml`` (x_2(t_on)),
        ``basin_boundary_bml`` [BML] (prediction at t_on); ``predicted_bite_sized_fold``
        and ``fold_time_s`` (the same comparison at the first time the unstable
        equilibrium exists with the activations of that moment).
    """
    params = params or Parameters.default()
    p = params.record
    delays = np.asarray(delays_s, float)
    freqs = np.asarray(freqs_hz, float)
    # the compiled solver at rtol 1e-9: x_2 within 6e-7 BML of an rtol-1e-11 run (SciPy's DOP853 at
    # its default 1e-7: 4e-6 BML, at ten times the cost), on the default 1-ms grid
    i2_only = simulate(square_pulses(i2=[(protocol.i2_hz, 0.0, protocol.i2_duration_s)]), params, form="quasi-static",
                       tolerances=I2_ONLY_TOLERANCES, save=SaveAt(courses=("x_bml", "act_i2")),
                       duration=protocol.duration_s + 1.0)
    t2, x2, act2 = i2_only.time.values, i2_only.x_bml.values, i2_only.act_i2.values
    shape = (freqs.size, delays.size)
    pred = np.zeros(shape, dtype=np.int8)
    t_on = np.full(shape, np.nan)
    x_on = np.full(shape, np.nan)
    x_u = np.full(shape, np.nan)
    table = _basin_table(p)
    pred_fold = np.zeros(shape, dtype=np.int8)
    t_fold = np.full(shape, np.nan)
    step = 0.01  # [s] time step of the search for the fold
    for i, f in enumerate(freqs):
        lag = i1i3_activation_delay(f, p, horizon_s=protocol.i1i3_burst_s)
        if not math.isfinite(lag):
            continue  # I1/I3 never active: I2 alone
        ts = np.arange(lag, protocol.i1i3_burst_s + step, step)
        act13 = activation_curve(f, ts, p, "i1i3")
        for j, d in enumerate(delays):
            a2 = np.interp(d + ts, t2, act2)
            # (1) at t_on, against the boundary of the burst's final I1/I3 activation
            t_on[i, j] = d + lag
            x_on[i, j] = np.interp(t_on[i, j], t2, x2)
            x_u[i, j] = table(a2[:1], act13[-1:])[0]
            pred[i, j] = 1 if (not math.isfinite(x_u[i, j]) or x_on[i, j] > x_u[i, j]) else 0
            # (2) at the fold, when the bistability first exists with the activations of the moment
            xu = table(a2, act13)
            k = np.flatnonzero(np.isfinite(xu))
            if k.size:
                t_fold[i, j] = d + ts[k[0]]
                pred_fold[i, j] = 1 if np.interp(t_fold[i, j], t2, x2) > xu[k[0]] else 0
    coords = {"i1i3_hz": ("i1i3_hz", freqs, {"units": "Hz"}), "delay_s": ("delay_s", delays, {"units": "s"})}
    dims = ("i1i3_hz", "delay_s")
    return xr.Dataset(
        {
            "predicted_bite_sized": (dims, pred, {"units": "1", "long_name": "basin-boundary prediction: bite-sized"}),
            "i1i3_active_time_s": (dims, t_on, {"units": "s", "long_name": "time I1/I3's Act first exceeds 0"}),
            "onset_position_bml": (dims, x_on, {"units": "BML", "long_name": "I2-only position at that time"}),
            "basin_boundary_bml": (dims, x_u, {"units": "BML", "long_name": "I1/I3 basin boundary at that time"}),
            "predicted_bite_sized_fold": (dims, pred_fold, {"units": "1",
                                          "long_name": "prediction at the fold (bistability first exists)"}),
            "fold_time_s": (dims, t_fold, {"units": "s", "long_name": "time the unstable equilibrium first exists"}),
        },
        coords=coords,
    )


def _simulate_cells(stimuli, params, duration, progress):
    """Peak protraction [BML], I1/I3-protracts flag (total impulse to the peak) and the paper's
    criterion (+1 protracts, -1 retracts, 0 neither: the sign of I1/I3's active force while it
    acts, :func:`buccalmass.analysis.behaviours.i1i3_force_verdict` of the solver's
    ``i1i3_active_impulse_ns``) of each stimulus (the compiled solver, summary only)."""
    from .behaviours import i1i3_force_verdict

    ds = simulate(stimuli, params, form="quasi-static", duration=duration, save=SaveAt(summary_only=True),
                  progress=progress or None)
    sign = {"protracts": 1, "retracts": -1, "neither": 0}
    force = np.array([sign[i1i3_force_verdict(float(q), float(t))] for q, t in
                      zip(ds["i1i3_active_impulse_ns"].values, ds["i1i3_active_time_s"].values)], dtype=np.int8)
    return ds["peak_protraction_bml"].values, ds["i1i3_protracts"].values.astype(np.int8), force, ds.attrs["solver"]


def timing_map(grid=40, params: Parameters | None = None, progress=None, *,
               protocol: TimingProtocol = TimingProtocol()) -> xr.Dataset:
    """Peak protraction over a grid of I1/I3 onset delay x I1/I3 frequency.

    Parameters
    ----------
    grid : int or (int, int)
        Points per axis (delays, frequencies); >= 2 each.
    params : Parameters, optional
    progress : callable, optional
        ``progress(done, total)`` while simulating (:func:`buccalmass.progress.progress_bar`).
    protocol : TimingProtocol

    Returns
    -------
    xarray.Dataset
        Over (``i1i3_hz`` [Hz], ``delay_s`` [s]): ``peak_protraction_bml``,
        ``i1i3_protracts`` (1/0, the older total-impulse criterion), ``i1i3_force`` (+1/-1/0, the
        paper's criterion, :func:`_simulate_cells`), ``bite_sized`` (1/0, peak >= threshold), and the
        :func:`predicted_bite` variables.  Attributes: protocol, threshold and
        boundary rule, ``prediction_agreement`` (fraction of cells where the
        prediction matches), ``boundary_delay_difference_s`` (largest difference
        between simulated and predicted boundary delays at a frequency, in
        delay-grid steps times the step), runtime.

    Raises
    ------
    InputError
        On a bad grid.
    """
    n_d, n_f = _check_grid(grid)
    params = params or Parameters.default()
    start = time.perf_counter()
    delays = np.linspace(*protocol.delay_range_s, n_d)
    freqs = np.linspace(*protocol.frequency_range_hz, n_f)
    stimuli = [timing_stimulus(d, f, protocol) for f in freqs for d in delays]
    peak, protracts, force, engine = _simulate_cells(stimuli, params, protocol.duration_s, progress)
    peak = peak.reshape(n_f, n_d)
    protracts = protracts.reshape(n_f, n_d)
    force = force.reshape(n_f, n_d)
    pred = predicted_bite(delays, freqs, params, protocol)
    bite = (peak >= BITE_SWALLOW_THRESHOLD_BML).astype(np.int8)
    ds = pred.copy()
    dims = ("i1i3_hz", "delay_s")
    ds["peak_protraction_bml"] = (dims, peak, {"units": "BML", "long_name": "peak protraction from rest"})
    ds["i1i3_protracts"] = (dims, protracts, {"units": "1", "long_name": "I1/I3 impulse up to the peak > 0"})
    ds["i1i3_force"] = (dims, force, {"units": "1", "long_name": "paper's criterion: +1 I1/I3's active force protracts while it acts, -1 retracts, 0 not activated"})
    ds["bite_sized"] = (dims, bite, {"units": "1", "long_name": f"peak >= {BITE_SWALLOW_THRESHOLD_BML:.3f} BML"})
    agree, ddiff = boundary_agreement(ds)
    agree_fold, ddiff_fold = boundary_agreement(ds, "predicted_bite_sized_fold")
    bracketed = boundary_bracketed(ds)
    ds.attrs.update(
        protocol=protocol.describe(),
        i2_hz=protocol.i2_hz,
        i2_duration_s=protocol.i2_duration_s,
        i1i3_burst_s=protocol.i1i3_burst_s,
        duration_s=protocol.duration_s,
        bite_swallow_threshold_bml=BITE_SWALLOW_THRESHOLD_BML,
        boundary_rule=("bite-sized if peak >= 0.445 BML, midway between the in vivo swallowing range's top "
                       "(0.28 + 0.07) and the biting range's bottom (0.56 - 0.02)"),
        prediction_rule=("bite-sized iff the I2-only position when I1/I3's Act first exceeds 0 lies anterior of "
                         "I1/I3's basin boundary (I2 at its activation then, I1/I3 at its burst's activation)"),
        prediction_agreement=agree,
        boundary_delay_difference_s=ddiff,
        prediction_fold_agreement=agree_fold,
        boundary_delay_difference_fold_s=ddiff_fold,
        boundary_bracketed_fraction=bracketed,
        engine=engine,
        runtime_s=time.perf_counter() - start,
        buccal_mass_length_m=float(params["buccal_mass_length"]),
    )
    return ds


def boundary_agreement(ds: xr.Dataset, prediction: str = "predicted_bite_sized") -> tuple[float, float]:
    """(fraction of cells where simulated and predicted classes agree [-], largest
    difference of the boundary delays at any frequency [s]).

    A boundary delay is the midpoint between neighbouring delays where the class
    changes; boundaries are paired in order, and a frequency with a different
    number of boundaries counts as the whole delay span.

    Parameters
    ----------
    ds : xarray.Dataset
        The map: ``bite_sized`` and ``prediction`` over (``i1i3_hz``, ``delay_s`` [s]).
    prediction : str
        The predicted class's variable.

    Returns
    -------
    agreement : float
        Fraction of cells that agree [-].
    worst : float
        Largest difference of the boundary delays [s].
    """
    sim = ds["bite_sized"].values
    pre = ds[prediction].values
    agree = float(np.mean(sim == pre))
    d = ds["delay_s"].values
    mid = 0.5 * (d[1:] + d[:-1])
    worst = 0.0
    for a, b in zip(sim, pre):
        ea = mid[np.flatnonzero(np.diff(a) != 0)]
        eb = mid[np.flatnonzero(np.diff(b) != 0)]
        if ea.size != eb.size:
            worst = max(worst, float(d[-1] - d[0]))
        elif ea.size:
            worst = max(worst, float(np.max(np.abs(ea - eb))))
    return agree, worst


def _edges(row, mid):
    return mid[np.flatnonzero(np.diff(row) != 0)]


def boundary_bracketed(ds: xr.Dataset) -> float:
    """Fraction of frequencies whose simulated bite/swallow boundaries lie between
    the t_on and the fold predictions (each within one delay step) [-].

    Frequencies where no class changes in any of the three count as bracketed.

    Parameters
    ----------
    ds : xarray.Dataset
        The map: ``bite_sized``, ``predicted_bite_sized`` and ``predicted_bite_sized_fold``
        over (``i1i3_hz``, ``delay_s`` [s]).

    Returns
    -------
    float
        The fraction [-].
    """
    d = ds["delay_s"].values
    mid = 0.5 * (d[1:] + d[:-1])
    tol = (d[1] - d[0]) * 1.001
    ok = 0
    rows = zip(ds["bite_sized"].values, ds["predicted_bite_sized"].values, ds["predicted_bite_sized_fold"].values)
    n = 0
    for sim, a, b in rows:
        n += 1
        es, ea, eb = _edges(sim, mid), _edges(a, mid), _edges(b, mid)
        if not (es.size == ea.size == eb.size):
            continue
        lo, hi = np.minimum(ea, eb) - tol, np.maximum(ea, eb) + tol
        ok += bool(np.all((es >= lo) & (es <= hi)))
    return ok / n
