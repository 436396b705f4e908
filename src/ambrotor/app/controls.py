"""The design page's controls: the widgets, their ranges and units, and the values they
stand for (:class:`.state.Values`)."""

from __future__ import annotations

import math
from pathlib import Path

import panel as pn

import ambrotor as amb

from . import state

__all__ = ["PageControls"]


def _range(value, start, end):
    """Slider bounds widened to hold the configured value."""
    return min(start, value), max(end, value)


class PageControls:
    """The controls of the design page (a base of :class:`.page.DesignPage`).

    :meth:`build_widgets` makes the widgets (``w_*``, those watched in ``inputs``) and the
    file buttons (``b_*``) from the page's ``initial`` values, ``base`` configuration and
    ``config_path``; the buttons call the page's ``reset``, ``save`` and ``write_report``.
    :meth:`values` reads the controls back, :meth:`set_values` sets them.
    """

    def build_widgets(self):
        """Make the widgets and buttons from ``self.initial``, as the page opens."""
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
        self.sync_visibility()

    @staticmethod
    def _amplitude_label(kind, axis):
        unit = amb.amplitude_unit(kind, axis)
        return f"amplitude [{unit}]" if unit else "amplitude (none: unbalance)"

    def sync_visibility(self):
        """Show the controls of the chosen controller mode only; enable the limits, the
        sample rate and the amplitude only where they apply; label the amplitude with the
        unit of the scenario and axis."""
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

    def set_values(self, v: state.Values):
        """Set every control to ``v`` (each change fires the page's watcher: the page mutes
        it, see :meth:`.page.DesignPage.reset`).

        Parameters
        ----------
        v : state.Values
            The values to show.
        """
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
