"""Recording → :class:`~buccalmass.stimulus.Stimulus` (paper §2.8).

I2 frequency from the I2 EMG (:func:`~buccalmass.recordings.emg.emg_to_frequency`),
I1/I3 frequency from the chosen amplitude classes of the BN2 ENG
(:func:`~buccalmass.recordings.eng.isi_frequency`); both are piecewise constant
and are merged onto the union of their breakpoints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..stimulus import Stimulus
from . import emg as _emg
from . import eng as _eng
from .readers import Recording, check_channel, read_amplitude_windows, read_recording

__all__ = ["ConversionDiagnostics", "recording_to_stimulus", "convert_file"]


@dataclass(frozen=True)
class ConversionDiagnostics:
    """What the conversion found, for reports and plots.

    Attributes
    ----------
    emg_channel, eng_channel : str
        Channels used.
    eng_classes : tuple of str
        Classes that drive I1/I3.
    detection : SpikeDetection
        All detected spikes with their classes.
    spike_counts : dict of str to int
        Spikes per class (``""``: outside every window).
    i2_peak_hz, i1i3_peak_hz : float
        Largest frequencies in the stimulus [Hz].
    first_drive_spike_s : float
        Time of the first spike of the driving classes (onset of I1/I3 input) [s].
    """

    emg_channel: str
    eng_channel: str
    eng_classes: tuple
    detection: _eng.SpikeDetection
    spike_counts: dict
    i2_peak_hz: float
    i1i3_peak_hz: float
    first_drive_spike_s: float


def _step_values(breaks: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    k = np.searchsorted(breaks, at, side="right") - 1
    return np.where(k >= 0, values[np.clip(k, 0, None)], 0.0)


def recording_to_stimulus(
    recording: Recording,
    emg_channel: str | int,
    eng_channel: str | int,
    *,
    eng_classes: Sequence[str] = ("large",),
    windows: Mapping[str, tuple[float, float]] | None = None,
    windows_unit: str = "sd",
    threshold_sd: float = _eng.DEFAULT_THRESHOLD_SD,
    refractory_s: float = _eng.DEFAULT_REFRACTORY_S,
    max_isi_s: float = _eng.DEFAULT_MAX_ISI_S,
    emg_scale_hz_per_mv: float = _emg.EMG_SCALE_HZ_PER_MV,
    emg_smoothing_s: float = _emg.DEFAULT_SMOOTHING_S,
    bin_s: float = _emg.DEFAULT_BIN_S,
) -> tuple[Stimulus, ConversionDiagnostics]:
    """Convert an I2 EMG + BN2 ENG recording to stimulation frequencies.

    Parameters
    ----------
    recording : Recording
        The recording (voltages [V]).
    emg_channel, eng_channel : str or int
        I2 EMG and BN2 ENG channels (name or 0-based index).
    eng_classes : sequence of str
        Amplitude classes whose spikes drive I1/I3 (default the large units,
        whose onset the paper's Fig. 6 marks).
    windows : dict of str to (float, float), optional
        Amplitude windows; default :data:`~buccalmass.recordings.eng.DEFAULT_WINDOWS_SD`.
    windows_unit : {"sd", "V"}
        Unit of ``windows``: noise SDs or volts.
    threshold_sd, refractory_s : float
        Spike detection threshold [noise SD] and dead time [s].
    max_isi_s : float
        Longer inter-spike intervals count as silence [s].
    emg_scale_hz_per_mv, emg_smoothing_s, bin_s : float
        EMG scaling [Hz/mV], smoothing window [s] and output bin [s].

    Returns
    -------
    stimulus : Stimulus
        ``time_s, i2_hz, i1i3_hz``, time 0 = the recording's first sample.
    diagnostics : ConversionDiagnostics
    """
    where = recording.source
    emg_name = check_channel(recording, emg_channel, role="EMG")
    eng_name = check_channel(recording, eng_channel, role="ENG")
    fs = recording.sampling_rate_hz
    if not fs >= _eng.MIN_ENG_RATE_HZ:
        raise InputError(
            f"{where}: sampled at {fs:g} Hz; BN2 spike detection needs at least {_eng.MIN_ENG_RATE_HZ:g} Hz "
            f"(spikes last about 1 ms): use a recording sampled at {_eng.MIN_ENG_RATE_HZ / 1e3:g} kHz or faster"
        )
    detection = _eng.detect_and_sort(
        recording.channels[eng_name], fs, windows=windows, windows_unit=windows_unit,
        threshold_sd=threshold_sd, refractory_s=refractory_s,
    )
    classes = tuple(eng_classes)
    unknown = [c for c in classes if c not in detection.windows]
    if not classes or unknown:
        raise InputError(
            f"{where}: ENG class {unknown[0] if unknown else '(none)'!r} is not an amplitude window "
            f"(windows: {', '.join(detection.windows)})"
        )
    drive = detection.times_of(classes)
    n_drive = sum(t.size for t in drive.values())
    if max(t.size for t in drive.values()) < 2:
        raise InputError(
            f"{where}: ENG channel {eng_name!r} has {n_drive} spikes in class(es) {', '.join(classes)} "
            f"over {recording.duration_s:.3g} s; need 2 in one class for an interspike interval "
            f"(check the windows and threshold)"
        )
    eng_t, eng_hz = _eng.isi_frequency(drive, max_isi_s=max_isi_s)
    emg_t, emg_hz = _emg.emg_to_frequency(
        recording.channels[emg_name], fs, scale_hz_per_mv=emg_scale_hz_per_mv,
        smoothing_s=emg_smoothing_s, bin_s=bin_s,
    )
    times = np.unique(np.concatenate([emg_t, eng_t[eng_t < recording.duration_s], [recording.duration_s]]))
    i2 = _step_values(emg_t, emg_hz, times)
    i1i3 = _step_values(eng_t, eng_hz, times)
    i2[-1] = i1i3[-1] = 0.0  # the recording ends: no input after its last sample
    stimulus = Stimulus(times, i2, i1i3)
    first = min(float(t[0]) for t in drive.values() if t.size)
    diagnostics = ConversionDiagnostics(
        emg_channel=emg_name,
        eng_channel=eng_name,
        eng_classes=classes,
        detection=detection,
        spike_counts=detection.counts(),
        i2_peak_hz=float(i2.max()),
        i1i3_peak_hz=float(i1i3.max()),
        first_drive_spike_s=first,
    )
    return stimulus, diagnostics


def convert_file(
    recording_path: str | Path,
    out_path: str | Path,
    emg: str | int,
    eng: str | int,
    *,
    eng_classes: Sequence[str] = ("large",),
    windows_yaml: str | Path | None = None,
    windows_dataset: str | None = None,
    threshold_sd: float = _eng.DEFAULT_THRESHOLD_SD,
    max_isi_s: float = _eng.DEFAULT_MAX_ISI_S,
    emg_scale_hz_per_mv: float = _emg.EMG_SCALE_HZ_PER_MV,
    emg_smoothing_s: float = _emg.DEFAULT_SMOOTHING_S,
    bin_s: float = _emg.DEFAULT_BIN_S,
    provenance: dict | None = None,
) -> ConversionDiagnostics:
    """Read ``recording_path``, convert it and write the stimulus CSV ``out_path`` atomically.

    ``windows_yaml`` (a neurotic metadata file) supplies the amplitude windows
    [its units → V] of the ENG channel; without it the default windows in noise
    SDs are used.  ``provenance`` goes beside the CSV (``<out>.provenance.json``).
    Nothing is written if any step fails.

    Parameters
    ----------
    recording_path : str or pathlib.Path
        The recording (CSV, or any format Neo reads; :func:`read_recording`).
    out_path : str or pathlib.Path
        The stimulus CSV to write (``time_s,i2_hz,i1i3_hz``).
    emg, eng : str or int
        I2 EMG and BN2 ENG channels (name or 0-based index).
    eng_classes : sequence of str
        Amplitude classes whose spikes drive I1/I3.
    windows_yaml : str or pathlib.Path, optional
        A neurotic metadata file with the ENG channel's amplitude windows.
    windows_dataset : str, optional
        Which top-level data set of ``windows_yaml`` to use; required if several have
        discriminators.
    threshold_sd : float
        Spike detection threshold [noise SD].
    max_isi_s : float
        Longer inter-spike intervals count as silence [s].
    emg_scale_hz_per_mv, emg_smoothing_s, bin_s : float
        EMG scaling [Hz/mV], smoothing window [s] and output bin [s].
    provenance : dict, optional
        Provenance record for the sidecar; no sidecar when None.

    Returns
    -------
    ConversionDiagnostics
        What the conversion found (:func:`recording_to_stimulus`).
    """
    recording = read_recording(recording_path, emg=emg, eng=eng)
    windows, unit = None, "sd"
    if windows_yaml is not None:
        windows = read_amplitude_windows(windows_yaml, dataset=windows_dataset,
                                         channel=recording.channel_name(eng))
        unit = "V"
    stimulus, diagnostics = recording_to_stimulus(
        recording, emg, eng, eng_classes=eng_classes, windows=windows, windows_unit=unit,
        threshold_sd=threshold_sd, max_isi_s=max_isi_s, emg_scale_hz_per_mv=emg_scale_hz_per_mv,
        emg_smoothing_s=emg_smoothing_s, bin_s=bin_s,
    )
    stimulus.write_csv(out_path, provenance=provenance)
    return diagnostics
