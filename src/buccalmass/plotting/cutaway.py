"""The mid-sagittal cut-through of the buccal mass, drawn to scale, and the movie frame.

Computes no physics: the positions come from a run (``x_m`` and the time courses of
:func:`buccalmass.solve.simulate`) and
the shapes from :func:`buccalmass.geometry.cut_through` (eqs 1, 2 and I2's tangent-and-
arc path, docs/model.md).  Drawn, in millimetres, in the plane of the axis:

* the sphere (radula/odontophore), radius R, centred at X;
* the I1/I3 ring as its two tube cross-sections, circles of radius r at (0, +-Y) in
  the ring's plane x = 0, filled in I1/I3's colour at its activation;
* I2 along its path: straight from its attachment (-r, +-Y) to the tangent point,
  then wrapped on the sphere to the posterior pole; straight across the ring once it
  has left the sphere; in I2's colour at its activation;
* the hinge as a spring from the sphere's posterior pole to an anchor at
  X_h0 - R (where the pole is at zero hinge displacement; the spring's length is the
  hinge displacement x_h = X - X_h0);
* the axial forces on the sphere (positive anterior) as arrows from the sphere's
  centre line, below the ring.

Drawing departure: I2 is drawn a tenth of a millimetre outside the sphere so that the
line does not hide the sphere's edge.

The movie frame (:class:`MovieFrame`) has a fixed layout: figure
:data:`FIGURE_SIZE_IN` at :data:`BASE_DPI` (1120 x 480 px), the cut-through in the
figure-fraction rectangle :data:`CUTAWAY_RECT` with limits :data:`CUTAWAY_XLIM_MM`,
:data:`CUTAWAY_YLIM_MM` (equal scale, 20 px/mm at the base dpi); so a pixel of a frame
maps to millimetres without matplotlib.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle, FancyArrowPatch  # noqa: E402

from ..geometry import cut_through
from ..reference import IN_VIVO_PEAK_BML

__all__ = [
    "CutawayGeometry",
    "Cutaway",
    "MovieFrame",
    "FIGURE_SIZE_IN",
    "BASE_DPI",
    "CUTAWAY_RECT",
    "CUTAWAY_XLIM_MM",
    "CUTAWAY_YLIM_MM",
    "SPHERE_COLOUR",
    "I2_COLOURS",
    "I1I3_COLOURS",
    "run_state_at",
]

#: Movie frame size [in] and the dpi at which it is 1120 x 480 px (multiples of 16, as MP4 wants).
FIGURE_SIZE_IN = (14.0, 6.0)
BASE_DPI = 80
_W_PX, _H_PX = FIGURE_SIZE_IN[0] * BASE_DPI, FIGURE_SIZE_IN[1] * BASE_DPI
#: Cut-through limits [mm]: 30 x 20.5 mm.
CUTAWAY_XLIM_MM = (-18.0, 12.0)
CUTAWAY_YLIM_MM = (-12.0, 8.5)
#: Cut-through axes in figure fractions (left, bottom, width, height): 600 x 410 px at BASE_DPI,
#: i.e. 20 px/mm on both axes.
CUTAWAY_RECT = (40 / _W_PX, 40 / _H_PX, 600 / _W_PX, 410 / _H_PX)
#: Fill of the sphere (a colour nothing else in the cut-through uses).
SPHERE_COLOUR = "#d6607a"
#: Muscle colours: inactive (Act 0) to fully active (Act 1).
I2_COLOURS = ("#cccccc", "#1f77b4")
I1I3_COLOURS = ("#cccccc", "#ff7f0e")
# as lists: matplotlib 3.8.0 reads a tuple of two as one (colour, alpha) pair
_I2_CMAP = LinearSegmentedColormap.from_list("i2_activation", list(I2_COLOURS))
_I1I3_CMAP = LinearSegmentedColormap.from_list("i1i3_activation", list(I1I3_COLOURS))
_HINGE_COLOUR = "0.25"
#: Arrow length per newton of axial force [mm/N].
FORCE_SCALE_MM_PER_N = 5.0
_ARROW_ROWS_MM = {"f_i2_n": -9.3, "f_i1i3_n": -10.3, "f_hinge_n": -11.3}
_ARROW_LABELS = {"f_i2_n": "I2", "f_i1i3_n": "I1/I3", "f_hinge_n": "hinge"}
_ARROW_COLOURS = {"f_i2_n": I2_COLOURS[1], "f_i1i3_n": I1I3_COLOURS[1], "f_hinge_n": _HINGE_COLOUR}
_I2_OFFSET_MM = 0.1
_BAND_COLOURS = {"bite": "tab:purple", "swallow": "tab:green"}

#: Run variables a frame reads, interpolated at the frame's time.
STATE_VARIABLES = ("x_m", "x_bml", "act_i2", "act_i1i3", "f_i2_n", "f_i1i3_n", "f_hinge_n")


@dataclass(frozen=True)
class CutawayGeometry:
    """The fixed sizes of the drawing [m]: sphere radius R, ring volume V_I1I3 [m^3], hinge zero
    X_h0, rest position and buccal-mass length (from :class:`buccalmass.params.Parameters`)."""

    sphere_radius: float
    ring_volume: float
    hinge_zero_position: float
    rest_position: float
    buccal_mass_length: float

    @classmethod
    def from_params(cls, params) -> "CutawayGeometry":
        """The drawing's geometry from a parameter set.

        Parameters
        ----------
        params : Parameters
            Its ``sphere_radius`` [m], ``ring_volume`` [m^3], ``hinge_zero_position`` [m],
            ``rest_position`` [m] and ``buccal_mass_length`` [m] are used.

        Returns
        -------
        CutawayGeometry
            Those five values.
        """
        return cls(*(float(params[n]) for n in ("sphere_radius", "ring_volume", "hinge_zero_position",
                                                 "rest_position", "buccal_mass_length")))


def run_state_at(run, t: float) -> dict[str, float]:
    """The variables of :data:`STATE_VARIABLES` at time ``t`` [s], linearly interpolated in the run
    (a Dataset, or a dict of its arrays with ``time``).

    Parameters
    ----------
    run : xarray.Dataset or dict
        Time courses with ``time`` [s] and the :data:`STATE_VARIABLES` (SI units, x_bml in [BML]).
    t : float
        Time [s].

    Returns
    -------
    dict of str to float
        Each state variable at ``t``.
    """
    time = run["time"].values if hasattr(run["time"], "values") else run["time"]
    return {name: float(np.interp(t, time, getattr(run[name], "values", run[name]))) for name in STATE_VARIABLES}


def _spring(x0: float, x1: float, coils: int = 9, amplitude: float = 0.7) -> tuple[np.ndarray, np.ndarray]:
    """A zig-zag from (x0, 0) to (x1, 0) [mm]."""
    if x1 - x0 < 0.5:
        return np.array([x0, x1]), np.array([0.0, 0.0])
    lead = 0.15 * (x1 - x0)
    xs = np.linspace(x0 + lead, x1 - lead, 2 * coils + 1)
    ys = amplitude * np.where(np.arange(xs.size) % 2 == 0, 0.0, np.where(np.arange(xs.size) % 4 == 1, 1.0, -1.0))
    return np.concatenate([[x0], xs, [x1]]), np.concatenate([[0.0], ys, [0.0]])


class Cutaway:
    """The cut-through on a matplotlib Axes; :meth:`update` moves it to a state.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn in millimetres; limits :data:`CUTAWAY_XLIM_MM`, :data:`CUTAWAY_YLIM_MM`.
    geometry : CutawayGeometry
    fixed_layout : bool
        The axes already has an equal scale (:data:`CUTAWAY_RECT` in a :data:`FIGURE_SIZE_IN`
        figure); otherwise matplotlib shrinks the box to an equal scale.
    """

    def __init__(self, ax, geometry: CutawayGeometry, fixed_layout: bool = False) -> None:
        self.ax = ax
        self.geometry = geometry
        g = geometry
        ax.set_xlim(*CUTAWAY_XLIM_MM)
        ax.set_ylim(*CUTAWAY_YLIM_MM)
        # with the fixed layout the scale is equal by construction (600 x 410 px for 30 x 20.5 mm);
        # "auto" then keeps the axes exactly where CUTAWAY_RECT puts them
        ax.set_aspect("auto" if fixed_layout else "equal")
        ax.set_xlabel("x: anterior →  [mm]", fontsize=8, labelpad=1)
        ax.tick_params(labelsize=7, pad=1)
        ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
        ax.axvline(0.0, color="0.6", lw=0.8, ls="--", zorder=1)
        ax.text(0.2, CUTAWAY_YLIM_MM[1] - 0.3, "ring plane", fontsize=7, color="0.4", va="top")
        anchor = 1e3 * (g.hinge_zero_position - g.sphere_radius)
        self.anchor_mm = anchor
        ax.plot([anchor, anchor], [-2.5, 2.5], color=_HINGE_COLOUR, lw=3, solid_capstyle="butt", zorder=2)
        ax.text(anchor, -2.9, "hinge\nanchor", fontsize=7, color="0.3", ha="center", va="top")
        self.sphere = Circle((0.0, 0.0), 1e3 * g.sphere_radius, facecolor=SPHERE_COLOUR, edgecolor="none", lw=0, zorder=3)
        ax.add_patch(self.sphere)
        self.tubes = [Circle((0.0, s), 1.0, edgecolor="0.35", lw=0.8, zorder=4) for s in (1.0, -1.0)]
        for tube in self.tubes:
            ax.add_patch(tube)
        (self.i2_line,) = ax.plot([], [], lw=3.0, solid_capstyle="round", zorder=2)
        (self.hinge_line,) = ax.plot([], [], color=_HINGE_COLOUR, lw=1.2, zorder=2)
        self.arrows = {}
        for name, row in _ARROW_ROWS_MM.items():
            ax.text(CUTAWAY_XLIM_MM[0] + 0.4, row, _ARROW_LABELS[name], fontsize=7, va="center", color=_ARROW_COLOURS[name])
            arrow = FancyArrowPatch((0, row), (0, row), arrowstyle="-|>", mutation_scale=9, lw=1.6,
                                    color=_ARROW_COLOURS[name], shrinkA=0, shrinkB=0, zorder=5)
            ax.add_patch(arrow)
            self.arrows[name] = arrow
        ax.text(CUTAWAY_XLIM_MM[1] - 0.3, _ARROW_ROWS_MM["f_i2_n"] + 0.75,
                f"axial forces on the sphere (+ anterior; {FORCE_SCALE_MM_PER_N:g} mm = 1 N)",
                fontsize=6.5, color="0.3", ha="right", va="center")
        (self.force_axis,) = ax.plot([], [], color="0.7", lw=0.6, zorder=1)
        self.labels = {
            "i2": ax.text(0, 0, "I2", fontsize=8, color=I2_COLOURS[1], ha="right", va="center", zorder=6),
            "i1i3": ax.text(0, 0, "I1/I3", fontsize=8, color=I1I3_COLOURS[1], ha="left", va="bottom", zorder=6),
        }

    def moving_artists(self) -> list:
        """The artists :meth:`update` changes (for blitting: everything else stays still).

        Returns
        -------
        list of matplotlib.artist.Artist
            The moving artists.
        """
        return [self.i2_line, self.hinge_line, self.sphere, *self.tubes, self.force_axis, *self.arrows.values(),
                *self.labels.values()]

    def update(self, state: dict[str, float]) -> None:
        """Move the drawing to ``state`` (:data:`STATE_VARIABLES`, SI units).

        Parameters
        ----------
        state : dict of str to float
            The state, as :func:`run_state_at` returns it.
        """
        g = self.geometry
        c = cut_through(state["x_m"], g.sphere_radius, g.ring_volume)
        mm = 1e3
        x, y, r, R = mm * c.x, mm * c.ring_major_radius, mm * c.tube_radius, mm * g.sphere_radius
        self.sphere.center = (x, 0.0)
        act13 = min(max(state["act_i1i3"], 0.0), 1.0)
        for tube, s in zip(self.tubes, (1.0, -1.0)):
            tube.center = (0.0, s * y)
            tube.radius = r
            tube.set_facecolor(_I1I3_CMAP(act13))
        px, py = mm * c.attachment[0], mm * c.attachment[1]
        if c.on_sphere:
            ro = R + _I2_OFFSET_MM
            arc = np.linspace(c.tangent_angle, 2.0 * math.pi - c.tangent_angle, 61)  # upper tangent point, pole, lower
            xs = np.concatenate([[px], x + ro * np.cos(arc), [px]])
            ys = np.concatenate([[py], ro * np.sin(arc), [-py]])
        else:
            xs, ys = np.array([px, px]), np.array([py, -py])
        self.i2_line.set_data(xs, ys)
        self.i2_line.set_color(_I2_CMAP(min(max(state["act_i2"], 0.0), 1.0)))
        hx, hy = _spring(self.anchor_mm, x - R)
        self.hinge_line.set_data(hx, hy)
        for name, arrow in self.arrows.items():
            row = _ARROW_ROWS_MM[name]
            arrow.set_positions((x, row), (x + FORCE_SCALE_MM_PER_N * state[name], row))
        self.force_axis.set_data([x, x], [_ARROW_ROWS_MM["f_i2_n"] + 0.5, _ARROW_ROWS_MM["f_hinge_n"] - 0.5])
        self.labels["i2"].set_position((min(xs.min(), px) - 0.3, 0.6 * py))
        self.labels["i1i3"].set_position((r + 0.2, y + 0.6 * r))


class MovieFrame:
    """One movie frame: the cut-through, the displacement trace with a cursor, the activations.

    Parameters
    ----------
    run : xarray.Dataset
        A run over ``time`` [s] with :data:`STATE_VARIABLES`.
    geometry : CutawayGeometry
    reference_lines : sequence of (label, displacement [BML], linestyle)
        Horizontal lines on the displacement trace (the I1/I3 transition, equilibria).
    title : str
        Shown above the trace.
    dpi : float
        Render resolution [dots per inch]; :data:`BASE_DPI` gives 1120 x 480 px.
    """

    def __init__(self, run, geometry: CutawayGeometry, reference_lines=(), title: str = "", dpi: float = BASE_DPI) -> None:
        self.run = run
        self._arrays = {name: np.asarray(run[name].values) for name in ("time", *STATE_VARIABLES)}  # no xarray per frame
        self.figure = Figure(figsize=FIGURE_SIZE_IN, dpi=dpi, facecolor="white")
        self.canvas = FigureCanvasAgg(self.figure)
        ax = self.figure.add_axes(CUTAWAY_RECT)
        self.cutaway = Cutaway(ax, geometry, fixed_layout=True)
        ax.set_title("mid-sagittal cut-through, to scale [mm]", fontsize=9, pad=3)
        t = run["time"].values
        left, width = 720 / _W_PX, 370 / _W_PX
        trace = self.figure.add_axes((left, 205 / _H_PX, width, 235 / _H_PX))
        acts = self.figure.add_axes((left, 45 / _H_PX, width, 120 / _H_PX), sharex=trace)
        for name, (mean, sd) in IN_VIVO_PEAK_BML.items():
            trace.axhspan(mean - sd, mean + sd, color=_BAND_COLOURS[name], alpha=0.18, lw=0, label=f"in vivo {name} {mean}±{sd}")
        for label, value, style in reference_lines:
            trace.axhline(value, color="0.35", lw=0.9, ls=style, label=label)
        trace.plot(t, run["x_bml"].values, color="k", lw=1.3, label="model")
        (self.cursor_dot,) = trace.plot([], [], "o", color="k", ms=5)
        # the equilibria at the activations of the moment, drawn at the cursor
        (self.eq_zones,) = trace.plot([], [], color="tab:green", lw=5, alpha=0.7, solid_capstyle="butt",
                                      label="now: neutral zone")
        (self.eq_stable,) = trace.plot([], [], "s", color="tab:red", ms=5, label="now: stable")
        (self.eq_unstable,) = trace.plot([], [], "s", mfc="white", mec="tab:red", mew=1.2, ms=5, label="now: unstable")
        self.cursor_trace = trace.axvline(t[0], color="tab:red", lw=1)
        x = run["x_bml"].values
        lo, hi = min(-0.05, float(np.nanmin(x)) - 0.03), max(0.7, float(np.nanmax(x)) + 0.05)
        trace.set_ylim(lo, hi)
        trace.set_xlim(t[0], t[-1])
        trace.set_ylabel("displacement from rest [BML]", fontsize=8)
        trace.tick_params(labelsize=7, labelbottom=False)
        trace.legend(fontsize=6.5, loc="best", ncol=2, framealpha=0.8)
        trace.set_title(title, fontsize=9, pad=3)
        acts.plot(t, run["act_i2"].values, color=I2_COLOURS[1], lw=1.1, label="I2")
        acts.plot(t, run["act_i1i3"].values, color=I1I3_COLOURS[1], lw=1.1, ls="--", label="I1/I3")
        self.cursor_acts = acts.axvline(t[0], color="tab:red", lw=1)
        acts.set_ylim(-0.03, 1.0)
        acts.set_ylabel("activation [-]", fontsize=8)
        acts.set_xlabel("time [s]", fontsize=8, labelpad=1)
        acts.tick_params(labelsize=7)
        acts.legend(fontsize=6.5, loc="upper left", ncol=2)
        self.stamp = self.figure.text(CUTAWAY_RECT[0] + 0.005, CUTAWAY_RECT[1] + CUTAWAY_RECT[3] - 0.01, "",
                                      fontsize=11, family="monospace", va="top", ha="left")
        self.readout = self.figure.text(CUTAWAY_RECT[0] + CUTAWAY_RECT[2] - 0.005, CUTAWAY_RECT[1] + CUTAWAY_RECT[3] - 0.01,
                                        "", fontsize=8, family="monospace", va="top", ha="right")
        self._background = None

    def _moving(self) -> list:
        return [*self.cutaway.moving_artists(), self.cursor_trace, self.cursor_acts, self.eq_zones, self.eq_stable,
                self.eq_unstable, self.cursor_dot, self.stamp, self.readout]

    def draw(self, t: float, equilibria=None) -> None:
        """Move everything to time ``t`` [s] and render; ``equilibria`` (optional): the
        ``equilibria`` list of :func:`buccalmass.analysis.equilibria_report.equilibria_report` at the
        activations of that moment, marked on the trace at the cursor.

        The still parts are rendered once; each frame restores them and draws only the
        moving artists on top (matplotlib's blitting), several times faster than a full draw.

        Parameters
        ----------
        t : float
            Model time [s].
        equilibria : list of dict, optional
            The equilibria at this moment's activations; none marked when None.
        """
        if self._background is None:
            for artist in self._moving():
                artist.set_animated(True)
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.figure.bbox)
        state = run_state_at(self._arrays, t)
        self.cutaway.update(state)
        self.cursor_trace.set_xdata([t, t])
        self.cursor_acts.set_xdata([t, t])
        self.cursor_dot.set_data([t], [state["x_bml"]])
        eq = equilibria or []
        zones = [e for e in eq if e["kind"] == "zone"]
        self.eq_zones.set_data([x for _ in zones for x in (t, t, np.nan)],
                               [v for e in zones for v in (e["lo_bml"], e["hi_bml"], np.nan)])
        stable = [e["position_bml"] for e in eq if e["kind"] == "point" and e["stability"] == "stable"]
        other = [e["position_bml"] for e in eq if e["kind"] == "point" and e["stability"] != "stable"]
        self.eq_stable.set_data([t] * len(stable), stable)
        self.eq_unstable.set_data([t] * len(other), other)
        self.stamp.set_text(f"t = {t:6.2f} s")
        self.readout.set_text(f"x = {state['x_bml']:+.3f} BML\nAct I2 {state['act_i2']:.2f}  I1/I3 {state['act_i1i3']:.2f}")
        self.canvas.restore_region(self._background)
        for artist in self._moving():
            self.figure.draw_artist(artist)

    def rgb(self) -> np.ndarray:
        """The rendered frame as an (height, width, 3) uint8 array.

        Returns
        -------
        numpy.ndarray
            Shape (height, width, 3), dtype uint8 (RGB).
        """
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()
