"""``buccalmass sweep``: a parameter/stimulus sweep on Dask into a Zarr store (docs/sweeps.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

__all__ = ["check_cluster_options", "run"]


def check_cluster_options(scheduler: Optional[str], workers: Optional[int]) -> None:
    """Fail now if the cluster options contradict each other or are malformed.

    Parameters
    ----------
    scheduler : str or None
        Address of an existing Dask cluster (``tcp://HOST:PORT``).
    workers : int or None
        Worker processes of a local cluster, >= 1.
    """
    from ..errors import InputError

    if scheduler is not None and workers is not None:
        raise InputError("give --scheduler (an existing cluster) or --workers (a local one), not both")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if scheduler is not None and "://" not in scheduler:
        raise InputError(f"--scheduler {scheduler!r}: expected an address like tcp://HOST:PORT")


def run(
    spec_file: Path,
    out: Path,
    scheduler: Optional[str],
    workers: Optional[int],
    overwrite: bool,
    chunk_size: Optional[int],
) -> None:
    """Check the inputs, run (or resume) the sweep into ``out``, print the throughput.

    Parameters
    ----------
    spec_file : Path
        Sweep spec (TOML), or a shipped example's name.
    out : Path
        Zarr store to write (resumed if it exists).
    scheduler : str or None
        Address of an existing Dask cluster (``tcp://HOST:PORT``).
    workers : int or None
        Worker processes of the local cluster; ``None``: one per core.
    overwrite : bool
        Replace a store made from a different spec.
    chunk_size : int or None
        Members per task; ``None``: chosen from the sweep's size.
    """
    import contextlib
    import time

    from ..sweeps.cluster import ClusterClient, starts_before_the_plan
    from ..sweeps.spec import check_out, load_spec

    t0 = time.perf_counter()
    check_cluster_options(scheduler, workers)
    check_out(out)
    spec = load_spec(spec_file)  # ~1 ms for an open-loop spec (it imports nothing heavy)
    # a new store on the local cluster: start the workers now (a bad member still exits 2 with
    # nothing written; the workers are closed)
    early = ClusterClient(None, workers) if starts_before_the_plan(scheduler, out) else None
    with early if early is not None else contextlib.nullcontext():
        if early is not None:
            early.connect_in_background()
        from ..sweeps.run import plan_sweep, run_sweep  # xarray, Zarr: imported once the fork server is starting

        plan = plan_sweep(spec, out, overwrite=overwrite, chunk_size=chunk_size)
        result = run_sweep(plan, scheduler=scheduler, workers=workers, echo=typer.echo, cluster=early, t0=t0)
    if early is not None:
        result["seconds"] = time.perf_counter() - t0  # with the cluster's shutdown, as without an early start
    if result["computed"]:
        rate = result["computed"] / result["seconds"]
        rate = f"{rate:,.0f}" if rate >= 10 else f"{rate:.2g}"  # a short closed-loop sweep runs under 1 member/s
        typer.echo(
            f"{out}: {result['members']:,} members in {result['chunks']} chunks; computed {result['computed']:,} "
            f"in {result['seconds']:.1f} s ({rate} members/s; {result['compute_seconds']:.1f} s before the cluster's shutdown)"
        )
