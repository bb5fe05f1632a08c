"""``buccalmass convert``: an I2 EMG + BN2 ENG recording as a stimulus CSV (paper §2.8)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import check_out

__all__ = ["run"]


def run(
    recording: Path,
    emg: str,
    eng: str,
    out: Path,
    classes: Optional[List[str]],
    windows: Optional[Path],
    dataset: Optional[str],
    threshold_sd: float,
    max_isi: float,
    emg_scale: float,
    emg_smoothing: float,
    bin_s: float,
    plot: Optional[Path],
) -> None:
    """Check the outputs, convert ``recording`` into ``out`` (and the spike plot), print the peaks.

    Parameters
    ----------
    recording : Path
        The recording: CSV (``time_s`` + channels) or a Neo format.
    emg : str
        I2 EMG channel (name or index).
    eng : str
        BN2 ENG channel (name or index).
    out : Path
        Stimulus CSV to write.
    classes : list of str or None
        ENG amplitude classes driving I1/I3; ``None``: ``large``.
    windows : Path or None
        neurotic metadata YAML with ``amplitude_discriminators``.
    dataset : str or None
        Dataset key in ``windows``.
    threshold_sd : float
        Spike threshold [noise SD].
    max_isi : float
        Longer interspike intervals are silence [s].
    emg_scale : float
        I2 EMG scaling [Hz/mV].
    emg_smoothing : float
        EMG moving-average window [s].
    bin_s : float
        Output time bin [s].
    plot : Path or None
        PNG of the ENG with the sorted spikes, written as well (both or neither).
    """
    from ..recordings.convert import convert_file

    check_out(out, (".csv",), inputs=(recording, windows))
    if plot is not None:
        check_out(plot, (".png",), "--plot", inputs=(recording, windows, out))
    from ..provenance import provenance

    diag = convert_file(
        recording, out, emg, eng, provenance=provenance(),
        eng_classes=tuple(classes) if classes else ("large",),
        windows_yaml=windows, windows_dataset=dataset, threshold_sd=threshold_sd, max_isi_s=max_isi,
        emg_scale_hz_per_mv=emg_scale, emg_smoothing_s=emg_smoothing, bin_s=bin_s,
    )
    if plot is not None:
        _plot(recording, emg, eng, out, plot, diag)
    counts = ", ".join(f"{k or 'unsorted'} {v}" for k, v in diag.spike_counts.items())
    typer.echo(f"{out}: I2 up to {diag.i2_peak_hz:.1f} Hz, I1/I3 up to {diag.i1i3_peak_hz:.1f} Hz; spikes: {counts}")


def _plot(recording: Path, emg: str, eng: str, out: Path, plot: Path, diag) -> None:
    """The spike-sorting PNG; on any failure the stimulus CSV and its sidecar are removed too."""
    from ..io import atomic_path, sidecar_path
    from ..io import write_png
    from ..plotting.spikes import plot_spike_sorting
    from ..recordings.readers import read_recording

    try:
        rec = read_recording(recording, emg=emg, eng=eng)
        fig = plot_spike_sorting(rec.channels[diag.eng_channel], diag.detection, title=str(recording))
        with atomic_path(plot) as tmp:
            write_png(fig, tmp, 120)
    except BaseException:
        out.unlink(missing_ok=True)  # all or nothing
        sidecar_path(out).unlink(missing_ok=True)
        raise
