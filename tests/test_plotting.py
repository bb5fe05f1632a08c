"""Writing figures: :func:`buccalmass.io.write_png` against matplotlib's own ``savefig``."""

import io

import numpy as np
from matplotlib.figure import Figure

from buccalmass.io import write_png


def _figure():
    fig = Figure(figsize=(6, 4), layout="constrained")
    axes = fig.subplots(2, 2, sharex="col")
    x = np.linspace(0.0, 1.0, 200)
    for k, ax in enumerate(axes.flat):
        ax.plot(x, np.sin((k + 1) * 3 * x), label=f"sin {k + 1}")
        ax.set(title=f"panel {k}", ylabel="value [-]")
        ax.legend(loc="best", fontsize=7)
    fig.suptitle("a constrained layout")
    return fig


def test_write_png_is_savefig_byte_for_byte():
    # savefig draws a constrained-layout figure twice (layout, then render); write_png once
    ours, theirs = io.BytesIO(), io.BytesIO()
    write_png(_figure(), ours, 90)
    _figure().savefig(theirs, format="png", dpi=90)
    assert ours.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    assert ours.getvalue() == theirs.getvalue()


def test_write_png_writes_at_the_dpi_asked():
    from PIL import Image

    out = io.BytesIO()
    write_png(_figure(), out, 50)
    assert Image.open(io.BytesIO(out.getvalue())).size == (300, 200)  # 6 x 4 in at 50 dpi
