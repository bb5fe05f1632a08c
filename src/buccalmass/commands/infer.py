"""``buccalmass infer``: the motor pattern (stimulus of I2 and I1/I3) that reproduces measured kinematics.

Parses, loads, calls :func:`buccalmass.inference.infer` and writes ``DIR/infer.json``,
``DIR/stimulus.csv`` (the best pattern; ``simulate --stimulus`` reads it) and ``DIR/infer.png``
all at once: the folder is written beside the target and moved into place at the end, so an
error or Ctrl-C leaves nothing half-written.  Exit codes: 0 converged, 2 bad input (nothing
written), 3 (:data:`buccalmass.fitting.EXIT_NOT_CONVERGED`) not converged (outputs written).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import List, Optional

import typer

from ..errors import InputError
from ..io import atomic_directory, check_out_folder
from .common import parameters

OUTPUT_FILES = ("infer.json", "stimulus.csv", "infer.png")


def _bursts(text: str) -> tuple[int, int]:
    """``i2=N,i1i3=M`` → (N, M)."""
    counts = {"i2": 1, "i1i3": 1}
    for part in (p for p in text.split(",") if p.strip()):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in counts:
            raise InputError(f"--bursts {text!r}: expected i2=N,i1i3=M (bursts per muscle)")
        try:
            n = int(value)
        except ValueError:
            raise InputError(f"--bursts {text!r}: {value.strip()!r} is not a whole number") from None
        if not 0 <= n <= 4:
            raise InputError(f"--bursts {text!r}: give 0 to 4 bursts per muscle")
        counts[name] = n
    if counts["i2"] + counts["i1i3"] == 0:
        raise InputError(f"--bursts {text!r}: at least one burst in all")
    return counts["i2"], counts["i1i3"]


def run(
    data: List[Path],
    out: Path,
    pattern: str,
    bursts: str,
    interval: float,
    bound: Optional[List[str]],
    free: Optional[List[str]],
    offset: bool,
    set_values: Optional[List[str]],
    params_file: Optional[Path],
    starts: int,
    seed: int,
    profiles: bool,
) -> None:
    """Check every input, infer the pattern, write ``out/`` and print the summary line; exit 3 if not converged.

    Parameters
    ----------
    data : list of Path
        Measured trace CSVs of one behaviour (``time_s`` and ``x_m`` [m] or ``x_mm`` [mm]).
    out : Path
        Output folder.
    pattern : str
        ``"bursts"`` or ``"piecewise"``.
    bursts : str
        Bursts per muscle, ``i2=N,i1i3=M``.
    interval : float
        Interval of the piecewise pattern [s].
    bound : list of str or None
        ``FEATURE=LOW:HIGH`` bounds of features [s] or [Hz].
    free : list of str or None
        Model parameters fitted jointly: ``NAME`` or ``NAME=LOW:HIGH`` [SI units].
    offset : bool
        Also fit one constant position offset shared by all traces.
    set_values : list of str or None
        ``--set NAME=VALUE`` texts of fixed parameters [SI units].
    params_file : Path or None
        ``--params`` file of overrides.
    starts : int
        Sobol starts over the bounds, 1 to 4096.
    seed : int
        Seed of the Sobol starts.
    profiles : bool
        Profile-likelihood intervals and verdicts (bursts); ``False``: linearised intervals only.
    """
    from ..fitting import EXIT_NOT_CONVERGED, parse_free, read_trace
    from ..inference import BurstPattern, InferProblem, PiecewisePattern, infer, parse_bound

    check_out_folder(out, "infer.json")
    if pattern == "bursts":
        shape = BurstPattern(*_bursts(bursts))
    elif pattern == "piecewise":
        if not (interval == interval and 0.05 <= interval <= 60.0):
            raise InputError(f"--interval {interval:g}: give an interval from 0.05 to 60 s")
        shape = PiecewisePattern(interval)
    else:
        raise InputError(f"--pattern {pattern!r}: use bursts or piecewise")
    if isinstance(starts, bool) or starts < 1 or starts > 4096:
        raise InputError(f"--starts {starts}: give a whole number from 1 to 4096")
    traces = [read_trace(d) for d in data]
    base = parameters(set_values, params_file)
    bounds = dict(parse_bound(b) for b in (bound or []))
    problem = InferProblem(traces, shape, [parse_free(f) for f in (free or [])], base, bounds, fit_offset=offset)

    from rich.console import Console

    console = Console(stderr=True)
    with console.status("inferring") as status:
        result = infer(problem, n_starts=starts, seed=seed, profiles=profiles, progress=lambda text: status.update(f"infer: {text}"))

    from ..io import write_png
    from ..plotting.infer import plot_infer
    from ..provenance import provenance

    report = {**result.to_json(), "provenance": provenance(base)}
    figure = plot_infer(result)
    stim = result.stimulus
    with atomic_directory(out) as tmp:
        (tmp / "infer.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        (tmp / "stimulus.csv").write_text(stim.to_frame().to_csv(index=False, float_format="%.17g"), encoding="utf-8")
        write_png(figure, tmp / "infer.png", 110)
    typer.echo(f"{out}/: {', '.join(OUTPUT_FILES)}; {result.status}; {summary(result)}; rms residual {report['rms_residual_m'] * 1e3:.3g} mm")
    if not result.converged:
        raise SystemExit(EXIT_NOT_CONVERGED)


def summary(result) -> str:
    """One line: each burst's onset-offset and frequency (bursts), or the chosen penalty (piecewise).

    Parameters
    ----------
    result : buccalmass.inference.InferResult
        The inference's result.

    Returns
    -------
    str
        The line (times [s], frequencies [Hz]).
    """
    if result.piecewise:
        return f"piecewise, lambda {result.penalty['lambda']:g} (GCV), {result.penalty['effective_dof']:.1f} effective unknowns"
    parts = []
    for muscle, bursts in result.bursts.items():
        for b in bursts:
            parts.append(f"{muscle} {b['onset_s']['estimate']:.3f}-{b['offset_s']['estimate']:.3f} s at {b['frequency_hz']['estimate']:.3g} Hz")
    lag = result.features.get("i1i3_lag_s")
    if lag:
        parts.append(f"I1/I3 onset - I2 onset {lag['estimate']:+.3f} s ({lag['identified']})")
    return ", ".join(parts)
