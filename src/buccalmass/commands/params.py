"""``buccalmass params``: every parameter with its value, unit and source (the names ``--set`` takes)."""

from __future__ import annotations

import json

import typer

__all__ = ["run"]


def run(as_json: bool, printed: bool) -> None:
    """Print the parameter table, as a text table or as JSON.

    Parameters
    ----------
    as_json : bool
        Print ``{name: {value, unit, source, ...}}`` as JSON.
    printed : bool
        Table 1 exactly as printed in the paper (misprints included) instead of the defaults.
    """
    from ..params import Parameters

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
