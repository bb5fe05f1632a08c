"""Seeded synthetic I2 EMG + BN2 ENG recordings of bites and swallows.

These stand in for the in vivo recordings of Hurwitz et al. (1996) that drove
Fig. 6 of Sutton et al. (2004), which are not public.  They are meant to
exercise the conversion (``recording → stimulus``) with a known ground truth,
not to reproduce the paper's data.  Each number below is either quoted from
the paper or marked as an assumption; none was tuned to make a result come out.

Timeline of one behaviour (times from the start of the recording)
-----------------------------------------------------------------
I2 is active during protraction in bites and swallows alike ("During both
behaviors, protraction is initiated by contraction of I2 (Hurwitz et al. 1996)",
paper Introduction; Hurwitz et al. 1996: "EMGs consistent with B31/B32 activity
are seen in the I2 muscle during the protraction phase of biting, swallowing, and
rejection movements"), so peak protraction is taken to be the end of the I2 burst
(assumption), and the I2 burst is the protraction phase.

* **Bites**: ``pre_s`` of baseline, then the cycle of duration ``T`` uniform in
  ``cycle_s`` = [5, 7] s: "the animal completes a biting behavior in under 7 s"
  (paper Discussion; Susswein et al. 1976, Rosen et al. 1983, 1989; the lower
  bound is an assumption).  I2 burst from the cycle start for a fraction
  ``i2_fraction`` = [1/2, 2/3] of ``T``: "the I2 only receiving stimulation for
  between half to two thirds of that time (Hurwitz et al. 1996)" (paper
  Discussion, of biting).
* **Swallows** are not bites with a later I1/I3 (the generator's 0.1 version copied
  the bite's I2 burst).  What the literature gives about the swallow's protraction
  phase is its size and speed: peak protraction 0.28 ± 0.07 BML (Neustadter et
  al. 2002, paper Results) reached at speeds of at most 4.0 mm/s ("the maximum
  radula/odontophore velocity observed during swallowing from Neustadter et al.
  (2002)", paper Fig 4c caption).  The I2 burst (= protraction phase, above)
  lasts D / (r v_max): D uniform in the in vivo mean ± 1 SD,
  ``swallow_peak_bml`` = [0.21, 0.35] BML, times ``buccal_mass_length_m`` (the
  model's calibrated BML, 17.06 mm, as the paper applies the in vivo speeds to
  its model in Fig 4c), v_max = ``swallow_peak_speed_m_s`` = 4.0 mm/s, and
  r = ``swallow_mean_over_peak_speed`` = 1/2, the mean speed of a symmetric
  (triangular) speed profile over its peak (assumption).  That gives 1.8–3.0 s
  (bites: 2.5–4.7 s).  Since 4.0 mm/s is the *largest* speed seen, this is the
  shortest protraction consistent with the kinematics; the sensitivity table of
  report.md shows what longer or stronger swallow drive does.  The swallow's cycle
  is the I2 burst over a fraction uniform in ``i2_fraction`` (the bite's
  proportion; assumption for swallows).
* Neustadter et al. (2007) ascribe the larger biting protraction partly to "a
  larger amplitude contraction of protractor muscle I2"; that is a statement about
  I2's shortening (an output of the model), not its drive, so it sets no input.
* Large BN2 units (I1/I3 motor neurons; "BN2 innervates the I1/I3 muscles",
  Fig. 6 caption) fire from their onset to the end of the cycle.  Bites: onset
  during protraction, at ``bite_onset_fraction`` = [0.5, 0.9] of the I2 burst
  (an early onset in a short, weak burst can start I1/I3 behind its unstable
  equilibrium, 0.258 BML, and the bite then ends the size of a swallow: seed 11,
  0.256 BML, whose large units start at 0.18 BML; the paper's "premature
  activation of I1/I3" in two of its nine bites, Discussion; docs/validation.md);
  swallows: after peak protraction, ``swallow_onset_delay_s`` = [0, 0.5] s after
  the I2 burst ends.  Paper Introduction: "During swallows, I1/I3 receives
  neural activation only after full protraction ... during bites ... I1/I3
  begins to receive neural input during the protraction phase (Hurwitz et al.
  1996)"; Fig. 6 caption: the onset "was consistently observed" earlier in all
  9 bites than in all 6 swallows.  The fractions and delays are assumptions.
* Medium BN2 units fire during the I2 burst (protraction).  Assumption, in the
  spirit of the paper's Discussion: B47, an I1/I3 motor neuron, "fires during
  the protraction phase" (Church and Lloyd 1994); its size class is unknown.
* Small BN2 units fire sparsely throughout (assumption).

Signals
-------
* Sampling rate 10 kHz (assumption; resolves ~1 ms potentials).
* ENG noise: Gaussian, band-passed 300–3000 Hz (the usual extracellular band,
  assumption), SD 5 µV.  Spike classes: peak amplitudes 40, 80, 160 µV for
  small, medium, large (assumption; the order of magnitude of neurotic's BN2
  example window "B3 neuron: [50, 100] uV").  Per-spike amplitude jitter 5 %.
  Waveform: biphasic, a positive Gaussian phase (SD 0.15 ms) then a negative
  phase of 40 % (SD 0.2 ms, 0.35 ms later), ~1 ms in all (assumption).
* Unit firing: renewal process with gamma ISIs of CV 0.3 (assumption: bursting
  buccal motor neurons fire fairly regularly); rates per unit: large 12 Hz,
  medium 8 Hz, small 3 Hz; one large, one medium, two small units
  (assumptions).
* I2 EMG: Gaussian noise band-passed 20–1000 Hz (assumption) times a
  trapezoidal envelope (0.2 s rise and fall, assumption), on a baseline noise
  of 0.05 mV SD (assumption).  The burst's mean rectified amplitude is the one
  that Table 1's scaling (7.0 Hz/mV) turns into an I2 frequency uniform in
  ``bite_i2_hz`` = ``swallow_i2_hz`` = 15–25 Hz: "B31/B32 fire at frequencies
  of 15-25 Hz" (Hurwitz et al. 1996; B31/B32 innervate I2, and their EMGs are
  seen in I2 in biting and swallowing alike, so the same range is used for
  both; the paper's Discussion likewise treats the in vivo I2 input as its
  maximal 20 Hz, only shorter).
* Animal-to-animal variation: a recording gain, log-normal with SD 0.2, scales
  the whole ENG (spikes and noise alike, as electrode contact would), unit
  rates vary ±20 % (uniform), and the timing draws above (all assumptions).
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import InputError
from .emg import EMG_SCALE_HZ_PER_MV
from .readers import Recording

__all__ = [
    "SynthParams",
    "swallow_i2_duration_s",
    "GroundTruth",
    "SyntheticBehaviour",
    "synthesize_behaviour",
    "default_behaviour_set",
    "write_recording",
    "EMG_CHANNEL",
    "ENG_CHANNEL",
    "BEHAVIOURS",
]

EMG_CHANNEL = "I2_EMG"
ENG_CHANNEL = "BN2_ENG"
BEHAVIOURS = ("bite", "swallow")
CLASSES = ("small", "medium", "large")


@dataclass(frozen=True)
class SynthParams:
    """Generator settings; every default is sourced or an assumption (module docstring)."""

    sampling_rate_hz: float = 10_000.0  # [Hz] assumption
    pre_s: float = 0.5  # [s] baseline before the cycle, assumption
    post_s: float = 0.5  # [s] baseline after the cycle, assumption
    cycle_s: tuple[float, float] = (5.0, 7.0)  # [s] paper Discussion "under 7 s"; 5 s assumption
    i2_fraction: tuple[float, float] = (0.5, 2.0 / 3.0)  # [-] paper Discussion, Hurwitz et al. 1996
    bite_onset_fraction: tuple[float, float] = (0.5, 0.9)  # [-] of the I2 burst, assumption
    swallow_onset_delay_s: tuple[float, float] = (0.0, 0.5)  # [s] after the I2 burst, assumption
    eng_noise_sd_v: float = 5e-6  # [V] assumption
    eng_band_hz: tuple[float, float] = (300.0, 3000.0)  # [Hz] assumption
    class_amplitude_v: tuple[float, float, float] = (40e-6, 80e-6, 160e-6)  # [V] small, medium, large; assumption
    amplitude_jitter: float = 0.05  # [-] per-spike SD, assumption
    units_per_class: tuple[int, int, int] = (2, 1, 1)  # [-] assumption
    rate_hz: tuple[float, float, float] = (3.0, 8.0, 12.0)  # [Hz] per unit, assumption
    rate_variation: float = 0.2  # [-] uniform ± per unit and behaviour, assumption
    isi_cv: float = 0.3  # [-] gamma ISIs, assumption
    gain_sd: float = 0.2  # [-] log-normal recording gain, assumption
    bite_i2_hz: tuple[float, float] = (15.0, 25.0)  # [Hz] I2 frequency the burst converts to; Hurwitz et al. 1996 (B31/B32)
    swallow_i2_hz: tuple[float, float] = (15.0, 25.0)  # [Hz] the same, swallows; Hurwitz et al. 1996 (B31/B32)
    swallow_peak_bml: tuple[float, float] = (0.21, 0.35)  # [BML] in vivo 0.28 ± 0.07 (Neustadter et al. 2002; paper Results)
    swallow_peak_speed_m_s: float = 4.0e-3  # [m/s] largest swallowing speed (Neustadter et al. 2002; paper Fig 4c caption)
    swallow_mean_over_peak_speed: float = 0.5  # [-] triangular speed profile, assumption
    buccal_mass_length_m: float = 0.017059746945006397  # [m] the model's calibrated BML (parameters.toml), to turn BML into m
    emg_baseline_sd_v: float = 5e-5  # [V] assumption
    emg_band_hz: tuple[float, float] = (20.0, 1000.0)  # [Hz] assumption
    emg_ramp_s: float = 0.2  # [s] envelope rise and fall, assumption


@dataclass(frozen=True)
class GroundTruth:
    """What the generator put into one recording (times [s], amplitudes [V])."""

    behaviour: str
    seed: int
    cycle_s: float
    i2_on_s: float
    i2_off_s: float
    peak_protraction_s: float
    large_onset_s: float
    emg_burst_amplitude_v: float
    eng_gain: float
    spike_times_s: np.ndarray = field(repr=False)
    spike_classes: np.ndarray = field(repr=False)
    spike_amplitudes_v: np.ndarray = field(repr=False)

    def to_json(self) -> str:
        """The ground truth as JSON (arrays as lists).

        Returns
        -------
        str
            The fields as a JSON object, indented by one space.
        """
        d = asdict(self)
        for k in ("spike_times_s", "spike_classes", "spike_amplitudes_v"):
            d[k] = np.asarray(d[k]).tolist()
        return json.dumps(d, indent=1)


@dataclass(frozen=True)
class SyntheticBehaviour:
    """A synthetic recording and its ground truth."""

    recording: Recording
    truth: GroundTruth


@lru_cache(maxsize=16)
def _bandpass(fs: float, lo: float, hi: float) -> np.ndarray:
    """Second-order Butterworth band-pass ``lo``-``hi`` [Hz] at ``fs`` [Hz], second-order sections
    (designed once per band: a behaviour filters three noises, a Fig 6 report ~100 behaviours)."""
    from scipy.signal import butter

    return butter(2, [lo, min(hi, 0.45 * fs)], btype="bandpass", fs=fs, output="sos")


#: Largest number of band-passed noises :func:`_bandpass_noise` keeps [-]: the noises of one
#: default set (15 behaviours, three each) and a few more; at 10 kHz a noise of 8 s is 640 kB,
#: so with noises of up to 8 s the memo holds at most about 30 MB.
NOISE_MEMO_SIZE = 48
_noise_memo: OrderedDict = OrderedDict()
_noise_lock = threading.Lock()


def _frozen(value):
    """A bit generator's state (nested dicts of ints, strings and arrays) as a hashable value."""
    if isinstance(value, dict):
        return tuple(sorted((k, _frozen(v)) for k, v in value.items()))
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes())
    return value


