"""The figure of an inferred motor pattern (:func:`buccalmass.inference.infer`): data and fit,
the pattern with its bands, and (bursts) each feature's profile likelihood.

How to read it: docs/inference.md.  The plot computes nothing: it draws what the
:class:`~buccalmass.inference.InferResult` holds.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .fit import _VERDICT, _short, draw_profile, profile_figure  # noqa: E402

__all__ = ["plot_infer"]

_COLOURS = {"i2": "C0", "i1i3": "C1"}
_LABELS = {"i2": "I2", "i1i3": "I1/I3"}


def plot_infer(result) -> Figure:
    """Data and fit [mm] over time [s] per trace; the inferred stimulation [Hz] over time with the
    95 % bands (bursts: onset and offset intervals as shaded spans, the frequency interval as a
    band; piecewise: the band per interval); the features' profiles (ΔRSS/s² [-]).

    Parameters
    ----------
    result : buccalmass.inference.InferResult
        The inference.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not saved).
    """
    problem = result.problem
    shown = [e for e in result.fit.parameters if e.profile_values.size] if result.fit is not None else []
    fig, axes, prof_axes, bottom = profile_figure(len(problem.traces), len(shown))
    pos = 0
    for k, trace in enumerate(problem.traces):
        n = trace.time_s.size
        model = result.model_m[pos : pos + n] * 1e3
        ax = axes[0, k]
        ax.plot(trace.time_s, trace.x_m * 1e3, ".", ms=1.5, color="0.55", label="data")
        rms = math.sqrt(np.mean((trace.x_m * 1e3 - model) ** 2))
        ax.plot(trace.time_s, model, color="C3", lw=1.4, label=f"model with the inferred pattern (rms {rms:.3g} mm)")
        ax.set_title(_short(trace.name), fontsize=9)
        ax.set_ylabel("x [mm]")
        ax.legend(fontsize=7, loc="best")
        _pattern(axes[1, k], result)
        pos += n
    handles = None
    for ax, est in zip(prof_axes, shown):
        handles = draw_profile(ax, est, result.fit)
        ax.set_title(f"{est.name}: " + _VERDICT[est.identified].format(partner=est.partner), fontsize=8)
    if handles:
        bottom.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=7, frameon=False)
    fig.suptitle(f"infer ({problem.pattern.kind}): {result.status}", fontsize=10)
    return fig


def _pattern(ax, result) -> None:
    """The inferred stimulation of each muscle [Hz] against time [s], with its 95 % bands."""
    end = result.problem.end_s
    stim = result.stimulus
    t = np.append(stim.time_s, max(end, stim.end_s))
    for muscle, values in (("i2", stim.i2_hz), ("i1i3", stim.i1i3_hz)):
        ax.step(t, np.append(values, values[-1]), where="post", color=_COLOURS[muscle], lw=1.5, label=_LABELS[muscle])
    if result.piecewise:
        for muscle, entry in result.piecewise.items():
            edges = np.array(entry["edges_s"])
            lo = np.append(entry["band_low_hz"], entry["band_low_hz"][-1])
            hi = np.append(entry["band_high_hz"], entry["band_high_hz"][-1])
            ax.fill_between(edges, lo, hi, step="post", color=_COLOURS[muscle], alpha=0.2, lw=0)
    for muscle, bursts in result.bursts.items():
        colour = _COLOURS[muscle]
        for b in bursts:
            f = b["frequency_hz"]
            a, z = b["onset_s"]["estimate"], b["offset_s"]["estimate"]
            flo, fhi = f["ci95"]
            ax.fill_between([max(a, 0.0), min(z, end)], [flo] * 2, [fhi] * 2, color=colour, alpha=0.15, lw=0)
            for key in ("onset_s", "offset_s"):
                lo, hi = b[key]["ci95"]
                if lo is None or hi is None:
                    continue
                lo, hi = max(lo, 0.0), min(hi, end)
                if hi > lo:
                    ax.axvspan(lo, hi, color=colour, alpha=0.25, lw=0)
    ax.set_xlim(0.0, end)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("stimulation [Hz]")
    ax.set_title("inferred pattern; shaded: 95 % intervals (onsets, offsets, frequencies)", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
