"""Bites and swallows driven by (synthetic) recordings: the paper's Fig 6 and its counts.

Sutton et al. (2004), Results on Fig 6, drove the model with the I2 EMG and BN2
ENG of nine bites and six swallows (Hurwitz et al. 1996) and reported:

* peak protractions "consistent with" in vivo MRI: bites 0.56 ± 0.02 BML
  (Sutton et al. 2004), swallows 0.28 ± 0.07 BML (Neustadter et al. 2002);
* in 5 of 6 swallows I1/I3 retracted the radula/odontophore, and in 7 of 9
  bites I1/I3 assisted protraction (the other two: "premature activation of
  I1/I3", Discussion, probably the inhibitory B47 counted as excitatory);
* the onset of large BN2 units relative to I2's activation was earlier in all
  9 bites than in all 6 swallows (Fig 6 caption).

The recordings here are **synthetic** (:mod:`buccalmass.recordings.synth`), not
the Hurwitz et al. (1996) recordings, which are not public.  Nothing here tunes
the generator or the model: the summary reports what comes out.

The paper's criterion (defined here, once, as pure functions of a run Dataset):

* **Force while I1/I3 acts** (:func:`i1i3_active_impulse`, :func:`i1i3_force_verdict`):
  the paper judges each behaviour by the sign of I1/I3's force while it acts ("I1/I3's
  force is negative", Fig 6 a4; "positive", b4).  We integrate the *active* part of
  I1/I3's axial force on the sphere, 2 pi F_o Act LT FV X/Y (eqs 5, 11b without the
  passive tension of eq 9), over the time where Act_I1I3 > 0 (trapezoidal rule on the
  samples; the active part is zero where Act = 0, so this is its integral over the
  whole run).  Positive: I1/I3 "protracts" (assists protraction); negative: it
  "retracts"; no activation (or |impulse| < :data:`ACTIVE_IMPULSE_TOLERANCE_NS`):
  "neither".  One integrand, :func:`buccalmass.forces.i1i3_active_axial_force`, and
  one definition, :func:`buccalmass.summary.active_summary` on the run's 1 ms samples:
  the report counts with it (:func:`_simulate_members`).  The compiled solver
  integrates the same integrand along its steps (the solve layer's
  ``i1i3_active_impulse_ns``); the two agree to the sampling error (tested).
* **Attractor** (:func:`i1i3_attractor`): "I1/I3 moved the radula/odontophore to the
  stable equilibrium point at which it was stably retracted [protracted] by I1/I3"
  (Discussion).  The run's final state (position and Maxwell force) is continued at
  the run's final activations until it settles (:func:`~buccalmass.analysis.equilibria.
  constant_activation_run`, 200 s), and the attracting equilibrium set it settles in
  is named "protracted" if it lies anterior of the ring plane (X > 0, where I1/I3's
  mechanical advantage is positive, Fig 4e) and "retracted" otherwise.
* The older criterion, the sign of I1/I3's *total* (active + passive) impulse from the
  start to the peak (:func:`buccalmass.summary.i1i3_protracts`), is kept as a third
  column; it counts passive I1/I3 force as I1/I3 retracting (a swallow with no I1/I3
  activation at all "retracts" by it), and it stops at the peak, before a swallow's
  I1/I3 acts.

Other definitions (ours; the paper gives none):

* I2 onset and offset: first and last time the I2 stimulation frequency is at
  least half its largest value (robust to EMG baseline noise; Fig 6 marks the
  I2 burst with a line under the first trace).
* Large-unit onset: first time the I1/I3 stimulation frequency (large units,
  the default ``eng_classes``) is non-zero.  Isolated misclassified spikes
  (collisions) give no interval <= ``max_isi_s`` and so do not count, unlike
  ``ConversionDiagnostics.first_drive_spike_s``.
* Onset "relative to I2": the latency from I2 onset [s], and the phase, that
  latency over the I2 burst duration [-] (< 1: during the I2 burst).  The
  every-bite-earlier test is made on the phase, and reported for the latency.

The report's rows and table of Fig 6 are in :mod:`buccalmass.analysis.behaviour_report`, the
sensitivity of the counts to the synthetic recordings in
:mod:`buccalmass.analysis.behaviour_sensitivity`.
"""

