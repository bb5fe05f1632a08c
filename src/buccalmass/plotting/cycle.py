"""Figures of a closed-loop cycle: the orbit with its events, the phase response curve, and the
period and Floquet multipliers along a continuation.  Take the plain data of
:func:`buccalmass.control.floquet.cycle_report` / :func:`~buccalmass.control.floquet.continue_cycle`
and return a Figure; no physics here."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["plot_cycle", "plot_branch"]


def plot_cycle(report: dict) -> Figure:
    """X over one period with the events (top), the iPRC to X and to a load pulse (bottom).

    Parameters
    ----------
    report : dict
        A cycle report: ``orbit`` (``t_s`` [s], ``x_bml`` [BML]), ``events``, ``period_s`` [s],
        ``multiplier_moduli`` [-], ``controller``, ``behaviour`` and optionally ``prc``
        (``t_s`` [s]; ``z_s_per_unit``, the iPRC per state variable, column 0 to X [s/m];
        ``z_load_s_per_n_s``, to a load pulse [s per N s]).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(8, 6.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t, x = np.asarray(report["orbit"]["t_s"]), np.asarray(report["orbit"]["x_bml"])
    ax1.plot(t, x, color="k")
    for e in report["events"]:
        color = "C0" if e["kind"].startswith("comparator") else ("C2" if e["kind"].startswith("hinge") else "C4")
        ax1.axvline(e["time_s"], color=color, lw=0.6, alpha=0.6)
    ax1.plot([], [], color="C0", lw=0.6, label="comparator event")
    ax1.plot([], [], color="C2", lw=0.6, label="hinge switch / stick zone")
    ax1.plot([], [], color="C4", lw=0.6, label="activation bound")
    ax1.set_ylabel("X [BML from rest]")
    mods = ", ".join(f"{m:.3g}" for m in report["multiplier_moduli"])
    ax1.set_title(f"{report['controller']} ({report['behaviour']}): period {report['period_s']:.6g} s, |multipliers| {mods}", fontsize=9)
    ax1.legend(fontsize=7, loc="upper right")
    if "prc" in report:
        tp = np.asarray(report["prc"]["t_s"])
        z = np.asarray(report["prc"]["z_s_per_unit"])
        ax2.plot(tp, z[:, 0] * 1e-3, color="k", label="z_X [s/mm]")
        ax2.plot(tp, np.asarray(report["prc"]["z_load_s_per_n_s"]), color="C3", label="z . df/dload [s per N s]")
        ax2.axhline(0, color="0.7", lw=0.6)
        ax2.legend(fontsize=7)
        ax2.set_ylabel("phase advance")
    ax2.set_xlabel("time from the section [s]")
    fig.tight_layout()
    return fig


def plot_branch(rows: list, parameter: str, unit: str = "") -> Figure:
    """Period and multiplier moduli along a continuation of the cycle, in arclength order.

    Parameters
    ----------
    rows : list of dict
        :func:`buccalmass.control.floquet.continue_cycle`'s rows.
    parameter : str
        The continued parameter's name.
    unit : str
        Its unit.

    Returns
    -------
    Figure
        Period (points coloured by behaviour, the branch solid where stable, dashed where not)
        and the nontrivial multipliers' moduli; folds, behaviour and stability changes and a lost
        cycle marked.
    """
    fig = Figure(figsize=(7, 5.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ok = [r for r in rows if r["status"] == "ok"]
    T = np.array([r["period_s"] for r in ok], dtype=float)
    colors = {"bite": "C3", "swallow": "C0", "rejection": "C2"}
    for a, b in zip(ok, ok[1:]):
        ax1.plot([a["value"], b["value"]], [a["period_s"], b["period_s"]], "-" if b["stable"] else "--", color="0.4", lw=1)
    for r in ok:
        ax1.plot(r["value"], r["period_s"], "o", ms=4, color=colors.get(r["behaviour"], "k"))
        mu = np.array([complex(*m) for m in r["multipliers"]])
        if mu.size:
            mods = np.abs(np.delete(mu, int(np.argmin(np.abs(mu - 1.0)))))
            ax2.plot([r["value"]] * mods.size, mods, ".", color="k", ms=4)
    for r in rows:
        if r["status"] != "ok":
            ax1.plot(r["value"], np.nanmin(T) if T.size else 0, "x", color="k")
        if "change" in r:
            for ax in (ax1, ax2):
                ax.axvline(r.get("fold_value", r["value"]), color="0.5", ls=":", lw=1)
            ax1.annotate(r["change"], (r["value"], np.nanmax(T) if T.size else 1), fontsize=7, rotation=90, va="top")
    for name, c in colors.items():
        ax1.plot([], [], "o", color=c, label=name)
    ax1.plot([], [], "o", color="k", label="several feeding cycles per period (e.g. bite+swallow)")
    ax1.plot([], [], "x", color="k", label="no cycle")
    ax1.plot([], [], "--", color="0.4", label="unstable")
    ax1.legend(fontsize=7)
    ax1.set_ylabel("period [s]")
    ax2.axhline(1.0, color="0.6", lw=0.8)
    ax2.set_ylabel("|multipliers| (trivial one left out)")
    ax2.set_xlabel(f"{parameter} [{unit}]" if unit else parameter)
    fig.tight_layout()
    return fig