def _generator_key(rng: np.random.Generator) -> tuple:
    """The complete state of ``rng`` as a hashable tuple: two generators with equal keys draw the
    same numbers (NumPy's ``Generator`` keeps no state outside its bit generator)."""
    return _frozen(rng.bit_generator.state)


def _bandpass_noise(rng, n, fs, band, sd):
    """``n`` samples of white Gaussian noise from ``rng``, band-passed (:func:`_bandpass`, forward
    and backward) and scaled to SD ``sd`` [the unit of ``sd``].

    A pure function of the generator's state and the arguments: the result and the generator's
    state after the draw are kept (:data:`NOISE_MEMO_SIZE` of them, least recently used dropped),
    so that the variants of one set (:func:`default_behaviour_set` with another I2 drive draws the
    same noises) filter each noise once.  Returns a new array each call; the generator ends in the
    state the draw leaves it in, memo or not.
    """
    from scipy.signal import sosfiltfilt

    key = (_generator_key(rng), int(n), float(fs), float(band[0]), float(band[1]), float(sd))
    with _noise_lock:
        hit = _noise_memo.get(key)
        if hit is not None:
            _noise_memo.move_to_end(key)
    if hit is None:
        white = rng.standard_normal(n)
        x = sosfiltfilt(_bandpass(float(fs), float(band[0]), float(band[1])).copy(), white)  # a copy: the cached design stays as designed
        noise = x * (sd / x.std())
        noise.setflags(write=False)  # the memo's copy; callers get their own
        hit = (noise, rng.bit_generator.state)
        with _noise_lock:
            _noise_memo[key] = hit
            while len(_noise_memo) > NOISE_MEMO_SIZE:
                _noise_memo.popitem(last=False)
    else:
        rng.bit_generator.state = hit[1]
    return hit[0].copy()


