"""``buccalmass animate``: a movie (MP4 or GIF) of a run, the cut-through beside its trace."""

from __future__ import annotations

import math
import signal
from pathlib import Path
from typing import List, Optional

import typer

from .common import check_out, compile_notice, parameters
from ..errors import InputError


def _terminate(signum, frame):  # SIGTERM: unwind (the atomic output removes its temporary file), exit 143
    raise SystemExit(143)


def run(
    run_file: Optional[Path],
    out: Path,
    stimulus: Optional[Path],
    pulses: Optional[str],
    duration: Optional[float],
    fps: float,
    speed: float,
    dpi: int,
    set_values: Optional[List[str]],
    params_file: Optional[Path],
    max_memory: str,
) -> None:
    """Check every input (the movie's size before simulating), simulate if asked, write the movie.

    Parameters
    ----------
    run_file : Path or None
        A run written by ``buccalmass simulate`` (``.nc`` or ``.csv``).
    out : Path
        Movie to write: ``.mp4`` or ``.gif``.
    stimulus : Path or None
        Stimulus CSV to simulate first.
    pulses : str or None
        Inline square pulses to simulate first.
    duration : float or None
        Length of the simulated run [s]; ``None``: the stimulus's.
    fps : float
        Movie frames per second [1/s].
    speed : float
        Model seconds per movie second [-].
    dpi : int
        Resolution [dots per inch].
    set_values : list of str or None
        ``--set NAME=VALUE`` texts [SI units].
    params_file : Path or None
        ``--params`` file of overrides.
    max_memory : str
        Memory budget of the simulated run (e.g. ``"4GB"``).
    """
    from ..budget import check_output_memory, parse_memory
    from ..movie import MOVIE_SUFFIXES, SIMULATE_DT_S, check_dpi, frame_times, load_run, simulate_run, write_movie
    from ..progress import progress_bar

    budget = parse_memory(max_memory)
    given = [n for n, v in (("RUN", run_file), ("--stimulus", stimulus), ("--pulses", pulses)) if v is not None]
    if len(given) != 1:
        raise InputError("give exactly one of RUN (a .nc/.csv run), --stimulus STIM.csv, --pulses P")
    check_out(out, MOVIE_SUFFIXES, inputs=(run_file, stimulus, params_file))
    check_dpi(dpi)
    frame_times(0.0, 1.0, fps, speed)  # --fps and --speed are positive numbers
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {duration!r}")
    if run_file is not None and duration is not None:
        raise InputError("--duration applies to --stimulus/--pulses; a run file has its own length")
    if out.suffix.lower() == ".mp4":
        from ..movie import _mp4_encoder

        _mp4_encoder()  # fail before simulating if MP4 cannot be written
    params = parameters(set_values, params_file)
    stim = None
    if run_file is not None:
        run = load_run(run_file)
        t = run["time"].values
        frame_times(float(t[0]), float(t[-1] - t[0]), fps, speed)  # the movie's size, before any drawing
    else:
        if stimulus is not None:
            from ..stimulus import read_stimulus_csv

            stim = read_stimulus_csv(stimulus)
        else:
            from ..stimulus import parse_pulses

            try:
                stim = parse_pulses(pulses)
            except InputError as exc:
                raise InputError(f"--pulses {str(exc).removeprefix('pulses: ')}") from None
        length = duration if duration is not None else stim.end_s
        if length <= 0:
            raise InputError("the stimulus ends at 0 s (one row): give --duration")
        frame_times(0.0, length, fps, speed)  # the movie's size, before simulating
        check_output_memory(length, SIMULATE_DT_S, ".nc", budget, what="the simulated run (one sample per ms)")
        with compile_notice():
            run = simulate_run(stim, params, duration)
    # the title comes from the run alone, so a run file and its stimulus give the same movie
    import numpy as np

    k = int(np.argmax(run["x_bml"].values))
    title = f"peak {float(run['x_bml'][k]):.3f} BML at {float(run['time'][k]):.2f} s"
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        with compile_notice(), progress_bar("animating", delay_s=0.0) as progress:
            n = write_movie(run, params, out, fps=fps, speed=speed, dpi=dpi, title=title, progress=progress)
    finally:
        signal.signal(signal.SIGTERM, previous)
    t = run["time"].values
    typer.echo(f"{out}: {n} frames at {fps:g} fps ({t[-1] - t[0]:g} s of model time at speed {speed:g})")
