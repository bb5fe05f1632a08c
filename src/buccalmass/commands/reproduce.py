"""``buccalmass reproduce``: the paper's analyses (Figs 4-7) as figures, ``report.md`` and ``summary.json``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import compile_notice, parameters

__all__ = ["run"]


def run(out: Path, set_values: Optional[List[str]], params_file: Optional[Path]) -> None:
    """Check the inputs, reproduce the analyses into ``out`` and print what was written.

    Parameters
    ----------
    out : Path
        Output folder.
    set_values : list of str or None
        ``--set NAME=VALUE`` texts [SI units].
    params_file : Path or None
        ``--params`` file of overrides.
    """
    from ..io import check_writable
    from ..provenance import provenance
    from ..reproduce import run_reproduction

    check_writable(out, directory=True)
    params = parameters(set_values, params_file)
    with compile_notice():
        summary = run_reproduction(out, params, provenance=provenance(params))
    typer.echo(f"{out}/: report.md, summary.json and {len(summary['figures'])} figures written")
