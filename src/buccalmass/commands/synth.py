"""``buccalmass synth``: a synthetic I2 EMG + BN2 ENG recording of a bite or a swallow."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import InputError
from .common import check_out

__all__ = ["run"]


def run(behaviour: str, seed: int, out: Path, truth: Optional[Path]) -> None:
    """Check the inputs, write the recording (and its ground truth), print the channels.

    Parameters
    ----------
    behaviour : str
        ``"bite"`` or ``"swallow"``.
    seed : int
        Random seed (reproducible), >= 0.
    out : Path
        Recording to write: ``.csv`` or ``.mat``.
    truth : Path or None
        JSON file for the ground truth.
    """
    from ..recordings.synth import EMG_CHANNEL, ENG_CHANNEL, synth_file

    if seed < 0:
        raise InputError(f"--seed {seed}: must be a whole number >= 0")
    check_out(out, (".csv", ".mat"))
    if truth is not None:
        check_out(truth, (".json",), "--truth", inputs=(out,))
    from ..provenance import provenance

    synth_file(behaviour, seed, out, truth_path=truth, provenance=provenance())
    typer.echo(f"{out}: synthetic {behaviour} (seed {seed}); channels {EMG_CHANNEL}, {ENG_CHANNEL}")