from __future__ import annotations

import json
import math
from typing import Callable, Sequence

import numpy as np
import xarray as xr

from ..params import Parameters
from .settling import ATTRACTOR_RTOL, end_attractors  # the physics; re-exported here
from ..recordings import default_behaviour_set, recording_to_stimulus
from ..recordings.synth import EMG_CHANNEL, ENG_CHANNEL, SyntheticBehaviour
from ..reference import IN_VIVO_PEAK_BML
from ..solve import simulate
from ..summary import active_summary, i1i3_protracts, protraction_summary

__all__ = [
    "IN_VIVO_PEAK_BML",
    "PEAK_TOLERANCE_BML",
    "PAPER_COUNTS",
    "SYNTHETIC_NOTE",
    "run_behaviour",
    "behaviour_metrics",
    "stimulus_onsets",
    "behaviour_set_summary",
    "PEAK_ACCEPTED_BML",
    "i1i3_transition_bml",
    "ACTIVE_IMPULSE_TOLERANCE_NS",
    "i1i3_active_axial_force",
    "i1i3_active_impulse",
    "i1i3_force_verdict",
    "i1i3_attractor",
    "i1i3_attractors",
    "end_attractors",
    "run_behaviours",
]

#: |active impulse| below which I1/I3 counts as neither protracting nor retracting [N s]
#: (the behaviours' impulses are 1e-3 to 1e-1 N s).
ACTIVE_IMPULSE_TOLERANCE_NS = 1e-9


def i1i3_active_axial_force(run: xr.Dataset, params: Parameters | None = None) -> np.ndarray:
    """The active part of I1/I3's axial force on the sphere at each sample [N], positive anterior.

    2 pi F_oI1I3 Act LT(l) FV(k V) X/Y (eqs 5, 7, 8, 11b) without the passive tension
    (eq 9): the run's ``f_i1i3_active_n``, which the solve layer computes with the one
    integrand :func:`buccalmass.forces.i1i3_active_axial_force` (also the compiled
    solver's quadrature).  ``params`` is accepted for compatibility and not used.

    Parameters
    ----------
    run : xarray.Dataset
        A run of :func:`buccalmass.solve.simulate`.
    params : Parameters or None
        Not used.

    Returns
    -------
    numpy.ndarray
        The force at each sample [N], positive anterior.
    """
    return np.asarray(run["f_i1i3_active_n"].values, dtype=float)


def i1i3_active_impulse(run: xr.Dataset, params: Parameters | None = None) -> tuple[float, float]:
    """(impulse [N s], time [s]) of I1/I3's active axial force over the time Act_I1I3 > 0.

    :func:`buccalmass.summary.active_summary` on the run's samples (trapezoidal rule;
    module docstring): the quadrature the report uses.

    Parameters
    ----------
    run : xarray.Dataset
        A run of :func:`buccalmass.solve.simulate`.
    params : Parameters or None
        Not used.

    Returns
    -------
    tuple of float
        (impulse [N s], time I1/I3 is active [s]).
    """
    t = run["time"].values
    if t.size < 2:
        return 0.0, 0.0
    a0 = (params or Parameters.default())["activation_offset"]
    return active_summary(t, run["a_i1i3"].values - a0, i1i3_active_axial_force(run))


def i1i3_force_verdict(impulse_ns: float, active_time_s: float) -> str:
    """"protracts", "retracts" or "neither" from :func:`i1i3_active_impulse` (module docstring).

    Parameters
    ----------
    impulse_ns : float
        I1/I3's active impulse [N s].
    active_time_s : float
        Time I1/I3 is active [s].

    Returns
    -------
    str
        ``"protracts"``, ``"retracts"`` or ``"neither"``.
    """
    if not (active_time_s > 0.0) or not math.isfinite(impulse_ns) or abs(impulse_ns) < ACTIVE_IMPULSE_TOLERANCE_NS:
        return "neither"
    return "protracts" if impulse_ns > 0.0 else "retracts"


