"""Figures.  Plots compute no physics: they take results and return a Figure.

Matplotlib is used with the non-interactive Agg backend (no screen needed).
"""

import matplotlib

matplotlib.use("Agg")

__all__ = ["write_png"]


def write_png(figure, target, dpi: float) -> None:
    """Write ``figure`` as PNG at ``dpi``, drawn once: the same file as ``figure.savefig(target,
    format="png", dpi=dpi)``.

    ``savefig`` of a figure with a layout engine (constrained layout) draws it twice: once with
    rendering disabled to run the layout, then again to render.  Drawing on an Agg canvas at
    the output's dpi runs the layout inside the one draw that renders; the file (pixels and
    metadata) is byte for byte the one ``savefig`` writes.  The figure keeps ``dpi`` and the
    Agg canvas afterwards.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    target : str, pathlib.Path or binary file
        Where to write.
    dpi : float
        Resolution [dots per inch].
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure.set_dpi(dpi)
    FigureCanvasAgg(figure).print_png(target)
