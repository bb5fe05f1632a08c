"""Where an output came from: package version, command line, changed parameters.

Every output the package writes records the same three facts, built here once:

* the package version (:data:`buccalmass.__version__`),
* the command line that made it (as the user typed it, shell-quoted),
* every parameter whose value differs from :meth:`Parameters.default`, with its
  value, default and unit (SI).

Use :func:`provenance` to build the record, then the helper for the format:

* NetCDF / Zarr attributes: ``ds.attrs.update(provenance_attrs(record))``
  (flat strings and numbers, which both formats store);
* JSON (``summary.json``): ``summary["provenance"] = record``;
* Markdown (``report.md``): ``provenance_markdown(record)``;
* CSV and other files without a place for metadata: a sidecar JSON file
  ``<file>.provenance.json`` beside them, :func:`buccalmass.io.write_sidecar` (atomic).

The command line is the one :func:`buccalmass.cli.main` received
(:func:`set_command_line`); from Python it is the process's own (``python script.py ...``).

Examples
--------
>>> from buccalmass.params import Parameters
>>> rec = provenance(Parameters.default().replace(i2_max_force=0.72), ["simulate", "--set", "i2_max_force=0.72"])
>>> rec["command"], list(rec["parameters_changed"])
('buccalmass simulate --set i2_max_force=0.72', ['i2_max_force'])
>>> rec["parameters_changed"]["i2_max_force"]["value"]
0.72
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from typing import Any, Sequence

__all__ = [
    "provenance",
    "changed_parameters",
    "provenance_attrs",
    "provenance_markdown",
    "set_command_line",
    "command_line",
]

_COMMAND_LINE: list[str] | None = None


def set_command_line(argv: Sequence[str] | None) -> None:
    """Record the arguments the command line was called with (without the program name).

    Parameters
    ----------
    argv : sequence of str or None
        The arguments; ``None`` forgets them.
    """
    global _COMMAND_LINE
    _COMMAND_LINE = None if argv is None else [str(a) for a in argv]


def command_line(argv: Sequence[str] | None = None) -> str:
    """The command, shell-quoted: ``buccalmass ARGS...`` from ``argv`` or the command line
    :func:`buccalmass.cli.main` recorded; otherwise (called from Python) the process's own,
    ``python SCRIPT ARGS...``.

    Parameters
    ----------
    argv : sequence of str or None
        The arguments; ``None``: the recorded ones, or the process's.

    Returns
    -------
    str
        The command, shell-quoted.
    """
    if argv is None and _COMMAND_LINE is None:
        return shlex.join([Path(sys.executable).name, *sys.argv])
    return shlex.join(["buccalmass", *[str(a) for a in (argv if argv is not None else _COMMAND_LINE)]])


def changed_parameters(params) -> dict[str, dict[str, Any]]:
    """``{name: {"value", "default", "unit"}}`` for each parameter that differs from the defaults [SI].

    Parameters
    ----------
    params : Parameters or None
        The parameter set [SI units]; ``None``: none changed.

    Returns
    -------
    dict
        ``{name: {value, default, unit}}``.
    """
    from .params import SPECS, Parameters

    if params is None:
        return {}
    default = Parameters.default().as_dict()
    out = {}
    for name, value in params.as_dict().items():
        if value != default[name]:
            out[name] = {"value": value, "default": default[name], "unit": SPECS[name].unit}
    return out


def provenance(params=None, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """The provenance record of an output.

    Parameters
    ----------
    params : Parameters, optional
        The parameter set used (``None``: no model parameters involved).
    argv : sequence of str, optional
        The command's arguments; default the recorded command line (or ``sys.argv``).

    Returns
    -------
    dict
        ``{"package": "buccalmass", "version", "command", "parameters": "default" |
        "modified", "parameters_changed": {name: {value, default, unit}}}``.
    """
    from . import __version__

    changed = changed_parameters(params)
    return {
        "package": "buccalmass",
        "version": __version__,
        "command": command_line(argv),
        "parameters": "modified" if changed else "default",
        "parameters_changed": changed,
    }


def provenance_attrs(record: dict[str, Any]) -> dict[str, str | float]:
    """Flat attributes for NetCDF / Zarr: strings and numbers only.

    ``buccalmass_version``, ``command``, ``parameters`` ("default"/"modified"),
    ``parameters_changed`` (the JSON of the changed set) and one
    ``parameter_<name>`` [SI, unit in the JSON] per changed parameter.

    Parameters
    ----------
    record : dict
        The record (:func:`provenance`).

    Returns
    -------
    dict
        ``{attribute: str or float}``.
    """
    attrs: dict[str, str | float] = {
        "buccalmass_version": record["version"],
        "command": record["command"],
        "parameters": record["parameters"],
        "parameters_changed": json.dumps(record["parameters_changed"], sort_keys=True),
    }
    for name, entry in record["parameters_changed"].items():
        attrs[f"parameter_{name}"] = float(entry["value"])
    return attrs


def provenance_markdown(record: dict[str, Any]) -> str:
    """A ``## Provenance`` section for a markdown report.

    Parameters
    ----------
    record : dict
        The record (:func:`provenance`).

    Returns
    -------
    str
        The section, Markdown.
    """
    lines = [
        "## Provenance",
        "",
        f"- buccalmass {record['version']}",
        f"- command: `{record['command']}`",
    ]
    changed = record["parameters_changed"]
    if not changed:
        lines.append("- parameters: the defaults (`buccalmass params`)")
    else:
        lines.append("- parameters changed from the defaults:")
        lines += [f"  - `{n}` = {e['value']:.6g} {e['unit']} (default {e['default']:.6g})" for n, e in changed.items()]
    return "\n".join(lines) + "\n"
