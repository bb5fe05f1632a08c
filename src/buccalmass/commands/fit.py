"""``buccalmass fit``: fit free parameters (and a landmark offset) to measured kinematics.

Parses, loads, calls :func:`buccalmass.fitting.fit` and writes ``DIR/fit.json``,
``DIR/fit.png`` and ``DIR/params.json`` (the base parameters' changes plus the estimates, read
by ``--params`` of every command), all at once: the folder is written beside the target and
moved into place at the end.  Exit codes: 0 converged, 2 bad input (nothing written),
3 (:data:`buccalmass.fitting.EXIT_NOT_CONVERGED`) the fit did not converge (outputs written,
``status`` says why).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import List, Optional

import typer

from ..errors import InputError
from ..io import atomic_directory, check_out_folder
from .common import parameters

OUTPUT_FILES = ("fit.json", "fit.png", "params.json")


def run(
    data: List[Path],
    stimulus: Optional[List[Path]],
    pulses: Optional[List[str]],
    free: List[str],
    offset: bool,
    out: Path,
    set_values: Optional[List[str]],
    params_file: Optional[Path],
    starts: int,
    seed: int,
) -> None:
    """Check every input, fit, write ``out/`` and print the summary line; exit 3 if not converged.

    Parameters
    ----------
    data : list of Path
        Measured trace CSVs (``time_s`` and ``x_m`` [m] or ``x_mm`` [mm]).
    stimulus : list of Path or None
        Stimulus CSV of each trace, in the same order.
    pulses : list of str or None
        Inline pulses of each trace, in the same order.
    free : list of str
        Parameters to fit: ``NAME`` or ``NAME=LOW:HIGH`` [SI units].
    offset : bool
        Also fit one constant position offset shared by all traces.
    out : Path
        Output folder.
    set_values : list of str or None
        ``--set NAME=VALUE`` texts of fixed parameters [SI units].
    params_file : Path or None
        ``--params`` file of overrides (the fixed values and the start).
    starts : int
        Sobol starts over the bounds, 1 to 4096.
    seed : int
        Seed of the Sobol starts.
    """
    from ..fitting import EXIT_NOT_CONVERGED, FitProblem, fit, parse_free, read_trace
    from ..stimulus import parse_pulses, read_stimulus_csv

    # everything is checked before any work and before the output folder exists
    check_out_folder(out, "fit.json")
    if stimulus and pulses:
        raise InputError("give either --stimulus or --pulses for the traces, not both")
    stimuli = [read_stimulus_csv(s) for s in stimulus] if stimulus else [parse_pulses(p) for p in (pulses or [])]
    if not stimuli:
        raise InputError("give one --stimulus or --pulses per --data")
    if len(stimuli) != len(data):
        kind = "--stimulus" if stimulus else "--pulses"
        raise InputError(f"{len(data)} --data but {len(stimuli)} {kind}; give one per --data, in the same order")
    traces = [read_trace(d) for d in data]
    if isinstance(starts, bool) or starts < 1 or starts > 4096:
        raise InputError(f"--starts {starts}: give a whole number from 1 to 4096")
    base = parameters(set_values, params_file)
    problem = FitProblem(traces, stimuli, [parse_free(f) for f in free], base, fit_offset=offset)

    from rich.console import Console

    console = Console(stderr=True)
    with console.status("fitting") as status:
        result = fit(problem, n_starts=starts, seed=seed, progress=lambda text: status.update(f"fit: {text}"))

    from ..io import write_png
    from ..plotting.fit import plot_fit
    from ..provenance import provenance

    report = {**result.to_json(), "provenance": provenance(base)}
    overrides = _overrides(result)
    figure = plot_fit(result)
    with atomic_directory(out) as tmp:
        (tmp / "fit.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        (tmp / "params.json").write_text(json.dumps(overrides, indent=2) + "\n", encoding="utf-8")
        write_png(figure, tmp / "fit.png", 110)
    summary = ", ".join(
        # the 95 % interval, numerical floor included (a bare standard error leaves the solver's error out)
        f"{e.name} {e.estimate:.6g} {e.unit} (95 % {e.ci95[0]:.6g} to {e.ci95[1]:.6g}; {e.identified}"
        f"{' with ' + e.partner if e.partner else ''})"
        for e in result.parameters
    )
    off = f", offset {result.offset_m * 1e3:+.3f} mm" if offset else ""
    typer.echo(f"{out}/: {', '.join(OUTPUT_FILES)}; {result.status}; {summary}{off}; rms residual {result.rms_residual_m * 1e3:.3g} mm")
    if not result.converged:
        raise SystemExit(EXIT_NOT_CONVERGED)


def _overrides(result) -> dict:
    """``params.json``: every value that differs from the defaults (the fixed ones the fit used
    and the estimates), as ``{name: {value, unit, source}}`` (read by ``--params``)."""
    from ..params import SPECS, Parameters

    default = Parameters.default().as_dict()
    fitted = result.fitted_parameters().as_dict()
    estimates = {e.name: e for e in result.parameters}
    out = {}
    for name, value in fitted.items():
        if name in estimates:
            e = estimates[name]
            out[name] = {"value": value, "unit": SPECS[name].unit, "source": f"buccalmass fit ({e.identified}; stderr {e.stderr:.3g} {e.unit})"}
        elif value != default[name]:
            out[name] = {"value": value, "unit": SPECS[name].unit, "source": "fixed during the fit (--set/--params)"}
    return out
