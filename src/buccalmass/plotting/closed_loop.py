"""Closed-loop runs: time courses with the controller's drive and events, and the x_on sweep.

Plots compute no physics: they take :func:`buccalmass.control.simulate_closed_loop` results.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["plot_closed_loop_runs", "plot_x_on_sweep"]


def plot_closed_loop_runs(runs: dict, unstable_bml: float | None = None) -> Figure:
    """One row per run (``{title: Dataset}``): X [BML], and I2/I1/I3 drive and the grasper closed as bars below.

    Parameters
    ----------
    runs : dict of str to xarray.Dataset
        Closed-loop runs by title: ``x_bml`` [BML], ``i2_hz``, ``i1i3_hz`` [Hz] and, where present,
        ``grasp`` [-] and ``load_n`` [N] over ``time`` [s].
    unstable_bml : float, optional
        Position of the unstable equilibrium of I1/I3 alone [BML], drawn as a line.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(10, 2.4 * len(runs)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(runs), 1, sharex=True))
    for ax, (title, ds) in zip(axes, runs.items()):
        t = ds.time.values
        ax.plot(t, ds.x_bml.values, color="k", lw=1.2, label="X")
        lo = -0.15
        ax.fill_between(t, lo, lo + 0.04 * (ds.i2_hz.values > 0), step="post", color="tab:blue", alpha=0.6, label="I2 driven")
        ax.fill_between(t, lo + 0.05, lo + 0.05 + 0.04 * (ds.i1i3_hz.values > 0), step="post", color="tab:red", alpha=0.6, label="I1/I3 driven")
        if "grasp" in ds:
            ax.fill_between(t, lo + 0.10, lo + 0.10 + 0.04 * (ds.grasp.values >= 0.5), step="post", color="tab:olive", alpha=0.6,
                            label="grasper closed (g >= 0.5)")
        if "load_n" in ds and np.nanmax(ds.load_n.values) > 0:
            ax2 = ax.twinx()
            ax2.plot(t, ds.load_n.values, color="tab:green", lw=0.8)
            ax2.set_ylabel("load [N]", color="tab:green")
        if unstable_bml is not None:
            ax.axhline(unstable_bml, color="grey", ls=":", lw=1, label="unstable eq. (I1/I3 alone)")
        ax.set_ylim(lo - 0.02, 0.65)
        ax.set_ylabel("X [BML]")
        ax.set_title(f"{title}: status {ds.status.item()}, {int(ds.n_events)} neuron changes", fontsize=10)
    axes[0].legend(loc="upper right", fontsize=8, ncol=4)
    axes[-1].set_xlabel("time [s]")
    return fig


def plot_x_on_sweep(x_on, classes, periods, unstable_bml: float) -> Figure:
    """Behaviour and last period [s] against x_on [BML] (reduced controller, only x_on changed).

    Parameters
    ----------
    x_on : array_like
        The switch position x_on of each run [BML], shape (n,).
    classes : array_like of str
        Each run's behaviour (``"swallow"``, ``"mixed"`` or ``"bite"``), shape (n,).
    periods : array_like
        Each run's last cycle period [s], shape (n,).
    unstable_bml : float
        Position of the unstable equilibrium of I1/I3 alone [BML].

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(7, 3.6), layout="constrained")
    ax = fig.subplots()
    colours = {"swallow": "tab:blue", "mixed": "tab:orange", "bite": "tab:red"}
    for kind, c in colours.items():
        m = np.asarray(classes) == kind
        ax.scatter(np.asarray(x_on)[m], np.asarray(periods)[m], color=c, label=kind, s=18)
    ax.axvline(unstable_bml, color="grey", ls=":", label="unstable equilibrium of I1/I3 alone")
    ax.set_xlabel("x_on: I2 -> I1/I3 switch position [BML]")
    ax.set_ylabel("last cycle period [s]")
    ax.legend(fontsize=8)
    return fig
