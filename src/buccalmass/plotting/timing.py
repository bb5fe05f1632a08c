"""The I1/I3 timing map's figure.

:func:`plot_timing_map` draws :func:`buccalmass.analysis.timing.timing_map`'s
peak protraction over onset delay x frequency with the bite/swallow boundary
(simulated, solid) and the basin-boundary predictions (dashed: at I1/I3's first
activation; dotted: at the fold), and returns the figure; the command line writes it.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["plot_timing_map"]


def plot_timing_map(ds) -> Figure:
    """Peak protraction [BML] over I1/I3 onset delay [s] x frequency [Hz], with the boundaries.

    Parameters
    ----------
    ds : xarray.Dataset
        :func:`buccalmass.analysis.timing.timing_map`'s result: ``peak_protraction_bml`` [BML],
        ``bite_sized`` and ``predicted_bite_sized`` [-] over ``delay_s`` [s] x ``i1i3_hz`` [Hz].

    Returns
    -------
    matplotlib.figure.Figure
        The map (8 x 5.2 in), not yet saved.
    """
    fig = Figure(figsize=(8, 5.2), layout="constrained")
    ax = fig.subplots()
    d, f = ds["delay_s"].values, ds["i1i3_hz"].values
    mesh = ax.pcolormesh(d, f, ds["peak_protraction_bml"].values, shading="nearest", cmap="viridis",
                         vmin=0.0, vmax=0.6)
    fig.colorbar(mesh, ax=ax, label="peak protraction from rest [BML]")
    thr = ds.attrs["bite_swallow_threshold_bml"]
    if np.ptp(ds["bite_sized"].values) > 0:
        ax.contour(d, f, ds["bite_sized"].values.astype(float), levels=[0.5], colors="white", linewidths=2.2)
    if np.ptp(ds["predicted_bite_sized"].values) > 0:
        ax.contour(d, f, ds["predicted_bite_sized"].values.astype(float), levels=[0.5], colors="red",
                   linewidths=1.5, linestyles="--")
    if "predicted_bite_sized_fold" in ds and np.ptp(ds["predicted_bite_sized_fold"].values) > 0:
        ax.contour(d, f, ds["predicted_bite_sized_fold"].values.astype(float), levels=[0.5], colors="orange",
                   linewidths=1.5, linestyles=":")
    ax.plot([], [], color="white", lw=2.2, label=f"simulated bite/swallow boundary (peak = {thr:.3f} BML)")
    ax.plot([], [], color="red", ls="--", label="basin-boundary prediction, at I1/I3's first activation")
    ax.plot([], [], color="orange", ls=":", label="basin-boundary prediction, at the fold")
    ax.axvline(ds.attrs["i2_duration_s"], color="0.8", lw=1)
    ax.text(ds.attrs["i2_duration_s"], f[-1], " I2 off", color="0.9", va="top", fontsize=8)
    ax.set_xlabel("I1/I3 onset delay after I2 onset [s]")
    ax.set_ylabel("I1/I3 frequency [Hz]")
    ax.set_title(f"I1/I3 timing map: {ds.attrs['protocol']}", fontsize=8)
    leg = ax.legend(fontsize=7, loc="lower right", framealpha=0.8)
    leg.get_frame().set_facecolor("0.3")
    for text in leg.get_texts():
        text.set_color("white")
    ax.text(0.02, 0.97,
            f"prediction agreement {100 * ds.attrs['prediction_agreement']:.0f}% of cells",
            transform=ax.transAxes, color="white", fontsize=8, va="top")
    return fig
