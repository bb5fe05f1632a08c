"""Buccal nerve 2 electroneurogram (BN2 ENG) → I1/I3 stimulation frequency.

Sutton et al. (2004) §2.8: "Buccal nerve 2 ENG was converted to frequency by
using a windowing algorithm to divide the ENG into three categories: small
extracellular potentials, medium-sized potentials, and large potentials,
corresponding to different groups of motor neurons (Morton and Chiel 1993a).
The largest reciprocal of each interspike interval was passed into the
activation function."

Three steps, each a pure function:

1. :func:`detect_spikes` — threshold ``k × σ_n`` on the median-centred trace,
   with the robust noise estimate ``σ_n = median(|x − median(x)|) / 0.6745``
   (Quiroga et al. 2004, Neural Comput 16:1661; 0.6745 is the normal
   distribution's median absolute deviation).  A crossing of ``|x|`` starts a
   search of ``peak_search_s`` for the extreme sample (the spike's time and
   signed amplitude); no new spike is accepted within ``refractory_s`` of a peak,
   so the second phase of a biphasic potential is not counted again.
2. :func:`sort_spikes` — amplitude windows ``[low, high)`` on ``|amplitude|``,
   either in the trace's unit [V] or in multiples of ``σ_n``.
3. :func:`isi_frequency` — our reading of "the largest reciprocal of each
   interspike interval": within each selected class, the interval between
   consecutive spikes ``t_k`` and ``t_{k+1}`` gives the rate ``1/(t_{k+1} − t_k)``,
   held from ``t_k`` until ``t_{k+1}``; where intervals of several classes
   overlap the largest rate is taken; an interval longer than ``max_isi_s``
   counts as silence (rate 0), as does the time before the first and after the
   last spike.

Sampling rate
-------------
Every duration (peak search, refractory period) is in seconds and made whole
samples by rounding up, and a trace sampled below :data:`ANALYSIS_RATE_HZ` is
interpolated band-limited to that rate before detection, so a peak between two
samples is found at its height and time.  Traces below :data:`MIN_ENG_RATE_HZ`
are refused with one line naming the minimum (too few samples inside a spike for
its amplitude class to survive; measured, see the constant).  Without the
interpolation a recording at 1 kHz would have each spike's peak searched in the
samples only, and the spikes sorted by the height of whichever sample fell
nearest the peak (often one on the rising edge).  Rounding up matters:
at 1 kHz a peak search rounded down would cover the crossing sample only, which
lies on the spike's rising edge, and spikes would be sorted by its height.

Departures from the paper
-------------------------
* The paper does not give its thresholds, windows or how classes were combined;
  all three are parameters here, with defaults that are assumptions
  (:data:`DEFAULT_WINDOWS_SD`, ``threshold_sd = 5``, per-class intervals).
* Like the paper (Discussion), we cannot tell the inhibitory motor neuron B47
  from excitatory units: every spike in a selected class drives I1/I3.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError

__all__ = [
    "DEFAULT_WINDOWS_SD",
    "SpikeDetection",
    "noise_sd",
    "detect_spikes",
    "resolve_windows",
    "sort_spikes",
    "isi_frequency",
    "detect_and_sort",
    "ANALYSIS_RATE_HZ",
    "MIN_ENG_RATE_HZ",
]

MAD_TO_SD = 0.6745  # [-] median(|N(0,1)|); Quiroga et al. 2004 Eq. 3.1

# [noise SD] Assumption: windows an octave apart, starting just above the detection threshold.
DEFAULT_WINDOWS_SD: dict[str, tuple[float, float]] = {
    "small": (5.0, 12.0),
    "medium": (12.0, 24.0),
    "large": (24.0, np.inf),
}
DEFAULT_THRESHOLD_SD = 5.0  # [noise SD] assumption (Quiroga et al. 2004 use 4-5)
DEFAULT_REFRACTORY_S = 1.5e-3  # [s] > duration of a ~1 ms biphasic potential
DEFAULT_PEAK_SEARCH_S = 0.5e-3  # [s] rising edge to peak of an extracellular potential
DEFAULT_MAX_ISI_S = 1.0  # [s] assumption; below 1 Hz is far under the I3 threshold of 5 Hz (paper §2.6)
# [Hz] traces sampled more slowly are interpolated (band-limited) to at least this rate before detection:
# 10 samples per ms resolve the ~0.3 ms wide peak of a ~1 ms extracellular potential
ANALYSIS_RATE_HZ = 10_000.0
# [Hz] the lowest ENG rate accepted.  Measured (docs/recordings.md, "Sampling rate"): synthetic bites
# (seeds 1-5) resampled to 4, 5, 10, 20 kHz give the same large-unit spikes and I1/I3 peak frequency
# as at 10 kHz; at 3 kHz up to 4 of ~37 large spikes are lost, at 2.5 kHz a third, at 1 kHz most: the
# recording's anti-alias filter (below fs/2) removes most of a ~1 ms potential's energy, and its height
# relative to the noise, which sorts it, is no longer the unit's.
MIN_ENG_RATE_HZ = 4_000.0


def noise_sd(trace: np.ndarray) -> float:
    """Robust noise standard deviation ``median(|x - median(x)|) / 0.6745``.

    Parameters
    ----------
    trace : array of float
        Samples [V].

    Returns
    -------
    float
        Noise SD estimate [V].

    Examples
    --------
    >>> round(noise_sd(np.random.default_rng(0).normal(0.0, 2.0, 100_000)), 1)
    2.0
    """
    x = np.asarray(trace, dtype=float)
    return float(np.median(np.abs(x - np.median(x))) / MAD_TO_SD)  # Quiroga et al. 2004 Eq. 3.1


@dataclass(frozen=True)
class SpikeDetection:
    """Detected and sorted spikes of one trace.

    Attributes
    ----------
    index : array of int
        Sample of the trace nearest to each spike's peak [-].
    time_s : array of float
        Peak times, to a fraction of a sample below :data:`ANALYSIS_RATE_HZ` [s].
    amplitude : array of float
        Signed peak value, median removed [V].
    label : array of str
        Class of each spike (a window name) or ``""`` if no window holds it.
    sampling_rate_hz : float
        Sampling rate of the trace [Hz].
    noise_sd : float
        Robust noise SD [V].
    threshold : float
        Detection threshold on ``|x|`` [V].
    windows : dict of str to (float, float)
        The windows used, resolved to the trace's unit [V].
    """

    index: np.ndarray
    time_s: np.ndarray
    amplitude: np.ndarray
    label: np.ndarray
    sampling_rate_hz: float
    noise_sd: float
    threshold: float
    windows: dict = field(default_factory=dict)

    def times_of(self, classes: Sequence[str]) -> dict[str, np.ndarray]:
        """Spike times of each class in ``classes`` [s].

        Parameters
        ----------
        classes : sequence of str
            Class names (keys of :attr:`windows`, or ``""`` for the unsorted spikes).

        Returns
        -------
        dict of str to numpy.ndarray
            Spike times [s] per class, increasing.
        """
        return {c: self.time_s[self.label == c] for c in classes}

    def counts(self) -> dict[str, int]:
        """Number of spikes per class (``""`` = outside every window).

        Returns
        -------
        dict of str to int
            Spike count per window name, and ``""`` for the spikes outside every window.
        """
        names = list(self.windows) + [""]
        return {c: int(np.sum(self.label == c)) for c in names}


def _upsampling_factor(sampling_rate_hz: float) -> int:
    """Integer factor that brings ``sampling_rate_hz`` to at least :data:`ANALYSIS_RATE_HZ` [-]."""
    return max(1, int(np.ceil(ANALYSIS_RATE_HZ / sampling_rate_hz - 1e-9)))


def _detect(
    trace: np.ndarray,
    sampling_rate_hz: float,
    threshold_sd: float,
    refractory_s: float,
    peak_search_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """Peak times [s], peak samples of the trace [-], amplitudes [V], threshold [V], noise SD [V]."""
    if threshold_sd <= 0:
        raise InputError(f"spike threshold must be > 0 noise SDs, got {threshold_sd:g}")
    if not sampling_rate_hz >= MIN_ENG_RATE_HZ:
        raise InputError(
            f"ENG sampled at {sampling_rate_hz:g} Hz: spike detection needs at least {MIN_ENG_RATE_HZ:g} Hz "
            f"(extracellular potentials last about 1 ms)"
        )
    x = np.asarray(trace, dtype=float)
    x = x - np.median(x)
    factor = _upsampling_factor(sampling_rate_hz)
    if factor > 1:
        from scipy.signal import resample_poly

        # band-limited interpolation: the trace as the continuous signal the (anti-aliased)
        # recording samples, so a peak that falls between samples is found at its height
        x = resample_poly(x, factor, 1)
    rate = sampling_rate_hz * factor
    sigma = noise_sd(x)
    threshold = threshold_sd * sigma
    mag = np.abs(x)
    above = mag > threshold
    onsets = np.flatnonzero(above & ~np.concatenate(([False], above[:-1])))
    # windows in seconds, made whole samples by rounding up (the window always covers its duration)
    search = int(np.ceil(peak_search_s * rate - 1e-9)) + 1  # the crossing sample and those within peak_search_s
    dead = max(1, int(np.ceil(refractory_s * rate - 1e-9)))
    peaks = []
    next_allowed = -1
    for onset in onsets:
        if onset < next_allowed:
            continue
        stop = min(x.size, onset + search)
        peak = onset + int(np.argmax(mag[onset:stop]))
        peaks.append(peak)
        next_allowed = peak + dead
    index_fine = np.asarray(peaks, dtype=int)
    offset, amplitude = _parabolic_peak(x, index_fine)
    time_s = (index_fine + offset) / rate
    index = np.clip(np.rint(time_s * sampling_rate_hz).astype(int), 0, max(0, np.asarray(trace).size - 1))
    return time_s, index, amplitude, float(threshold), sigma


def _parabolic_peak(x: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offset [samples] and value [V] of the vertex of the parabola through each peak and its neighbours.

    On a trace sampled at :data:`ANALYSIS_RATE_HZ` or faster the parabola is close to the
    (band-limited) signal, so the peak's height and time no longer depend on where the
    samples fell (at 10 kHz a 0.15 ms-wide phase read off its nearest sample can be 5 % low).
    """
    amplitude = x[index].astype(float)
    offset = np.zeros(index.size)
    inner = (index > 0) & (index < x.size - 1)
    if not inner.any():
        return offset, amplitude
    k = index[inner]
    y0, y1, y2 = x[k - 1], x[k], x[k + 1]
    curvature = y0 - 2.0 * y1 + y2
    ok = curvature * np.sign(y1) < 0  # a true extremum of the peak's polarity
    d = np.where(ok, 0.5 * (y0 - y2) / np.where(ok, curvature, 1.0), 0.0)
    d = np.clip(d, -0.5, 0.5)
    offset[inner] = d
    amplitude[inner] = y1 - 0.25 * (y0 - y2) * d
    return offset, amplitude


