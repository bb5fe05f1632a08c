"""Fig 7: phase portraits at constant activation (no muscle, I2 maximal, I1/I3 maximal).

Takes the data of :func:`buccalmass.analysis.equilibrium_figures.fig7` and draws, for each
case, displacement from rest [BML] against velocity [mm/s]: trajectories (grey),
the relaxed phase curve v(X) at F_M = 0 (black), stable equilibria filled,
unstable open, zones of neutral stability as a shaded band on v = 0.  In b (I2
maximal) the point a run from rest reaches (red star, the paper's 0.45 BML) is
marked first; the hinge's stick zone it lies on follows in the note.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["plot_fig7", "draw_equilibria"]

TITLES = {"rest": "a  no muscle active", "i2_max": "b  I2 maximally active", "i1i3_max": "c  I1/I3 maximally active"}


def draw_equilibria(ax, report: dict, y: float = 0.0) -> None:
    """Mark the equilibria of one :func:`equilibria_report` on ``ax`` at height ``y``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to draw on (x in [BML]).
    report : dict
        An equilibria report (``equilibria``: points at ``position_bml`` [BML] and zones
        ``lo_bml``-``hi_bml`` [BML], each with its ``stability``).
    y : float
        Height of the marks, in the axes' y unit.
    """
    for e in report["equilibria"]:
        if e["kind"] == "zone":
            ax.axvspan(e["lo_bml"], e["hi_bml"], color="tab:green", alpha=0.25, lw=0)
            ax.plot([e["lo_bml"], e["hi_bml"]], [y, y], color="tab:green", lw=5, solid_capstyle="butt",
                    label=f"zone ({e['stability']})")
        else:
            filled = e["stability"] == "stable"
            ax.plot(e["position_bml"], y, "o", ms=9, mec="k", mew=1.5, mfc="k" if filled else "white", zorder=5,
                    label=e["stability"])


def plot_fig7(data: dict) -> Figure:
    """The three phase portraits of Fig 7 from :func:`~buccalmass.analysis.equilibrium_figures.fig7` data.

    Parameters
    ----------
    data : dict
        For ``"rest"``, ``"i2_max"`` and ``"i1i3_max"``: ``trajectories`` (``x_bml`` [BML],
        ``v_m_s`` [m/s]), ``curve_x_bml`` [BML], ``curve_v_m_s`` [m/s] and ``report``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    axes = fig.subplots(1, 3, sharex=True)
    for ax, key in zip(axes, ("rest", "i2_max", "i1i3_max")):
        d = data[key]
        for tr in d["trajectories"]:
            ax.plot(tr["x_bml"], 1e3 * tr["v_m_s"], color="0.6", lw=0.9)
            ax.plot(tr["x_bml"][0], 1e3 * tr["v_m_s"][0], ">", color="0.6", ms=4)
        ax.plot(d["curve_x_bml"], 1e3 * d["curve_v_m_s"], color="k", lw=1.2, label="v(X), F_M = 0")
        ax.axhline(0.0, color="k", lw=0.5)
        draw_equilibria(ax, d["report"])
        reached = d["report"].get("reached_from_rest_bml")
        if reached is not None and key == "i2_max":
            ax.plot(reached, 0.0, "*", ms=13, color="tab:red", mec="k", zorder=6, label=f"reached from rest {reached:.3f}")
            zones = [e for e in d["report"]["equilibria"] if e["kind"] == "zone"]
            text = f"from rest: stops at {reached:.3f} BML"
            if zones:
                text += "\n" + ", ".join(f"stick zone [{e['lo_bml']:.3f}, {e['hi_bml']:.3f}]" for e in zones)
            ax.text(0.02, 0.04, text, transform=ax.transAxes, fontsize=8, va="bottom")
        ax.set_title(f"{TITLES[key]}\nAct I2 = {d['act_i2']:.2f}, I1/I3 = {d['act_i1i3']:.2f}", fontsize=10)
        ax.set_xlabel("displacement from rest [BML]")
        ax.set_xlim(-0.22, 0.92)
        ax.set_ylim(-40, 40)
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        ax.legend(uniq.values(), uniq.keys(), fontsize=8, loc="upper right")
    axes[0].set_ylabel("velocity [mm/s]")
    return fig
