"""The ``buccalmass`` command line: the typer app, each command's options, and the entry point.

This module only wires: every command function here declares its options and hands them to
``buccalmass.commands.<name>.run``, which checks the input, calls the package and writes and
prints the output (imported when the command runs, so ``--help`` loads none of it).
:func:`main` turns every problem with what the user gave (files, values) and every run that
fails its self-checks into one line on standard error and exit code 2; nothing is written in
that case (all output is atomic).
"""

from __future__ import annotations

import importlib
import os
import sys
from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer

from .errors import BuccalmassError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    # plain help: rich markup would eat the units in brackets ("[s]", "[Hz/mV]") and show flags as "<bool>"
    rich_markup_mode=None,
    help="Kinetic model of the Aplysia buccal mass (Sutton et al. 2004, Biol Cybern 91:333).",
)

EXIT_USER_ERROR = 2


def _print_version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"buccalmass {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_print_version, help="Print the version and exit."),
) -> None:
    """Kinetic model of the Aplysia buccal mass (Sutton et al. 2004, Biol Cybern 91:333)."""


def _call(command: str, **options) -> None:
    """Run ``buccalmass.commands.<command>.run(**options)``; ``options`` are the command
    function's parameters (its ``locals()`` before anything else is bound)."""
    importlib.import_module(f".commands.{command}", __package__).run(**options)


class Behaviour(str, Enum):
    """The behaviours ``synth`` writes a recording of."""

    bite = "bite"
    swallow = "swallow"


