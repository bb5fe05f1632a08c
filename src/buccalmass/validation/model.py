"""The metrics of :mod:`.metrics` on the model's built-in behaviours.

* **Closed-loop presets** (:mod:`buccalmass.control`): ``reduced-bite``, ``boolean-bite``,
  ``reduced-swallow``, ``boolean-swallow``, ``boolean-reject``, each run :data:`DURATION_S` from rest;
  the metrics are those of the **last complete cycle** (the loops settle within 4-6 cycles,
  docs/control.md). Loaded swallows: the swallow presets with each built-in load
  (:data:`LOADS`), lengthening against the same preset unloaded.
* **Synthetic recordings** (:func:`buccalmass.recordings.default_behaviour_set`, seed 0, the
  Fig 6 set): the peak protraction of each run; their cycle timing is an input of the
  generator, not an output of the model, so it is not compared.

Every value is measured here; nothing is fitted to the animals.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..params import Parameters
from . import metrics as m

__all__ = ["PRESETS", "LOADS", "DURATION_S", "PHASE", "closed_loop_run", "cycle_metrics", "closed_loop_periods",
           "model_values", "tau_sweep", "TAU_SWEEP_S"]

#: The closed-loop presets of each behaviour.
PRESETS = {"bite": ("reduced-bite", "boolean-bite"), "swallow": ("reduced-swallow", "boolean-swallow"),
           "rejection": ("boolean-reject",)}
#: The built-in loads a loaded swallow is run with.
LOADS = ("seaweed", "seaweed-breakable", "seaweed-latching", "ramp")
#: Length of each closed-loop run [s]: at least four complete cycles of the slowest preset (9.9 s).
DURATION_S = 50.0
#: Phase grid [-] of the normalised cycle.
PHASE = np.linspace(0.0, 1.0, 201)


def closed_loop_run(preset: str, params: Parameters | list[Parameters] | None = None, load: str | None = None,
                    duration: float = DURATION_S) -> xr.Dataset:
    """One closed-loop run (or a batch over ``params``) of a built-in preset from rest.

    Parameters
    ----------
    preset : str
        A built-in controller preset (e.g. ``"reduced-bite"``).
    params : Parameters or list of Parameters, optional
        One set, a batch, or None for the defaults.
    load : str, optional
        A built-in load preset; none when None.
    duration : float
        Run length [s].

    Returns
    -------
    xarray.Dataset
        The closed-loop run (``member`` dimension for a batch).
    """
    from ..control import simulate_closed_loop

    return simulate_closed_loop(preset, params, duration, load=load, on_failure="raise")


def cycle_metrics(run: xr.Dataset, params: Parameters | None = None) -> dict:
    """The metrics of the last complete cycle of one closed-loop run (SI units; peak in BML), its
    normalised translation curve (``curve_m`` over :data:`PHASE`), ``cycles`` and ``status``.

    Parameters
    ----------
    run : xarray.Dataset
        One closed-loop run (``time`` [s], ``x_bml`` [BML], ``i2_hz`` [Hz], ``status``).
    params : Parameters, optional
        Its parameters (for the BML in metres); the defaults when None.

    Returns
    -------
    dict
        ``cycles``, ``status``, ``cycle_period`` [s], ``protraction_fraction`` [-],
        ``range_of_motion`` [m], ``peak_protraction`` [BML], ``peak_phase`` [-] (NaN with fewer
        than two onsets) and ``curve_m`` [m], shape (len(PHASE),).
    """
    params = params or Parameters.default()
    t, x_bml, drive = run["time"].values, run["x_bml"].values, run["i2_hz"].values
    onsets = m.cycle_onsets(t, drive)
    out = {"cycles": int(max(onsets.size - 1, 0)), "status": str(run["status"].values)}
    if onsets.size < 2:
        return out | {k: float("nan") for k in ("cycle_period", "protraction_fraction", "range_of_motion", "peak_protraction", "peak_phase")}
    a, b = onsets[-2], onsets[-1]
    x_m = x_bml * params["buccal_mass_length"]
    return out | {
        "cycle_period": m.cycle_period(onsets),
        "protraction_fraction": m.protraction_fraction(t, drive, a, b),
        "range_of_motion": m.range_of_motion(t, x_m, a, b),
        "peak_protraction": m.peak_protraction(t, x_bml, a, b),
        "peak_phase": m.peak_phase(t, x_bml, a, b),
        "curve_m": m.normalised_cycle(t, x_m, a, b, PHASE),
    }


def closed_loop_periods(preset: str, params: Parameters | None = None, duration: float = DURATION_S) -> dict:
    """``period_s`` [s] and ``cycles`` of a preset's last complete cycle (the reproduction's bite duration).

    Parameters
    ----------
    preset : str
        A built-in controller preset.
    params : Parameters, optional
        The parameters; the defaults when None.
    duration : float
        Run length [s].

    Returns
    -------
    dict
        ``period_s`` [s] (NaN with fewer than two cycles) and ``cycles``.
    """
    c = cycle_metrics(closed_loop_run(preset, params, duration=duration), params)
    return {"period_s": c["cycle_period"], "cycles": c["cycles"]}


def model_values(params: Parameters | None = None) -> dict:
    """Every built-in behaviour's metrics.

    Parameters
    ----------
    params : Parameters, optional
        The parameters; the defaults when None.

    Returns
    -------
    dict
        ``values``: list of ``{metric, behaviour, source, value}`` (SI units; peak in BML);
        ``curves``: ``{behaviour: {preset: curve [m] over PHASE}}``; ``runs``: per source its
        cycle metrics and status.
    """
    from ..analysis.behaviours import run_behaviours
    from ..recordings import default_behaviour_set

    params = params or Parameters.default()
    values, curves, runs = [], {"bite": {}, "swallow": {}}, {}
    keys = ("cycle_period", "protraction_fraction", "range_of_motion", "peak_protraction", "peak_phase")
    unloaded = {}
    for behaviour, presets in PRESETS.items():
        for preset in presets:
            c = cycle_metrics(closed_loop_run(preset, params), params)
            runs[preset] = {k: v for k, v in c.items() if k != "curve_m"}
            unloaded[preset] = c["cycle_period"]
            if behaviour in curves and "curve_m" in c:
                curves[behaviour][preset] = c["curve_m"]
            for k in keys:
                values.append({"metric": k, "behaviour": behaviour, "source": f"closed loop: {preset}", "value": c[k]})
    for preset in PRESETS["swallow"]:
        for load in LOADS:
            c = cycle_metrics(closed_loop_run(preset, params, load=load), params)
            source = f"closed loop: {preset} + {load}"
            runs[f"{preset}+{load}"] = {k: v for k, v in c.items() if k != "curve_m"}
            values.append({"metric": "loaded_lengthening", "behaviour": "loaded-swallow", "source": source,
                           "value": m.loaded_lengthening(c["cycle_period"], unloaded[preset])})
            values.append({"metric": "protraction_fraction", "behaviour": "loaded-swallow", "source": source,
                           "value": c["protraction_fraction"]})
    behaviours = default_behaviour_set(0)
    peaks = [float(r.attrs.get("peak_protraction_bml", r["x_bml"].max())) for r in run_behaviours(behaviours, params, "quasi-static")]
    for kind in ("bite", "swallow"):
        mine = [p for b, p in zip(behaviours, peaks) if b.truth.behaviour == kind]
        values.append({"metric": "peak_protraction", "behaviour": kind, "value": float(np.mean(mine)),
                       "source": f"synthetic recordings: mean of {len(mine)} (seed 0, Fig 6 set)",
                       "spread": [float(min(mine)), float(max(mine))]})
    return {"values": values, "curves": curves, "runs": runs}


#: Activation time constants [s] :func:`tau_sweep` runs besides the parameters' own (faster ones:
#: how far a quicker activation would shorten the bite).
TAU_SWEEP_S = (0.5, 1.0, 1.5, 2.0)


def tau_sweep(params: Parameters | None = None, taus_s=None) -> dict:
    """The bite presets' period [s] against the activation time constant tau [s] (shared by I2
    and I1/I3), everything else unchanged: ``{preset: [period per tau]}``, ``taus_s``.

    Parameters
    ----------
    params : Parameters, optional
        The parameters; the defaults (Table 1's tau, ``data/parameters.toml``) when None.
    taus_s : sequence of float, optional
        Activation time constants [s]; when None, :data:`TAU_SWEEP_S` and the parameters' own
        ``activation_time_constant``, in increasing order.

    Returns
    -------
    dict
        ``taus_s`` and, per bite preset, the periods [s], one per tau.
    """
    params = params or Parameters.default()
    if taus_s is None:
        taus_s = sorted({*TAU_SWEEP_S, params["activation_time_constant"]})
    batch = [params.replace(activation_time_constant=tau) for tau in taus_s]
    out = {"taus_s": list(taus_s)}
    for preset in PRESETS["bite"]:
        ds = closed_loop_run(preset, batch)
        out[preset] = [cycle_metrics(ds.isel(member=k), params)["cycle_period"] for k in range(len(taus_s))]
    return out
