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
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import panel as pn

import ambrotor as amb

from . import compute, state, tables
from .controls import PageControls

# (the figures' constants are importable from here, as before they moved to .figures)
from .figures import AXIS_UNITS as AXIS_UNITS
from .figures import COLORS as COLORS
from .figures import PLOT_POINTS as PLOT_POINTS
from .figures import ZONE_COLORS as ZONE_COLORS
from .figures import PageFigures
from .tables import CSS
from .worker import Worker

__all__ = ["DesignPage"]

SLOW_DELAY_MS = 500
"""The slow analyses start when no control has changed for this long, ms."""

_WORKER = Worker()
"""The one process of the slow analyses, shared by the sessions."""


class DesignPage(PageControls, PageFigures):
    """One browser session's page on ``config`` (``config_path``: its file, if any, for the
    default save and report locations): the controls (:class:`.controls.PageControls`) and
    figures (:class:`.figures.PageFigures`) laid out, and the callbacks that update them."""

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
        self.build_widgets()
        self.build_figures()
        self.layout = self._build_layout()
        for w in self.inputs:
            w.param.watch(self._changed, "value")
        self.update()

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
            self.sync_visibility()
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
        self.plot_time_response(fast)
        self.indices.object = tables.indices_html(fast)
        self.plot_poles(fast["poles"])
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
        self.plot_campbell(cb)
        self.show_sensitivity(sens)
        self.capacity.object = tables.capacity_html(cap)
        if self.review_rows is not None:  # the last review, until the new one arrives
            self.verdict.object = tables.review_html(self.review_rows, stale=True)

    def _apply_review(self, generation, rows, err):
        if generation != self.generation:
            return
        if err is not None:
            self.verdict.object = (f"<div class='amb-error'>design review: "
                                   f"{html.escape(state.error_line(err))}</div>")
        else:
            self.review_rows = rows
            self.verdict.object = tables.review_html(rows)
        self._set_busy(False)

    # -- buttons -------------------------------------------------------------------------
    def reset(self):
        """Every control back to the configuration's value (one update)."""
        v = self.initial
        self.muted = True
        try:
            self.set_values(v)
        finally:
            self.muted = False
        self.sync_visibility()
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