def _spike_waveform(tau_s):
    """Biphasic extracellular potential, peak 1 at ``tau_s = 0`` [-] (assumption, module docstring)."""
    tau_s = np.asarray(tau_s, dtype=float)
    positive = np.exp(-0.5 * (tau_s / 0.15e-3) ** 2)
    negative = 0.4 * np.exp(-0.5 * ((tau_s - 0.35e-3) / 0.2e-3) ** 2)
    at_zero = 1.0 - 0.4 * np.exp(-0.5 * (0.35 / 0.2) ** 2)
    return (positive - negative) / at_zero


def _add_spikes(signal: np.ndarray, times_s: np.ndarray, amplitudes: np.ndarray, fs: float) -> None:
    """Add to ``signal`` (sampled at ``fs`` [Hz]) each spike's waveform (:func:`_spike_waveform`)
    times its amplitude, sampled at the true (sub-sample) spike time from -1 ms to +1.5 ms.

    Where spikes overlap their contributions are summed in the order of ``times_s``
    (``np.add.at`` adds sequentially in the order of its indices, spike by spike).
    """
    span = np.arange(-10, 16)  # [samples] -1 ms .. +1.5 ms around each spike
    k = np.round(times_s * fs).astype(int)[:, None] + span
    values = amplitudes[:, None] * _spike_waveform(k / fs - times_s[:, None])
    inside = (k >= 0) & (k < signal.size)
    np.add.at(signal, k[inside], values[inside])