@app.command()
def simulate(
    out: Path = typer.Option(..., "--out", help="Output file: .csv (full precision) or .nc (NetCDF)."),
    stimulus: Optional[Path] = typer.Option(
        None, "--stimulus", help="CSV with columns time_s,i2_hz,i1i3_hz; each row holds until the next."
    ),
    pulses: Optional[str] = typer.Option(
        None, "--pulses", help="Inline square pulses, e.g. 'i2=20@0-5;i1i3=20@3-8.5' (MUSCLE=HZ@START-END s)."
    ),
    recording: Optional[Path] = typer.Option(None, "--recording", help="EMG/ENG recording (CSV or a Neo format)."),
    emg: Optional[str] = typer.Option(None, "--emg", help="I2 EMG channel of --recording (name or index)."),
    eng: Optional[str] = typer.Option(None, "--eng", help="BN2 ENG channel of --recording (name or index)."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Length of the run [s]; default the stimulus's."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides."),
    quasi_static: bool = typer.Option(
        False, "--quasi-static", help="Massless form, integrated by the compiled engine (fast; default: the full inertial form)."
    ),
    output_interval: float = typer.Option(1e-3, "--dt", help="Output sample spacing [s]."),
    rtol: float = typer.Option(1e-7, "--rtol", help="Relative tolerance of the integration [-], 1e-12 to 1e-2."),
    controller: Optional[str] = typer.Option(
        None, "--controller", help="Closed loop: a built-in controller (reduced-bite, reduced-swallow, boolean-bite, boolean-swallow, boolean-reject) or a TOML file; quasi-static form; needs --duration."
    ),
    load: Optional[str] = typer.Option(None, "--load", help="External load with --controller: ramp, seaweed, seaweed-breakable, seaweed-latching or a TOML file."),
    max_memory: str = typer.Option("1GB", "--max-memory", help="Refuse a run whose output would need more memory than this (e.g. 4GB)."),
) -> None:
    """Simulate the model from stimulation frequencies, a recording, or a closed-loop controller.
    \f
    Parameters
    ----------
    out : Path
        ``--out``: Output file: .csv (full precision) or .nc (NetCDF).
    stimulus : Path or None
        ``--stimulus``: CSV with columns time_s,i2_hz,i1i3_hz; each row holds until the next.
    pulses : str or None
        ``--pulses``: Inline square pulses, e.g. 'i2=20@0-5;i1i3=20@3-8.5' (MUSCLE=HZ@START-END s).
    recording : Path or None
        ``--recording``: EMG/ENG recording (CSV or a Neo format).
    emg : str or None
        ``--emg``: I2 EMG channel of --recording (name or index).
    eng : str or None
        ``--eng``: BN2 ENG channel of --recording (name or index).
    duration : float or None
        ``--duration``: Length of the run [s]; default the stimulus's.
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    params_file : Path or None
        ``--params``: JSON/TOML file of parameter overrides.
    quasi_static : bool
        ``--quasi-static``: Massless form, integrated by the compiled engine (fast; default: the full inertial form).
    output_interval : float
        ``--dt``: Output sample spacing [s].
    rtol : float
        ``--rtol``: Relative tolerance of the integration [-], 1e-12 to 1e-2.
    controller : str or None
        ``--controller``: Closed loop: a built-in controller (reduced-bite, reduced-swallow, boolean-bite, boolean-swallow, boolean-reject) or a TOML file; quasi-static form; needs --duration.
    load : str or None
        ``--load``: External load with --controller: ramp, seaweed, seaweed-breakable, seaweed-latching or a TOML file.
    max_memory : str
        ``--max-memory``: Refuse a run whose output would need more memory than this (e.g. 4GB).
    """
    _call("simulate", **locals())


@app.command()
def params(
    as_json: bool = typer.Option(False, "--json", help="Print {name: {value, unit, source}} as JSON."),
    printed: bool = typer.Option(False, "--printed", help="Table 1 exactly as printed (misprints included)."),
) -> None:
    """Print every parameter with its value, unit and source (the names --set takes).
    \f
    Parameters
    ----------
    as_json : bool
        ``--json``.
    printed : bool
        ``--printed``.
    """
    _call("params", **locals())


@app.command()
def reproduce(
    out: Path = typer.Option(Path("reproduce-out"), "--out", help="Folder for figures, report.md, summary.json."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides."),
) -> None:
    """Reproduce the paper's analyses (Figs 4-7): figures, report.md, summary.json.
    \f
    Parameters
    ----------
    out : Path
        ``--out``: Folder for figures, report.md, summary.json.
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    params_file : Path or None
        ``--params``: JSON/TOML file of parameter overrides.
    """
    _call("reproduce", **locals())


@app.command()
def validate(
    out: Path = typer.Option(Path("validate-out"), "--out", help="Folder for validation.json, validation.md and the figures."),
    data: Optional[List[Path]] = typer.Option(None, "--data", help="Your measurements: a table (.csv/.toml: metric, behaviour, "
                                              "mean, sd, n, unit) or a curve (.csv: phase, mean_mm, sd_mm, behaviour). Repeatable."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides."),
) -> None:
    """The model against published animal measurements: equivalence tests (TOST), a table and a figure per metric.
    \f
    Parameters
    ----------
    out : Path
        ``--out``: Folder for validation.json, validation.md and the figures.
    data : list of Path or None
        ``--data``: Your measurements: a table (.csv/.toml: metric, behaviour, mean, sd, n, unit) or a curve (.csv: phase, mean_mm, sd_mm, behaviour). Repeatable.
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    params_file : Path or None
        ``--params``: JSON/TOML file of parameter overrides.
    """
    _call("validate", **locals())


@app.command()
def convert(
    recording: Path = typer.Argument(..., help="Recording: CSV (time_s + channels) or a Neo format."),
    emg: str = typer.Option(..., "--emg", help="I2 EMG channel (name or index)."),
    eng: str = typer.Option(..., "--eng", help="BN2 ENG channel (name or index)."),
    out: Path = typer.Option(..., "--out", help="Stimulus CSV to write (time_s,i2_hz,i1i3_hz)."),
    classes: Optional[List[str]] = typer.Option(None, "--classes", help="ENG amplitude classes driving I1/I3 (default: large)."),
    windows: Optional[Path] = typer.Option(None, "--windows", help="neurotic metadata YAML with amplitude_discriminators."),
    dataset: Optional[str] = typer.Option(None, "--dataset", help="Dataset key in the YAML file."),
    threshold_sd: float = typer.Option(5.0, "--threshold-sd", help="Spike threshold [noise SD]."),
    max_isi: float = typer.Option(1.0, "--max-isi", help="Longer interspike intervals are silence [s]."),
    emg_scale: float = typer.Option(7.0, "--emg-scale", help="I2 EMG scaling [Hz/mV] (Table 1: 7.0)."),
    emg_smoothing: float = typer.Option(0.05, "--emg-smoothing", help="EMG moving-average window [s]."),
    bin_s: float = typer.Option(0.01, "--bin", help="Output time bin [s]."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Also write a PNG of the ENG with the sorted spikes."),
) -> None:
    """Convert an I2 EMG + BN2 ENG recording to a stimulus CSV (paper §2.8).
    \f
    Parameters
    ----------
    recording : Path
        the RECORDING argument: Recording: CSV (time_s + channels) or a Neo format.
    emg : str
        ``--emg``: I2 EMG channel (name or index).
    eng : str
        ``--eng``: BN2 ENG channel (name or index).
    out : Path
        ``--out``: Stimulus CSV to write (time_s,i2_hz,i1i3_hz).
    classes : list of str or None
        ``--classes``: ENG amplitude classes driving I1/I3 (default: large).
    windows : Path or None
        ``--windows``: neurotic metadata YAML with amplitude_discriminators.
    dataset : str or None
        ``--dataset``: Dataset key in the YAML file.
    threshold_sd : float
        ``--threshold-sd``: Spike threshold [noise SD].
    max_isi : float
        ``--max-isi``: Longer interspike intervals are silence [s].
    emg_scale : float
        ``--emg-scale``: I2 EMG scaling [Hz/mV] (Table 1: 7.0).
    emg_smoothing : float
        ``--emg-smoothing``: EMG moving-average window [s].
    bin_s : float
        ``--bin``: Output time bin [s].
    plot : Path or None
        ``--plot``: Also write a PNG of the ENG with the sorted spikes.
    """
    _call("convert", **locals())


@app.command()
def synth(
    behaviour: Behaviour = typer.Option(..., "--behaviour", "--behavior", help="bite or swallow (either spelling)."),
    seed: int = typer.Option(0, "--seed", help="Random seed (reproducible)."),
    out: Path = typer.Option(..., "--out", help="Recording to write: .csv or .mat (Neo's NeoMatlabIO)."),
    truth: Optional[Path] = typer.Option(None, "--truth", help="Also write the ground truth as JSON."),
) -> None:
    """Write a synthetic I2 EMG + BN2 ENG recording of a bite or a swallow.
    \f
    Parameters
    ----------
    behaviour : Behaviour
        ``--behaviour``: bite or swallow (either spelling).
    seed : int
        ``--seed``: Random seed (reproducible).
    out : Path
        ``--out``: Recording to write: .csv or .mat (Neo's NeoMatlabIO).
    truth : Path or None
        ``--truth``: Also write the ground truth as JSON.
    """
    _call("synth", behaviour=behaviour.value, seed=seed, out=out, truth=truth)


@app.command()
def equilibria(
    i2: str = typer.Option(..., "--i2", help="I2 activation Act, 0 to 1 (paper's maximal: 0.76 = 8 s at 20 Hz)."),
    i1i3: str = typer.Option(..., "--i1i3", help="I1/I3 activation Act, 0 to 1 (maximal: 0.80)."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
) -> None:
    """Every equilibrium and zone of neutral stability at constant activations, with stability.
    \f
    Parameters
    ----------
    i2 : str
        ``--i2``: I2 activation Act, 0 to 1 (paper's maximal: 0.76 = 8 s at 20 Hz).
    i1i3 : str
        ``--i1i3``: I1/I3 activation Act, 0 to 1 (maximal: 0.80).
    as_json : bool
        ``--json``: Print the report as JSON.
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    """
    _call("equilibria", **locals())


@app.command("timing-map")
def timing_map(
    out: Path = typer.Option(..., "--out", help="Folder for timing_map.png and timing_map.nc."),
    grid: str = typer.Option("40", "--grid", help="Grid size N (N x N), or NxM (onset delays x frequencies)."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
) -> None:
    """Peak protraction over I1/I3 onset delay x I1/I3 frequency, with the bite/swallow boundary.
    \f
    Parameters
    ----------
    out : Path
        ``--out``: Folder for timing_map.png and timing_map.nc.
    grid : str
        ``--grid``: Grid size N (N x N), or NxM (onset delays x frequencies).
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    """
    _call("timing_map", **locals())


@app.command()
def bifurcation(
    out: Path = typer.Option(..., "--out", help="Folder for bifurcation.png and the NetCDF data."),
    levels: str = typer.Option("0,0.25,0.5,0.8", "--levels", help="Activations of the held muscle, comma-separated, 0 to 1."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
) -> None:
    """Equilibria as I2 activation grows at several I1/I3 levels, and the reverse, folds marked.
    \f
    Parameters
    ----------
    out : Path
        ``--out``: Folder for bifurcation.png and the NetCDF data.
    levels : str
        ``--levels``: Activations of the held muscle, comma-separated, 0 to 1.
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    """
    _call("bifurcation", **locals())


@app.command("fit")
def fit_command(
    data: List[Path] = typer.Option(..., "--data", help="Measured trace CSV: time_s and x_m (m) or x_mm (mm); a simulate CSV as it is. Repeat for several traces."),
    stimulus: Optional[List[Path]] = typer.Option(None, "--stimulus", help="Stimulus CSV (time_s,i2_hz,i1i3_hz) of each --data, in the same order."),
    pulses: Optional[List[str]] = typer.Option(None, "--pulses", help="Inline pulses of each --data, in the same order, e.g. 'i2=20@0-5;i1i3=20@3-8.5'."),
    free: List[str] = typer.Option(..., "--free", help="Parameter to fit: NAME or NAME=LOW:HIGH (SI units; default bounds: its allowed range). Repeat."),
    offset: bool = typer.Option(False, "--offset", help="Also fit one constant position offset shared by all traces (unknown landmark), reported in mm."),
    out: Path = typer.Option(..., "--out", help="Folder for fit.json, fit.png, params.json."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a fixed parameter: NAME=VALUE (SI units)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides (the fixed values and the start)."),
    starts: int = typer.Option(16, "--starts", help="Sobol starts over the bounds (rounded up to a power of two)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the Sobol starts (reproducible)."),
) -> None:
    """Fit parameters to measured odontophore kinematics, with standard errors, profile-likelihood intervals and identifiability.
    \f
    Parameters
    ----------
    data : list of Path
        ``--data``: Measured trace CSV: time_s and x_m (m) or x_mm (mm); a simulate CSV as it is. Repeat for several traces.
    stimulus : list of Path or None
        ``--stimulus``: Stimulus CSV (time_s,i2_hz,i1i3_hz) of each --data, in the same order.
    pulses : list of str or None
        ``--pulses``: Inline pulses of each --data, in the same order, e.g. 'i2=20@0-5;i1i3=20@3-8.5'.
    free : list of str
        ``--free``: Parameter to fit: NAME or NAME=LOW:HIGH (SI units; default bounds: its allowed range). Repeat.
    offset : bool
        ``--offset``: Also fit one constant position offset shared by all traces (unknown landmark), reported in mm.
    out : Path
        ``--out``: Folder for fit.json, fit.png, params.json.
    set_values : list of str or None
        ``--set``: Change a fixed parameter: NAME=VALUE (SI units).
    params_file : Path or None
        ``--params``: JSON/TOML file of parameter overrides (the fixed values and the start).
    starts : int
        ``--starts``: Sobol starts over the bounds (rounded up to a power of two).
    seed : int
        ``--seed``: Seed of the Sobol starts (reproducible).
    """
    _call("fit", **locals())


@app.command("animate")
def animate(
    run_file: Optional[Path] = typer.Argument(None, help="A run written by `buccalmass simulate` (.nc or .csv)."),
    out: Path = typer.Option(..., "--out", help="Movie to write: .mp4 (H.264, imageio-ffmpeg's ffmpeg) or .gif (Pillow)."),
    stimulus: Optional[Path] = typer.Option(None, "--stimulus", help="Simulate this stimulus CSV (time_s,i2_hz,i1i3_hz) first."),
    pulses: Optional[str] = typer.Option(None, "--pulses", help="Simulate inline square pulses first, e.g. 'i2=20@0-5;i1i3=20@3-8.5'."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Length of the simulated run [s]; default the stimulus's."),
    fps: float = typer.Option(25.0, "--fps", help="Movie frames per second [1/s]."),
    speed: float = typer.Option(1.0, "--speed", help="Model seconds per movie second [-]."),
    dpi: int = typer.Option(80, "--dpi", help="Resolution: 80 gives 1120 x 480 pixels."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units); for a run file, the run's."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides."),
    max_memory: str = typer.Option("1GB", "--max-memory", help="Refuse a simulated run that would need more memory than this (e.g. 4GB)."),
) -> None:
    """Movie of a run: the mid-sagittal cut-through to scale, the displacement trace, the activations.

    A stimulus is simulated with the quasi-static form (buccalmass.solve.simulate, compiled, as
    `buccalmass simulate --quasi-static`).  Frames: duration x fps / speed.
    \f
    Parameters
    ----------
    run_file : Path or None
        the RUN_FILE argument: A run written by `buccalmass simulate` (.nc or .csv).
    out : Path
        ``--out``: Movie to write: .mp4 (H.264, imageio-ffmpeg's ffmpeg) or .gif (Pillow).
    stimulus : Path or None
        ``--stimulus``: Simulate this stimulus CSV (time_s,i2_hz,i1i3_hz) first.
    pulses : str or None
        ``--pulses``: Simulate inline square pulses first, e.g. 'i2=20@0-5;i1i3=20@3-8.5'.
    duration : float or None
        ``--duration``: Length of the simulated run [s]; default the stimulus's.
    fps : float
        ``--fps``: Movie frames per second [1/s].
    speed : float
        ``--speed``: Model seconds per movie second [-].
    dpi : int
        ``--dpi``: Resolution: 80 gives 1120 x 480 pixels.
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units); for a run file, the run's.
    params_file : Path or None
        ``--params``: JSON/TOML file of parameter overrides.
    max_memory : str
        ``--max-memory``: Refuse a simulated run that would need more memory than this (e.g. 4GB).
    """
    _call("animate", **locals())


@app.command("explore")
def explore(
    port: int = typer.Option(5006, "--port", help="Port on 127.0.0.1 to serve the page on."),
    no_browser: bool = typer.Option(False, "--no-browser", help="Do not open a browser (print the address)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides to start from."),
) -> None:
    """Explore the model in a browser: sliders, time courses, the cut-through, Fig 7, the timing map.
    \f
    Parameters
    ----------
    port : int
        ``--port``: Port on 127.0.0.1 to serve the page on.
    no_browser : bool
        ``--no-browser``: Do not open a browser (print the address).
    params_file : Path or None
        ``--params``: JSON/TOML file of parameter overrides to start from.
    """
    _call("explore", **locals())


@app.command("sweep")
def sweep(
    spec_file: Path = typer.Argument(..., help="Sweep spec (TOML; docs/sweeps.md), or a shipped example's name: sweep-timing, sweep-robustness, sweep-x-on (a closed-loop threshold)."),
    out: Path = typer.Option(..., "--out", help="Zarr store to write (a folder named *.zarr); resumed if it exists."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Run on an existing Dask cluster: tcp://HOST:PORT."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes of the local cluster (default: one per core)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a store made from a different spec."),
    chunk_size: Optional[int] = typer.Option(None, "--chunk-size", help="Members per task (default: chosen from the sweep's size)."),
) -> None:
    """Run a sweep over parameters and stimulus placeholders on Dask; results in a Zarr store.
    \f
    Parameters
    ----------
    spec_file : Path
        the SPEC_FILE argument: Sweep spec (TOML; docs/sweeps.md), or a shipped example's name: sweep-timing, sweep-robustness, sweep-x-on (a closed-loop threshold).
    out : Path
        ``--out``: Zarr store to write (a folder named *.zarr); resumed if it exists.
    scheduler : str or None
        ``--scheduler``: Run on an existing Dask cluster: tcp://HOST:PORT.
    workers : int or None
        ``--workers``: Worker processes of the local cluster (default: one per core).
    overwrite : bool
        ``--overwrite``: Replace a store made from a different spec.
    chunk_size : int or None
        ``--chunk-size``: Members per task (default: chosen from the sweep's size).
    """
    _call("sweep", **locals())


@app.command("sensitivity")
def sensitivity(
    spec_file: Path = typer.Argument(..., help="Sweep spec (TOML) whose [factors] are ranges ([design] gives only the seed), or a shipped example's name: sensitivity-hinge."),
    method: str = typer.Option("sobol", "--method", help="sobol (Saltelli sampling, S1/ST) or morris (elementary effects)."),
    out: Path = typer.Option(..., "--out", help="Folder for indices.json, indices.csv, sensitivity.png, samples.zarr."),
    n: Optional[int] = typer.Option(None, "--n", help="Base samples N (sobol: a power of 2; N(D+2) runs) or trajectories (morris; N(D+1) runs) (default 256 / 64)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Run on an existing Dask cluster: tcp://HOST:PORT."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes of the local cluster (default: one per core)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace samples made from a different spec."),
) -> None:
    """Global sensitivity (SALib) of every summary output, its samples run (resumably) on Dask.
    \f
    Parameters
    ----------
    spec_file : Path
        the SPEC_FILE argument: Sweep spec (TOML) whose [factors] are ranges ([design] gives only the seed), or a shipped example's name: sensitivity-hinge.
    method : str
        ``--method``: sobol (Saltelli sampling, S1/ST) or morris (elementary effects).
    out : Path
        ``--out``: Folder for indices.json, indices.csv, sensitivity.png, samples.zarr.
    n : int or None
        ``--n``: Base samples N (sobol: a power of 2; N(D+2) runs) or trajectories (morris; N(D+1) runs) (default 256 / 64).
    scheduler : str or None
        ``--scheduler``: Run on an existing Dask cluster: tcp://HOST:PORT.
    workers : int or None
        ``--workers``: Worker processes of the local cluster (default: one per core).
    overwrite : bool
        ``--overwrite``: Replace samples made from a different spec.
    """
    _call("sensitivity", **locals())


@app.command("infer")
def infer_command(
    data: List[Path] = typer.Option(..., "--data", help="Measured trace CSV: time_s and x_m (m) or x_mm (mm); a simulate CSV as it is. Repeat for several traces of one behaviour (one pattern drives each)."),
    out: Path = typer.Option(..., "--out", help="Folder for infer.json, stimulus.csv, infer.png."),
    pattern: str = typer.Option("bursts", "--pattern", help="bursts (onset, offset, frequency of each burst) or piecewise (a frequency per interval, roughness penalty by GCV)."),
    bursts: str = typer.Option("i2=1,i1i3=1", "--bursts", help="Bursts per muscle for --pattern bursts, e.g. i2=1,i1i3=2."),
    interval: float = typer.Option(0.5, "--interval", help="Interval of --pattern piecewise [s]."),
    bound: Optional[List[str]] = typer.Option(None, "--bound", help="Bounds of a feature: FEATURE=LOW:HIGH (s or Hz; frequencies within 0-30 Hz), e.g. i2_onset_s=0:2. Repeat."),
    free: Optional[List[str]] = typer.Option(None, "--free", help="Model parameter fitted jointly: NAME or NAME=LOW:HIGH (SI units). Repeat."),
    offset: bool = typer.Option(False, "--offset", help="Also fit one constant position offset shared by all traces (unknown landmark)."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a fixed parameter: NAME=VALUE (SI units)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides (the fixed values)."),
    starts: int = typer.Option(32, "--starts", help="Sobol starts over the bounds (rounded up to a power of two)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the Sobol starts (reproducible)."),
    profiles: bool = typer.Option(True, "--profiles/--no-profiles", help="Profile-likelihood intervals and verdicts (bursts); --no-profiles: linearised intervals only, faster."),
) -> None:
    """Infer the motor pattern (I2 and I1/I3 stimulation) that reproduces measured odontophore kinematics, with intervals and identifiability.
    \f
    Parameters
    ----------
    data : list of Path
        ``--data``: Measured trace CSV: time_s and x_m (m) or x_mm (mm); a simulate CSV as it is. Repeat for several traces of one behaviour (one pattern drives each).
    out : Path
        ``--out``: Folder for infer.json, stimulus.csv, infer.png.
    pattern : str
        ``--pattern``: bursts (onset, offset, frequency of each burst) or piecewise (a frequency per interval, roughness penalty by GCV).
    bursts : str
        ``--bursts``: Bursts per muscle for --pattern bursts, e.g. i2=1,i1i3=2.
    interval : float
        ``--interval``: Interval of --pattern piecewise [s].
    bound : list of str or None
        ``--bound``: Bounds of a feature: FEATURE=LOW:HIGH (s or Hz; frequencies within 0-30 Hz), e.g. i2_onset_s=0:2. Repeat.
    free : list of str or None
        ``--free``: Model parameter fitted jointly: NAME or NAME=LOW:HIGH (SI units). Repeat.
    offset : bool
        ``--offset``: Also fit one constant position offset shared by all traces (unknown landmark).
    set_values : list of str or None
        ``--set``: Change a fixed parameter: NAME=VALUE (SI units).
    params_file : Path or None
        ``--params``: JSON/TOML file of parameter overrides (the fixed values).
    starts : int
        ``--starts``: Sobol starts over the bounds (rounded up to a power of two).
    seed : int
        ``--seed``: Seed of the Sobol starts (reproducible).
    profiles : bool
        ``--profiles/--no-profiles``: Profile-likelihood intervals and verdicts (bursts); --no-profiles: linearised intervals only, faster.
    """
    _call("infer", **locals())


@app.command("continue")
def continue_command(
    parameter: str = typer.Option(..., "--parameter", help="Continued: act_i2, act_i1i3 (held activations) or a parameter name (`buccalmass params`)."),
    over: str = typer.Option(..., "--range", help="LO,HI of the continued parameter [its unit], e.g. 0,1."),
    out: Path = typer.Option(..., "--out", help="Folder for continuation.json and continuation.png."),
    i2: float = typer.Option(0.0, "--i2", help="I2 activation held (start value if continued) [-]."),
    i1i3: float = typer.Option(0.0, "--i1i3", help="I1/I3 activation held (start value if continued) [-]."),
    second: Optional[str] = typer.Option(None, "--second", help="Continue every fold in this second parameter too (fold curves)."),
    second_range: Optional[str] = typer.Option(None, "--second-range", help="LO,HI of the second parameter [its unit], e.g. 0,1."),
    step: float = typer.Option(0.005, "--step", help="Largest continuation step in (X [BML], parameter/scale) [-]."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
) -> None:
    """Equilibria and stick-zone edges continued in one parameter: stability, folds, fold curves.
    \f
    Parameters
    ----------
    parameter : str
        ``--parameter``: Continued: act_i2, act_i1i3 (held activations) or a parameter name (`buccalmass params`).
    over : str
        ``--range``: LO,HI of the continued parameter [its unit], e.g. 0,1.
    out : Path
        ``--out``: Folder for continuation.json and continuation.png.
    i2 : float
        ``--i2``: I2 activation held (start value if continued) [-].
    i1i3 : float
        ``--i1i3``: I1/I3 activation held (start value if continued) [-].
    second : str or None
        ``--second``: Continue every fold in this second parameter too (fold curves).
    second_range : str or None
        ``--second-range``: LO,HI of the second parameter [its unit], e.g. 0,1.
    step : float
        ``--step``: Largest continuation step in (X [BML], parameter/scale) [-].
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    """
    _call("continuation", **locals())


@app.command("cycle")
def cycle_command(
    controller: str = typer.Option(..., "--controller", help="A built-in controller (reduced-bite, reduced-swallow, boolean-bite, boolean-swallow, boolean-reject) or a TOML file."),
    out: Path = typer.Option(..., "--out", help="Folder for cycle.json, cycle.png (and branch.json, branch.png with --continue)."),
    load: Optional[str] = typer.Option(None, "--load", help="A load (seaweed or a TOML file; unbreakable), or a number: a static load F x g [N]."),
    threshold: Optional[List[str]] = typer.Option(None, "--threshold", help="A comparator's threshold: NAME=VALUE [signal units] (repeatable)."),
    continue_in: Optional[str] = typer.Option(None, "--continue", help="Continue the cycle (pseudo-arclength: through folds) in a comparator's threshold (its name) or 'load' [N]."),
    values: Optional[str] = typer.Option(None, "--values", help="LO:HI:N: the --continue parameter's range, from LO to HI, in its unit (the comparator's signal unit; newtons for load); pseudo-arclength steps at most (HI-LO)/(N-1)."),
    prc_samples: int = typer.Option(200, "--prc-samples", help="Number of phases at which the phase response curve is given [-]."),
    rtol: float = typer.Option(1e-10, "--rtol", help="Relative tolerance of the integration [-], 1e-12 to 1e-6."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
) -> None:
    """The closed-loop cycle: period, Floquet multipliers, phase response, response to load.
    \f
    Parameters
    ----------
    controller : str
        ``--controller``: A built-in controller (reduced-bite, reduced-swallow, boolean-bite, boolean-swallow, boolean-reject) or a TOML file.
    out : Path
        ``--out``: Folder for cycle.json, cycle.png (and branch.json, branch.png with --continue).
    load : str or None
        ``--load``: A load (seaweed or a TOML file; unbreakable), or a number: a static load F x g [N].
    threshold : list of str or None
        ``--threshold``: A comparator's threshold: NAME=VALUE [signal units] (repeatable).
    continue_in : str or None
        ``--continue``: Continue the cycle (pseudo-arclength: through folds) in a comparator's threshold (its name) or 'load' [N].
    values : str or None
        ``--values``: LO:HI:N: the --continue parameter's range, from LO to HI, in its unit (the comparator's signal unit; newtons for load); pseudo-arclength steps at most (HI-LO)/(N-1).
    prc_samples : int
        ``--prc-samples``: Number of phases at which the phase response curve is given [-].
    rtol : float
        ``--rtol``: Relative tolerance of the integration [-], 1e-12 to 1e-6.
    set_values : list of str or None
        ``--set``: Change a parameter: NAME=VALUE (SI units).
    """
    _call("cycle", **locals())


def _option_value(args: List[str], names: tuple[str, ...]) -> Optional[str]:
    """The text given to an option in ``args`` (``--opt VALUE`` or ``--opt=VALUE``), if any."""
    for k, arg in enumerate(args):
        for name in names:
            if arg == name and k + 1 < len(args):
                return args[k + 1]
            if arg.startswith(name + "="):
                return arg[len(name) + 1 :]
    return None


def _usage_error_line(exc, args: List[str]) -> str:
    """One line for an error of the option parser (click's UsageError and subclasses), in our words."""
    kind = type(exc).__name__
    param = getattr(exc, "param", None)
    opts = tuple(getattr(param, "opts", ()) or ())
    typed = [o for o in opts if any(a == o or a.startswith(o + "=") for a in args)]
    where = (typed or list(opts))[0] if opts else (getattr(param, "name", None) or "")  # in the user's spelling
    if kind == "MissingParameter" and where:
        is_argument = getattr(param, "param_type_name", "") == "argument"
        line = f"the {where.upper()} argument is required" if is_argument else f"{where} is required"
    elif kind == "BadParameter" and where:
        message = str(getattr(exc, "message", "") or exc.format_message())
        value = _option_value(args, opts)
        if "valid number" in message or "valid float" in message:
            message = "not a number"
        elif "valid integer" in message:
            message = "not a whole number"
        message = message.removeprefix("Value error, ")
        if value is not None and message.startswith(repr(value) + " "):
            message = message[len(repr(value)) + 1 :]  # "--behavior 'Bite': is not one of ..."
        message = message.rstrip(".")
        line = f"{where} {value!r}: {message}" if value is not None else f"{where}: {message}"
    else:
        line = exc.format_message()
    line = " ".join(line.split())
    ctx = getattr(exc, "ctx", None)
    command = getattr(ctx, "command_path", None) or "buccalmass"
    return f"{line} (see `{command} --help`)"


def main(argv: Optional[List[str]] = None) -> None:
    """Entry point: run the app; our errors and the parser's become one line and exit code 2,
    SIGINT/SIGTERM one line and exit code 130/143 (:mod:`buccalmass.signals`).

    Parameters
    ----------
    argv : list of str or None
        The arguments (without the program name); ``None``: the process's command line, and
        the signal handlers stay installed until it exits.
    """
    from .provenance import set_command_line
    from .signals import handlers_installed, install_handlers, restore_handlers

    args = list(sys.argv[1:] if argv is None else argv)
    previous = {} if handlers_installed() else install_handlers()  # installed by __main__.run: keep what they received
    if argv is None:  # the process's command line: our handlers stay until it exits
        try:
            _run(args)
        finally:
            _skip_exit_collection()
        return
    try:  # called from Python (tests, scripts): give the caller its handlers back
        _run(args)
    finally:
        restore_handlers(previous)
        set_command_line(None)


def _skip_exit_collection() -> None:
    """Spare the interpreter's exit its full garbage collection: the command has finished and
    written its output; the process is about to end and the system frees its memory.

    With numba, SciPy, xarray and Dask imported that collection walks millions of objects:
    measured 0.9 s at the end of a `sweep` on the 2-core machine, 0.06 s with this
    (:func:`gc.freeze` moves every object to the permanent generation, which no collection
    visits).  Objects are still released at exit as usual; streams are still flushed.
    """
    import gc

    gc.freeze()


def _run(args: List[str]) -> None:
    from .provenance import set_command_line
    from .signals import EXIT_SIGINT, Interrupted, acknowledge, interruption_in

    _one_line_warnings()
    set_command_line(args)
    try:
        code = app(args=args, standalone_mode=False, prog_name="buccalmass")
    except Interrupted as exc:
        acknowledge()
        _fail(exc.message(), exc.exit_code)
    except BuccalmassError as exc:
        _fail(f"error: {exc}", EXIT_USER_ERROR)
    except Exception as exc:  # click's usage errors (typer vendors click) and the unexpected
        hidden = interruption_in(exc)  # a library wrapped the interruption in its own exception
        if hidden is not None:
            acknowledge()
            _fail(hidden.message(), hidden.exit_code)
        kind = type(exc).__name__
        if kind == "Exit" and hasattr(exc, "exit_code"):
            sys.exit(exc.exit_code)
        if kind == "NoArgsIsHelpError":  # `buccalmass` or `buccalmass COMMAND` alone: the help, as click shows it
            typer.echo(exc.format_message())
            sys.exit(exc.exit_code)
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):  # UsageError, BadParameter, ...
            _fail(f"error: {_usage_error_line(exc, args)}", EXIT_USER_ERROR if exc.exit_code == 2 else exc.exit_code)
        if kind == "Abort":
            _fail(Interrupted().message(), EXIT_SIGINT)
        if os.environ.get("BUCCALMASS_DEBUG"):
            raise
        _fail(f"internal error: {type(exc).__name__}: {exc} (set BUCCALMASS_DEBUG=1 for the traceback)", 1)
    if code == EXIT_SIGINT:  # typer turns a KeyboardInterrupt raised around our handler into this code
        _fail(Interrupted().message(), EXIT_SIGINT)
    if isinstance(code, int) and code != 0:
        sys.exit(code)


def _one_line_warnings() -> None:
    """Show a library's warning as one line, once per message (no source line, no file path)."""
    import warnings

    from .signals import interrupting

    shown: set = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text in shown or interrupting():  # after a signal the one line is the interruption's
            return
        shown.add(text)
        print(f"buccalmass: warning: {text}", file=sys.stderr, flush=True)

    warnings.showwarning = show


def _fail(line: str, code: int) -> None:
    """Print ``buccalmass: LINE`` on standard error and exit with ``code``."""
    try:
        print(f"buccalmass: {line}", file=sys.stderr, flush=True)
    except Exception:  # noqa: BLE001  a closed stderr must not turn an exit code into a traceback
        pass
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
