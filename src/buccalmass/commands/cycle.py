"""``buccalmass cycle``: the closed loop's periodic orbit, its Floquet multipliers (saltation
matrices at every event), its phase response and its response to a load; optionally the cycle
continued in a threshold or the load magnitude."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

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


def run(
    *,
    controller,
    out,
    load,
    threshold,
    continue_in,
    values,
    prc_samples,
    rtol,
    set_values,
) -> None:
    """The closed-loop cycle: period, Floquet multipliers, phase response, response to load.

    Parameters
    ----------
    controller : str
        ``--controller`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    out : Path
        ``--out`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    load : str or None
        ``--load`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    threshold : list of str or None
        ``--threshold`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    continue_in : str or None
        ``--continue`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    values : str or None
        ``--values`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    prc_samples : int
        ``--prc-samples`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    rtol : float
        ``--rtol`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    set_values : list of str or None
        ``--set`` of ``buccalmass cycle`` (its ``--help``: units and ranges).
    """
    from ..control.floquet import HybridLoop, continue_cycle, cycle_report, periodic_orbit
    from ..io import check_writable, write_json_and_figures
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
    documents, figures = {"cycle.json": report}, {"cycle.png": plot_cycle(report)}
    if rows is not None:
        documents["branch.json"] = {"parameter": continue_in, "rows": rows}
        figures["branch.png"] = plot_branch(rows, continue_in, "N" if continue_in == "load" else "")
    write_json_and_figures(out, documents, figures)
    mods = ", ".join(f"{m:.4g}" for m in report["multiplier_moduli"])
    extra = ", branch.json, branch.png" if rows is not None else ""
    typer.echo(f"{out}/: cycle.json, cycle.png{extra}; period {report['period_s']:.9g} s ({report['behaviour']}), "
               f"|multipliers| {mods}, dT/dload {report['dperiod_dload_s_per_n']:.5g} s/N")
