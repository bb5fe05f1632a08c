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
"""

from __future__ import annotations

import json
import math
from typing import Callable, Sequence

import numpy as np
import xarray as xr

from ..params import Parameters
from .equilibria import ATTRACTOR_RTOL, end_attractors  # the physics; re-exported here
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
    "report_lines",
    "fig6_checks",
    "PEAK_ACCEPTED_BML",
    "i1i3_transition_bml",
    "i2_drive_sensitivity",
    "sensitivity_lines",
    "swallow_duration_sensitivity",
    "duration_sensitivity_lines",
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
    """
    return np.asarray(run["f_i1i3_active_n"].values, dtype=float)


def i1i3_active_impulse(run: xr.Dataset, params: Parameters | None = None) -> tuple[float, float]:
    """(impulse [N s], time [s]) of I1/I3's active axial force over the time Act_I1I3 > 0.

    :func:`buccalmass.summary.active_summary` on the run's samples (trapezoidal rule;
    module docstring): the quadrature the report uses.
    """
    t = run["time"].values
    if t.size < 2:
        return 0.0, 0.0
    a0 = (params or Parameters.default())["activation_offset"]
    return active_summary(t, run["a_i1i3"].values - a0, i1i3_active_axial_force(run))


def i1i3_force_verdict(impulse_ns: float, active_time_s: float) -> str:
    """"protracts", "retracts" or "neither" from :func:`i1i3_active_impulse` (module docstring)."""
    if not (active_time_s > 0.0) or not math.isfinite(impulse_ns) or abs(impulse_ns) < ACTIVE_IMPULSE_TOLERANCE_NS:
        return "neither"
    return "protracts" if impulse_ns > 0.0 else "retracts"


def i1i3_attractor(run: xr.Dataset, params: Parameters | None = None, *, settle_s: float = 200.0) -> dict:
    """The stable equilibrium the run ends in (module docstring); :func:`i1i3_attractors` of one run."""
    return i1i3_attractors([run], params, settle_s=settle_s)[0]


def i1i3_attractors(runs: Sequence[xr.Dataset], params: Parameters | None = None, *, settle_s: float = 200.0) -> list[dict]:
    """The stable equilibrium each run ends in (module docstring).

    Every run's final state (position and Maxwell force) is continued at its final
    activations for ``settle_s`` [s], all runs in one compiled batch
    (:func:`~buccalmass.analysis.equilibria.settle_many`).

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
    """Recording → stimulus → simulation for many behaviours, in one batch (:func:`run_behaviour`)."""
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
    """(I2 onset, I2 offset, large-unit onset) of the stimulus [s] (module docstring)."""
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
    (:func:`buccalmass.analysis.protocols.transition_bml`)."""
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


def fig6_checks(summary: dict, check_cls) -> list:
    """Counted rows of the reproduction report for Fig 6 (paper Results, Fig 6, Discussion).

    ``check_cls`` is :class:`buccalmass.reproduce.Check` (passed in so that analysis does
    not import the reporting layer).  Accepted ranges: the peak means' from
    :data:`PEAK_ACCEPTED_BML`, the counts a majority of each kind (the paper's own
    counts, 7 of 9 and 5 of 6, are majorities; the rows accept at least 5 of 9 and 4
    of 6).
    """
    c, p, tm = summary["counts"], summary["peaks"], summary["timing"]
    rows = []
    for kind, label in (("bite", "bites"), ("swallow", "swallows")):
        q = p[kind]
        lo, hi = PEAK_ACCEPTED_BML[kind]
        rows.append(check_cls(
            f"Fig 6: mean peak protraction, {label} [BML]",
            f"{q['in_vivo_mean_bml']:.2f} ± {q['in_vivo_sd_bml']:.2f} (in vivo)",
            q["mean_bml"], lo, hi,
            f"model {q['mean_bml']:.3f} ± {q['sd_bml']:.3f}, n = {q['n']}; the mean is "
            f"{'inside' if abs(q['mean_bml'] - q['in_vivo_mean_bml']) <= q['in_vivo_sd_bml'] else 'outside'} the in vivo "
            f"mean ± 1 SD, {q['n_within_in_vivo_sd']} of {q['n']} runs inside it; the range is ours, the paper says "
            f"only 'consistent with' the in vivo means",
        ))
    nb, ns = c["bites"], c["swallows"]
    rows += [
        check_cls("Fig 6: bites in which I1/I3's active force is positive while it acts", "7 of 9",
                  float(c["bites_i1i3_protracts"]), 5, None,
                  f"of {nb}; older criterion (total impulse to the peak > 0): {c['bites_impulse_to_peak_positive']} of {nb}", count=True),
        check_cls("Fig 6: swallows in which I1/I3's active force is negative while it acts", "5 of 6",
                  float(c["swallows_i1i3_retracts"]), 4, None,
                  f"of {ns}; older criterion (total impulse to the peak ≤ 0): {c['swallows_impulse_to_peak_not_positive']} of {ns}", count=True),
        check_cls("Discussion: bites that end in I1/I3's protracted stable state", "biting: 'stably protracted'",
                  float(c["bites_attractor_protracted"]), 5, None, f"of {nb}; the equilibria at the run's final activations", count=True),
        check_cls("Discussion: swallows that end in I1/I3's retracted stable state", "swallowing: 'stably retracted'",
                  float(c["swallows_attractor_retracted"]), 4, None, f"of {ns}; the equilibria at the run's final activations", count=True),
        check_cls("Fig 6 caption: large-unit onset earlier (relative to I2) in every bite than in every swallow", "all 9 vs all 6",
                  "yes" if tm["large_onset_earlier_in_every_bite"] else "no", expected="yes",
                  note=f"bite max phase {tm['bite_max_phase']:.2f} vs swallow min {tm['swallow_min_phase']:.2f} of the I2 burst; "
                       f"by latency {tm['bite_max_latency_s']:.2f} s vs {tm['swallow_min_latency_s']:.2f} s"),
    ]
    return rows


