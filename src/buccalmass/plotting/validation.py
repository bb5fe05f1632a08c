"""Figures of ``buccalmass validate``: one per metric (model against animals), a user's curve,
and the two "why" figures.  They take the comparison's numbers and compute no physics."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..params import SPECS  # noqa: E402

__all__ = ["plot_metric", "plot_curve", "plot_why_bite_period", "plot_why_swallow_range"]

_COLOURS = {"equivalent": "tab:green", "not equivalent": "tab:red"}


def plot_metric(metric: str, rows: list[dict], info: tuple) -> Figure:
    """Each comparison of one metric: the animals' mean ± SD (bar) and the TOST bound (shaded),
    the model's value (dot; green equivalent, red not, grey not tested).

    Parameters
    ----------
    metric : str
        The metric's name (a key of :data:`buccalmass.validation.metrics.METRICS`).
    rows : list of dict
        One per comparison: ``animal_mean``, ``animal_sd`` (or None), ``bound`` (or None) and
        ``model`` in the metric's SI unit, ``verdict``, ``behaviour``, ``model_source``.
    info : tuple
        The metric's (SI unit, display unit, display scale [display unit per SI unit],
        description).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    _, unit, scale, description = info
    fig = Figure(figsize=(8, 0.5 + 0.42 * max(len(rows), 2)), layout="constrained")
    ax = fig.subplots()
    for k, r in enumerate(rows):
        m = r["animal_mean"] * scale
        if r["bound"] is not None:
            ax.fill_betweenx([k - 0.3, k + 0.3], m - r["bound"] * scale, m + r["bound"] * scale, color="0.88", lw=0)
        sd = 0.0 if r["animal_sd"] is None else r["animal_sd"] * scale
        ax.errorbar(m, k, xerr=sd, fmt="s", color="k", ms=5, capsize=3)
        ax.plot(r["model"] * scale, k, "o", color=_COLOURS.get(r["verdict"], "0.5"), ms=7)
    ax.set_yticks(range(len(rows)), [f"{r['behaviour']}: {r['model_source']}" for r in rows], fontsize=7)
    ax.set_xlabel(f"{metric} [{unit}]")
    ax.set_title(f"{description}\nanimals (black: mean ± SD; grey: equivalence bound) vs model (dot)", fontsize=8)
    ax.invert_yaxis()
    return fig


def plot_curve(curve, model_curves: dict, phase: np.ndarray) -> Figure:
    """A user's translation curve (mean ± SD, 0 at phase 0) and the model's normalised cycles [mm].

    Parameters
    ----------
    curve : AnimalCurve
        An animal's curve: ``phase`` [-], ``mean_m`` and ``sd_m`` [m], ``source``, ``behaviour``.
    model_curves : dict of str to array_like
        The model's translation [m] over ``phase`` by source.
    phase : numpy.ndarray
        Phase of the cycle [-], shape (n,).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(6.5, 4), layout="constrained")
    ax = fig.subplots()
    ax.fill_between(curve.phase, 1e3 * (curve.mean_m - curve.sd_m), 1e3 * (curve.mean_m + curve.sd_m), color="0.85",
                    label=f"{curve.source}: mean ± SD")
    ax.plot(curve.phase, 1e3 * curve.mean_m, "k-")
    for source, y in model_curves.items():
        ax.plot(phase, 1e3 * np.asarray(y), label=f"model: {source}")
    ax.set_xlabel("phase of the cycle [-]")
    ax.set_ylabel("translation from phase 0 [mm]")
    ax.set_title(f"{curve.behaviour}: translation over the normalised cycle", fontsize=9)
    ax.legend(fontsize=7)
    return fig


def plot_why_bite_period(sweep: dict, animals: list) -> Figure:
    """The bite presets' period [s] over the activation time constant [s], the animals' band.

    Parameters
    ----------
    sweep : dict
        ``taus_s`` (the time constants [s]) and, per bite preset, its periods [s].
    animals : list
        The animals' bite-period entries (``mean``, ``sd`` [s], ``n``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(6.5, 4), layout="constrained")
    ax = fig.subplots()
    for a in animals:
        ax.axhspan(a.mean - a.sd, a.mean + a.sd, color="0.85", label=f"animals {a.mean:.2f} ± {a.sd:.2f} s (N = {a.n})")
    for preset, periods in sweep.items():
        if preset != "taus_s":
            ax.plot(sweep["taus_s"], periods, "o-", label=preset)
    table = SPECS["activation_time_constant"]  # the parameter table's value and its source (Table 1)
    ax.axvline(table.value, color="k", ls=":", label=f"{table.source}: tau = {table.value:g} {table.unit}")
    ax.set_xlabel("activation time constant tau [s]")
    ax.set_ylabel("bite period [s]")
    ax.set_title("Bite period against the activation time constant (all else as shipped)", fontsize=9)
    ax.legend(fontsize=7)
    return fig


def plot_why_swallow_range(limits: dict, rows: list[dict]) -> Figure:
    """The animals' ranges of motion, the model's, and the largest a swallow can have in this model [mm].

    Parameters
    ----------
    limits : dict
        ``largest_swallow_range_m`` [m].
    rows : list of dict
        The range-of-motion comparisons (``animal_mean``, ``animal_sd``, ``model`` [m],
        ``behaviour``, ``model_source``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(7, 3.6), layout="constrained")
    ax = fig.subplots()
    labels, k = [], 0
    for r in rows:
        ax.errorbar(1e3 * r["animal_mean"], k, xerr=1e3 * (r["animal_sd"] or 0.0), fmt="s", color="k", capsize=3)
        ax.plot(1e3 * r["model"], k, "o", color="tab:red")
        labels.append(f"{r['behaviour']}: {r['model_source']}")
        k += 1
    ax.axvline(1e3 * limits["largest_swallow_range_m"], color="tab:blue", ls="--",
               label="largest swallow range: I1/I3's unstable to its retracted equilibrium")
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("range of motion [mm]")
    ax.set_title("Animals (black) vs model (red): what can retract the sphere", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    return fig
