"""``buccalmass sensitivity``: Sobol' or Morris indices of the summary outputs, samples run as a sweep."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

__all__ = ["run"]


def run(
    spec_file: Path,
    method: str,
    out: Path,
    n: Optional[int],
    scheduler: Optional[str],
    workers: Optional[int],
    overwrite: bool,
) -> None:
    """Check the inputs, run the samples as a sweep, analyse, write ``out/`` and print the indices.

    Parameters
    ----------
    spec_file : Path
        Sweep spec (TOML) whose factors are ranges, or a shipped example's name.
    method : str
        ``"sobol"`` or ``"morris"``.
    out : Path
        Output folder.
    n : int or None
        Base samples (sobol) or trajectories (morris); ``None``: 256 / 64.
    scheduler : str or None
        Address of an existing Dask cluster.
    workers : int or None
        Worker processes of the local cluster.
    overwrite : bool
        Replace samples made from a different spec.
    """
    from ..errors import InputError
    from ..io import atomic_path, atomic_write_text
    from ..provenance import provenance
    from ..sweeps import sensitivity as sa
    from ..sweeps.run import plan_sweep, run_sweep
    from ..sweeps.spec import load_spec
    from .sweep import check_cluster_options

    check_cluster_options(scheduler, workers)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if n is None:
        n = 256 if method == "sobol" else 64
    spec = sa.check_for_sensitivity(load_spec(spec_file, design_required=False), method, n)
    plan = plan_sweep(spec, out / "samples.zarr", overwrite=overwrite)
    typer.echo(f"{method}: N = {n}, {len(spec.factors)} factors, {spec.n_members:,} runs")
    run_sweep(plan, scheduler=scheduler, workers=workers, echo=typer.echo)

    import pandas as pd
    import xarray as xr

    with xr.open_zarr(plan.out) as ds:
        result = sa.analyze(spec, ds.load())
    if not result["indices"]:
        raise InputError(f"{out}: no output could be analysed: " + "; ".join(f"{k}: {v}" for k, v in result["skipped"].items()))
    atomic_write_text(out / "indices.json", json.dumps(result["indices"], indent=2) + "\n")
    note = sa.convergence_note(spec, result)
    convergence = {"method": method, "n": n, "n_half": n // 2, "runs": spec.n_members, "conf_level": sa.CONF_LEVEL,
                   "bootstrap_resamples": sa.RESAMPLES, "half": result["half"], "note": note, "skipped": result["skipped"],
                   "provenance": provenance(spec.base_parameters())}
    atomic_write_text(out / "convergence.json", json.dumps(convergence, indent=2) + "\n")
    rows = sa.to_rows(spec, result)
    atomic_write_text(out / "indices.csv", pd.DataFrame(rows).to_csv(index=False, float_format="%.6g"))
    from ..io import write_png
    from ..plotting.sensitivity import plot_sensitivity

    fig = plot_sensitivity(result["indices"], method, n)
    with atomic_path(out / "sensitivity.png") as tmp:
        write_png(fig, tmp, 110)
    main_key = "ST" if method == "sobol" else "mu_star"
    for output, table in result["indices"].items():
        ranked = sorted(table.items(), key=lambda kv: -kv[1][main_key])
        shown = ", ".join(f"{f} {v[main_key]:.3g}+-{v[main_key + '_conf']:.2g}" for f, v in ranked)
        typer.echo(f"  {output}: {main_key} {shown}")
    for output, reason in result["skipped"].items():
        typer.echo(f"  {output}: not analysed ({reason})")
    typer.echo(f"convergence: {note}")
    typer.echo(f"{out}/: indices.json, indices.csv, convergence.json, sensitivity.png, samples.zarr")
