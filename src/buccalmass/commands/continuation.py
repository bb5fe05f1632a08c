"""``buccalmass continue``: pseudo-arclength continuation of the equilibria in one parameter,
with stability, folds and (optionally) the folds continued in a second parameter."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import compile_notice as _compile_notice
from .common import parameters as _params
from ..errors import InputError


def _range(text: str, option: str) -> tuple[float, float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"{option} {text!r}: expected two numbers LO,HI") from None
    if not lo < hi:
        raise InputError(f"{option} {text!r}: need LO < HI")
    return lo, hi


def run(
    *,
    parameter,
    over,
    out,
    i2,
    i1i3,
    second,
    second_range,
    step,
    set_values,
) -> None:
    """Equilibria and stick-zone edges continued in one parameter: stability, folds, fold curves.

    Parameters
    ----------
    parameter : str
        ``--parameter`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    over : str
        ``--range`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    out : Path
        ``--out`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    i2 : float
        ``--i2`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    i1i3 : float
        ``--i1i3`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    second : str or None
        ``--second`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    second_range : str or None
        ``--second-range`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    step : float
        ``--step`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    set_values : list of str or None
        ``--set`` of ``buccalmass continue`` (its ``--help``: units and ranges).
    """
    from ..analysis.continuation import ContinuationProblem, continuation_report, continue_equilibria, continue_fold
    from ..io import check_writable, write_json_and_figures
    from ..plotting.continuation import plot_continuation
    from ..provenance import provenance

    check_writable(out, directory=True)
    lo, hi = _range(over, "--range")
    if (second is None) != (second_range is None):
        raise InputError("--second and --second-range go together")
    if not (0.0 < step <= 0.05):
        raise InputError(f"--step {step:g}: must be in (0, 0.05]")
    params = _params(set_values, None)
    prob = ContinuationProblem(parameter, act_i2=i2, act_i1i3=i1i3, params=params)
    if second is not None:
        s_lo, s_hi = _range(second_range, "--second-range")
        ContinuationProblem(second, act_i2=i2, act_i1i3=i1i3, params=params)  # checks the name
        if second == parameter:
            raise InputError("--second must differ from --parameter")
    with _compile_notice():
        branches = continue_equilibria(prob, (lo, hi), ds=step)
        curves = []
        if second is not None:
            for b in branches:
                for f in b.folds:
                    if f.kind == "smooth":
                        curves.append(continue_fold(prob, f, second, (s_lo, s_hi), ds=step))
    report = continuation_report(prob, branches, curves)
    report["provenance"] = provenance(params)
    write_json_and_figures(out, {"continuation.json": report}, {"continuation.png": plot_continuation(report)})
    folds = ", ".join(f"{f['value']:.6g} ({f['branch'][0]}, X {f['x_bml']:.4f} BML)" for f in report["folds"]) or "none"
    typer.echo(f"{out}/: continuation.json, continuation.png; {len(branches)} curves; folds in {parameter}: {folds}")
