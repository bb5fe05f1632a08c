"""The explorer page (Panel + Bokeh): controls, time courses, the cut-through, Fig 7, the timing map.

Each change of a control computes a new run with the compiled quasi-static solver
(:mod:`buccalmass.explorer.model`) and updates the page in place; the page states how
long that took.  Plots compute no physics: they show the run and the equilibria that
:mod:`.model` returns.  Create the page with :func:`create_app`; ``buccalmass explore``
serves it with Bokeh's ``server`` resources (the JavaScript comes from the local server,
never a CDN).
"""

from __future__ import annotations

import html
import io
import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import panel as pn
from bokeh.models import BoxAnnotation, ColumnDataSource, HoverTool, Span, TapTool
from bokeh.plotting import figure
from bokeh.transform import linear_cmap
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..errors import BuccalmassError
from ..params import PARAMETER_NAMES, Parameters
from ..plotting.cutaway import I1I3_COLOURS, I2_COLOURS, Cutaway, CutawayGeometry, run_state_at
from ..reference import IN_VIVO_PEAK_BML
from . import model
from .model import PRESETS, Settings

__all__ = ["Explorer", "create_app"]

#: Step of the time slider [s].
TIME_STEP_S = 0.05
_CUSTOM = "(custom)"
_BAND_COLOURS = {"bite": "purple", "swallow": "green"}
_PLOT_POINTS = 1200  # time courses are sent to the browser at about this many points


#: Widget parameters Panel 1.9 renamed (the old names deprecated there, to go in Panel 2.0): old -> new.
_RENAMED = {"name": "label", "button_type": "color"}


def _widget(kind, **params):
    """A widget of class ``kind``, its parameters under the names this Panel knows.

    ``params`` use Panel 1.5's names (the lowest version allowed); each of :data:`_RENAMED` is
    passed under its new name where the class has a parameter of that name (``kind.param``).
    """
    for old, new in _RENAMED.items():
        if old in params and new in kind.param:
            params[new] = params.pop(old)
    return kind(**params)


def _float_slider(name: str, start: float, end: float, step: float, value: float, key: str):
    """A slider with a number box; ``key`` names it for scripts and tests (CSS class ``bm-KEY``)."""
    return _widget(pn.widgets.EditableFloatSlider, name=name, start=start, end=end, step=step, value=value, width=280,
                   fixed_start=start, fixed_end=end, css_classes=[f"bm-{key}"])


