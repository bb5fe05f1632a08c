"""The figure of a fit (:func:`buccalmass.fitting.fit`): data and fitted trajectories,
residuals, and each free parameter's profile likelihood.

How to read the profiles: docs/fitting.md.  The plot computes nothing: it draws what the
:class:`~buccalmass.fitting.FitResult` holds.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["draw_profile", "plot_fit", "profile_figure"]

_VERDICT = {"identified": "identified", "in_combination": "only with {partner}", "not_identified": "not identified"}


def plot_fit(result) -> Figure:
    """Data and fit [mm] over time [s] per trace, residuals [mm], and the profiles
    (ΔRSS / s² against each parameter's distance from its estimate, with the 95 % threshold and
    interval; for a parameter identified only in combination, its partner's re-optimised value
    along the profile, dashed, right axis).

    Parameters
    ----------
    result : buccalmass.fitting.FitResult
        The fit.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not saved).
    """
    problem = result.problem
    shown = [e for e in result.parameters if e.profile_values.size]
    fig, axes, prof_axes, bottom = profile_figure(len(problem.traces), len(shown))
    pos = 0
    offset_mm = result.offset_m * 1e3
    for k, trace in enumerate(problem.traces):
        n = trace.time_s.size
        model = result.model_m[pos : pos + n] * 1e3
        ax, axr = axes[0, k], axes[1, k]
        ax.plot(trace.time_s, trace.x_m * 1e3, ".", ms=1.5, color="0.55", label="data")
        label = "fit" + (f" (offset {offset_mm:+.3f} mm)" if problem.fit_offset else "")
        ax.plot(trace.time_s, model, color="C3", lw=1.4, label=label)
        ax.set_title(_short(trace.name), fontsize=9)
        ax.set_ylabel("x [mm]")
        ax.legend(fontsize=8, loc="best")
        axr.plot(trace.time_s, trace.x_m * 1e3 - model, ".", ms=1.5, color="C0")
        axr.axhline(0.0, color="k", lw=0.8)
        axr.set_xlabel("time [s]")
        axr.set_ylabel("data − fit [mm]")
        axr.set_title(f"residuals: rms {math.sqrt(np.mean((trace.x_m - model * 1e-3) ** 2)) * 1e3:.3g} mm", fontsize=9)
        pos += n
    handles = None
    for ax, est in zip(prof_axes, shown):
        handles = draw_profile(ax, est, result)
        if est.partner is not None:  # the partner that keeps the profile flat, re-optimised along it
            if est.partner == "offset":
                values, label = est.profile_offset_m * 1e3, "offset [mm]"
            else:
                j = problem.names.index(est.partner)
                values, label = est.profile_others[:, j], f"{est.partner} [{_unit(problem.free[j].unit)}]"
            twin = ax.twinx()
            twin.plot(est.profile_values - est.estimate, values, "--", color="0.5", lw=1)
            twin.set_ylabel(label, color="0.4", fontsize=7)
            twin.tick_params(labelsize=7)
        ax.set_title(_VERDICT[est.identified].format(partner=est.partner), fontsize=9)
    if handles:
        bottom.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=7, frameon=False)
    fig.suptitle(f"fit: {result.status}", fontsize=10)
    return fig


def profile_figure(n_traces: int, n_profiles: int) -> tuple:
    """The layout of a fit's (and an inference's) figure: per trace a column of two panels
    (data and model; residuals or pattern), and below them the profile panels, three a row.

    Parameters
    ----------
    n_traces : int
        Traces, one column each.
    n_profiles : int
        Profile panels (0: none, and no lower part).

    Returns
    -------
    tuple
        (the Figure, the upper axes (2, n_traces), the ``n_profiles`` profile axes (the grid's
        unused ones hidden), the lower subfigure for the legend, or None without profiles).
    """
    cols = min(3, max(n_profiles, 1))
    prof_rows = math.ceil(n_profiles / cols) if n_profiles else 0
    width = max(4.2 * n_traces, 4.2 * cols, 8.0)
    fig = Figure(figsize=(width, 2.9 * (2 + prof_rows)), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[2, max(prof_rows, 0.01)]) if prof_rows else (fig, None)
    axes = top.subplots(2, n_traces, squeeze=False, sharex="col")
    prof_axes = []
    if bottom is not None:
        grid = bottom.subplots(prof_rows, cols, squeeze=False).ravel()
        for ax in grid[n_profiles:]:
            ax.set_visible(False)
        prof_axes = list(grid[:n_profiles])
    return fig, axes, prof_axes, bottom


def draw_profile(ax, est, result) -> list:
    """One profile panel: ΔRSS/s² [-] (from 0) against the parameter's distance from its estimate
    (its own unit, the estimate in the label), the 95 % threshold, and the interval (numerical
    floor included) as a bar on the threshold.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel to draw in.
    est : buccalmass.fitting.ParameterEstimate
        The parameter's estimate with its profile.
    result : buccalmass.fitting.FitResult
        The fit (its RSS [m^2], residual SD [m] and threshold [m^2]).

    Returns
    -------
    list
        The legend handles (profile, threshold, interval, estimate).
    """
    from matplotlib.ticker import MaxNLocator, ScalarFormatter

    s2 = result.sigma_m**2
    level = (result.profile_threshold_m2 - result.rss_m2) / s2
    dx = est.profile_values - est.estimate
    dy = np.maximum((est.profile_rss_m2 - result.rss_m2) / s2, 0.0)  # a point below the minimum: a note in the JSON says so
    line, = ax.plot(dx, dy, "o", ms=3.5, color="C2", label="profile (others re-optimised)")
    thr = ax.axhline(level, color="C3", ls="--", lw=1, label=f"95 % threshold (ΔRSS/s² = {level:.2f})")
    lo, hi = est.profile_ci95
    lo_d = (lo if lo is not None else est.bounds[0]) - est.estimate
    hi_d = (hi if hi is not None else est.bounds[1]) - est.estimate
    bar, = ax.plot([lo_d, hi_d], [level, level], color="C3", lw=4, alpha=0.5, solid_capstyle="butt",
                   label="95 % interval (numerical floor included)")
    mark, = ax.plot([0.0], [0.0], "kD", ms=5, label="estimate")
    # the axis spans the interval (numerical floor included); markers only, no connecting lines:
    # with noise-free data the profile is the solver's own jitter, and lines would be vertical
    span = max(hi_d - lo_d, 1e-300)
    ax.set_xlim(lo_d - 0.15 * span, hi_d + 0.15 * span)
    floor = f"\nnumerical floor ±{est.floor:.2g}" if est.floor > 0 else ""
    ax.text(0.02, 0.97, f"95 %: {_end(lo)} to {_end(hi)}{floor}", transform=ax.transAxes, va="top", fontsize=7,
            bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.8", alpha=0.9))
    # ΔRSS from 0, linear up to the threshold and logarithmic above it (a profile at the
    # solver's jitter sits thousands of s² up)
    ax.set_yscale("symlog", linthresh=level, linscale=1.0)
    ax.set_ylim(0.0, max(4.0 * level, 1.5 * float(dy.max()) if dy.size else 0.0))
    ax.xaxis.set_major_locator(MaxNLocator(4))
    fmt = ScalarFormatter(useOffset=False)
    fmt.set_powerlimits((-3, 3))
    ax.xaxis.set_major_formatter(fmt)
    ax.set_xlabel(f"{est.name} − {est.estimate:.6g} [{_unit(est.unit)}]", fontsize=8)
    ax.set_ylabel("ΔRSS / s² [-]", fontsize=8)
    ax.tick_params(labelsize=7)
    return [line, thr, bar, mark]


def _end(value) -> str:
    return "bound" if value is None else f"{value:.6g}"


def _unit(unit: str) -> str:
    return "-" if unit == "1" else unit


def _short(text: str, width: int = 48) -> str:
    return text if len(text) <= width else "…" + text[-(width - 1):]