def _renewal_train(rng, rate, start, stop, cv):
    """Gamma renewal spike times in [start, stop) [s]."""
    if rate <= 0 or stop <= start:
        return np.empty(0)
    shape = 1.0 / cv**2
    n = int((stop - start) * rate * 2 + 10)
    isi = rng.gamma(shape, 1.0 / (rate * shape), n)
    t = start + rng.uniform(0, 1.0 / rate) + np.concatenate(([0.0], np.cumsum(isi[:-1])))
    return t[t < stop]


def swallow_i2_duration_s(peak_bml: float, params: SynthParams = SynthParams()) -> float:
    """The I2 burst (protraction phase) of a swallow reaching ``peak_bml`` [BML] → [s].

    D / (r v_max) with D = ``peak_bml`` x ``buccal_mass_length_m`` [m], v_max =
    ``swallow_peak_speed_m_s`` and r = ``swallow_mean_over_peak_speed`` (module docstring).

    Parameters
    ----------
    peak_bml : float
        Peak protraction of the swallow [BML].
    params : SynthParams
        The generator's parameters.

    Returns
    -------
    float
        Duration of the I2 burst [s].

    Examples
    --------
    >>> round(swallow_i2_duration_s(0.28), 2)
    2.39
    """
    p = params
    return float(peak_bml * p.buccal_mass_length_m / (p.swallow_mean_over_peak_speed * p.swallow_peak_speed_m_s))