class Explorer:
    """One browser session's page.

    Parameters
    ----------
    base : Parameters
        The parameter set the controls start from (``--params FILE`` or the defaults).
    params_file : str, optional
        The file ``base`` came from, for the command line offered.
    """

    def __init__(self, base: Parameters | None = None, params_file: str | None = None) -> None:
        self.base = base or Parameters.default()
        self.params_file = params_file
        self._quiet = False  # set while controls are changed programmatically
        self.settings = model.preset_settings(PRESETS[0], self.base)
        self.run = None
        self.timings: list[dict] = []
        self._build_controls()
        self._build_views()
        self._build_timing_tab()
        self._apply_settings(self.settings, preset=PRESETS[0])
        self.layout = pn.Row(
            pn.Column(*self._controls, width=310),
            pn.Tabs(("run", self._run_tab), ("timing map", self._timing_tab), dynamic=False),
            sizing_mode="stretch_width",
        )

    # ------------------------------------------------------------------ controls
    def _build_controls(self) -> None:
        w = pn.widgets
        self.preset = _widget(w.Select, name="preset", options=[_CUSTOM, *PRESETS], value=PRESETS[0], width=280, css_classes=["bm-preset"])
        self.i2_hz = _float_slider("I2 frequency [Hz]", 0.0, 40.0, 0.5, 20.0, "i2-hz")
        self.i2_on = _float_slider("I2 on [s]", 0.0, 20.0, 0.05, 0.0, "i2-on")
        self.i2_off = _float_slider("I2 off [s]", 0.0, 20.0, 0.05, 8.0, "i2-off")
        self.i1i3_hz = _float_slider("I1/I3 frequency [Hz]", 0.0, 40.0, 0.5, 20.0, "i1i3-hz")
        self.i1i3_on = _float_slider("I1/I3 onset [s]", 0.0, 20.0, 0.05, 3.0, "i1i3-on")
        self.i1i3_off = _float_slider("I1/I3 offset [s]", 0.0, 20.0, 0.05, 8.0, "i1i3-off")
        self.duration = _float_slider("run length [s]", 0.5, 20.0, 0.5, 8.0, "duration")
        self.param_name = _widget(w.Select, name="parameter (any, by name)", options=list(PARAMETER_NAMES),
                                   value="i2_max_force", width=280)
        self.param_value = _widget(w.FloatInput, name="value (SI units)", value=self.base["i2_max_force"], width=280)
        self.param_help = pn.pane.HTML("", width=280, styles={"font-size": "11px"})
        self.overrides_view = pn.pane.HTML("", width=280, styles={"font-size": "12px"})
        self.reset = _widget(w.Button, name="reset to defaults", button_type="warning", width=280)
        self.message = pn.pane.HTML("", width=280, styles={"color": "firebrick", "font-size": "12px"})
        self.download_csv = w.FileDownload(callback=self._run_bytes(".csv"), filename="run.csv", label="run as CSV", width=135)
        self.download_nc = w.FileDownload(callback=self._run_bytes(".nc"), filename="run.nc", label="run as NetCDF", width=135)
        self.download_params = w.FileDownload(callback=self._params_bytes, filename="parameters.json",
                                              label="parameters file", width=135)
        self.download_command = w.FileDownload(callback=self._command_bytes, filename="simulate.sh",
                                               label="command line", width=135)
        for widget in (self.i2_hz, self.i2_on, self.i2_off, self.i1i3_hz, self.i1i3_on, self.i1i3_off, self.duration):
            widget.param.watch(self._on_control, "value")
        self.preset.param.watch(self._on_preset, "value")
        self.param_name.param.watch(self._on_param_name, "value")
        self.param_value.param.watch(self._on_param_value, "value")
        self.reset.on_click(self._on_reset)
        self._controls = [
            pn.pane.HTML("<b>buccalmass explorer</b><br><small>Sutton et al. 2004, quasi-static form, compiled solver</small>"),
            self.preset,
            pn.pane.HTML("<b>I2</b>"), self.i2_hz, self.i2_on, self.i2_off,
            pn.pane.HTML("<b>I1/I3</b>"), self.i1i3_hz, self.i1i3_on, self.i1i3_off,
            self.duration,
            pn.pane.HTML("<b>parameters</b>"), self.param_name, self.param_value, self.param_help, self.overrides_view,
            self.reset, self.message,
            pn.pane.HTML("<b>download</b>"), pn.Row(self.download_csv, self.download_nc), pn.Row(self.download_params, self.download_command),
        ]
        self._show_param_help()

    def _widget_settings(self) -> Settings:
        return replace(self.settings, i2_hz=self.i2_hz.value, i2_on_s=self.i2_on.value, i2_off_s=self.i2_off.value,
                       i1i3_hz=self.i1i3_hz.value, i1i3_on_s=self.i1i3_on.value, i1i3_off_s=self.i1i3_off.value,
                       duration_s=self.duration.value, recording=None, label="custom")

    def _apply_settings(self, settings: Settings, preset: str = _CUSTOM) -> None:
        """Show ``settings`` in the controls (without a run per control) and run them."""
        self._quiet = True
        try:
            for widget, value in ((self.i2_hz, settings.i2_hz), (self.i2_on, settings.i2_on_s), (self.i2_off, settings.i2_off_s),
                                  (self.i1i3_hz, settings.i1i3_hz), (self.i1i3_on, settings.i1i3_on_s),
                                  (self.i1i3_off, settings.i1i3_off_s), (self.duration, settings.duration_s)):
                widget.value = float(value)
            self.preset.value = preset
        finally:
            self._quiet = False
        self._update(settings)
        if self.run is not None:  # show the new run at its peak
            t0 = float(self.run["time"].values[0])
            peak_t = self.summary_values["peak_time_s"]
            self.player.value = min(int(round((peak_t - t0) / TIME_STEP_S)), self.player.end)

    def _on_control(self, event) -> None:
        if self._quiet:
            return
        self._quiet = True
        self.preset.value = _CUSTOM
        self._quiet = False
        self._update(self._widget_settings())

    def _on_preset(self, event) -> None:
        if self._quiet or event.new == _CUSTOM:
            return
        self._apply_settings(model.preset_settings(event.new, self.base), preset=event.new)

    def _on_param_name(self, event) -> None:
        self._quiet = True
        self.param_value.value = self._current_params()[event.new]
        self._quiet = False
        self._show_param_help()

    def _on_param_value(self, event) -> None:
        if self._quiet or event.new is None:
            return
        try:
            settings = self.settings.with_override(self.param_name.value, float(event.new))
        except BuccalmassError as exc:
            self.message.object = html.escape(str(exc))
            return
        self._update(settings)
        self._show_param_help()

    def _on_reset(self, event) -> None:
        self._apply_settings(model.preset_settings(PRESETS[0], self.base), preset=PRESETS[0])
        self._on_param_name(type("E", (), {"new": self.param_name.value})())

    def _current_params(self) -> Parameters:
        return model.parameters_of(self.settings, self.base)

    def _show_param_help(self) -> None:
        name = self.param_name.value
        self.param_help.object = html.escape(model.parameter_help(name, self._current_params()[name]))
        rows = "".join(f"<li><code>{html.escape(n)} = {v:g}</code></li>" for n, v in self.settings.overrides)
        self.overrides_view.object = f"changed: <ul style='margin:0'>{rows}</ul>" if rows else "changed: none (defaults)"

    # ------------------------------------------------------------------ views
    def _build_views(self) -> None:
        tools = "pan,wheel_zoom,box_zoom,reset,save"
        self.ts = ColumnDataSource({k: [] for k in ("t", "x_bml", "act_i2", "act_i1i3", "f_i2", "f_i1i3", "f_hinge")})
        self.disp = figure(height=230, width=580, tools=tools, x_axis_label="time [s]", name="displacement",
                           y_axis_label="displacement from rest [BML]", title="displacement (in vivo bands: bite, swallow)")
        for kind, (mean, sd) in IN_VIVO_PEAK_BML.items():
            self.disp.add_layout(BoxAnnotation(bottom=mean - sd, top=mean + sd, fill_color=_BAND_COLOURS[kind], fill_alpha=0.15))
        self.transition = Span(location=0.25, dimension="width", line_dash="dotted", line_color="gray")
        self.disp.add_layout(self.transition)
        self.disp.line("t", "x_bml", source=self.ts, color="black", line_width=2, legend_label="model")
        self.peak_marker = ColumnDataSource({"t": [], "x": []})
        self.disp.scatter("t", "x", source=self.peak_marker, marker="inverted_triangle", size=9, color="black")
        self.acts = figure(height=160, width=580, tools=tools, x_range=self.disp.x_range, x_axis_label="time [s]",
                           y_axis_label="activation [-]", title="activations", y_range=(-0.03, 1.0))
        self.acts.line("t", "act_i2", source=self.ts, color=I2_COLOURS[1], line_width=2, legend_label="I2")
        self.acts.line("t", "act_i1i3", source=self.ts, color=I1I3_COLOURS[1], line_width=2, line_dash="dashed", legend_label="I1/I3")
        self.forces = figure(height=180, width=580, tools=tools, x_range=self.disp.x_range, x_axis_label="time [s]",
                             y_axis_label="axial force [N]", title="axial forces on the sphere (+ anterior)")
        self.forces.line("t", "f_i2", source=self.ts, color=I2_COLOURS[1], line_width=2, legend_label="I2")
        self.forces.line("t", "f_i1i3", source=self.ts, color=I1I3_COLOURS[1], line_width=2, line_dash="dashed", legend_label="I1/I3")
        self.forces.line("t", "f_hinge", source=self.ts, color="black", line_width=1.5, legend_label="hinge")
        self.cursors = []
        for fig in (self.disp, self.acts, self.forces):
            fig.legend.location = "top_left"
            fig.legend.label_text_font_size = "9pt"
            cursor = Span(location=0.0, dimension="height", line_color="red", line_width=1)
            fig.add_layout(cursor)
            self.cursors.append(cursor)
        # the cut-through, drawn by the movie's code; the still parts rendered once, then blitted
        self.cut_figure = Figure(figsize=(6.1, 4.2), dpi=72, facecolor="white")
        self.cut_canvas = FigureCanvasAgg(self.cut_figure)
        self.cut_ax = self.cut_figure.add_axes((0.08, 0.1, 0.9, 0.84))
        self._cut_geometry = CutawayGeometry.from_params(self.base)
        self.cutaway = Cutaway(self.cut_ax, self._cut_geometry)
        self.cut_title = self.cut_figure.text(0.5, 0.975, "", fontsize=10, ha="center", va="top")
        self._cut_background = None
        self.cut_pane = pn.pane.PNG(None, width=439, height=302)
        self.player = _widget(pn.widgets.Player, name="time", start=0, end=160, value=0, interval=150, loop_policy="once",
                                        width=430, show_value=False, step=1)
        self.player.param.watch(self._on_time, "value")
        self.time_text = pn.pane.HTML("", width=440)
        # Fig 7 at the activations of the moment shown
        self.phase = figure(height=330, width=440, tools=tools, x_axis_label="displacement from rest [BML]", name="phase",
                            y_axis_label="velocity [mm/s]", x_range=(-0.22, 0.92), y_range=(-40, 40),
                            title="equilibria at the activations of this moment (Fig 7)")
        self.phase_curve = ColumnDataSource({"x": [], "v": []})
        self.phase.line("x", "v", source=self.phase_curve, color="black", legend_label="v(X), F_M = 0")
        self.phase_zones = ColumnDataSource({"x0": [], "x1": [], "y": []})
        self.phase.segment("x0", "y", "x1", "y", source=self.phase_zones, color="green", line_width=7, alpha=0.6, legend_label="zone")
        self.phase_stable = ColumnDataSource({"x": [], "y": []})
        self.phase.scatter("x", "y", source=self.phase_stable, size=11, color="black", legend_label="stable")
        self.phase_unstable = ColumnDataSource({"x": [], "y": []})
        self.phase.scatter("x", "y", source=self.phase_unstable, size=11, line_color="black", fill_color="white", line_width=2,
                           legend_label="unstable")
        self.phase_state = ColumnDataSource({"x": [], "y": []})
        self.phase.scatter("x", "y", source=self.phase_state, size=10, color="red", marker="diamond", legend_label="state now")
        self.phase.add_layout(Span(location=0, dimension="width", line_color="gray", line_width=0.5))
        legend = self.phase.legend[0]
        legend.orientation = "horizontal"
        legend.label_text_font_size = "8pt"
        legend.spacing = 4
        self.phase.add_layout(legend, "below")  # outside the frame: it hides no equilibrium
        self.summary = pn.pane.HTML("", sizing_mode="stretch_width", styles={"font-size": "14px"})
        self.command = pn.pane.HTML("", sizing_mode="stretch_width", styles={"font-size": "12px"})
        self.latency = pn.pane.HTML("", styles={"font-size": "11px", "color": "gray"})
        self._run_tab = pn.Column(
            self.summary,
            pn.Row(pn.Column(self.disp, self.acts, self.forces),
                   pn.Column(self.cut_pane, self.player, self.time_text, self.phase)),
            self.command, self.latency,
        )

    def _on_time(self, event) -> None:
        started = time.perf_counter()
        with pn.io.hold(pn.state.curdoc):  # the document named (Panel 1.5 has no default)
            self._show_time()
        self.latency.object = self._latency_text(extra=f"; time step drawn in {1e3 * (time.perf_counter() - started):.0f} ms")

    def _cut_png(self, state: dict) -> bytes:
        """The cut-through at ``state`` as PNG bytes (blitting: only the moving artists are drawn)."""
        from PIL import Image

        moving = [*self.cutaway.moving_artists(), self.cut_title]
        if self._cut_background is None:
            for artist in moving:
                artist.set_animated(True)
            self.cut_canvas.draw()
            self._cut_background = self.cut_canvas.copy_from_bbox(self.cut_figure.bbox)
        self.cutaway.update(state)
        self.cut_canvas.restore_region(self._cut_background)
        for artist in moving:
            self.cut_figure.draw_artist(artist)
        out = io.BytesIO()
        Image.fromarray(np.asarray(self.cut_canvas.buffer_rgba())[:, :, :3]).save(out, format="PNG", compress_level=1)
        return out.getvalue()

    def _time_now(self) -> float:
        t = self.run["time"].values
        return float(min(t[0] + self.player.value * TIME_STEP_S, t[-1]))

    def _show_time(self) -> None:
        if self.run is None:
            return
        t = self._time_now()
        state = run_state_at(self.run, t)
        v = float(np.interp(t, self.run["time"].values, self.run["v_m_s"].values))
        self.cut_title.set_text(f"t = {t:.2f} s   x = {state['x_bml']:+.3f} BML")
        self.cut_pane.object = self._cut_png(state)
        for cursor in self.cursors:
            cursor.location = t
        ph = model.phase_portrait(state["act_i2"], state["act_i1i3"], self._current_params())
        self.phase_curve.data = {"x": ph["x_bml"], "v": 1e3 * ph["v_m_s"]}
        eq = ph["report"]["equilibria"]
        zones = [e for e in eq if e["kind"] == "zone"]
        self.phase_zones.data = {"x0": [e["lo_bml"] for e in zones], "x1": [e["hi_bml"] for e in zones], "y": [0.0] * len(zones)}
        stable = [e["position_bml"] for e in eq if e["kind"] == "point" and e["stability"] == "stable"]
        other = [e["position_bml"] for e in eq if e["kind"] == "point" and e["stability"] != "stable"]
        self.phase_stable.data = {"x": stable, "y": [0.0] * len(stable)}
        self.phase_unstable.data = {"x": other, "y": [0.0] * len(other)}
        self.phase_state.data = {"x": [state["x_bml"]], "y": [1e3 * v]}
        listing = ", ".join(
            f"{e['stability']} {e['kind']} {e['position_bml']:.3f}" if e["kind"] == "point"
            else f"{e['stability']} zone {e['lo_bml']:.3f}..{e['hi_bml']:.3f}" for e in eq) or "none"
        self.time_text.object = (f"<span data-q='time'>t = {t:.2f} s</span>: Act I2 {state['act_i2']:.2f}, I1/I3 {state['act_i1i3']:.2f}; "
                                 f"equilibria [BML]: {listing}")

    # ------------------------------------------------------------------ one update
    def _update(self, settings: Settings) -> None:
        started = time.perf_counter()
        try:
            params = model.parameters_of(settings, self.base)
            run = model.simulate_settings(settings, self.base)
            simulated = time.perf_counter()
            summary = model.run_summary(run, params)
        except BuccalmassError as exc:
            self.message.object = html.escape(str(exc))
            return
        self.message.object = ""
        self.settings, self.run, self.summary_values = settings, run, summary
        with pn.io.hold(pn.state.curdoc):  # the document named (Panel 1.5 has no default)
            t = run["time"].values
            stride = max(1, t.size // _PLOT_POINTS)
            sl = slice(None, None, stride)
            self.ts.data = {"t": t[sl], "x_bml": run["x_bml"].values[sl], "act_i2": run["act_i2"].values[sl],
                            "act_i1i3": run["act_i1i3"].values[sl], "f_i2": run["f_i2_n"].values[sl],
                            "f_i1i3": run["f_i1i3_n"].values[sl], "f_hinge": run["f_hinge_n"].values[sl]}
            self.peak_marker.data = {"t": [summary["peak_time_s"]], "x": [summary["peak_protraction_bml"]]}
            from ..analysis.protocols import transition_bml

            self.transition.location = transition_bml(params)
            geometry = CutawayGeometry.from_params(params)
            if geometry != self._cut_geometry:  # the still parts (hinge anchor) move: draw afresh
                self.cut_ax.clear()
                self.cutaway = Cutaway(self.cut_ax, geometry)
                self._cut_geometry, self._cut_background = geometry, None
            end = int(math.floor((t[-1] - t[0]) / TIME_STEP_S + 1e-9))
            self._quiet = True
            self.player.end = max(end, 1)
            if self.player.value > end:
                self.player.value = end
            self._quiet = False
            self._show_time()
            self.summary.object = self._summary_html(settings, summary)
            self.command.object = ("<b>same run on the command line:</b> <code data-q='command'>"
                                   f"{html.escape(model.command_line(settings, self.params_file))}</code>")
            self._show_param_help()
        finished = time.perf_counter()
        self.timings.append({"simulate_s": simulated - started, "total_s": finished - started})
        self.latency.object = self._latency_text()

    def _latency_text(self, extra: str = "") -> str:
        if not self.timings:
            return ""
        last = self.timings[-1]
        return (f"<span data-q='latency'>last update {1e3 * last['total_s']:.0f} ms on the server "
                f"(simulation {1e3 * last['simulate_s']:.0f} ms){html.escape(extra)}</span>")

    def _summary_html(self, settings: Settings, s: dict) -> str:
        verdict = "protracted (assisted protraction)" if s["i1i3_protracts"] else "retracted (did not assist)"
        eq = s["nearest_equilibrium"]
        if eq is None:
            eq_text = "no equilibrium at the final activations"
        else:
            where = (f"{eq['position_bml']:.3f} BML" if eq["kind"] == "point" else f"{eq['lo_bml']:.3f}..{eq['hi_bml']:.3f} BML")
            state = "reached" if s["equilibrium_reached"] else f"not reached (v = {1e3 * s['end']['v_m_s']:.2f} mm/s at the end)"
            eq_text = f"{eq['stability']} {eq['kind']} at {where}: <span data-q='reached'>{state}</span>"
        source = (f"driven by the synthetic {settings.recording} recording (seed {model.RECORDING_SEED}), not by the "
                  "stimulation controls; moving one of them switches to square pulses") if settings.recording else \
            html.escape(model.pulses_text(settings) or "no stimulation")
        return (f"<div><b>{html.escape(settings.label)}</b> &nbsp; <small>{source}</small><br>"
                f"peak protraction <b data-q='peak'>{s['peak_protraction_bml']:.4f}</b> BML at "
                f"<b data-q='peak_time'>{s['peak_time_s']:.3f}</b> s; "
                f"I1/I3 <b data-q='i1i3'>{verdict}</b>; equilibrium at the end: {eq_text}</div>")

    # ------------------------------------------------------------------ downloads
    def _run_bytes(self, suffix: str):
        def callback():
            from ..io import write_run

            with tempfile.TemporaryDirectory() as d:
                path = Path(d) / f"run{suffix}"
                write_run(self.run, path)
                return io.BytesIO(path.read_bytes())

        return callback

    def _params_bytes(self):
        return io.BytesIO(model.parameters_file_text(self.settings, self.base).encode())

    def _command_bytes(self):
        text = "#!/bin/sh\n# the explorer's current run\n" + model.command_line(self.settings, self.params_file) + "\n"
        return io.BytesIO(text.encode())

    # ------------------------------------------------------------------ timing map
    def _build_timing_tab(self) -> None:
        self.map_button = _widget(pn.widgets.Button, name="compute the timing map (17 x 16 runs)", button_type="primary", width=300, css_classes=["bm-map-button"])
        self.map_button.on_click(self._on_map)
        self.map_source = ColumnDataSource({"d": [], "f": [], "peak": [], "w": [], "h": [], "bite": []})
        self.map = figure(height=420, width=620, tools="tap", toolbar_location=None, name="timing_map",
                          x_range=(-0.25, 8.25), y_range=(-1.0, 31.0),
                          x_axis_label="I1/I3 onset after I2 [s]", y_axis_label="I1/I3 frequency [Hz]",
                          title="peak protraction [BML]; click a cell to load it")
        mapper = linear_cmap("peak", "Viridis256", 0.0, 0.7)
        cells = self.map.rect("d", "f", "w", "h", source=self.map_source, fill_color=mapper, line_color=None,
                              selection_line_color="red", selection_line_width=2, nonselection_fill_alpha=1.0)
        self.map.rect("d", "f", "w", "h", source=self.map_source, fill_alpha=0.0, line_color="white",
                      line_alpha="bite", line_width=1)
        self.map.add_tools(HoverTool(renderers=[cells], tooltips=[("onset", "@d{0.00} s"), ("frequency", "@f{0.0} Hz"),
                                                                  ("peak", "@peak{0.000} BML")]))
        self.map.select_one(TapTool).renderers = [cells]
        self.map_source.selected.on_change("indices", self._on_map_cell)
        self.map_note = pn.pane.HTML("", width=620)
        self._timing_tab = pn.Column(self.map_button, self.map, self.map_note)

    def _on_map(self, event) -> None:
        started = time.perf_counter()
        self.map_note.object = "computing..."
        grid = model.timing_grid(self._current_params())
        d, f = np.meshgrid(grid["delay_s"].values, grid["i1i3_hz"].values)
        peak = grid["peak_protraction_bml"].values
        bite = (peak >= grid.attrs["bite_swallow_threshold_bml"]).astype(float)
        dd = float(np.diff(grid["delay_s"].values)[0])
        df = float(np.diff(grid["i1i3_hz"].values)[0])
        self.map_source.data = {"d": d.ravel(), "f": f.ravel(), "peak": peak.ravel(), "w": np.full(d.size, dd),
                                "h": np.full(d.size, df), "bite": bite.ravel()}
        self.map_note.object = (f"{html.escape(grid.attrs['protocol'])}. White outline: bite-sized (peak &ge; "
                                f"{grid.attrs['bite_swallow_threshold_bml']:.3f} BML). Computed in "
                                f"<span data-q='map_time'>{time.perf_counter() - started:.2f}</span> s.")

    def _on_map_cell(self, attr, old, new) -> None:
        if not new:
            return
        k = new[0]
        d, f = self.map_source.data["d"][k], self.map_source.data["f"][k]
        self._apply_settings(model.timing_cell_settings(d, f, self.settings))


def create_app(base: Parameters | None = None, params_file: str | None = None):
    """A new page (one per browser session).

    Parameters
    ----------
    base : Parameters, optional
        The parameters the page starts from; the defaults when None.
    params_file : str, optional
        The ``--params`` file they came from (named in the page's command line).

    Returns
    -------
    panel.Row
        The page's layout.
    """
    return Explorer(base, params_file).layout