def i1i3_attractor(run: xr.Dataset, params: Parameters | None = None, *, settle_s: float = 200.0) -> dict:
    """The stable equilibrium the run ends in (module docstring); :func:`i1i3_attractors` of one run.

    Parameters
    ----------
    run : xarray.Dataset
        A run of :func:`buccalmass.solve.simulate`.
    params : Parameters or None
        The run's parameters; ``None``: the defaults.
    settle_s : float
        How long the final state is continued [s].

    Returns
    -------
    dict
        The run's entry of :func:`i1i3_attractors`.
    """
    return i1i3_attractors([run], params, settle_s=settle_s)[0]


def i1i3_attractors(runs: Sequence[xr.Dataset], params: Parameters | None = None, *, settle_s: float = 200.0) -> list[dict]:
    """The stable equilibrium each run ends in (module docstring).

    Every run's final state (position and Maxwell force) is continued at its final
    activations for ``settle_s`` [s], all runs in one compiled batch
    (:func:`~buccalmass.analysis.settling.settle_many`).

    Parameters
    ----------
    runs : sequence of xarray.Dataset
        Runs of :func:`buccalmass.solve.simulate`.
    params : Parameters or None
        Their parameters; ``None``: the defaults.
    settle_s : float
        How long the final states are continued [s].

    Returns
    -------
    list of dict
        Per run: ``attractor`` ("protracted" or "retracted"), ``n_attractors``,
        ``settled_bml`` (where the continued run settles) and ``attractors_bml``
        (midpoints of every attracting set at the final activations) [BML],
        ``final_act_i2``, ``final_act_i1i3`` [-].
    """
    from .equilibria import find_equilibria

    params = params or Parameters.default()
    p = params.record
    bml, rest = p.buccal_mass_length, p.rest_position
    a2 = np.array([float(np.clip(r["act_i2"].values[-1], 0.0, 1.0)) for r in runs])
    a13 = np.array([float(np.clip(r["act_i1i3"].values[-1], 0.0, 1.0)) for r in runs])
    x0 = np.array([float(r["x_bml"].values[-1]) for r in runs])
    fm = np.array([float(r["maxwell_force_n"].values[-1]) if "maxwell_force_n" in r else 0.0 for r in runs])
    settled, labels = end_attractors(x0, a2, a13, fm, params, settle_s=settle_s)
    out = []
    for i in range(len(runs)):
        sets = [e for e in find_equilibria(a2[i], a13[i], p) if e.attracting]
        out.append({
            "attractor": str(labels[i]),
            "n_attractors": len(sets),
            "settled_bml": float(settled[i]),
            "attractors_bml": [float((e.position_m - rest) / bml) for e in sets],
            "final_act_i2": float(a2[i]),
            "final_act_i1i3": float(a13[i]),
        })
    return out


#: Tolerance on the model's *mean* peak per behaviour [BML].  Bites: 3 in vivo SDs
#: (0.02 BML is from few MRI bites and is finer than the model claims to be; 3 SD
#: still excludes the I2-only limit of 0.45 BML, paper Results).  Swallows: 0.10 BML,
#: 1.4 in vivo SDs (our acceptance for synthetic recordings).  The paper itself says only "consistent with".
PEAK_TOLERANCE_BML = {"bite": 0.06, "swallow": 0.10}

#: Accepted range of the model's mean peak per behaviour [BML]: in vivo mean ± tolerance.
PEAK_ACCEPTED_BML = {k: (IN_VIVO_PEAK_BML[k][0] - t, IN_VIVO_PEAK_BML[k][0] + t) for k, t in PEAK_TOLERANCE_BML.items()}

#: Paper Results on Fig 6: (count, of).
PAPER_COUNTS = {"bites_i1i3_protracts": (7, 9), "swallows_i1i3_retracts": (5, 6)}

