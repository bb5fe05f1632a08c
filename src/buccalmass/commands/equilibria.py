"""``buccalmass equilibria``: every equilibrium and zone of neutral stability at constant
activations, with stability, as text (the analysis returns data; this module words it) or JSON."""

from __future__ import annotations

import json
from typing import List, Optional

import typer

from .common import activation, compile_notice, parameters

__all__ = ["format_equilibria_report", "run"]


def run(i2: str, i1i3: str, as_json: bool, set_values: Optional[List[str]]) -> None:
    """Check the activations, find the equilibria, print the report.

    Parameters
    ----------
    i2 : str
        I2 activation as given, 0 to 1 [-].
    i1i3 : str
        I1/I3 activation as given, 0 to 1 [-].
    as_json : bool
        Print the report as JSON instead of text.
    set_values : list of str or None
        ``--set NAME=VALUE`` texts [SI units].
    """
    from ..analysis.equilibria_report import equilibria_report

    params = parameters(set_values, None)
    act_i2, act_i1i3 = activation(i2, "--i2"), activation(i1i3, "--i1i3")
    with compile_notice():
        report = equilibria_report(act_i2, act_i1i3, params)
    typer.echo(json.dumps(report, indent=2) if as_json else format_equilibria_report(report))


def format_equilibria_report(report: dict) -> str:
    """Human-readable text of :func:`~buccalmass.analysis.equilibria_report.equilibria_report`: one labelled coordinate per line.

    Two coordinates are shown, never mixed on one line: ``x``, the sphere's
    displacement from rest in buccal-mass lengths [BML], and ``X``, the position of
    the sphere's centre relative to the I1/I3 ring plane, anterior positive [mm].

    Parameters
    ----------
    report : dict
        The report (:func:`~buccalmass.analysis.equilibria_report.equilibria_report`).

    Returns
    -------
    str
        The text, several lines.
    """
    bml_mm = 1e3 * report["buccal_mass_length_m"]
    lines = [
        f"Equilibria at Act_I2 = {report['act_i2']:.3f}, Act_I1I3 = {report['act_i1i3']:.3f} "
        f"(scanned x = {report['range_bml'][0]:g} to {report['range_bml'][1]:g} BML)",
        f"  x: displacement of the sphere from rest [BML; 1 BML = {bml_mm:.2f} mm]",
        "  X: sphere centre relative to the I1/I3 ring plane, anterior positive [mm]",
    ]
    reached = report.get("reached_from_rest_bml")
    if reached is not None:
        lines.append(f"  reached from rest: a run from rest (0 BML) at these activations settles at {reached:+.4f} BML")
    if not report["equilibria"]:
        lines.append("  none")
    for k, e in enumerate(report["equilibria"], start=1):
        lines.append(f"  {k}. {e['kind']}, {e['stability']}")
        if e["kind"] == "zone":
            lines.append(f"       x = {e['lo_bml']:+.4f} .. {e['hi_bml']:+.4f} BML")
            lines.append(f"       X = {1e3 * e['lo_m']:+.3f} .. {1e3 * e['hi_m']:+.3f} mm")
            if reached is not None and e["lo_bml"] - 1e-3 <= reached <= e["hi_bml"] + 1e-3 and not e["lo_bml"] - 1e-3 <= 0.0 <= e["hi_bml"] + 1e-3:
                edge = "posterior" if abs(reached - e["lo_bml"]) <= abs(reached - e["hi_bml"]) else "anterior"
                lines.append(f"       the run from rest stops at its {edge} edge; the rest of the zone is reached only from starts anterior of it")
        else:
            lines.append(f"       x = {e['position_bml']:+.4f} BML")
            lines.append(f"       X = {1e3 * e['position_m']:+.3f} mm")
        for g in e["edges"]:
            if g["branch"] == "none":
                lines.append(f"       {g['side']} edge: at the end of the scanned range")
                continue
            ev = ", ".join(f"{re:.3g}{im:+.3g}j" if im else f"{re:.3g}" for re, im in g["eigenvalues_quasi_static_per_s"])
            label = f"{g['side']} edge, {g['branch']} branch" if e["kind"] == "zone" else f"{g['branch']} branch"
            lines.append(
                f"       {label}: x = {g['x_bml']:+.4f} BML, "
                f"dF/dX = {g['force_slope_n_per_m']:.3g} N/m, eigenvalues (quasi-static) {ev} 1/s, "
                f"{'attracting' if g['attracting'] else 'repelling'}"
            )
    return "\n".join(lines)
