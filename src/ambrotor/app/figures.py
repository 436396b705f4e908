"""The design page's figures: the Bokeh plots of the time response, the closed-loop poles,
the Campbell diagram and the sensitivity, and the data each update sends them."""

from __future__ import annotations

import numpy as np
from bokeh.models import BoxAnnotation, ColumnDataSource, Range1d, Span
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

from . import compute
from .tables import fmt

__all__ = ["PageFigures", "COLORS", "PLOT_POINTS", "AXIS_UNITS", "ZONE_COLORS"]

COLORS = Category10_10
PLOT_POINTS = 1000
"""Bins of each time series sent to the browser (two samples each: min and max)."""
AXIS_UNITS = {"xc": "m", "yc": "m", "theta": "rad", "phi": "rad"}
ZONE_COLORS = (("A", 0, 3, "#2ca02c"), ("B", 3, 4, "#bcbd22"), ("C", 4, 5, "#ff7f0e"),
               ("D", 5, 1e9, "#d62728"))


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


class PageFigures:
    """The figures of the design page (a base of :class:`.page.DesignPage`).

    :meth:`build_figures` makes them and their data sources (``src_*``); the ``plot_*``
    methods and :meth:`show_sensitivity` replace the sources' data on each answer (only the
    new arrays travel to the browser). The page provides ``initial`` (the speed marked on
    the Campbell diagram as it opens) and, for the sensitivity, the ``sens_plot`` column
    and the ``sens_note`` pane of its layout.
    """

    def build_figures(self):
        """Make the figures and their (empty) data sources, as the page opens."""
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

    def plot_time_response(self, fast: dict):
        """Send the time response to its figures (each series binned to at most
        2 x :data:`PLOT_POINTS` samples: the minimum and maximum of each bin).

        Parameters
        ----------
        fast : dict
            :func:`.compute.response`'s answer (``t_ms``, ``displacement_um`` and
            ``current_a`` per axis).
        """
        t = _envelope_times(fast["t_ms"])
        self.src_x.data = {"t": t, **{ax: _envelope(fast["displacement_um"][ax])
                                      for ax in compute.AXES}}
        self.src_i.data = {"t": t, **{ax: _envelope(fast["current_a"][ax])
                                      for ax in compute.AXES}}

    def plot_poles(self, poles):
        """Send the closed-loop poles to their figure (red: real part >= 0).

        Parameters
        ----------
        poles : ndarray, complex
            The closed-loop eigenvalues, 1/s.
        """
        self.src_poles.data = {"re": poles.real, "im": poles.imag,
                               "color": ["#c62828" if z.real >= 0 else "#1f77b4"
                                         for z in poles]}

    def plot_campbell(self, cb: dict):
        """Send the Campbell diagram to its figure; its title says the stability.

        Parameters
        ----------
        cb : dict
            :func:`.compute.campbell_data`'s answer.
        """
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

    def show_sensitivity(self, sens: dict):
        """The |S| curves and their zones; for an unstable loop a message instead (the
        sensitivity of an unstable loop is no measure of its margin).

        Parameters
        ----------
        sens : dict
            :func:`.compute.sensitivity_data`'s answer.
        """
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
        peaks = ", ".join(f"{ax} {fmt(p)}" for ax, p in sens["peak"].items())
        self.fig_sens.title.text = f"sensitivity: zone {sens['worst_zone']} (peaks {peaks})"
        self.sens_note.object = ""
        self.sens_plot.visible = True