def synthesize_behaviour(behaviour: str, seed: int, params: SynthParams = SynthParams()) -> SyntheticBehaviour:
    """One synthetic bite or swallow (I2 EMG and BN2 ENG channels) with its ground truth.

    Parameters
    ----------
    behaviour : {"bite", "swallow"}
    seed : int
        Seed of the random generator; the same seed gives the same recording.
    params : SynthParams
        Generator settings.

    Returns
    -------
    SyntheticBehaviour
        ``recording`` (channels :data:`EMG_CHANNEL`, :data:`ENG_CHANNEL` [V]) and ``truth``.

    Examples
    --------
    >>> s = synthesize_behaviour("bite", seed=1)
    >>> s.recording.names, s.recording.sampling_rate_hz
    (['I2_EMG', 'BN2_ENG'], 10000.0)
    >>> s.truth.i2_on_s < s.truth.large_onset_s < s.truth.i2_off_s
    True
    """
    if behaviour not in BEHAVIOURS:
        raise InputError(f"behaviour must be one of {', '.join(BEHAVIOURS)}, got {behaviour!r}")
    p = params
    rng = np.random.default_rng(seed)
    fs = p.sampling_rate_hz
    i2_on = p.pre_s
    if behaviour == "bite":
        cycle = rng.uniform(*p.cycle_s)
        i2_off = i2_on + rng.uniform(*p.i2_fraction) * cycle
        large_on = i2_on + rng.uniform(*p.bite_onset_fraction) * (i2_off - i2_on)
        i2_hz = rng.uniform(*p.bite_i2_hz)
    else:
        i2_s = swallow_i2_duration_s(rng.uniform(*p.swallow_peak_bml), p)
        cycle = i2_s / rng.uniform(*p.i2_fraction)
        i2_off = i2_on + i2_s
        large_on = i2_off + rng.uniform(*p.swallow_onset_delay_s)
        i2_hz = rng.uniform(*p.swallow_i2_hz)
    end = i2_on + cycle
    duration = end + p.post_s
    n = int(round(duration * fs))
    t = np.arange(n) / fs

    # I2 EMG: band-limited noise x trapezoidal envelope
    # the burst size is its mean rectified amplitude, what the EMG conversion measures
    # (|x| of Gaussian noise has mean SD * sqrt(2/pi))
    emg_amplitude = i2_hz / EMG_SCALE_HZ_PER_MV * 1e-3  # [V]
    emg_sd = emg_amplitude / np.sqrt(2.0 / np.pi)
    ramp = p.emg_ramp_s
    envelope = np.clip(np.minimum((t - i2_on) / ramp, (i2_off - t) / ramp), 0.0, 1.0)
    emg = _bandpass_noise(rng, n, fs, p.emg_band_hz, 1.0) * emg_sd * envelope
    emg += _bandpass_noise(rng, n, fs, p.emg_band_hz, p.emg_baseline_sd_v)

    # BN2 ENG: spike trains of three classes
    active = {"small": (0.0, duration), "medium": (i2_on, i2_off), "large": (large_on, end)}
    times, classes, amps = [], [], []
    for c, name in enumerate(CLASSES):
        for _ in range(p.units_per_class[c]):
            rate = p.rate_hz[c] * rng.uniform(1 - p.rate_variation, 1 + p.rate_variation)
            tt = _renewal_train(rng, rate, *active[name], p.isi_cv)
            tt = tt[(tt > 2e-3) & (tt < duration - 2e-3)]
            times.append(tt)
            classes.append(np.full(tt.size, name))
            amps.append(p.class_amplitude_v[c] * (1 + p.amplitude_jitter * rng.standard_normal(tt.size)))
    times, classes, amps = (np.concatenate(a) for a in (times, classes, amps))
    order = np.argsort(times)
    times, classes, amps = times[order], classes[order], amps[order]
    gain = float(np.exp(p.gain_sd * rng.standard_normal()))
    eng = _bandpass_noise(rng, n, fs, p.eng_band_hz, p.eng_noise_sd_v)
    _add_spikes(eng, times, amps, fs)
    eng *= gain

    rec = Recording({EMG_CHANNEL: emg, ENG_CHANNEL: eng}, fs, {EMG_CHANNEL: "V", ENG_CHANNEL: "V"},
                    f"synthetic {behaviour} seed {seed}")
    truth = GroundTruth(
        behaviour=behaviour,
        seed=int(seed),
        cycle_s=float(cycle),
        i2_on_s=float(i2_on),
        i2_off_s=float(i2_off),
        peak_protraction_s=float(i2_off),
        large_onset_s=float(times[classes == "large"][0]) if np.any(classes == "large") else float(large_on),
        emg_burst_amplitude_v=float(emg_amplitude),
        eng_gain=gain,
        spike_times_s=times,
        spike_classes=classes,
        spike_amplitudes_v=amps * gain,
    )
    return SyntheticBehaviour(rec, truth)