SYNTHETIC_NOTE = (
    "The recordings are synthetic, generated by buccalmass.recordings.synth "
    "(default_behaviour_set); they are not the Hurwitz et al. (1996) recordings "
    "used by the paper, which are not public."
)

_TRUTH_FIELDS = ("behaviour", "seed", "cycle_s", "i2_on_s", "i2_off_s", "peak_protraction_s",
                 "large_onset_s", "emg_burst_amplitude_v", "eng_gain")


def _cut_rule(t: np.ndarray, duration: float) -> tuple[int, float | None]:
    """How a run sampled at ``t`` [s] is cut at ``duration`` [s]: ``(j, w)``, keep the samples
    ``0 .. j-1`` (those at t <= duration) and, unless ``w`` is None (the last kept sample is at
    the duration, or there is none after it), one more at ``duration``: (1 - w) x sample j-1 +
    w x sample j, linear interpolation."""
    j = int(np.searchsorted(t, duration + 1e-12, side="right"))  # samples at t <= duration
    if t[j - 1] >= duration - 1e-12 or j == t.size:
        return j, None
    return j, (duration - t[j - 1]) / (t[j] - t[j - 1])


def _cut_series(y: np.ndarray, j: int, w: float | None) -> np.ndarray:
    """One member's time course (1-D) cut by :func:`_cut_rule`'s ``(j, w)``."""
    return y[:j] if w is None else np.append(y[:j], (1.0 - w) * y[j - 1] + w * y[j])


def _cut_at(run: xr.Dataset, duration: float) -> xr.Dataset:
    """``run`` up to ``duration`` [s]: its samples at t <= duration and, if the last is earlier,
    one more at ``duration`` linearly interpolated between the samples around it (:func:`_cut_rule`)."""
    t = run["time"].values
    j, w = _cut_rule(t, duration)
    if w is None:
        return run.isel(time=slice(0, j))
    part = run.isel(time=slice(0, j + 1)).copy(deep=True)
    for name, var in part.data_vars.items():
        if "time" in var.dims and np.issubdtype(var.dtype, np.floating):
            a = np.moveaxis(var.values, var.get_axis_num("time"), 0)  # a view: written in place
            a[-1] = (1.0 - w) * a[-2] + w * a[-1]
    return part.assign_coords(time=("time", np.append(t[:j], duration), run["time"].attrs))


def _simulate_members(stimuli: Sequence, params: Parameters | None, form: str, durations: Sequence[float]) -> list[xr.Dataset]:
    """The one call to the solve layer of this module: every stimulus in ONE batch.

    ``durations`` [s] differ between recordings while a batch has one output grid, so
    the batch runs to the longest and each member is cut at its own duration (the
    motion up to a time does not depend on what follows; the last sample is
    interpolated at the duration from the 1 ms samples).  The summary variables of
    each member (``peak_protraction_bml``, ``peak_time_s``,
    ``i1i3_protraction_impulse_ns``, ``i1i3_protracts``, ``i1i3_active_impulse_ns``,
    ``i1i3_active_time_s``) are then recomputed from its samples by the functions of
    :mod:`buccalmass.summary`: the report counts with this one quadrature (the
    compiled solver's own quadrature of the same integrand agrees to the sampling
    error, ``tests/test_behaviours.py``).  Quasi-static form: the compiled
    Dormand-Prince solver (all members in parallel); full form: Radau.
    """
    params = params or Parameters.default()
    durations = [float(d) for d in durations]
    ds = simulate(list(stimuli), params, form=form, duration=max(durations))
    a0 = params["activation_offset"]
    out = []
    for b, d in enumerate(durations):
        part = _cut_at(ds.isel(member=b), d)
        t = np.array(part["time"].values)  # a writable copy of the (read-only) index: one compiled protraction_summary
        peak, peak_t, impulse = protraction_summary(t, part["x_bml"].values, np.ascontiguousarray(part["f_i1i3_n"].values))
        active, active_t = active_summary(t, part["a_i1i3"].values - a0, part["f_i1i3_active_n"].values)
        part = part.assign(
            peak_protraction_bml=((), float(peak), part["peak_protraction_bml"].attrs),
            peak_time_s=((), float(peak_t), part["peak_time_s"].attrs),
            i1i3_protraction_impulse_ns=((), float(impulse), part["i1i3_protraction_impulse_ns"].attrs),
            i1i3_protracts=((), bool(i1i3_protracts(float(impulse))), part["i1i3_protracts"].attrs),
            i1i3_active_impulse_ns=((), float(active), part["i1i3_active_impulse_ns"].attrs),
            i1i3_active_time_s=((), float(active_t), part["i1i3_active_time_s"].attrs),
            solver_i1i3_active_impulse_ns=((), float(part["i1i3_active_impulse_ns"]),
                                           {"units": "N s", "long_name": "the solver's own value of i1i3_active_impulse_ns over the batch's whole run"}),
        )
        part.attrs["duration_s"] = d
        out.append(part.drop_vars("member", errors="ignore"))
    return out


