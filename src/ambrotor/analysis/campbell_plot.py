"""Figure of the Campbell diagram: damped frequency and damping ratio against speed."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # (the result's module imports this one)
    from .campbell import CampbellResult

__all__ = ["plot_campbell"]


def plot_campbell(result: CampbellResult):
    """Campbell diagram and damping ratio vs speed (see :meth:`CampbellResult.plot`)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7.5), layout="constrained")
    ax_f, ax_z = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    s = result.speed_rpm
    f = result.frequency_hz
    z = result.damping_ratio
    whirl = result.whirl
    colors = {"cylindrical": "tab:blue", "conical": "tab:orange"}
    # a flexible rotor's bending modes: one colour per mode (its name in the legend)
    bending_colors = iter(["tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
                           "tab:olive", "tab:cyan", "tab:gray"] * 4)
    seen = set()
    for k, name in enumerate(result.names):
        bending = result.shapes[k] == "bending"
        c = next(bending_colors) if bending else colors[result.shapes[k]]
        group = name if bending else result.shapes[k]
        for style, kind in (("-", "forward"), ("--", "backward")):
            data = np.where(whirl[:, k] == kind, f[:, k], np.nan)
            if np.all(np.isnan(data)):
                continue
            key = (group, kind)
            ax_f.plot(s, data, style, color=c, lw=1.6,
                      label=None if key in seen else f"{group}, {kind}")
            seen.add(key)
        style = {"forward": "-", "backward": "--"}.get(whirl[len(s) // 2, k], ":")
        ax_z.plot(s, z[:, k], style, color=c, lw=1.2)
    fmax = float(np.nanmax(f)) if np.any(f > 0) else 1.0
    ax_f.plot(s, s / 60.0, "k-.", lw=1, label="1x synchronous")
    for crit in result.critical:
        ax_f.plot(crit["speed_rpm"], crit["frequency_hz"], "kx", ms=7)
    ax_f.set_ylim(0.0, 1.25 * fmax)
    ax_f.set_ylabel("damped natural frequency [Hz]")
    ax_f.set_title(f"Campbell diagram - {result.label}" if result.label else "Campbell diagram")
    ax_f.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_f.grid(True, alpha=0.3)
    for x, txt in ((result.max_speed_rpm, "max. speed"),):
        ax_f.axvline(x, color="grey", lw=0.8, ls=":")
        ax_f.annotate(txt, (x, 1.2 * fmax), fontsize=8, ha="right", va="top", rotation=90)
    if result.instability_speed_rpm is not None:
        for ax in (ax_f, ax_z):
            ax.axvspan(result.instability_speed_rpm, s[-1], color="red", alpha=0.08)
        ax_z.annotate(f"unstable from {result.instability_speed_rpm:.0f} rpm",
                      (result.instability_speed_rpm, 0.0), fontsize=8, color="red")
    ax_z.axhline(0.0, color="k", lw=0.8)
    ax_z.set_ylabel("damping ratio [-]")
    ax_z.set_title("damping ratio (dotted: non-oscillating modes, zero frequency)", fontsize=9)
    ax_z.set_xlabel("spin speed [rpm]")
    ax_z.grid(True, alpha=0.3)
    return fig