def detect_spikes(
    trace: np.ndarray,
    sampling_rate_hz: float,
    *,
    threshold_sd: float = DEFAULT_THRESHOLD_SD,
    refractory_s: float = DEFAULT_REFRACTORY_S,
    peak_search_s: float = DEFAULT_PEAK_SEARCH_S,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Threshold detection of extracellular spikes of either polarity.

    Every duration is in seconds and turned into samples at the trace's rate, so
    the result does not depend on the sampling rate.  A trace sampled below
    :data:`ANALYSIS_RATE_HZ` is first interpolated band-limited (polyphase,
    :func:`scipy.signal.resample_poly`) to at least that rate: a ~1 ms potential
    sampled at 1 kHz has its peak between samples, and its height (which sorts it)
    would otherwise depend on where the samples fell.  Below
    :data:`MIN_ENG_RATE_HZ` detection is refused (:class:`InputError`).

    Parameters
    ----------
    trace : array of float
        ENG samples [V].
    sampling_rate_hz : float
        Sampling rate [Hz].
    threshold_sd : float
        Threshold in multiples of the robust noise SD [-].
    refractory_s : float
        Dead time after each accepted peak [s].
    peak_search_s : float
        Search window for the peak after a threshold crossing [s].

    Returns
    -------
    index : array of int
        Sample of ``trace`` nearest to each spike's peak [-].
    amplitude : array of float
        Signed peak value, median removed [V].
    threshold : float
        Threshold used [V].
    sigma : float
        Robust noise SD [V].

    Examples
    --------
    >>> x = np.zeros(100); x[::2] = 1e-6; x[::4] = -1e-6   # noise of SD ~1 uV
    >>> x[30] = 50e-6; x[70] = -80e-6
    >>> idx, amp, thr, sd = detect_spikes(x, 10_000.0)
    >>> idx.tolist(), (amp * 1e6).round(1).tolist()
    ([30, 70], [50.0, -80.0])
    """
    _, index, amplitude, threshold, sigma = _detect(trace, sampling_rate_hz, threshold_sd, refractory_s, peak_search_s)
    return index, amplitude, threshold, sigma


def resolve_windows(
    windows: Mapping[str, tuple[float, float]] | None, unit: str, sigma: float
) -> dict[str, tuple[float, float]]:
    """Windows in the trace's unit [V] from windows in ``unit`` ("sd" or "V").

    ``None`` gives :data:`DEFAULT_WINDOWS_SD`.  Negative windows (troughs, as
    neurotic allows) are turned into windows on ``|amplitude|``.

    Parameters
    ----------
    windows : mapping of str to (float, float), optional
        Amplitude windows (low, high) by class name, in ``unit``.
    unit : {"sd", "V"}
        Unit of ``windows``: multiples of the noise SD, or volts.
    sigma : float
        Robust noise SD of the trace [V].

    Returns
    -------
    dict of str to (float, float)
        Windows on ``|amplitude|`` [V], 0 <= low < high.

    Raises
    ------
    InputError
        For another unit, a window that is not two numbers, or low >= high.

    Examples
    --------
    >>> resolve_windows({"a": (2.0, 4.0)}, "sd", 1e-6)
    {'a': (2e-06, 4e-06)}
    >>> resolve_windows({"a": (-8e-5, -5e-5)}, "V", 1e-6)
    {'a': (5e-05, 8e-05)}
    """
    if windows is None:
        windows, unit = DEFAULT_WINDOWS_SD, "sd"
    if unit not in ("sd", "V"):
        raise InputError(f"amplitude window unit must be 'sd' or 'V', got {unit!r}")
    factor = sigma if unit == "sd" else 1.0
    out = {}
    for name, bounds in windows.items():
        try:
            low, high = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise InputError(f"amplitude window {name!r}: need [low, high], got {bounds!r}") from None
        if low < 0 and high <= 0:
            low, high = -high, -low
        if low < 0 or not high > low:
            raise InputError(
                f"amplitude window {name!r}: need 0 <= low < high (or both negative), got [{low:g}, {high:g}]"
            )
        out[str(name)] = (low * factor, high * factor)
    return out


def sort_spikes(amplitude: np.ndarray, windows: Mapping[str, tuple[float, float]]) -> np.ndarray:
    """Class of each spike: the first window with ``low <= |amplitude| < high``.

    Parameters
    ----------
    amplitude : array of float
        Signed peak amplitudes [V].
    windows : dict of str to (float, float)
        Amplitude windows in the same unit [V].

    Returns
    -------
    array of str
        Window name per spike, ``""`` where no window holds it.

    Examples
    --------
    >>> sort_spikes(np.array([1.0, -3.0, 9.0]), {"small": (0.5, 2), "large": (2, 5)}).tolist()
    ['small', 'large', '']
    """
    mag = np.abs(np.asarray(amplitude, dtype=float))
    width = max([len(n) for n in windows] + [1])
    label = np.full(mag.shape, "", dtype=f"<U{width}")
    unset = np.ones(mag.shape, dtype=bool)
    for name, (low, high) in windows.items():
        hit = unset & (mag >= low) & (mag < high)
        label[hit] = name
        unset &= ~hit
    return label


def detect_and_sort(
    trace: np.ndarray,
    sampling_rate_hz: float,
    *,
    windows: Mapping[str, tuple[float, float]] | None = None,
    windows_unit: str = "sd",
    threshold_sd: float = DEFAULT_THRESHOLD_SD,
    refractory_s: float = DEFAULT_REFRACTORY_S,
    peak_search_s: float = DEFAULT_PEAK_SEARCH_S,
) -> SpikeDetection:
    """:func:`detect_spikes` then :func:`sort_spikes`; see those for parameters.

    ``windows_unit`` is ``"sd"`` (multiples of the noise SD) or ``"V"``.

    Parameters
    ----------
    trace : numpy.ndarray
        ENG samples [V], shape (n,).
    sampling_rate_hz : float
        Sampling rate [Hz].
    windows : mapping of str to (float, float), optional
        Amplitude windows by class name; :data:`DEFAULT_WINDOWS_SD` when None.
    windows_unit : {"sd", "V"}
        Unit of ``windows``.
    threshold_sd : float
        Threshold in multiples of the robust noise SD [-].
    refractory_s : float
        Dead time after each accepted peak [s].
    peak_search_s : float
        Search window for the peak after a threshold crossing [s].

    Returns
    -------
    SpikeDetection
        The spikes (sample, time [s], amplitude [V], class) and the detection's noise SD,
        threshold and windows [V].
    """
    time_s, index, amplitude, threshold, sigma = _detect(trace, sampling_rate_hz, threshold_sd, refractory_s, peak_search_s)
    resolved = resolve_windows(windows, windows_unit, sigma)
    return SpikeDetection(
        index=index,
        time_s=time_s,
        amplitude=amplitude,
        label=sort_spikes(amplitude, resolved),
        sampling_rate_hz=float(sampling_rate_hz),
        noise_sd=sigma,
        threshold=threshold,
        windows=resolved,
    )


def isi_frequency(
    spike_times_s: Mapping[str, np.ndarray] | np.ndarray,
    *,
    max_isi_s: float = DEFAULT_MAX_ISI_S,
) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant rate from inter-spike intervals (paper §2.8).

    Parameters
    ----------
    spike_times_s : array of float, or dict of str to array of float
        Spike times of one class, or of several classes [s].
    max_isi_s : float
        Longer intervals count as silence [s].

    Returns
    -------
    time_s : array of float
        Breakpoints; the rate holds from each until the next [s].  Starts at 0.
    rate_hz : array of float
        At each time the largest ``1/ISI`` over the classes' intervals that
        cover it, 0 where none does [Hz].

    Examples
    --------
    Spikes every 0.1 s, then every 0.05 s, then a 2 s gap:

    >>> t, r = isi_frequency(np.array([1.0, 1.1, 1.2, 1.25, 1.3, 3.3, 3.4]))
    >>> t.tolist()
    [0.0, 1.0, 1.2, 1.3, 3.3, 3.4]
    >>> np.round(r, 9).tolist()
    [0.0, 10.0, 20.0, 0.0, 10.0, 0.0]
    """
    if not max_isi_s > 0:
        raise InputError(f"maximum inter-spike interval must be > 0 s, got {max_isi_s:g}")
    if not isinstance(spike_times_s, Mapping):
        spike_times_s = {"": spike_times_s}
    trains = [np.sort(np.asarray(t, dtype=float)) for t in spike_times_s.values()]
    breaks = np.unique(np.concatenate([[0.0]] + trains))
    rate = np.zeros_like(breaks)
    for t in trains:
        if t.size < 2:
            continue
        isi = np.diff(t)
        r = np.where(isi <= max_isi_s, 1.0 / isi, 0.0)  # paper §2.8 "reciprocal of each interspike interval"
        k = np.searchsorted(t, breaks, side="right") - 1  # interval [t_k, t_k+1) holding each breakpoint
        inside = (k >= 0) & (k < isi.size)
        here = np.zeros_like(breaks)
        here[inside] = r[k[inside]]
        rate = np.maximum(rate, here)  # paper §2.8 "the largest reciprocal"
    # drop breakpoints that do not change the rate (to rounding: equal ISIs differ by ~1e-15 in floats)
    keep = np.concatenate(([True], ~np.isclose(rate[1:], rate[:-1], rtol=1e-9, atol=0.0)))
    return breaks[keep], rate[keep]