def run_behaviours(
    behaviours: Sequence[SyntheticBehaviour],
    params: Parameters | None = None,
    form: str = "quasi-static",
    **conversion,
) -> list[xr.Dataset]:
    """Recording → stimulus → simulation for many behaviours, in one batch (:func:`run_behaviour`).

    Parameters
    ----------
    behaviours : sequence of SyntheticBehaviour
        Recordings with their ground truth.
    params : Parameters or None
        Model parameters; ``None``: the defaults.
    form : str
        ``"quasi-static"`` or ``"full"``.
    **conversion
        Passed to :func:`~buccalmass.recordings.recording_to_stimulus`.

    Returns
    -------
    list of xarray.Dataset
        One run per behaviour (as :func:`run_behaviour`).
    """
    converted = [recording_to_stimulus(b.recording, EMG_CHANNEL, ENG_CHANNEL, **conversion) for b in behaviours]
    runs = _simulate_members([c[0] for c in converted], params, form, [b.recording.duration_s for b in behaviours])
    return [_annotate(run, b, stimulus, diag) for run, b, (stimulus, diag) in zip(runs, behaviours, converted)]


def run_behaviour(
    behaviour: SyntheticBehaviour,
    params: Parameters | None = None,
    form: str = "quasi-static",
    **conversion,
) -> xr.Dataset:
    """Recording → stimulus → simulation for one behaviour.

    Parameters
    ----------
    behaviour : SyntheticBehaviour
        A recording (channels ``I2_EMG``, ``BN2_ENG`` [V]) and its ground truth.
    params : Parameters, optional
        Model parameters; default :meth:`Parameters.default`.
    form : {"quasi-static", "full"}
        Equation of motion; the solve layer's default solver of the form (compiled
        Dormand-Prince for the quasi-static form, Radau for the full form).
    **conversion
        Passed to :func:`~buccalmass.recordings.recording_to_stimulus`.

    Returns
    -------
    xarray.Dataset
        The simulation (:func:`~buccalmass.solve.simulate`), over the whole
        recording, plus the stimulus as ``stimulus_i2_hz``, ``stimulus_i1i3_hz`` over
        ``stimulus_time`` [s, Hz]; attributes ``behaviour``, ``truth_*`` (the
        generator's ground truth, times [s]), ``truth_json`` (all of it),
        ``conversion_*`` (spike counts, peak frequencies, first drive spike),
        ``recording_source``; the paper's criterion: ``f_i1i3_active_n`` over ``time``
        [N], ``i1i3_active_impulse_ns`` [N s], ``i1i3_active_time_s`` [s] (from the
        samples, :func:`_simulate_members`) and the attribute ``i1i3_force``.
    """
    return run_behaviours([behaviour], params, form, **conversion)[0]


