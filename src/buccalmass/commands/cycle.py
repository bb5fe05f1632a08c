"""``buccalmass cycle``: the closed loop's periodic orbit, its Floquet multipliers (saltation
matrices at every event), its phase response and its response to a load; optionally the cycle
continued in a threshold or the load magnitude."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import List, Optional

import typer

from ..cli import app
from .common import compile_notice as _compile_notice
from .common import parameters as _params
from ..errors import InputError


def _load_option(text: Optional[str]):
    """(load, magnitude [N]) of --load: a built-in name or TOML file, or a number of newtons (a
    static load F x g)."""
    if text is None:
        return None, None
    try:
        value = float(text)
    except ValueError:
        return text, None
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"--load {text}: a static load must be a number of newtons >= 0")
    return None, value


def _values(text: str) -> list[float]:
    try:
        lo, hi, n = text.split(":")
        lo, hi, n = float(lo), float(hi), int(n)
    except ValueError:
        raise InputError(f"--values {text!r}: expected LO:HI:N (N values from LO to HI)") from None
    if n < 2 or not lo < hi:
        raise InputError(f"--values {text!r}: need LO < HI and N >= 2")
    import numpy as np

    return list(np.linspace(lo, hi, n))


@app.command("cycle")
def cycle_command(
    controller: str = typer.Option(..., "--controller", help="A built-in controller (reduced-bite, reduced-swallow, boolean-bite, boolean-swallow, boolean-reject) or a TOML file."),
    out: Path = typer.Option(..., "--out", help="Folder for cycle.json, cycle.png (and branch.json, branch.png with --continue)."),
    load: Optional[str] = typer.Option(None, "--load", help="A load (seaweed or a TOML file; unbreakable), or a number: a static load F x g [N]."),
    threshold: Optional[List[str]] = typer.Option(None, "--threshold", help="A comparator's threshold: NAME=VALUE [signal units] (repeatable)."),
    continue_in: Optional[str] = typer.Option(None, "--continue", help="Continue the cycle in a comparator's threshold (its name) or 'load' [N]."),
    values: Optional[str] = typer.Option(None, "--values", help="LO:HI:N: N values from LO to HI of the --continue parameter, in its unit (the comparator's signal unit; newtons for load)."),
    prc_samples: int = typer.Option(200, "--prc-samples", help="Number of phases at which the phase response curve is given [-]."),
    rtol: float = typer.Option(1e-10, "--rtol", help="Relative tolerance of the integration [-], 1e-12 to 1e-6."),
    set_values: Optional[List[str]] = typer.Option(None, "--set", help="Change a parameter: NAME=VALUE (SI units)."),
) -> None:
    """The closed-loop cycle: period, Floquet multipliers, phase response, response to load."""
    from ..control.floquet import HybridLoop, continue_cycle, cycle_report, periodic_orbit
    from ..io import atomic_directory, atomic_path, check_writable
    from ..plotting.cycle import plot_branch, plot_cycle
    from ..provenance import provenance

    check_writable(out, directory=True)
    if not (1e-12 <= rtol <= 1e-6):
        raise InputError(f"--rtol {rtol:g}: must be between 1e-12 and 1e-6")
    if not (10 <= prc_samples <= 10000):
        raise InputError(f"--prc-samples {prc_samples}: must be between 10 and 10000")
    if (continue_in is None) != (values is None):
        raise InputError("--continue and --values go together")
    thresholds = {}
    for text in threshold or []:
        name, sep, v = text.partition("=")
        try:
            thresholds[name.strip()] = float(v)
        except ValueError:
            raise InputError(f"--threshold {text!r}: expected NAME=VALUE") from None
        if not sep:
            raise InputError(f"--threshold {text!r}: expected NAME=VALUE")
    load_obj, load_n = _load_option(load)
    params = _params(set_values, None)
    grid = _values(values) if values is not None else None
    with _compile_notice():
        loop = HybridLoop(controller, params, load=load_obj, load_n=load_n, thresholds=thresholds, rtol=rtol)
        if continue_in is not None and continue_in != "load":
            loop.controller.comparator(continue_in)  # a bad name fails before the work
        cyc = periodic_orbit(loop)
        report = cycle_report(cyc, n_samples=prc_samples)
        rows = None
        if continue_in is not None:
            rows = continue_cycle(controller, grid, parameter=continue_in, params=params, load=load_obj, load_n=load_n,
                                  thresholds=thresholds, rtol=rtol)
    report["provenance"] = provenance(params)
    figure = plot_cycle(report)
    with atomic_directory(out) as folder:
        with atomic_path(folder / "cycle.json") as tmp:
            tmp.write_text(json.dumps(report, indent=1, default=str))
        with atomic_path(folder / "cycle.png") as tmp:
            figure.savefig(tmp, format="png", dpi=110)
        if rows is not None:
            unit = "N" if continue_in == "load" else ""
            with atomic_path(folder / "branch.json") as tmp:
                tmp.write_text(json.dumps({"parameter": continue_in, "rows": rows}, indent=1, default=str))
            with atomic_path(folder / "branch.png") as tmp:
                plot_branch(rows, continue_in, unit).savefig(tmp, format="png", dpi=110)
    mods = ", ".join(f"{m:.4g}" for m in report["multiplier_moduli"])
    extra = ", branch.json, branch.png" if rows is not None else ""
    typer.echo(f"{out}/: cycle.json, cycle.png{extra}; period {report['period_s']:.9g} s ({report['behaviour']}), "
               f"|multipliers| {mods}, dT/dload {report['dperiod_dload_s_per_n']:.5g} s/N")
