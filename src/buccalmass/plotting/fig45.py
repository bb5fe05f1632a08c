"""Figs 4 and 5: static force analysis, with the dynamic checks beside them.

The functions take the Dataset of :func:`buccalmass.analysis.static.static_curves`
(and runs of :mod:`buccalmass.analysis.protocols`) and return Figures; they
compute no physics.  Fig 4c/f draw the hinge at the in vivo speeds along a
constant-velocity ramp from rest (Maxwell element integrated,
:func:`~buccalmass.analysis.static.hinge_ramp_force`); the Maxwell element's
steady state F_M = c v at 4 mm/s is drawn dotted as a bound only.
"""

from __future__ import annotations


import numpy as np
from matplotlib.figure import Figure

from ..reference import IN_VIVO_PEAK_BML as IN_VIVO_BML

__all__ = ["plot_fig4", "plot_fig5", "IN_VIVO_BML"]


_PAPER_I2_LIMIT_BML = 0.45  # paper Fig 4c, Results


def _in_vivo_bands(ax, label: bool = True) -> None:
    colours = {"swallow": "tab:green", "bite": "tab:purple"}
    for name, (mean, sd) in IN_VIVO_BML.items():
        ax.axvspan(mean - sd, mean + sd, color=colours[name], alpha=0.15, lw=0, label=f"in vivo {name} {mean} ± {sd}" if label else None)


