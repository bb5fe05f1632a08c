"""``buccalmass bifurcation``: equilibria as I2 activation grows at several I1/I3 levels, and the
reverse, folds marked, as a figure and NetCDF."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ..errors import InputError
from .common import activation, compile_notice, parameters

__all__ = ["run"]


def run(out: Path, levels: str, set_values: Optional[List[str]]) -> None:
    """Check the inputs, compute both sweeps, write ``out/bifurcation*.{png,nc}``, print the files.

    Parameters
    ----------
    out : Path
        Output folder.
    levels : str
        Activations of the held muscle, comma-separated, 0 to 1 [-].
    set_values : list of str or None
        ``--set NAME=VALUE`` texts [SI units].
    """
    from ..analysis.equilibrium_figures import bifurcation as compute
    from ..io import atomic_directory, atomic_path, check_writable
    from ..io import write_png
    from ..plotting.bifurcation import plot_bifurcation
    from ..provenance import provenance, provenance_attrs

    check_writable(out, directory=True)
    held = tuple(activation(text.strip(), "--levels") for text in levels.split(",") if text.strip())
    if not held:
        raise InputError("--levels: give at least one activation between 0 and 1")
    params = parameters(set_values, None)
    with compile_notice():
        sweeps = {sweep: compute(params, sweep=sweep, levels=held) for sweep in ("i2", "i1i3")}
    figure = plot_bifurcation(sweeps["i2"], sweeps["i1i3"])
    attrs = provenance_attrs(provenance(params))
    with atomic_directory(out) as folder:
        with atomic_path(folder / "bifurcation.png") as tmp:
            write_png(figure, tmp, 110)
        for sweep, ds in sweeps.items():
            ds.attrs.update(attrs)
            with atomic_path(folder / f"bifurcation_{sweep}.nc") as tmp:
                ds.to_netcdf(tmp, engine="h5netcdf")
    typer.echo(f"{out}/: bifurcation.png, bifurcation_i2.nc, bifurcation_i1i3.nc")
