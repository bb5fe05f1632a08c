"""Continuation diagrams: equilibrium curves in (parameter, X) with stability, folds, fold curves.

Takes the report of :func:`buccalmass.analysis.continuation.continuation_report` (plain data)
and returns a Figure; computes no physics.  Solid: an attracting edge of an equilibrium set;
dashed: a repelling edge; thin grey: a root of one branch's force that is not an edge (the
other branch does not allow rest there).  Folds: crosses (smooth) or diamonds (corner).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["plot_continuation"]

_COLOR = {"protraction": "C0", "retraction": "C3"}


def _runs(mask):
    """Index ranges [a, b) over which ``mask`` is constant: (a, b, value)."""
    if mask.size == 0:
        return []
    cut = np.flatnonzero(mask[1:] != mask[:-1]) + 1
    bounds = np.concatenate([[0], cut, [mask.size]])
    return [(int(a), int(b), mask[a]) for a, b in zip(bounds[:-1], bounds[1:])]


def plot_continuation(report: dict) -> Figure:
    """The equilibrium curves of ``report`` (and its fold curves, in a second panel if any).

    Parameters
    ----------
    report : dict
        A continuation report: ``branches`` (``x_bml`` [BML], ``value`` in the continued
        parameter's unit, ``edge_of_equilibrium_set``, ``attracting``), ``folds`` and, if any,
        ``fold_curves``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    curves = report.get("fold_curves", [])
    fig = Figure(figsize=(11 if curves else 6.5, 4.6))
    axes = fig.subplots(1, 2 if curves else 1, squeeze=False)[0]
    ax = axes[0]
    for b in report["branches"]:
        x, v = np.asarray(b["x_bml"]), np.asarray(b["value"])
        edge, attr = np.asarray(b["edge_of_equilibrium_set"]), np.asarray(b["attracting"])
        code = np.where(edge, np.where(attr, 2, 1), 0)
        for a, e, c in _runs(code):
            sl = slice(a, min(e + 1, x.size))  # overlap one point so the pieces join
            style = {2: dict(ls="-", lw=1.8), 1: dict(ls="--", lw=1.4), 0: dict(ls="-", lw=0.6, alpha=0.5)}[int(c)]
            ax.plot(v[sl], x[sl], color=_COLOR[b["branch"]] if c else "0.6", **style)
    for f in report["folds"]:
        ax.plot(f["value"], f["x_bml"], "x" if f["kind"] == "smooth" else "D", color="k", ms=7, mfc="none")
    ax.plot([], [], color="C0", label="f+ = 0 (protraction branch)")
    ax.plot([], [], color="C3", label="f- = 0 (retraction branch)")
    ax.plot([], [], color="k", ls="--", label="repelling edge")
    ax.plot([], [], "x", color="k", label="fold")
    ax.set_xlabel(f"{report['parameter']} [{report['parameter_unit']}]")
    ax.set_ylabel("X [BML from rest]")
    ax.set_title("equilibria and stick-zone edges")
    ax.legend(fontsize=7, loc="best")
    if curves:
        ax2 = axes[1]
        for c in curves:
            ax2.plot(c["value"], c["second_value"], color=_COLOR[c["branch"]], lw=1.4)
        ax2.set_xlabel(f"{curves[0]['parameter']}")
        ax2.set_ylabel(f"{curves[0]['second_parameter']}")
        ax2.set_title("fold curves")
    fig.tight_layout()
    return fig