def default_behaviour_set(seed: int = 0, params: SynthParams = SynthParams(), *, only: str | None = None) -> list[SyntheticBehaviour]:
    """Nine bites and six swallows, as in the paper's data set (Results: "six swallows and nine bites").

    Each behaviour's seed is drawn from ``seed``, so the set is reproducible.
    ``only`` ("bite" or "swallow"): generate just those (the same behaviours as in the whole set).

    Parameters
    ----------
    seed : int
        Seed of the whole set.
    params : SynthParams
        The generator's parameters.
    only : {"bite", "swallow"}, optional
        Generate only that kind; both when None.

    Returns
    -------
    list of SyntheticBehaviour
        Bites first, then swallows.
    """
    seeds = np.random.SeedSequence(seed).generate_state(15)
    kinds = ["bite"] * 9 + ["swallow"] * 6
    return [synthesize_behaviour(k, int(s), params) for k, s in zip(kinds, seeds) if only is None or k == only]


def write_recording(recording: Recording, path: str | Path, provenance: dict | None = None) -> None:
    """Write ``recording`` atomically as ``.csv`` or as Neo MATLAB ``.mat``.

    CSV: ``time_s`` then one ``NAME [UNIT]`` column per channel, 9 significant
    digits.  ``.mat``: :class:`neo.io.NeoMatlabIO` (needs Neo and SciPy), one
    single-column AnalogSignal per channel, readable by :func:`read_recording`.
    ``provenance`` goes beside the file as ``<file>.provenance.json``.

    Parameters
    ----------
    recording : Recording
        The channels to write.
    path : str or pathlib.Path
        The file, ``.csv`` or ``.mat``.
    provenance : dict, optional
        Provenance record for the sidecar; no sidecar when None.

    Raises
    ------
    InputError
        For another suffix, or ``.mat`` without Neo installed.
    """
    from ..io import atomic_path_with_sidecar

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        import pandas as pd

        cols = {"time_s": recording.time_s}
        for name, x in recording.channels.items():
            cols[f"{name} [{recording.units[name]}]"] = x
        with atomic_path_with_sidecar(path, provenance) as tmp:
            pd.DataFrame(cols).to_csv(tmp, index=False, float_format="%.9g")
    elif suffix == ".mat":
        try:
            import neo
            import quantities as pq
            from neo.io import NeoMatlabIO
        except ImportError:
            raise InputError(f"{path}: writing .mat needs Neo: pip install 'buccalmass[neo]'") from None
        block = neo.Block(name=recording.source)
        seg = neo.Segment()
        block.segments.append(seg)
        for name, x in recording.channels.items():
            seg.analogsignals.append(
                neo.AnalogSignal(x.reshape(-1, 1), units=recording.units[name],
                                 sampling_rate=recording.sampling_rate_hz * pq.Hz, name=name)
            )
        with atomic_path_with_sidecar(path, provenance) as tmp:
            NeoMatlabIO(str(tmp)).write_block(block)
    else:
        raise InputError(f"{path}: cannot write recordings as {suffix or 'no extension'}; use .csv or .mat")


def synth_file(
    behaviour: str,
    seed: int,
    out_path: str | Path,
    truth_path: str | Path | None = None,
    provenance: dict | None = None,
) -> SyntheticBehaviour:
    """Generate one behaviour, write it to ``out_path`` (.csv or .mat) and optionally its truth as JSON.

    ``provenance`` goes beside the recording (``<file>.provenance.json``) and into the truth JSON.

    Parameters
    ----------
    behaviour : {"bite", "swallow"}
        The kind of behaviour.
    seed : int
        Its seed.
    out_path : str or pathlib.Path
        The recording to write (``.csv`` or ``.mat``).
    truth_path : str or pathlib.Path, optional
        Where to write the ground truth as JSON; not written when None.
    provenance : dict, optional
        Provenance record for the sidecar and the truth JSON.

    Returns
    -------
    SyntheticBehaviour
        The recording and its ground truth.
    """
    from ..io import atomic_write_text

    synth = synthesize_behaviour(behaviour, seed)
    truth_text = synth.truth.to_json()
    if provenance is not None:
        truth_text = json.dumps({**json.loads(truth_text), "provenance": provenance}, indent=1)
    write_recording(synth.recording, out_path, provenance=provenance)
    if truth_path is not None:
        try:
            atomic_write_text(truth_path, truth_text)
        except BaseException:
            from ..io import sidecar_path

            Path(out_path).unlink(missing_ok=True)  # both or neither
            sidecar_path(out_path).unlink(missing_ok=True)
            raise
    return synth
