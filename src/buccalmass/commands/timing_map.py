"""``buccalmass timing-map``: peak protraction over I1/I3 onset delay x I1/I3 frequency, with the
bite/swallow boundary, as a figure and NetCDF."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ..errors import InputError
from .common import compile_notice, parameters

__all__ = ["run"]


def run(out: Path, grid: str, set_values: Optional[List[str]]) -> None:
    """Check the inputs, compute the map, write ``out/timing_map.png`` and ``.nc``, print the grid.

    Parameters
    ----------
    out : Path
        Output folder.
    grid : str
        ``N`` (N x N) or ``NxM`` (onset delays x frequencies).
    set_values : list of str or None
        ``--set NAME=VALUE`` texts [SI units].
    """
    from ..analysis.timing import timing_map as compute
    from ..io import atomic_directory, atomic_path, check_writable
    from ..io import write_png
    from ..plotting.timing import plot_timing_map
    from ..progress import progress_bar
    from ..provenance import provenance, provenance_attrs

    check_writable(out, directory=True)
    parts = grid.lower().split("x")
    try:
        shape = tuple(int(x) for x in parts)
    except ValueError:
        raise InputError(f"--grid {grid!r}: expected N or NxM with whole numbers") from None
    params = parameters(set_values, None)
    with compile_notice(), progress_bar("timing map", delay_s=0.0) as progress:
        ds = compute(shape[0] if len(shape) == 1 else shape, params, progress=progress)
    ds.attrs.update(provenance_attrs(provenance(params)))
    figure = plot_timing_map(ds)
    with atomic_directory(out) as folder:
        with atomic_path(folder / "timing_map.png") as tmp:
            write_png(figure, tmp, 120)
        with atomic_path(folder / "timing_map.nc") as tmp:
            ds.to_netcdf(tmp)
    grid_text = " x ".join(str(n) for n in ds.sizes.values()) + f" grid over {', '.join(map(str, ds.sizes))}"
    typer.echo(f"{out}/: timing_map.png, timing_map.nc ({grid_text})")
