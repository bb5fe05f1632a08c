"""The ``buccalmass`` command line.  It only parses, loads, calls and writes.

Every problem with what the user gave (files, values) and every run that fails
its self-checks ends with one line on standard error and exit code 2; nothing
is written in that case (all output is atomic).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
from enum import Enum
from pathlib import Path
from typing import Iterator, List, Optional

import typer

from .errors import BuccalmassError, InputError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    # plain help: rich markup would eat the units in brackets ("[s]", "[Hz/mV]") and show flags as "<bool>"
    rich_markup_mode=None,
    help="Kinetic model of the Aplysia buccal mass (Sutton et al. 2004, Biol Cybern 91:333).",
)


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

EXIT_USER_ERROR = 2


def parse_set(assignments: List[str]) -> dict:
    """The ``--set NAME=VALUE`` options as ``{name: value}`` [SI units], each name known and each
    value within its allowed range (:data:`buccalmass.params.SPECS`).

    Parameters
    ----------
    assignments : list of str
        ``NAME=VALUE`` texts, in the order given (a later one wins).

    Returns
    -------
    dict
        ``{name: value}`` [the parameter's SI unit].
    """
    from .params import SPECS, _unknown

    changes: dict = {}
    for text in assignments:
        name, sep, value = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError(f"--set {text!r}: expected NAME=VALUE")
        if name not in SPECS:
            raise InputError(_unknown(name, prefix="--set "))
        changes[name] = SPECS[name].check(value.strip(), where="--set ")
    return changes


def _params(set_values: Optional[List[str]], params_file: Optional[Path]):
    """The defaults, then ``--params FILE``'s overrides, then the ``--set`` options."""
    from .params import Parameters

    params = Parameters.default()
    if params_file is not None:
        params = Parameters.from_file(params_file, params)
    return params.replace(**parse_set(set_values or []))


def _check_out(path: Path, suffixes: tuple[str, ...], option: str = "--out", inputs: tuple = ()) -> None:
    """Fail now, before any work, if ``path`` cannot be the output."""
    from .io import check_writable

    if path.suffix.lower() not in suffixes:
        raise InputError(f"{option} {path}: use one of {', '.join(suffixes)}")
    for given in inputs:
        if given is not None and Path(given).exists() and path.exists() and path.resolve() == Path(given).resolve():
            raise InputError(f"{option} {path}: is also an input file; choose another output")
    try:
        check_writable(path)
    except InputError as exc:
        raise InputError(f"{option} {exc}") from None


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
    """Simulate the model from stimulation frequencies, a recording, or a closed-loop controller."""
    from .io import write_run
    from .progress import progress_bar
    from .solve import SaveAt, Tolerances
    from .solve import simulate as run_simulation

    try:
        tolerances = Tolerances(rtol)
    except InputError as exc:
        raise InputError(f"--rtol: {exc}") from None
    try:
        save = SaveAt(dt=output_interval)
    except InputError as exc:
        raise InputError(f"--dt: {exc}") from None

    from .budget import parse_memory

    budget = parse_memory(max_memory)
    _check_out(out, (".csv", ".nc"), inputs=(stimulus, recording, params_file, controller, load))
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {duration!r}")
    if controller is not None or load is not None:
        from .control.cli import simulate_controller

        given = [name for name, v in (("--stimulus", stimulus), ("--pulses", pulses), ("--recording", recording)) if v is not None]
        if controller is None or given:
            raise InputError("--controller replaces --stimulus/--pulses/--recording (and --load needs --controller)")
        if duration is not None:
            _check_run_size(duration, output_interval, out, budget)
        typer.echo(simulate_controller(controller, load, duration, _params(set_values, params_file), out, rtol, output_interval))
        return
    given = [name for name, v in (("--stimulus", stimulus), ("--pulses", pulses), ("--recording", recording)) if v is not None]
    if len(given) != 1:
        raise InputError("give exactly one of --stimulus, --pulses, --recording")
    params = _params(set_values, params_file)
    if stimulus is not None:
        from .stimulus import read_stimulus_csv

        stim = read_stimulus_csv(stimulus)
    elif pulses is not None:
        from .stimulus import parse_pulses

        try:
            stim = parse_pulses(pulses)
        except InputError as exc:
            raise InputError(f"--pulses {str(exc).removeprefix('pulses: ')}") from None
    else:
        if emg is None or eng is None:
            raise InputError("--recording needs --emg CHANNEL and --eng CHANNEL")
        from .recordings.convert import recording_to_stimulus
        from .recordings.readers import read_recording

        rec = read_recording(recording, emg=emg, eng=eng)
        stim, _ = recording_to_stimulus(rec, emg, eng)
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {duration!r}")
    form = "quasi-static" if quasi_static else "full"
    _check_run_size(duration if duration is not None else stim.end_s, output_interval, out, budget)
    with _compile_notice(), progress_bar("simulating") as progress:
        # a CSV is written from the run's arrays: no xarray (nor pandas) imported for it
        ds = run_simulation(stim, params, form=form, tolerances=tolerances, save=save, duration=duration, progress=progress,
                            output="arrays" if out.suffix.lower() == ".csv" else "dataset")
    from .provenance import provenance

    write_run(ds, out, provenance(params))
    typer.echo(_run_line(out, ds, form))


def _check_run_size(duration_s: float, dt_s: float, out: Path, budget_bytes: int) -> None:
    """Before any work: the output of ``duration_s`` [s] every ``dt_s`` [s] fits ``--max-memory``
    and is fine enough for the summary read from its samples (:mod:`buccalmass.budget`)."""
    from .budget import check_output_memory, check_summary_grid

    if duration_s <= 0:
        return  # no length: the engine's own message ("give a duration")
    check_output_memory(duration_s, dt_s, out.suffix, budget_bytes, what=f"the {out.suffix} output")
    check_summary_grid(duration_s, dt_s)


def _run_line(out: Path, ds, form: str | None = None) -> str:
    """The summary line of ``simulate``, with a warning where the two forms part;
    ``ds`` the run's Dataset or its arrays (``simulate(..., output="arrays")``)."""
    from .checks import FORM_DIFFERENCE_NOTICE_BML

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


@app.command()
def params(
    as_json: bool = typer.Option(False, "--json", help="Print {name: {value, unit, source}} as JSON."),
    printed: bool = typer.Option(False, "--printed", help="Table 1 exactly as printed (misprints included)."),
) -> None:
    """Print every parameter with its value, unit and source (the names --set takes)."""
    from .params import Parameters

    table = (Parameters.printed() if printed else Parameters.default()).table()
    if as_json:
        typer.echo(json.dumps(table, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    title = (
        "Table 1 as printed in the paper (misprints included; SI units) - not the defaults"
        if printed
        else "buccalmass parameters: the defaults (SI units; Table 1 corrected, docs/model.md)"
    )
    t = Table(title=title)
    for col in ("name", "symbol", "value", "unit", "source"):
        t.add_column(col, overflow="fold")
    for name, e in table.items():
        t.add_row(name, e["symbol"], f"{e['value']:.6g}", e["unit"], e["source"])
    Console(width=max(160, Console().width)).print(t)


@app.command()
def reproduce(
    out: Path = typer.Option(Path("reproduce-out"), "--out", help="Folder for figures, report.md, summary.json."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides."),
) -> None:
    """Reproduce the paper's analyses (Figs 4-7): figures, report.md, summary.json."""
    from .io import check_writable
    from .provenance import provenance
    from .reproduce import run_reproduction

    check_writable(out, directory=True)
    params = _params(set_values, params_file)
    with _compile_notice():
        summary = run_reproduction(out, params, provenance=provenance(params))
    typer.echo(f"{out}/: report.md, summary.json and {len(summary['figures'])} figures written")


@app.command()
def validate(
    out: Path = typer.Option(Path("validate-out"), "--out", help="Folder for validation.json, validation.md and the figures."),
    data: Optional[List[Path]] = typer.Option(None, "--data", help="Your measurements: a table (.csv/.toml: metric, behaviour, "
                                              "mean, sd, n, unit) or a curve (.csv: phase, mean_mm, sd_mm, behaviour). Repeatable."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
    params_file: Optional[Path] = typer.Option(None, "--params", help="JSON/TOML file of parameter overrides."),
) -> None:
    """The model against published animal measurements: equivalence tests (TOST), a table and a figure per metric."""
    from .io import check_writable
    from .provenance import provenance
    from .validation.animals import load_data
    from .validation.report import run_validation

    check_writable(out, directory=True)
    for path in data or []:
        load_data(path)  # a bad file fails now, before any work
    params = _params(set_values, params_file)
    with _compile_notice():
        result = run_validation(out, params, data or [], provenance=provenance(params))
    c = result["counts"]
    typer.echo(f"{out}/: validation.md, validation.json and {len(result['figures'])} figures written "
               f"({c['equivalent']} equivalent, {c['not_equivalent']} not equivalent, {c['not_tested']} not tested)")


class Behaviour(str, Enum):
    bite = "bite"
    swallow = "swallow"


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
    """Convert an I2 EMG + BN2 ENG recording to a stimulus CSV (paper §2.8)."""
    from .recordings.convert import convert_file

    _check_out(out, (".csv",), inputs=(recording, windows))
    if plot is not None:
        _check_out(plot, (".png",), "--plot", inputs=(recording, windows, out))
    from .provenance import provenance

    diag = convert_file(
        recording, out, emg, eng, provenance=provenance(),
        eng_classes=tuple(classes) if classes else ("large",),
        windows_yaml=windows, windows_dataset=dataset, threshold_sd=threshold_sd, max_isi_s=max_isi,
        emg_scale_hz_per_mv=emg_scale, emg_smoothing_s=emg_smoothing, bin_s=bin_s,
    )
    if plot is not None:
        from .io import atomic_path
        from .plotting.spikes import plot_spike_sorting
        from .recordings.readers import read_recording

        try:
            rec = read_recording(recording, emg=emg, eng=eng)
            fig = plot_spike_sorting(rec.channels[diag.eng_channel], diag.detection, title=str(recording))
            with atomic_path(plot) as tmp:
                fig.savefig(tmp, format="png", dpi=120)
        except BaseException:
            from .io import sidecar_path

            out.unlink(missing_ok=True)  # all or nothing
            sidecar_path(out).unlink(missing_ok=True)
            raise
    counts = ", ".join(f"{k or 'unsorted'} {v}" for k, v in diag.spike_counts.items())
    typer.echo(f"{out}: I2 up to {diag.i2_peak_hz:.1f} Hz, I1/I3 up to {diag.i1i3_peak_hz:.1f} Hz; spikes: {counts}")


@app.command()
def synth(
    behaviour: Behaviour = typer.Option(..., "--behaviour", "--behavior", help="bite or swallow (either spelling)."),
    seed: int = typer.Option(0, "--seed", help="Random seed (reproducible)."),
    out: Path = typer.Option(..., "--out", help="Recording to write: .csv or .mat (Neo's NeoMatlabIO)."),
    truth: Optional[Path] = typer.Option(None, "--truth", help="Also write the ground truth as JSON."),
) -> None:
    """Write a synthetic I2 EMG + BN2 ENG recording of a bite or a swallow."""
    from .recordings.synth import EMG_CHANNEL, ENG_CHANNEL, synth_file

    if seed < 0:
        raise InputError(f"--seed {seed}: must be a whole number >= 0")
    _check_out(out, (".csv", ".mat"))
    if truth is not None:
        _check_out(truth, (".json",), "--truth", inputs=(out,))
    from .provenance import provenance

    synth_file(behaviour.value, seed, out, truth_path=truth, provenance=provenance())
    typer.echo(f"{out}: synthetic {behaviour.value} (seed {seed}); channels {EMG_CHANNEL}, {ENG_CHANNEL}")


@app.command()
def equilibria(
    i2: str = typer.Option(..., "--i2", help="I2 activation Act, 0 to 1 (paper's maximal: 0.76 = 8 s at 20 Hz)."),
    i1i3: str = typer.Option(..., "--i1i3", help="I1/I3 activation Act, 0 to 1 (maximal: 0.80)."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE."),
) -> None:
    """Every equilibrium and zone of neutral stability at constant activations, with stability."""
    from .analysis.equilibria import equilibria_report
    from .cli_reports import format_equilibria_report

    params = _params(set_values, None)
    act_i2, act_i1i3 = _activation(i2, "--i2"), _activation(i1i3, "--i1i3")
    with _compile_notice():
        report = equilibria_report(act_i2, act_i1i3, params)
    typer.echo(json.dumps(report, indent=2) if as_json else format_equilibria_report(report))


def _activation(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{option} {text!r}: not a number (an activation between 0 and 1)") from None
    if not (0.0 <= value <= 1.0):
        raise InputError(f"{option} {text}: activation must be between 0 and 1")
    return value


@app.command("timing-map")
def timing_map(
    out: Path = typer.Option(..., "--out", help="Folder for timing_map.png and timing_map.nc."),
    grid: str = typer.Option("40", "--grid", help="Grid size N (N x N), or NxM (onset delays x frequencies)."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE."),
) -> None:
    """Peak protraction over I1/I3 onset delay x I1/I3 frequency, with the bite/swallow boundary."""
    from .analysis.timing import timing_map as compute
    from .io import atomic_directory, atomic_path, check_writable
    from .plotting.timing import plot_timing_map
    from .provenance import provenance, provenance_attrs

    check_writable(out, directory=True)
    parts = grid.lower().split("x")
    try:
        shape = tuple(int(x) for x in parts)
    except ValueError:
        raise InputError(f"--grid {grid!r}: expected N or NxM with whole numbers") from None
    params = _params(set_values, None)
    from .progress import progress_bar

    with _compile_notice(), progress_bar("timing map", delay_s=0.0) as progress:
        ds = compute(shape[0] if len(shape) == 1 else shape, params, progress=progress)
    ds.attrs.update(provenance_attrs(provenance(params)))
    figure = plot_timing_map(ds)
    with atomic_directory(out) as folder:
        with atomic_path(folder / "timing_map.png") as tmp:
            figure.savefig(tmp, format="png", dpi=120)
        with atomic_path(folder / "timing_map.nc") as tmp:
            ds.to_netcdf(tmp)
    grid_text = " x ".join(str(n) for n in ds.sizes.values()) + f" grid over {', '.join(map(str, ds.sizes))}"
    typer.echo(f"{out}/: timing_map.png, timing_map.nc ({grid_text})")


@app.command()
def bifurcation(
    out: Path = typer.Option(..., "--out", help="Folder for bifurcation.png and the NetCDF data."),
    levels: str = typer.Option("0,0.25,0.5,0.8", "--levels", help="Activations of the held muscle, comma-separated, 0 to 1."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE."),
) -> None:
    """Equilibria as I2 activation grows at several I1/I3 levels, and the reverse, folds marked."""
    from .analysis.equilibrium_figures import bifurcation as compute
    from .io import atomic_directory, atomic_path, check_writable
    from .plotting.bifurcation import plot_bifurcation
    from .provenance import provenance, provenance_attrs

    check_writable(out, directory=True)
    held = tuple(_activation(text.strip(), "--levels") for text in levels.split(",") if text.strip())
    if not held:
        raise InputError("--levels: give at least one activation between 0 and 1")
    params = _params(set_values, None)
    with _compile_notice():
        sweeps = {sweep: compute(params, sweep=sweep, levels=held) for sweep in ("i2", "i1i3")}
    figure = plot_bifurcation(sweeps["i2"], sweeps["i1i3"])
    attrs = provenance_attrs(provenance(params))
    with atomic_directory(out) as folder:
        with atomic_path(folder / "bifurcation.png") as tmp:
            figure.savefig(tmp, format="png", dpi=110)
        for sweep, ds in sweeps.items():
            ds.attrs.update(attrs)
            with atomic_path(folder / f"bifurcation_{sweep}.nc") as tmp:
                ds.to_netcdf(tmp, engine="h5netcdf")
    typer.echo(f"{out}/: bifurcation.png, bifurcation_i2.nc, bifurcation_i1i3.nc")


#: The notice :func:`_compile_notice` prints (once per process).
COMPILE_NOTICE = "buccalmass: compiling the model, first run only (about half a minute)..."
_compile_notice_shown = False


@contextlib.contextmanager
def _compile_notice(delay_s: float = 1.0) -> Iterator[None]:
    """Around the model's work: if the compiled model is not built yet (first run, or after a
    code change), say so on standard error, terminal or log, once the work has gone on for
    ``delay_s`` [s], and once per process.  Not at once, so that an error the work finds in its
    first moments is still the only line printed.

    Parameters
    ----------
    delay_s : float
        Time the work runs before the notice [s].
    """
    import threading

    from .compiled import cache_is_cold

    def notice() -> None:
        global _compile_notice_shown
        if not _compile_notice_shown:
            _compile_notice_shown = True
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)

    timer = None
    if not _compile_notice_shown and cache_is_cold():
        timer = threading.Timer(delay_s, notice)
        timer.daemon = True
        timer.start()
    try:
        yield
    finally:
        if timer is not None:
            timer.cancel()


def _register_command_modules() -> None:
    """Import the command modules of :mod:`buccalmass.commands` (each registers itself on ``app``)."""
    import importlib

    from .commands import COMMAND_MODULES

    for name in COMMAND_MODULES:
        importlib.import_module(f".commands.{name}", __package__)


_register_command_modules()

# `buccalmass infer` (the motor pattern from movement): commands/infer.py registers itself on app
import importlib as _importlib  # noqa: E402

_importlib.import_module(".commands.infer", __package__)


# --- the cycle as a dynamical system: `continue` and `cycle` (buccalmass.commands.continuation, .cycle)
def _register_cycle_commands() -> None:
    import importlib

    for name in ("continuation", "cycle"):
        importlib.import_module(f".commands.{name}", __package__)


_register_cycle_commands()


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
    SIGINT/SIGTERM one line and exit code 130/143 (:mod:`buccalmass.signals`)."""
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

    shown: set = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text in shown:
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
