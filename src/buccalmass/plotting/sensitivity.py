"""Bar charts of sensitivity indices with their confidence intervals (computes no physics)."""

from __future__ import annotations

from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_sensitivity"]


def plot_sensitivity(indices: Mapping[str, Mapping[str, Mapping[str, float]]], method: str, n: int) -> Figure:
    """One panel per output; bars per factor with their 95 % bootstrap intervals.

    Sobol: first-order ``S1`` and total ``ST`` side by side; Morris: ``mu_star`` (and ``sigma``).

    Parameters
    ----------
    indices : mapping
        Output -> factor -> index name -> value (:func:`buccalmass.sweeps.sensitivity.analyze`'s
        ``indices``).
    method : {"sobol", "morris"}
        Which indices to draw.
    n : int
        Base samples or trajectories (in the title).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    outputs = list(indices)
    fig = Figure(figsize=(4.2 * max(1, len(outputs)), 3.6), layout="tight")
    axes = fig.subplots(1, max(1, len(outputs)), squeeze=False)
    for ax, out in zip(axes[0], outputs):
        table = indices[out]
        factors = list(table)
        pos = np.arange(len(factors))
        if method == "sobol":
            pairs = (("S1", "S1_conf", "first order S1"), ("ST", "ST_conf", "total ST"))
        else:
            pairs = (("mu_star", "mu_star_conf", "mu* (mean |EE|)"), ("sigma", None, "sigma"))
        width = 0.38
        for k, (key, conf, label) in enumerate(pairs):
            vals = [table[f][key] for f in factors]
            err = [table[f][conf] for f in factors] if conf else None
            ax.bar(pos + (k - 0.5) * width, vals, width, yerr=err, capsize=3, label=label)
        ax.set_xticks(pos, factors, rotation=30, ha="right", fontsize=8)
        ax.set_title(out, fontsize=9)
        ax.axhline(0, color="k", lw=0.5)
        if method == "sobol":
            ax.set_ylabel("index [-]")
        else:
            ax.set_ylabel("elementary effect [output unit]")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{'Sobol' if method == 'sobol' else 'Morris'} sensitivity, N = {n} (bars: 95 % bootstrap intervals)", fontsize=10)
    return fig
