"""Figures.  Plots compute no physics: they take results and return a Figure.

Matplotlib is used with the non-interactive Agg backend (no screen needed).
"""

import matplotlib

matplotlib.use("Agg")
