"""Bifurcation diagrams: equilibria as one activation grows, at levels of the other.

Takes :func:`buccalmass.analysis.equilibrium_figures.bifurcation` data (one or two sweeps).
Stable points filled, unstable open, neutral zones as bars, folds as crosses.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["plot_bifurcation"]

_STYLE = {
    "stable": dict(marker="o", ms=3, mfc="C", mec="C", ls=""),
    "unstable": dict(marker="o", ms=3, mfc="white", mec="C", ls=""),
    "semi-stable": dict(marker="^", ms=3, mfc="white", mec="C", ls=""),
}


def _panel(ax, ds) -> None:
    levels = ds.attrs["levels"]
    for k, lev in enumerate(levels):
        color = f"C{k}"
        sel = np.isclose(ds["level"].values, lev)
        act, stab, kind = ds["activation"].values[sel], ds["stability"].values[sel], ds["kind"].values[sel]
        lo, hi, pos = ds["lo_bml"].values[sel], ds["hi_bml"].values[sel], ds["position_bml"].values[sel]
        zone = kind == "zone"
        if zone.any():
            ax.vlines(act[zone], lo[zone], hi[zone], color=color, lw=2, alpha=0.5)
        for name, style in _STYLE.items():
            m = (stab == name) & ~zone
            st = {k2: (color if v == "C" else v) for k2, v in style.items()}
            ax.plot(act[m], pos[m], **st)
        ax.plot([], [], color=color, lw=3, label=f"{ds.attrs['held']} Act = {lev:.2f}")
        fsel = np.isclose(ds["fold_level"].values, lev)
        ax.plot(ds["fold_activation"].values[fsel], ds["fold_position_bml"].values[fsel], "x", color="k", ms=8,
                mew=2)
    ax.plot([], [], "x", color="k", label="fold")
    ax.plot([], [], "o", mfc="k", mec="k", ls="", label="stable")
    ax.plot([], [], "o", mfc="white", mec="k", ls="", label="unstable")
    ax.plot([], [], color="0.5", lw=2, label="neutral zone")
    ax.set_xlabel(f"{ds.attrs['swept']} activation Act")
    ax.set_ylabel("equilibrium displacement from rest [BML]")
    ax.set_title(f"Equilibria as {ds.attrs['swept']} activation grows", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)


def plot_bifurcation(*datasets) -> Figure:
    """One panel per bifurcation dataset (e.g. the I2 sweep and the I1/I3 sweep).

    Parameters
    ----------
    *datasets : xarray.Dataset
        Equilibria over an activation sweep (``activation`` [-], ``level`` [-], ``kind``,
        ``stability``, ``position_bml``/``lo_bml``/``hi_bml`` [BML]; ``levels`` in the attributes).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(6 * len(datasets), 4.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(datasets)))
    for ax, ds in zip(axes, datasets):
        _panel(ax, ds)
    return fig
