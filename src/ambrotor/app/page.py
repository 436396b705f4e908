"""The live design page: controls on the left, the answers on the right (Panel layout).

On every change of a control the page rebuilds the configuration (:mod:`.state`); a bad
value shows the CLI's one-line error and changes nothing else. Otherwise it runs the fast
part at once, in the callback: the nonlinear time response, the indices that mean something
for its scenario and the closed-loop poles (:func:`.compute.response`, milliseconds), sent
as one message; then, once the controls have rested for ``SLOW_DELAY_MS``, the slow
analyses in the analyses' process (:mod:`.worker`), waited on by one thread per session, in
two stages: the Campbell diagram, the sensitivity and the load capacity; then the design
review of ``ambrotor report`` (``ambrotor.review``: its run-up, sudden load and
stability-limit searches take the longest). A spinner and "computing…" show until the
review is posted back to the page. A newer change makes the thread drop the stale
analyses. The page states how long its last fast update took on the server.
"""

from __future__ import annotations

import html
import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import numpy as np
import panel as pn
from bokeh.models import BoxAnnotation, ColumnDataSource, Range1d, Span
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

import ambrotor as amb

from . import compute, state
from .worker import Worker

__all__ = ["DesignPage"]

COLORS = Category10_10
SLOW_DELAY_MS = 500
"""The slow analyses start when no control has changed for this long, ms."""
PLOT_POINTS = 1000
"""Bins of each time series sent to the browser (two samples each: min and max)."""
AXIS_UNITS = {"xc": "m", "yc": "m", "theta": "rad", "phi": "rad"}
ZONE_COLORS = (("A", 0, 3, "#2ca02c"), ("B", 3, 4, "#bcbd22"), ("C", 4, 5, "#ff7f0e"),
               ("D", 5, 1e9, "#d62728"))
CSS = """
table.amb { border-collapse: collapse; font-size: 13px; }
table.amb td, table.amb th { padding: 2px 8px; border-bottom: 1px solid #ddd; text-align: left; }
.amb-pass { color: #1a7f37; font-weight: bold; } .amb-fail { color: #c62828; font-weight: bold; }
.amb-error { color: #b00020; font-family: monospace; white-space: pre-wrap; }
table.amb td.num { text-align: right; white-space: nowrap; }
table.amb small { color: #555; }
table.amb.amb-stale { opacity: 0.45; }
.amb-overall { margin: 2px 0 4px 0; font-size: 14px; }
.amb-sens-unstable { height: 250px; max-width: 520px; display: flex; align-items: center;
  padding: 0 24px;
  border: 1px solid #d62728; background: #fdecea; color: #8e1b10; font-size: 14px; }
"""


def _fmt(value, scale=None):
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    v = value * scale if scale else value
    return f"{v:.5g}"


def _num(x, digits=4):
    """A review's value or limit to ``digits`` significant digits; "–" for None."""
    if x is None:
        return "–"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}g}"


_COMPARISON = {"<": "<", "<=": "≤", ">=": "≥", ">": ">"}