def _annotate(run: xr.Dataset, behaviour: SyntheticBehaviour, stimulus, diag) -> xr.Dataset:
    run = run.assign(
        stimulus_i2_hz=("stimulus_time", np.asarray(stimulus.i2_hz), {"units": "Hz", "long_name": "I2 stimulation from the EMG"}),
        stimulus_i1i3_hz=("stimulus_time", np.asarray(stimulus.i1i3_hz), {"units": "Hz", "long_name": "I1/I3 stimulation from the ENG"}),
    )
    run = run.assign_coords(stimulus_time=("stimulus_time", np.asarray(stimulus.time_s), {"units": "s", "long_name": "stimulus breakpoints"}))
    impulse, time_on = float(run["i1i3_active_impulse_ns"]), float(run["i1i3_active_time_s"])
    truth = behaviour.truth
    run.attrs.update(
        i1i3_active_impulse_ns=impulse,
        i1i3_active_time_s=time_on,
        i1i3_force=i1i3_force_verdict(impulse, time_on),
        behaviour=truth.behaviour,
        recording_source=behaviour.recording.source,
        truth_json=truth.to_json(),
        conversion_spike_counts=json.dumps(diag.spike_counts),
        conversion_i2_peak_hz=diag.i2_peak_hz,
        conversion_i1i3_peak_hz=diag.i1i3_peak_hz,
        conversion_first_drive_spike_s=diag.first_drive_spike_s,
        conversion_eng_classes=",".join(diag.eng_classes),
    )
    for name in _TRUTH_FIELDS:
        value = getattr(truth, name)
        run.attrs[f"truth_{name}"] = value if isinstance(value, str) else (int(value) if name == "seed" else float(value))
    return run


def stimulus_onsets(run: xr.Dataset) -> tuple[float, float, float]:
    """(I2 onset, I2 offset, large-unit onset) of the stimulus [s] (module docstring).

    Parameters
    ----------
    run : xarray.Dataset
        A run of :func:`run_behaviour` (its stimulus).

    Returns
    -------
    tuple of float
        (I2 onset, I2 offset, large-unit onset) [s]; NaN where there is none.
    """
    t = run["stimulus_time"].values
    i2 = run["stimulus_i2_hz"].values
    i1i3 = run["stimulus_i1i3_hz"].values
    above = np.flatnonzero(i2 >= 0.5 * i2.max()) if i2.max() > 0 else np.empty(0, int)
    i2_on = float(t[above[0]]) if above.size else math.nan
    # the value of row k holds until row k + 1: the burst ends at the next breakpoint
    i2_off = float(t[min(above[-1] + 1, t.size - 1)]) if above.size else math.nan
    firing = np.flatnonzero(i1i3 > 0)
    large_on = float(t[firing[0]]) if firing.size else math.nan
    return i2_on, i2_off, large_on


