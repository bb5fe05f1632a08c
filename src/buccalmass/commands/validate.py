"""``buccalmass validate``: the model against published animal measurements (equivalence tests)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import compile_notice, parameters

__all__ = ["run"]


def run(out: Path, data: Optional[List[Path]], set_values: Optional[List[str]], params_file: Optional[Path]) -> None:
    """Check the inputs (every ``--data`` file read first), validate into ``out``, print the counts.

    Parameters
    ----------
    out : Path
        Output folder.
    data : list of Path or None
        The user's measurement tables or curves.
    set_values : list of str or None
        ``--set NAME=VALUE`` texts [SI units].
    params_file : Path or None
        ``--params`` file of overrides.
    """
    from ..io import check_writable
    from ..provenance import provenance
    from ..validation.animals import load_data
    from ..validation.report import run_validation

    check_writable(out, directory=True)
    for path in data or []:
        load_data(path)  # a bad file fails now, before any work
    params = parameters(set_values, params_file)
    with compile_notice():
        result = run_validation(out, params, data or [], provenance=provenance(params))
    c = result["counts"]
    typer.echo(f"{out}/: validation.md, validation.json and {len(result['figures'])} figures written "
               f"({c['equivalent']} equivalent, {c['not_equivalent']} not equivalent, {c['not_tested']} not tested)")