def _bins(n):
    return max(1, -(-n // PLOT_POINTS))


def _envelope(y):
    """At most 2 x PLOT_POINTS samples drawing as ``y`` does: the minimum and maximum of
    each bin (a whirl at hundreds of Hz keeps its amplitude, unlike every k-th sample)."""
    y = np.asarray(y)
    k = _bins(len(y))
    if k == 1:
        return y
    pad = (-len(y)) % k
    yy = np.concatenate([y, np.repeat(y[-1:], pad)]).reshape(-1, k)
    return np.column_stack([yy.min(axis=1), yy.max(axis=1)]).ravel()


def _envelope_times(t):
    t = np.asarray(t)
    k = _bins(len(t))
    if k == 1:
        return t
    pad = (-len(t)) % k
    tt = np.concatenate([t, np.repeat(t[-1:], pad)]).reshape(-1, k)
    return np.column_stack([tt[:, 0], tt[:, -1]]).ravel()


def _range(value, start, end):
    """Slider bounds widened to hold the configured value."""
    return min(start, value), max(end, value)


_WORKER = Worker()
"""The one process of the slow analyses, shared by the sessions."""


class DesignPage:
    """One browser session's page on ``config`` (``config_path``: its file, if any, for the
    default save and report locations)."""

    def __init__(self, config, config_path=None):
        self.base = config
        self.config = config
        self.config_path = Path(config_path).resolve() if config_path else None
        self.initial = state.values_from_config(config)
        self.generation = 0
        self.muted = False
        self.doc = pn.state.curdoc  # the session's document (None outside a server)
        self.last_latency_ms = None
        self.review_rows = None  # the last design review shown
        self.pool = ThreadPoolExecutor(max_workers=1)  # waits on the analyses' process
        self._build_widgets()
        self._build_figures()
        self.layout = self._build_layout()
        for w in self.inputs:
            w.param.watch(self._changed, "value")
        self.update()

    # -- widgets -------------------------------------------------------------------------
    def _build_widgets(self):
        v = self.initial
        W = pn.widgets

        def slider(name, value, start, end, step, cls, fmt=None):
            lo, hi = _range(value, start, end)
            kw = {"format": fmt} if fmt else {}
            return W.FloatSlider(name=name, value=value, start=lo, end=hi, step=step,
                                 css_classes=[cls], sizing_mode="stretch_width", **kw)

        self.w_mode = W.RadioButtonGroup(name="controller", value="gains" if v.use_gains
                                         else "spec", options=["gains", "spec"],
                                         button_type="primary", css_classes=["amb-mode"])
        units = ("V/(m s)", "V/m", "V s/m", "V/A")
        self.w_gains = [W.FloatInput(name=f"K{k + 1} [{u}]", value=g,
                                     step=abs(g) * 0.01 or 1.0, css_classes=[f"amb-k{k + 1}"],
                                     width=150)
                        for k, (g, u) in enumerate(zip(v.gains, units))]
        self.w_overshoot = slider("overshoot [%]", v.overshoot * 100, 1, 60, 0.5, "amb-overshoot")
        self.w_settling = slider("settling time [ms]", v.settling_time * 1e3, 10, 500, 1,
                                 "amb-settling")
        ep = v.extra_poles or (None, None)
        self.w_extra = [W.FloatInput(name=f"extra pole {k + 1} [1/s] (empty: default)",
                                     value=ep[k], step=10.0, css_classes=[f"amb-extra{k + 1}"],
                                     width=150) for k in range(2)]
        self.w_bias = slider("bias current [A]", v.bias_current, 0.02, 0.5, 0.005, "amb-bias")
        self.w_gap = W.TextInput(name="air gap [m]", value=repr(v.gap), css_classes=["amb-gap"])
        self.w_speed = slider("speed [rpm]", v.speed_rpm, 0, 30000, 100, "amb-speed", "0")
        self.w_ecc = slider("eccentricity [µm]", v.eccentricity_um, 0, 20, 0.1, "amb-ecc")
        self.w_load = [slider(f"operating load f_o{a} [N]", f, -60, 60, 0.5, f"amb-load{a}")
                       for a, f in zip("xy", v.load)]
        self.w_amp = W.Checkbox(name="amplifier limits", value=v.amplifier,
                                css_classes=["amb-amp"])
        self.w_vlim = slider("voltage limit [V]", v.voltage_limit, 1, 200, 1, "amb-vlim")
        self.w_ilim = slider("current limit [A]", v.current_limit, 0.2, 20, 0.1, "amb-ilim")
        self.w_sampled = W.Checkbox(name="sampled control (zero-order hold)", value=v.sampled,
                                    css_classes=["amb-sampled"])
        self.w_rate = slider("sample rate [kHz]", v.rate_hz / 1e3, 1, 50, 0.5, "amb-rate")
        self.w_kind = W.Select(name="scenario", value=v.kind, options=list(amb.KINDS),
                               css_classes=["amb-kind"])
        self.w_axis = W.Select(name="axis", value=v.axis, options=list(amb.COORDINATES),
                               css_classes=["amb-axis"])
        self.w_amplitude = W.FloatInput(name=self._amplitude_label(v.kind, v.axis),
                                        value=v.amplitude, step=1e-5,
                                        css_classes=["amb-amplitude"])
        self.inputs = [self.w_mode, *self.w_gains, self.w_overshoot, self.w_settling,
                       *self.w_extra, self.w_bias, self.w_gap, self.w_speed, self.w_ecc,
                       *self.w_load, self.w_amp, self.w_vlim, self.w_ilim, self.w_sampled,
                       self.w_rate, self.w_kind, self.w_axis, self.w_amplitude]

        self.b_reset = W.Button(name="reset to the configuration", css_classes=["amb-reset"])
        self.b_reset.on_click(lambda event: self.reset())
        stem = (self.config_path.stem if self.config_path else self.base.name) or "machine"
        folder = self.config_path.parent if self.config_path else Path.cwd()
        self.w_save_path = W.TextInput(name="save as (TOML)",
                                       value=str(folder / f"{stem}_app.toml"),
                                       css_classes=["amb-save-path"])
        self.b_save = W.Button(name="save configuration", button_type="success",
                               css_classes=["amb-save"])
        self.b_save.on_click(lambda event: self.save())
        self.w_report_dir = W.TextInput(name="report folder",
                                        value=str(folder / f"report_{stem}"),
                                        css_classes=["amb-report-dir"])
        self.b_report = W.Button(name="write report", button_type="success",
                                 css_classes=["amb-report"])
        self.b_report.on_click(lambda event: self.write_report())
        self.files = pn.pane.HTML("", css_classes=["amb-files"], sizing_mode="stretch_width")
        self._sync_visibility()

    @staticmethod
    def _amplitude_label(kind, axis):
        unit = amb.amplitude_unit(kind, axis)
        return f"amplitude [{unit}]" if unit else "amplitude (none: unbalance)"

    def _sync_visibility(self):
        gains = self.w_mode.value == "gains"
        for w in self.w_gains:
            w.visible = gains
        for w in (self.w_overshoot, self.w_settling, *self.w_extra):
            w.visible = not gains
        self.w_vlim.disabled = self.w_ilim.disabled = not self.w_amp.value
        self.w_rate.disabled = not self.w_sampled.value
        self.w_amplitude.disabled = self.w_kind.value == "unbalance"
        self.w_amplitude.name = self._amplitude_label(self.w_kind.value, self.w_axis.value)

    def values(self) -> state.Values:
        """The controls' current values."""
        extra = [w.value for w in self.w_extra]
        return state.Values(
            use_gains=self.w_mode.value == "gains",
            gains=tuple(float(w.value if w.value is not None else math.nan)
                        for w in self.w_gains),
            overshoot=self.w_overshoot.value / 100, settling_time=self.w_settling.value / 1e3,
            extra_poles=None if any(e is None for e in extra) else tuple(extra),
            bias_current=self.w_bias.value, gap=self.w_gap.value, speed_rpm=self.w_speed.value,
            eccentricity_um=self.w_ecc.value, load=tuple(w.value for w in self.w_load),
            amplifier=self.w_amp.value, voltage_limit=self.w_vlim.value,
            current_limit=self.w_ilim.value, sampled=self.w_sampled.value,
            rate_hz=self.w_rate.value * 1e3, kind=self.w_kind.value, axis=self.w_axis.value,
            amplitude=(self.w_amplitude.value if self.w_amplitude.value is not None
                       else math.nan))

    # -- figures -------------------------------------------------------------------------
    def _build_figures(self):
        opts = dict(height=260, sizing_mode="stretch_width", toolbar_location="right",
                    tools="pan,wheel_zoom,box_zoom,reset,save")
        # one source per figure: one message and one repaint per update
        empty = {"t": [], **{ax: [] for ax in compute.AXES}}
        self.src_x = ColumnDataSource(dict(empty))
        self.src_i = ColumnDataSource(dict(empty))
        fx = figure(title="displacement at the bearings", x_axis_label="t [ms]",
                    y_axis_label="displacement [µm]", **opts)
        fi = figure(title="control current", x_axis_label="t [ms]",
                    y_axis_label="current [A]", x_range=fx.x_range, **opts)
        for k, ax in enumerate(compute.AXES):
            fx.line("t", ax, source=self.src_x, color=COLORS[k], legend_label=ax)
            fi.line("t", ax, source=self.src_i, color=COLORS[k], legend_label=ax)
        for f in (fx, fi):
            f.legend.location = "top_right"
            f.legend.click_policy = "hide"
        self.fig_time = (fx, fi)

        self.src_poles = ColumnDataSource({"re": [], "im": [], "color": []})
        fp = figure(title="closed-loop poles (linearised, at the set speed)",
                    x_axis_label="Re [1/s]",
                    y_axis_label="Im [rad/s]", **opts)
        fp.add_layout(Span(location=0, dimension="height", line_color="#888",
                           line_dash="dashed"))
        fp.scatter("re", "im", source=self.src_poles, color="color", size=8, marker="x",
                   line_width=2)
        self.fig_poles = fp

        self.src_campbell = ColumnDataSource({"xs": [], "ys": [], "name": [], "color": []})
        self.src_1x = ColumnDataSource({"x": [], "y": []})
        self.campbell_range = Range1d(0, 100)
        fc = figure(title="Campbell diagram", x_axis_label="speed [rpm]",
                    y_axis_label="frequency [Hz]", y_range=self.campbell_range, **opts)
        fc.multi_line("xs", "ys", source=self.src_campbell, color="color", legend_field="name",
                      line_width=2)
        fc.line("x", "y", source=self.src_1x, color="black", line_dash="dashed",
                legend_label="1x")
        self.span_speed = Span(location=self.initial.speed_rpm, dimension="height",
                               line_color="#555", line_dash="dotted")
        fc.add_layout(self.span_speed)
        fc.add_layout(fc.legend[0], "right")  # beside the modes, not over them
        fc.legend.label_text_font_size = "8px"
        fc.legend.spacing = 0
        fc.legend.padding = 2
        fc.legend.background_fill_alpha = 0.6
        self.fig_campbell = fc

        self.src_sens = {ax: ColumnDataSource({"f": [], "s": []}) for ax in compute.AXES}
        self.sens_range = Range1d(0, 6)
        fs = figure(title="sensitivity |S| and ISO 14839-3 zones", x_axis_type="log",
                    x_axis_label="frequency [Hz]", y_axis_label="|S|", y_range=self.sens_range,
                    **opts)
        for zone, lo, hi, color in ZONE_COLORS:
            fs.add_layout(BoxAnnotation(bottom=lo, top=hi, fill_color=color, fill_alpha=0.08))
        for limit in compute.ISO_LIMITS:
            fs.add_layout(Span(location=limit, dimension="width", line_color="#999",
                               line_dash="dashed"))
        for k, ax in enumerate(compute.AXES):
            fs.line("f", "s", source=self.src_sens[ax], color=COLORS[k], legend_label=ax)
        fs.legend.location = "top_left"
        self.fig_sens = fs

    # -- layout --------------------------------------------------------------------------
    def _build_layout(self):
        self.error = pn.pane.HTML("", css_classes=["amb-error-pane"], sizing_mode="stretch_width",
                                  stylesheets=[CSS])
        # fixed sizes: a new table does not lay the page out again
        self.indices = pn.pane.HTML("", css_classes=["amb-indices"], stylesheets=[CSS],
                                    width=330, height=300)
        self.timing = pn.pane.HTML("", css_classes=["amb-timing"], width=330, height=60)
        self.capacity = pn.pane.HTML("", css_classes=["amb-capacity"], stylesheets=[CSS])
        self.verdict = pn.pane.HTML("", css_classes=["amb-verdicts"], stylesheets=[CSS],
                                    sizing_mode="stretch_width")
        self.spinner = pn.indicators.LoadingSpinner(value=False, size=20, name="",
                                                    css_classes=["amb-spinner"])
        self.busy = pn.pane.HTML("", css_classes=["amb-busy"], width=120, height=24)
        self.p_time = pn.Column(pn.pane.Bokeh(self.fig_time[0]), pn.pane.Bokeh(self.fig_time[1]),
                                sizing_mode="stretch_width")
        self.p_poles = pn.pane.Bokeh(self.fig_poles, sizing_mode="stretch_width")
        self.p_campbell = pn.pane.Bokeh(self.fig_campbell, sizing_mode="stretch_width")
        self.p_sens = pn.pane.Bokeh(self.fig_sens, sizing_mode="stretch_width")
        # hidden, and a message shown instead, when the loop is unstable (a Column: the
        # visibility of a Bokeh pane itself does not come back once set to False)
        self.sens_plot = pn.Column(self.p_sens, sizing_mode="stretch_width",
                                   css_classes=["amb-sens-plot"])
        self.sens_note = pn.pane.HTML("", css_classes=["amb-sens-note"], stylesheets=[CSS],
                                      sizing_mode="stretch_width")

        card = partial(pn.Card, sizing_mode="stretch_width", margin=(4, 4))
        controls = pn.Column(
            card(self.w_mode, pn.Row(*self.w_gains[:2]), pn.Row(*self.w_gains[2:]),
                 self.w_overshoot, self.w_settling, pn.Row(*self.w_extra),
                 title="Controller"),
            card(self.w_bias, self.w_gap, self.w_speed, self.w_ecc, *self.w_load,
                 title="Machine"),
            card(self.w_amp, self.w_vlim, self.w_ilim, self.w_sampled, self.w_rate,
                 title="Amplifier and sampling"),
            card(self.w_kind, self.w_axis, self.w_amplitude, title="Disturbance"),
            card(self.b_reset, self.w_save_path, self.b_save, self.w_report_dir,
                 self.b_report, self.files, title="Files"),
            width=380)
        answers = pn.Column(
            self.error,
            pn.Row(self.p_time, pn.Column(self.indices, self.timing), sizing_mode="stretch_width"),
            pn.Row(pn.pane.HTML("<b>slower analyses</b>"), self.spinner, self.busy),
            pn.GridBox(self.p_poles, self.p_campbell,
                       pn.Column(self.sens_note, self.sens_plot, sizing_mode="stretch_width"),
                       self.capacity, ncols=2, sizing_mode="stretch_width"),
            self.verdict,
            sizing_mode="stretch_width")
        title = (f"<h2 style='margin:4px 8px'>ambrotor — live design page: "
                 f"{html.escape(self.base.name)}</h2>")
        return pn.Column(pn.pane.HTML(title, css_classes=["amb-title"]),
                         pn.Row(controls, answers, sizing_mode="stretch_width"),
                         sizing_mode="stretch_width")

    # -- updates -------------------------------------------------------------------------
    def _changed(self, event):
        if event.obj in (self.w_mode, self.w_amp, self.w_sampled, self.w_kind, self.w_axis):
            self._sync_visibility()
        if not self.muted:
            self.update()

    def show_error(self, err):
        self.error.object = (f"<div class='amb-error'>{html.escape(state.error_line(err))}"
                             f"</div>")

    def update(self):
        """Rebuild the configuration; on success show the fast answers and start the slow
        ones. Returns the seconds the fast part took (None on an error)."""
        t0 = time.perf_counter()
        try:
            values = self.values()
            config = state.build(self.base, values)
            scen = state.scenario(values)
            fast = compute.response(config, scen)
        except amb.AmbrotorError as err:
            self.show_error(err)
            return None
        self.error.object = ""
        self.config = config
        t1 = time.perf_counter()
        with pn.io.hold():  # one message to the browser
            self._show_fast(fast)
            self.generation += 1
            self._start_slow(config, self.generation)
        elapsed = time.perf_counter() - t0
        self.last_latency_ms = elapsed * 1e3
        self.timing.object = (f"<small>last update on the server: "
                              f"<span class='amb-latency'>{elapsed * 1e3:.0f}</span> ms "
                              f"(configuration, simulation and poles {(t1 - t0) * 1e3:.0f} ms, "
                              f"of which simulation and poles {fast['seconds'] * 1e3:.0f} ms)"
                              f"</small>")
        return elapsed

    def _show_fast(self, fast):
        t = _envelope_times(fast["t_ms"])
        self.src_x.data = {"t": t, **{ax: _envelope(fast["displacement_um"][ax])
                                      for ax in compute.AXES}}
        self.src_i.data = {"t": t, **{ax: _envelope(fast["current_a"][ax])
                                      for ax in compute.AXES}}
        ind = fast["indices"]
        p = fast["poles"]
        rows = []
        for key, label, unit, scale in compute.INDEX_ROWS:
            if key not in fast["shown"]:  # (e.g. the "orbit" of a step: rounding)
                continue
            value = ind.get(key)
            cls = ""
            if key == "stable":
                cls = "amb-pass" if value else "amb-fail"
            rows.append(f"<tr data-key='{key}' data-value='{html.escape(repr(value))}'>"
                        f"<td>{label}</td><td class='{cls}'>{_fmt(value, scale)}</td>"
                        f"<td>{unit}</td></tr>")
        worst = float(p.real.max())
        rows.append(f"<tr data-key='max_pole_real' data-value='{worst!r}'><td>largest pole "
                    f"real part</td><td class='{'amb-fail' if worst >= 0 else ''}'>"
                    f"{worst:.5g}</td><td>1/s</td></tr>")
        self.indices.object = (f"<table class='amb' data-kind='{html.escape(fast['kind'])}'>"
                               f"<tr><th colspan=3>indices of the {html.escape(fast['kind'])} "
                               "response</th></tr>" + "".join(rows) + "</table>")
        self.src_poles.data = {"re": p.real, "im": p.imag,
                               "color": ["#c62828" if z.real >= 0 else "#1f77b4" for z in p]}
        self.span_speed.location = self.config.rotor.speed_rpm

    def _set_busy(self, busy):
        self.spinner.value = busy
        self.busy.object = ("<i class='amb-computing'>computing…</i>" if busy
                            else "<i>up to date</i>")
        # (the panes' own loading overlays cost the browser a relayout of the page, some
        # hundred milliseconds on two cores, at each change: the spinner alone does not)

    def _start_slow(self, config, generation):
        """Mark the slow panes "computing…"; start their analyses once the controls have
        rested for SLOW_DELAY_MS (a slider being dragged does not start them at every
        step, and they do not compete with the next fast update for the two cores)."""
        self._set_busy(True)
        if self.doc is not None and getattr(self.doc, "session_context", None) is not None:
            self.doc.add_timeout_callback(partial(self._kick_slow, config, generation),
                                          SLOW_DELAY_MS)
        else:
            self._kick_slow(config, generation)

    def _kick_slow(self, config, generation):
        if generation == self.generation:
            self.pool.submit(self._slow, config, generation)

    def _post(self, fn, *args):
        if self.doc is not None and getattr(self.doc, "session_context", None) is not None:
            self.doc.add_next_tick_callback(partial(fn, *args))
        else:  # no server (tests): apply at once
            fn(*args)

    def _slow(self, config, generation):
        """In the session's waiting thread: the panes' analyses, then the design review,
        each posted to the page when it arrives (a newer change drops them)."""
        try:
            # in the second process: the server's own process keeps its GIL for the
            # fast updates (a thread computing here slows them several times)
            panes = _WORKER.call("panes", config)
        except Exception as err:  # shown on the page, the worker goes on
            self._post(self._apply_error, generation, err)
            return
        if generation != self.generation:
            return
        self._post(self._apply_panes, generation, panes)
        try:
            # the worker judges the very results of the panes (kept there) and computes
            # the rest of the review: run-up, sudden load, the paper's cases, the
            # stability-limit searches
            review = _WORKER.call("review", config)
        except Exception as err:
            self._post(self._apply_review, generation, None, err)
            return
        self._post(self._apply_review, generation, review, None)

    def _apply_error(self, generation, err):
        if generation != self.generation:
            return
        self.show_error(err)
        self._set_busy(False)

    def _apply_panes(self, generation, out):
        if generation != self.generation:
            return
        cb, sens, cap = out["campbell"], out["sensitivity"], out["capacity"]
        names = list(cb["frequency_hz"])
        self.src_campbell.data = {
            "xs": [cb["speed_rpm"]] * len(names),
            "ys": [cb["frequency_hz"][n] for n in names],
            "name": [f"{n} ({cb['whirl'][n]})" for n in names],
            "color": [COLORS[k % 10] for k in range(len(names))]}
        top = cb["max_speed_rpm"]
        fmax = max((float(np.nanmax(f)) for f in cb["frequency_hz"].values()), default=0.0)
        self.campbell_range.end = max(1.0, 1.6 * fmax)  # the modes, not the whole 1x line
        self.src_1x.data = {"x": [0.0, top], "y": [0.0, top / 60.0]}
        inst = cb["instability_speed_rpm"]
        self.fig_campbell.title.text = ("Campbell diagram: stable up to "
                                        f"{top:.0f} rpm" if inst is None else
                                        f"Campbell diagram: UNSTABLE from {inst:.0f} rpm")
        self._show_sensitivity(sens)
        self.capacity.object = (
            f"<table class='amb'><tr><th colspan=2>load capacity</th></tr>"
            f"<tr data-key='max_static_load' data-value='{cap['max_static_load']!r}'>"
            f"<td>largest static x load held</td><td>{cap['max_static_load']:.4g} N</td></tr>"
            f"<tr><td>operating load</td><td>{cap['operating_load']:.4g} N</td></tr>"
            f"<tr><td>beyond it</td><td>{html.escape(str(cap['reason']))}</td></tr></table>")
        if self.review_rows is not None:  # the last review, until the new one arrives
            self.verdict.object = self._review_html(self.review_rows, stale=True)

    def _show_sensitivity(self, sens):
        """The |S| curves and their zones; for an unstable loop a message instead (the
        sensitivity of an unstable loop is no measure of its margin)."""
        if not sens["stable"]:
            for ax in compute.AXES:
                self.src_sens[ax].data = {"f": [], "s": []}
            self.sens_plot.visible = False
            self.sens_note.object = (
                "<div class='amb-sens-unstable'><div><b>Closed loop unstable at "
                f"{sens['speed_rpm']:.0f} rpm: no sensitivity function.</b><br>"
                "|S| = |1/(1 + L)| measures the stability margin of a stable loop only; "
                "an unstable loop is ISO 14839-3 zone D. Make the loop stable (see the "
                "closed-loop poles) to see |S| and its zones.</div></div>")
            return
        peak = 0.0
        for ax in compute.AXES:
            s = sens["magnitude"][ax]
            self.src_sens[ax].data = {"f": sens["frequency_hz"], "s": s}
            peak = max(peak, float(np.nanmax(s)))
        self.sens_range.end = max(6.0, 1.1 * peak)
        peaks = ", ".join(f"{ax} {_fmt(p)}" for ax, p in sens["peak"].items())
        self.fig_sens.title.text = f"sensitivity: zone {sens['worst_zone']} (peaks {peaks})"
        self.sens_note.object = ""
        self.sens_plot.visible = True

    @staticmethod
    def _review_html(rows, stale=False):
        """The design review's table (``ambrotor.review``'s criteria, as in the report)."""
        failed = [r for r in rows if not r["passed"]]
        if stale:
            head = "<i class='amb-review-pending'>design review: computing…</i>"
        elif failed:
            head = (f"<b class='amb-fail'>FAIL:</b> {len(failed)} of the {len(rows)} criteria "
                    "of the design review fail: "
                    + "; ".join(html.escape(r["criterion"]) for r in failed) + ".")
        else:
            head = (f"<b class='amb-pass'>PASS:</b> the machine meets all {len(rows)} "
                    "criteria of the design review.")
        body = "".join(
            f"<tr data-key='{html.escape(r['key'])}' data-value='{r['value']!r}' "
            f"data-limit='{r['limit']!r}' data-passed='{str(bool(r['passed'])).lower()}'>"
            f"<td>{html.escape(r['criterion'])}<br><small>{html.escape(r['detail'])}</small>"
            f"</td><td class='num'>{_num(r['value'])}</td>"
            f"<td class='num'>{html.escape(_COMPARISON.get(r['comparison'], r['comparison']))} "
            f"{_num(r['limit'])}</td><td>{html.escape(r['unit'] or '–')}</td>"
            f"<td class='{'amb-pass' if r['passed'] else 'amb-fail'}'>"
            f"{'PASS' if r['passed'] else 'FAIL'}</td>"
            f"<td><small>{html.escape(r['basis'])}</small></td></tr>" for r in rows)
        return (f"<div class='amb-overall'>{head}</div>"
                f"<table class='amb{' amb-stale' if stale else ''}'><tr><th>criterion</th>"
                "<th>value found</th><th>limit</th><th>unit</th><th>verdict</th>"
                "<th>basis of the limit</th></tr>" + body + "</table>"
                "<small>The design review of <code>ambrotor report</code> "
                "(<code>ambrotor.review</code>) on this configuration, with the limits of its "
                "<code>[review]</code> section.</small>")

    def _apply_review(self, generation, rows, err):
        if generation != self.generation:
            return
        if err is not None:
            self.verdict.object = (f"<div class='amb-error'>design review: "
                                   f"{html.escape(state.error_line(err))}</div>")
        else:
            self.review_rows = rows
            self.verdict.object = self._review_html(rows)
        self._set_busy(False)

    # -- buttons -------------------------------------------------------------------------
    def reset(self):
        """Every control back to the configuration's value (one update)."""
        v = self.initial
        self.muted = True
        try:
            self.w_mode.value = "gains" if v.use_gains else "spec"
            for w, g in zip(self.w_gains, v.gains):
                w.value = g
            self.w_overshoot.value = v.overshoot * 100
            self.w_settling.value = v.settling_time * 1e3
            for k, w in enumerate(self.w_extra):
                w.value = v.extra_poles[k] if v.extra_poles else None
            self.w_bias.value = v.bias_current
            self.w_gap.value = repr(v.gap)
            self.w_speed.value = v.speed_rpm
            self.w_ecc.value = v.eccentricity_um
            for w, f in zip(self.w_load, v.load):
                w.value = f
            self.w_amp.value = v.amplifier
            self.w_vlim.value = v.voltage_limit
            self.w_ilim.value = v.current_limit
            self.w_sampled.value = v.sampled
            self.w_rate.value = v.rate_hz / 1e3
            self.w_kind.value = v.kind
            self.w_axis.value = v.axis
            self.w_amplitude.value = v.amplitude
        finally:
            self.muted = False
        self._sync_visibility()
        self.update()

    def _current_config(self):
        try:
            return state.build(self.base, self.values())
        except amb.AmbrotorError as err:
            self.show_error(err)
            return None

    def save(self):
        """Write the current configuration as TOML to the path in the field."""
        config = self._current_config()
        if config is None:
            return None
        path = Path(self.w_save_path.value).expanduser().resolve()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(amb.dump_config(config), encoding="utf-8")
        except OSError as err:
            self.show_error(err)
            return None
        self.files.object = (f"<div class='amb-saved'>configuration saved to "
                             f"<code>{html.escape(str(path))}</code></div>")
        return path

    def write_report(self):
        """Write the report of the current configuration (in the worker thread)."""
        config = self._current_config()
        if config is None:
            return
        out_dir = Path(self.w_report_dir.value).expanduser().resolve()
        self.b_report.disabled = True
        self.b_report.loading = True
        self.files.object = (f"<div class='amb-reporting'>writing the report to "
                             f"<code>{html.escape(str(out_dir))}</code> …</div>")

        def work():
            try:
                path = amb.write_report(config, out_dir)
                text = (f"<div class='amb-reported'>report written to "
                        f"<code>{html.escape(str(path))}</code></div>")
            except (amb.AmbrotorError, OSError) as err:
                text = (f"<div class='amb-error'>{html.escape(state.error_line(err))}</div>")
            self._post(self._report_done, text)

        threading.Thread(target=work, daemon=True).start()

    def _report_done(self, text):
        self.files.object = text
        self.b_report.loading = False
        self.b_report.disabled = False