def behaviour_metrics(run: xr.Dataset, transition_bml: float | None = None, params: Parameters | None = None,
                      attractor: dict | None = None) -> dict:
    """Per-behaviour numbers of a :func:`run_behaviour` result, JSON-ready.

    Keys: ``kind``, ``seed``, ``peak_protraction_bml`` [BML], ``peak_time_s`` [s],
    ``i1i3_protraction_impulse_ns`` [N s], ``i1i3_protracts`` (the run summary's),
    ``i2_onset_s``, ``i2_offset_s``, ``large_onset_s`` [s], ``large_onset_latency_s``
    [s], ``large_onset_phase`` [-], ``i2_mean_hz`` (over the I2 burst) [Hz],
    ``x_at_large_onset_bml`` [BML], ``large_onset_after_transition`` (the model's
    displacement at large-unit onset beyond ``transition_bml``, where I1/I3's
    mechanical advantage changes sign), ``truth_peak_protraction_s``,
    ``truth_large_onset_s`` [s]; the paper's criterion (module docstring):
    ``i1i3_active_impulse_ns`` [N s], ``i1i3_active_time_s`` [s], ``i1i3_force``
    ("protracts" / "retracts" / "neither"), ``attractor``, ``settled_bml`` [BML]
    (``attractor``: the run's :func:`i1i3_attractors` entry, computed if not given).

    Parameters
    ----------
    run : xarray.Dataset
        A run of :func:`run_behaviour`.
    transition_bml : float or None
        I1/I3's transition [BML]; ``None``: :func:`i1i3_transition_bml`.
    params : Parameters or None
        The run's parameters; ``None``: the defaults.
    attractor : dict or None
        The run's :func:`i1i3_attractors` entry; ``None``: computed.

    Returns
    -------
    dict
        The numbers above.
    """
    i2_on, i2_off, large_on = stimulus_onsets(run)
    t = run["time"].values
    x = run["x_bml"].values
    latency = large_on - i2_on
    burst = (t >= i2_on) & (t < i2_off)
    x_on = float(np.interp(large_on, t, x)) if math.isfinite(large_on) else math.nan
    out = {
        "kind": run.attrs["behaviour"],
        "seed": int(run.attrs["truth_seed"]),
        "peak_protraction_bml": float(run["peak_protraction_bml"]),
        "peak_time_s": float(run["peak_time_s"]),
        "i1i3_protraction_impulse_ns": float(run["i1i3_protraction_impulse_ns"]),
        "i1i3_protracts": bool(i1i3_protracts(float(run["i1i3_protraction_impulse_ns"]))),
        "i2_onset_s": i2_on,
        "i2_offset_s": i2_off,
        "i2_mean_hz": float(run["i2_hz"].values[burst].mean()) if burst.any() else math.nan,
        "large_onset_s": large_on,
        "large_onset_latency_s": float(latency),
        "large_onset_phase": float(latency / (i2_off - i2_on)),
        "x_at_large_onset_bml": x_on,
        "truth_peak_protraction_s": float(run.attrs["truth_peak_protraction_s"]),
        "truth_large_onset_s": float(run.attrs["truth_large_onset_s"]),
    }
    if transition_bml is not None:
        out["large_onset_after_transition"] = bool(x_on > transition_bml)
    impulse, time_on = float(run["i1i3_active_impulse_ns"]), float(run["i1i3_active_time_s"])
    out["i1i3_active_impulse_ns"] = impulse
    out["i1i3_active_time_s"] = time_on
    out["i1i3_force"] = i1i3_force_verdict(impulse, time_on)
    att = attractor if attractor is not None else i1i3_attractor(run, params)
    out["attractor"] = att["attractor"]
    out["settled_bml"] = att["settled_bml"]
    return out


def i1i3_transition_bml(params: Parameters | None = None) -> float:
    """Displacement where I1/I3's mechanical advantage turns positive (Fig 4e "Trans.") [BML]:
    X/Y changes sign where the sphere's centre crosses the ring plane, X = 0
    (:func:`buccalmass.analysis.protocols.transition_bml`).

    Parameters
    ----------
    params : Parameters or None
        The parameters; ``None``: the defaults.

    Returns
    -------
    float
        The transition, displacement from rest [BML].
    """
    from .protocols import transition_bml

    return float(transition_bml(params or Parameters.default()))