def report_lines(summary: dict) -> list[str]:
    """Markdown for the report's Fig 6 section: a statement that the data are synthetic and a
    per-behaviour table (the counted rows are :func:`fig6_checks`)."""
    c = summary["counts"]
    lines = [
        f"> {summary['note']}",
        "",
        f"I1/I3's transition (mechanical advantage changes sign): {summary['i1i3_transition_bml']:.3f} BML; "
        f"bites with large-unit onset beyond it: {c['bites_large_onset_after_transition']} of {c['bites']}.",
        "Criterion (analysis/behaviours.py): the sign of the integral of I1/I3's *active* axial force "
        "(Act·LT·FV, no passive tension) over the time Act_I1I3 > 0; the attractor is the stable state the "
        "run's final state settles in at the final activations (protracted: anterior of the ring plane).",
        "",
        "| # | kind | peak [BML] | peak time [s] | I1/I3 active impulse [N s] | I1/I3 active for [s] | I1/I3 force | "
        "attractor (settles at [BML]) | total impulse to peak [N s] | I2 mean [Hz] | large onset − I2 onset [s] | "
        "phase of I2 burst | x at large onset [BML] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(summary["behaviours"]):
        lines.append(
            f"| {i} | {r['kind']} | {r['peak_protraction_bml']:.3f} | {r['peak_time_s']:.2f} "
            f"| {r['i1i3_active_impulse_ns']:.3g} | {r['i1i3_active_time_s']:.2f} | {r['i1i3_force']} "
            f"| {r['attractor']} ({r['settled_bml']:.3f}) | {r['i1i3_protraction_impulse_ns']:.3g} "
            f"| {r['i2_mean_hz']:.1f} | {r['large_onset_latency_s']:.2f} | {r['large_onset_phase']:.2f} "
            f"| {r['x_at_large_onset_bml']:.3f} |"
        )
    return lines


#: Synthetic I2 drive levels of :func:`i2_drive_sensitivity` [Hz]: the mean frequency the
#: I2 EMG burst converts to, each ±25 % between animals (the default set: 20 Hz, i.e.
#: 15–25 Hz, Hurwitz et al. 1996).
I2_DRIVE_LEVELS_HZ = (10.0, 15.0, 20.0, 25.0, 30.0)

#: Level of the default set [Hz] (:class:`~buccalmass.recordings.synth.SynthParams`).
DEFAULT_I2_DRIVE_HZ = 20.0


def _batch_verdicts(behaviours: Sequence[SyntheticBehaviour], params: Parameters) -> tuple[list[float], list[str]]:
    """(peaks [BML], verdicts of the paper's criterion) of behaviours, in one batch.

    The numbers of :func:`_simulate_members` (the same batch, each member cut at its own
    duration by :func:`_cut_rule`, the active quadrature of :func:`active_summary` on the cut
    samples) from the solve layer's plain arrays (``output="arrays"``): a sensitivity table has
    ~100 members and needs two numbers of each, not a Dataset each."""
    params = params or Parameters.default()
    durations = [float(b.recording.duration_s) for b in behaviours]
    stimuli = [recording_to_stimulus(b.recording, EMG_CHANNEL, ENG_CHANNEL)[0] for b in behaviours]
    out = simulate(stimuli, params, form="quasi-static", duration=max(durations), output="arrays")
    t, a0 = out["time"], params["activation_offset"]
    peaks, verdicts = [], []
    for b, d in enumerate(durations):
        j, w = _cut_rule(t, d)
        t_cut = np.array(t[:j]) if w is None else np.append(t[:j], d)  # writable, contiguous: one compiled signature
        x, a, f = (np.ascontiguousarray(_cut_series(out[name][b], j, w)) for name in ("x_bml", "a_i1i3", "f_i1i3_active_n"))
        active, active_t = active_summary(t_cut, a - a0, f)
        peaks.append(float(np.nanmax(x)))
        verdicts.append(i1i3_force_verdict(float(active), float(active_t)))
    return peaks, verdicts


def i2_drive_sensitivity(seed: int = 0, params: Parameters | None = None, levels_hz: Sequence[float] = I2_DRIVE_LEVELS_HZ) -> dict:
    """The Fig 6 counts and mean peaks as the synthetic I2 drive of one behaviour changes.

    The synthetic set's most consequential input is how strongly I2 is driven
    (docs/recordings.md): it decides how far I2 alone has carried the sphere, relative
    to I1/I3's unstable equilibrium, when I1/I3's force starts.  For each level f and
    each behaviour kind separately, the same default set (same seed, timing and ENG) is
    generated with that kind's I2 EMG burst converting to U(0.75 f, 1.25 f) Hz (the
    other kind at its default), converted, and simulated with the batch engine; the
    counts use the paper's criterion (:func:`i1i3_force_verdict`).

    Returns
    -------
    dict
        ``{"bite": rows, "swallow": rows}``; per row: ``i2_hz`` [Hz], ``n``,
        ``i1i3_protracts``, ``i1i3_retracts`` (counts of that kind), ``mean_peak_bml``
        [BML].
    """
    from ..recordings.synth import SynthParams

    params = params or Parameters.default()
    groups = []  # (kind, level, behaviours of that kind)
    for kind in ("bite", "swallow"):
        for level in levels_hz:
            drive = {f"{kind}_i2_hz": (0.75 * level, 1.25 * level)}
            groups.append((kind, level, default_behaviour_set(seed, SynthParams(**drive), only=kind)))
    peaks, verdicts = _batch_verdicts([b for _, _, bs in groups for b in bs], params)  # the whole table: one batch
    out = {"bite": [], "swallow": []}
    k = 0
    for kind, level, behaviours in groups:
        p_, v_ = peaks[k:k + len(behaviours)], verdicts[k:k + len(behaviours)]
        k += len(behaviours)
        out[kind].append(
            {
                "i2_hz": float(level),
                "n": len(behaviours),
                "i1i3_protracts": v_.count("protracts"),
                "i1i3_retracts": v_.count("retracts"),
                "mean_peak_bml": float(np.mean(p_)),
            }
        )
    return out


#: Factors on the swallows' I2 burst duration of :func:`swallow_duration_sensitivity` [-].
SWALLOW_DURATION_FACTORS = (1.0, 1.25, 1.5, 2.0)


def swallow_duration_sensitivity(seed: int = 0, params: Parameters | None = None,
                                 factors: Sequence[float] = SWALLOW_DURATION_FACTORS) -> list[dict]:
    """The swallow counts as the swallows' I2 burst (protraction phase) is made longer.

    The swallow's I2 burst is the shortest protraction the in vivo kinematics allow
    (:mod:`buccalmass.recordings.synth`: peak 0.28 ± 0.07 BML at half the largest speed,
    4.0 mm/s).  A factor f stands for a mean speed 1/f of that (``swallow_mean_over_peak_speed``
    / f); the rate, the ENG and the bites are unchanged.

    Returns
    -------
    list of dict
        Per factor: ``factor`` [-], ``i2_burst_s`` (range over the swallows) [s],
        ``mean_peak_bml`` [BML], ``i1i3_retracts``, ``n``.
    """
    from ..recordings.synth import SynthParams

    params = params or Parameters.default()
    base = SynthParams().swallow_mean_over_peak_speed
    rows = []
    groups = [(f, default_behaviour_set(seed, SynthParams(swallow_mean_over_peak_speed=base / f), only="swallow")) for f in factors]
    peaks, verdicts = _batch_verdicts([b for _, bs in groups for b in bs], params)  # the whole table: one batch
    k = 0
    for f, behaviours in groups:
        p_, v_ = peaks[k:k + len(behaviours)], verdicts[k:k + len(behaviours)]
        k += len(behaviours)
        bursts = [b.truth.i2_off_s - b.truth.i2_on_s for b in behaviours]
        rows.append({"factor": float(f), "i2_burst_s": [float(min(bursts)), float(max(bursts))],
                     "mean_peak_bml": float(np.mean(p_)), "i1i3_retracts": v_.count("retracts"), "n": len(behaviours)})
    return rows


def duration_sensitivity_lines(rows: list[dict]) -> list[str]:
    """Markdown table of :func:`swallow_duration_sensitivity`."""
    mean, sd = IN_VIVO_PEAK_BML["swallow"]
    count, of = PAPER_COUNTS["swallows_i1i3_retracts"]
    lines = [
        "Sensitivity of the swallows to the duration of their I2 burst (rate and everything else at the default; "
        "factor 1 = the shortest protraction the in vivo kinematics allow):",
        "",
        "| swallow I2 burst × | I2 burst [s] | mean swallow peak [BML] | I1/I3 retracts |",
        "| --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(f"| {r['factor']:g}{' (default)' if r['factor'] == 1.0 else ''} | {r['i2_burst_s'][0]:.2f}–{r['i2_burst_s'][1]:.2f} "
                     f"| {r['mean_peak_bml']:.3f} | {r['i1i3_retracts']} of {r['n']} |")
    lines += [f"| paper (in vivo recordings) | — | {mean:.2f} ± {sd:.2f} | {count} of {of} |", ""]
    near = min(rows, key=lambda r: abs(r["mean_peak_bml"] - mean))
    lines += [
        f"Closest to the in vivo mean swallow peak: factor {near['factor']:g} (mean {near['mean_peak_bml']:.3f} BML), "
        f"where {near['i1i3_retracts']} of {near['n']} swallows retract. In the model a swallow that protracts to the in vivo "
        "mean lies past I1/I3's unstable equilibrium (0.258 BML with I1/I3 maximal, Fig 7c) and holds its peak for about "
        "a second after the I2 burst (the hinge's stick zone, I2's slow relaxation), so I1/I3 arriving 0.4–0.9 s after the "
        "burst pushes it forward: the paper's 5 of 6 and its 0.28 BML mean are in tension in this model "
        "(docs/recordings.md).",
        "",
    ]
    return lines


def sensitivity_lines(table: dict) -> list[str]:
    """Markdown tables of :func:`i2_drive_sensitivity`, with where the paper's counts fall."""
    paper = {"bite": ("protracts", PAPER_COUNTS["bites_i1i3_protracts"], IN_VIVO_PEAK_BML["bite"]),
             "swallow": ("retracts", PAPER_COUNTS["swallows_i1i3_retracts"], IN_VIVO_PEAK_BML["swallow"])}
    lines = []
    for kind, label in (("bite", "bites"), ("swallow", "swallows")):
        key, (count, of), (mean, sd) = paper[kind]
        rows = table[kind]
        lines += [
            f"Sensitivity of the {label} to their synthetic I2 drive (the other kind at its default; "
            "same recordings otherwise; batch engine; the paper's criterion):",
            "",
            f"| {kind} I2 burst [Hz, ±25 %] | mean {kind} peak [BML] | I1/I3 protracts | I1/I3 retracts |",
            "| --- | --- | --- | --- |",
        ]
        for r in rows:
            mark = " (default)" if r["i2_hz"] == DEFAULT_I2_DRIVE_HZ else ""
            lines.append(f"| {r['i2_hz']:g}{mark} | {r['mean_peak_bml']:.3f} | {r['i1i3_protracts']} of {r['n']} | {r['i1i3_retracts']} of {r['n']} |")
        lines.append(f"| paper (in vivo recordings) | {mean:.2f} ± {sd:.2f} | "
                     + (f"{count} of {of} |  |" if kind == "bite" else f" | {count} of {of} |"))
        hits = [r["i2_hz"] for r in rows if r[f"i1i3_{key}"] * of >= count * r["n"]]
        within = [r["i2_hz"] for r in rows if abs(r["mean_peak_bml"] - mean) <= sd]
        lines += [
            "",
            f"The paper's {label} count ({count} of {of} {key}, or more) is met at I2 levels "
            f"{', '.join(f'{h:g}' for h in hits) + ' Hz' if hits else 'none of those tried'}; "
            f"its mean peak (within one in vivo SD) at "
            f"{', '.join(f'{h:g}' for h in within) + ' Hz' if within else 'none of those tried'}.",
            "",
        ]
    return lines
