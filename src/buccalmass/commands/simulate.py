"""``buccalmass simulate``: a run from stimulation frequencies, a recording, or a closed-loop
controller, written as CSV or NetCDF with its provenance."""

from __future__ import annotations

import math
from pathlib import Path
from typing import List, Optional

import typer

from ..errors import InputError
from .common import check_out, compile_notice, parameters

__all__ = ["check_run_size", "run", "run_line"]


def run(
    out: Path,
    stimulus: Optional[Path],
    pulses: Optional[str],
    recording: Optional[Path],
    emg: Optional[str],
    eng: Optional[str],
    duration: Optional[float],
    set_values: Optional[List[str]],
    params_file: Optional[Path],
    quasi_static: bool,
    output_interval: float,
    rtol: float,
    controller: Optional[str],
    load: Optional[str],
    max_memory: str,
) -> None:
    """Check every input, simulate, write ``out`` and print the summary line.

    Parameters
    ----------
    out : Path
        Output file, ``.csv`` or ``.nc``.
    stimulus : Path or None
        Stimulus CSV (``time_s,i2_hz,i1i3_hz``).
    pulses : str or None
        Inline square pulses (``MUSCLE=HZ@START-END``, [Hz], [s]).
    recording : Path or None
        EMG/ENG recording (CSV or a Neo format).
    emg : str or None
        I2 EMG channel of ``recording`` (name or index).
    eng : str or None
        BN2 ENG channel of ``recording`` (name or index).
    duration : float or None
        Length of the run [s]; ``None``: the stimulus's.
    set_values : list of str or None
        ``--set NAME=VALUE`` texts [SI units].
    params_file : Path or None
        ``--params`` file of overrides.
    quasi_static : bool
        The massless form (compiled engine) instead of the full inertial form.
    output_interval : float
        Output sample spacing [s].
    rtol : float
        Relative tolerance of the integration [-].
    controller : str or None
        Closed loop: a built-in controller's name or a TOML file.
    load : str or None
        External load of the closed loop: a built-in name or a TOML file.
    max_memory : str
        Memory budget of the output (e.g. ``"4GB"``).
    """
    from ..budget import parse_memory
    from ..io import write_run
    from ..progress import progress_bar
    from ..solve import SaveAt, Tolerances
    from ..solve import simulate as run_simulation

    try:
        tolerances = Tolerances(rtol)
    except InputError as exc:
        raise InputError(f"--rtol: {exc}") from None
    try:
        save = SaveAt(dt=output_interval)
    except InputError as exc:
        raise InputError(f"--dt: {exc}") from None

    budget = parse_memory(max_memory)
    check_out(out, (".csv", ".nc"), inputs=(stimulus, recording, params_file, controller, load))
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {duration!r}")
    given = [name for name, v in (("--stimulus", stimulus), ("--pulses", pulses), ("--recording", recording)) if v is not None]
    if controller is not None or load is not None:
        from ..control.cli import simulate_controller

        if controller is None or given:
            raise InputError("--controller replaces --stimulus/--pulses/--recording (and --load needs --controller)")
        if duration is not None:
            check_run_size(duration, output_interval, out, budget)
        typer.echo(simulate_controller(controller, load, duration, parameters(set_values, params_file), out, rtol, output_interval))
        return
    if len(given) != 1:
        raise InputError("give exactly one of --stimulus, --pulses, --recording")
    params = parameters(set_values, params_file)
    stim = _stimulus(stimulus, pulses, recording, emg, eng)
    form = "quasi-static" if quasi_static else "full"
    check_run_size(duration if duration is not None else stim.end_s, output_interval, out, budget)
    with compile_notice(), progress_bar("simulating") as progress:
        # a CSV is written from the run's arrays: no xarray (nor pandas) imported for it
        ds = run_simulation(stim, params, form=form, tolerances=tolerances, save=save, duration=duration, progress=progress,
                            output="arrays" if out.suffix.lower() == ".csv" else "dataset")
    from ..provenance import provenance

    write_run(ds, out, provenance(params))
    typer.echo(run_line(out, ds, form))


def _stimulus(stimulus: Optional[Path], pulses: Optional[str], recording: Optional[Path], emg: Optional[str], eng: Optional[str]):
    """The run's stimulus from the one of ``--stimulus``, ``--pulses``, ``--recording`` given."""
    if stimulus is not None:
        from ..stimulus import read_stimulus_csv

        return read_stimulus_csv(stimulus)
    if pulses is not None:
        from ..stimulus import parse_pulses

        try:
            return parse_pulses(pulses)
        except InputError as exc:
            raise InputError(f"--pulses {str(exc).removeprefix('pulses: ')}") from None
    if emg is None or eng is None:
        raise InputError("--recording needs --emg CHANNEL and --eng CHANNEL")
    from ..recordings.convert import recording_to_stimulus
    from ..recordings.readers import read_recording

    rec = read_recording(recording, emg=emg, eng=eng)
    stim, _ = recording_to_stimulus(rec, emg, eng)
    return stim


def check_run_size(duration_s: float, dt_s: float, out: Path, budget_bytes: int) -> None:
    """Before any work: the output of ``duration_s`` every ``dt_s`` fits ``--max-memory``
    and is fine enough for the summary read from its samples (:mod:`buccalmass.budget`).

    Parameters
    ----------
    duration_s : float
        Length of the run [s]; 0 or less: nothing to check (the engine names the problem).
    dt_s : float
        Output sample spacing [s].
    out : Path
        The output file (its suffix sets the bytes per sample).
    budget_bytes : int
        The memory budget [B].
    """
    from ..budget import check_output_memory, check_summary_grid

    if duration_s <= 0:
        return  # no length: the engine's own message ("give a duration")
    check_output_memory(duration_s, dt_s, out.suffix, budget_bytes, what=f"the {out.suffix} output")
    check_summary_grid(duration_s, dt_s)


def run_line(out: Path, ds, form: str | None = None) -> str:
    """The summary line of ``simulate``, with a warning where the two forms part.

    Parameters
    ----------
    out : Path
        The file written.
    ds : xarray.Dataset or dict
        The run's Dataset or its arrays (``simulate(..., output="arrays")``).
    form : str or None
        ``"full"`` or ``"quasi-static"``; ``None``: the Dataset's ``form`` attribute.

    Returns
    -------
    str
        The line: samples, form, peak protraction [BML] and its time [s].
    """
    from ..checks import FORM_DIFFERENCE_NOTICE_BML

    value = lambda name: float(ds[name].item() if hasattr(ds[name], "item") else ds[name])
    line = (
        f"{out}: {ds['time'].size} samples, {form or ds.attrs['form']} form, "
        f"peak protraction {value('peak_protraction_bml'):.4f} BML at {value('peak_time_s'):.3f} s"
    )
    diff = value("form_difference_bml")
    if diff > FORM_DIFFERENCE_NOTICE_BML:
        line += (
            f"; warning: the quasi-static form differs by up to {diff:.3g} BML (more than {FORM_DIFFERENCE_NOTICE_BML:g} "
            f"from t = {value('form_difference_time_s'):.3f} s; both integrated accurately: the forms part, e.g. near the unstable equilibrium)"
        )
    return line