def _mean_sd(values: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def behaviour_set_summary(
    seed: int = 0,
    params: Parameters | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    *,
    form: str = "quasi-static",
    behaviours: Sequence[SyntheticBehaviour] | None = None,
) -> dict:
    """Run the default synthetic set (9 bites, 6 swallows) and compare with the paper.

    Parameters
    ----------
    seed : int
        Seed of :func:`~buccalmass.recordings.default_behaviour_set`.
    params : Parameters, optional
    progress : callable, optional
        Called as ``progress(i, n, kind)`` after each behaviour.
    form : {"quasi-static", "full"}
    behaviours : sequence of SyntheticBehaviour, optional
        Use these instead of the default set (``seed`` is then only recorded).

    Returns
    -------
    dict
        JSON-ready: ``note`` (synthetic recordings), ``seed``, ``form``,
        ``i1i3_transition_bml``, ``behaviours`` (list of :func:`behaviour_metrics`),
        ``counts``, ``peaks`` (per kind: mean, SD, n, in vivo mean and SD,
        tolerance, ``mean_within_tolerance``, ``n_within_in_vivo_sd``) and
        ``timing`` (``large_onset_earlier_in_every_bite`` on the phase, and on the
        latency in seconds).
    """
    if behaviours is None:
        behaviours = default_behaviour_set(seed)
    transition = i1i3_transition_bml(params)
    runs = run_behaviours(behaviours, params, form)
    attractors = i1i3_attractors(runs, params)
    rows = []
    for i, (b, run, att) in enumerate(zip(behaviours, runs, attractors)):
        rows.append(behaviour_metrics(run, transition, params, att))
        if progress is not None:
            progress(i + 1, len(behaviours), b.truth.behaviour)
    bites = [r for r in rows if r["kind"] == "bite"]
    swallows = [r for r in rows if r["kind"] == "swallow"]
    counts = {
        "bites": len(bites),
        "swallows": len(swallows),
        # the paper's criterion: sign of I1/I3's active force while it acts
        "bites_i1i3_protracts": sum(r["i1i3_force"] == "protracts" for r in bites),
        "swallows_i1i3_retracts": sum(r["i1i3_force"] == "retracts" for r in swallows),
        "bites_i1i3_neither": sum(r["i1i3_force"] == "neither" for r in bites),
        "swallows_i1i3_neither": sum(r["i1i3_force"] == "neither" for r in swallows),
        # the attractor the run ends in
        "bites_attractor_protracted": sum(r["attractor"] == "protracted" for r in bites),
        "swallows_attractor_retracted": sum(r["attractor"] == "retracted" for r in swallows),
        # the older criterion: total I1/I3 impulse to the peak
        "bites_impulse_to_peak_positive": sum(r["i1i3_protracts"] for r in bites),
        "swallows_impulse_to_peak_not_positive": sum(not r["i1i3_protracts"] for r in swallows),
        "swallows_i1i3_impulse_negative": sum(r["i1i3_protraction_impulse_ns"] < -1e-12 for r in swallows),
        "bites_large_onset_after_transition": sum(r["large_onset_after_transition"] for r in bites),
        "paper_bites_i1i3_protracts": PAPER_COUNTS["bites_i1i3_protracts"][0],
        "paper_bites": PAPER_COUNTS["bites_i1i3_protracts"][1],
        "paper_swallows_i1i3_retracts": PAPER_COUNTS["swallows_i1i3_retracts"][0],
        "paper_swallows": PAPER_COUNTS["swallows_i1i3_retracts"][1],
    }
    peaks = {}
    for kind, group in (("bite", bites), ("swallow", swallows)):
        values = [r["peak_protraction_bml"] for r in group]
        mean, sd = _mean_sd(values) if values else (math.nan, math.nan)
        ref_mean, ref_sd = IN_VIVO_PEAK_BML[kind]
        tol = PEAK_TOLERANCE_BML[kind]
        peaks[kind] = {
            "n": len(values),
            "mean_bml": mean,
            "sd_bml": sd,
            "min_bml": float(min(values)) if values else math.nan,
            "max_bml": float(max(values)) if values else math.nan,
            "in_vivo_mean_bml": ref_mean,
            "in_vivo_sd_bml": ref_sd,
            "tolerance_bml": tol,
            "mean_within_tolerance": bool(abs(mean - ref_mean) <= tol),
            "n_within_in_vivo_sd": int(sum(abs(v - ref_mean) <= ref_sd for v in values)),
        }
    timing = {}
    for key, unit in (("large_onset_phase", "phase"), ("large_onset_latency_s", "latency_s")):
        b = [r[key] for r in bites]
        s = [r[key] for r in swallows]
        timing[f"bite_max_{unit}"] = float(max(b)) if b else math.nan
        timing[f"swallow_min_{unit}"] = float(min(s)) if s else math.nan
        timing[f"earlier_in_every_bite_by_{unit}"] = bool(b and s and max(b) < min(s))
    timing["large_onset_earlier_in_every_bite"] = timing["earlier_in_every_bite_by_phase"]
    return {
        "note": SYNTHETIC_NOTE,
        "seed": int(seed),
        "form": form,
        "i1i3_transition_bml": transition,
        "behaviours": rows,
        "counts": counts,
        "peaks": peaks,
        "timing": timing,
    }