def plot_fig4(curves, i2_limit_bml: float, transition_bml: float, i1i3_onset_bml: float) -> Figure:
    """Fig 4a-f.

    Parameters
    ----------
    curves : xarray.Dataset
        :func:`~buccalmass.analysis.static.static_curves` output.
    i2_limit_bml : float
        Model's I2-only static limit [BML] (crossing in panel c).
    transition_bml : float
        Model's I1/I3 transition point [BML] (panel e).
    i1i3_onset_bml : float
        Displacement beyond which I1/I3 is added in panel f [BML].

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    x = curves.x_bml.values
    fig = Figure(figsize=(13, 8), layout="constrained")
    axes = fig.subplots(2, 3)
    (a, b, c), (d, e, f) = axes
    a.plot(x, curves.i2_length_tension, "k")
    a.set(title="a  I2 length-tension", ylabel="LT [-]")
    a2 = a.twinx()
    a2.plot(x, curves.i2_length_ratio, color="0.6", ls=":")
    a2.set_ylabel("I2 length / optimal [-]", color="0.4")
    b.plot(x, curves.i2_mechanical_advantage, "k")
    b.set(title="b  I2 mechanical advantage", ylabel="axial force / 2π T_I2 [-]")
    b.set_ylim(0, min(4.0, 1.1 * float(np.nanmax(curves.i2_mechanical_advantage))))
    hinge = curves.hinge_ramp_force_n if "hinge_ramp_force_n" in curves else curves.hinge_force_n
    speeds = hinge.hinge_speed_m_s.values
    lo, mid, hi = (hinge.sel(hinge_speed_m_s=s).values for s in speeds)
    for ax in (c, f):
        ax.fill_between(x, lo, hi, color="0.85", label=f"hinge, ramp from rest at 0 to {speeds[2]:.1e} m/s")
        ax.plot(x, mid, color="0.3", lw=1.5, label=f"hinge, ramp from rest at {speeds[1]:.1e} m/s")
        ax.plot(x, lo, color="0.5", lw=0.8)
        if "hinge_ramp_force_n" in curves:
            bound = curves.hinge_force_n.sel(hinge_speed_m_s=speeds[1]).values
            ax.plot(x, bound, color="0.3", lw=0.8, ls=":", label=f"bound: steady state F_M = c v at {speeds[1]:.1e} m/s")
        _in_vivo_bands(ax, label=ax is c)
        ax.set_ylim(0, max(1.2 * float(np.nanmax(curves.i2_max_force_n)), 0.8))
        ax.set_ylabel("force on the sphere [N]")
    c.plot(x, curves.i2_max_force_n, "k--", label=f"I2 force (Act {curves.attrs['act_i2']:.2f})")
    c.axvline(i2_limit_bml, color="tab:red", lw=1)
    c.annotate(f"model {i2_limit_bml:.3f} BML\npaper {_PAPER_I2_LIMIT_BML}", (i2_limit_bml, 0.05), xytext=(5, 0), textcoords="offset points", color="tab:red", fontsize=8)
    c.set_title("c  largest I2 force vs hinge (ramps from rest)")
    c.legend(fontsize=7, loc="upper right")
    d.plot(x, curves.i1i3_length_tension, "k")
    d.set(title="d  I1/I3 length-tension", ylabel="LT [-]")
    e.plot(x, curves.i1i3_mechanical_advantage, "k")
    e.axhline(0, color="0.6", lw=0.8)
    e.axvline(transition_bml, color="tab:blue", lw=1)
    e.annotate(f"Trans. {transition_bml:.3f} BML", (transition_bml, 0.0), xytext=(5, 10), textcoords="offset points", color="tab:blue", fontsize=8)
    e.set(title="e  I1/I3 mechanical advantage", ylabel="axial force / 2π T_I1I3 [-]")
    e.set_ylim(max(-2.0, 1.1 * float(np.nanmin(curves.i1i3_mechanical_advantage))), min(3.0, 1.1 * float(np.nanmax(curves.i1i3_mechanical_advantage))))
    combined = np.where(x >= i1i3_onset_bml, curves.i2_max_force_n + curves.i1i3_max_force_n, curves.i2_max_force_n)
    f.plot(x, curves.i2_max_force_n, "k--", lw=0.8, label="I2 force")
    f.plot(x, combined, "k", label=f"I2 + I1/I3 (I1/I3 from {i1i3_onset_bml:.2f} BML)")
    f.set_title("f  I2 + I1/I3 force vs hinge")
    f.legend(fontsize=7, loc="upper left")
    for ax in axes.flat:
        ax.set_xlabel("displacement from rest [BML]")
        ax.set_xlim(x[0], x[-1])
    fig.suptitle("Fig 4 (model): I2 loses mechanical advantage; I1/I3 changes from retractor to protractor")
    return fig


def plot_fig5(curves, limits: dict[str, float], runs: dict[str, object]) -> Figure:
    """Fig 5 (static, left) and the four dynamic protocols (right).

    Parameters
    ----------
    curves : xarray.Dataset
        :func:`~buccalmass.analysis.static.static_curves` output.
    limits : dict
        Static limits [BML] keyed ``"I2"``, ``"A"``, ``"B"``.
    runs : dict of str to xarray.Dataset
        Runs to plot against time, keyed by label.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not attached to pyplot).
    """
    x = curves.x_bml.values
    fig = Figure(figsize=(13, 5), layout="constrained")
    left, right = fig.subplots(1, 2)
    lo = curves.hinge_force_n.sel(hinge_speed_m_s=0.0).values
    left.plot(x, lo, color="0.3", label="hinge, steady state")
    _in_vivo_bands(left)
    left.plot(x, curves.i2_max_force_n, "k--", lw=0.8, label=f"I2 (limit {limits['I2']:.3f} BML)")
    left.plot(x, curves.i2_fo_x3_force_n, "k", label=f"A: F_oI2 × 3 (limit {limits['A']:.3f} BML)")
    left.plot(x, curves.i2_fast_activation_force_n, color="0.55", label=f"B: faster activation (limit {limits['B']:.3f} BML)")
    left.set(xlabel="displacement from rest [BML]", ylabel="force on the sphere [N]", title="Fig 5: neuromodulation, static", xlim=(x[0], x[-1]))
    left.set_ylim(0, 1.1 * float(np.nanmax(curves.i2_fo_x3_force_n)))
    left.legend(fontsize=7)
    for label, run in runs.items():
        right.plot(run.time, run.x_bml, label=f"{label}: peak {float(run.x_bml.max()):.3f} BML")
    for name, (mean, sd) in IN_VIVO_BML.items():
        right.axhspan(mean - sd, mean + sd, color={"swallow": "tab:green", "bite": "tab:purple"}[name], alpha=0.15, lw=0)
        right.text(0.1, mean, f"in vivo {name}", fontsize=7, va="center")
    right.set(xlabel="time [s]", ylabel="displacement from rest [BML]", title="dynamic checks: 20 Hz to I2 for 8 s")
    right.legend(fontsize=7, loc="lower right")
    return fig
