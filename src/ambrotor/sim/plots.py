"""Figures. Every function returns a matplotlib Figure; nothing is shown or saved here.

Units on every axis: displacements in µm (or µrad), currents in A, time in s, poles in 1/s.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..cases.packing import tilt_lever
from ..model.layout import COORDINATES, S_I1, S_XC, S_YC

__all__ = [
    "plot_response", "plot_pole_zero", "plot_compare", "plot_rotor_poles", "plot_bearing_models",
    "plot_capacity", "at_rounding_level", "rounding_threshold", "ROUNDING_LEVEL",
    "NEGLIGIBLE_FRACTION",
]

_SCALE = {"xc": (1e6, "µm"), "yc": (1e6, "µm"), "theta": (1e6, "µrad"), "phi": (1e6, "µrad")}


def _figure(w=9.0, h=6.0) -> Figure:
    return Figure(figsize=(w, h), layout="constrained")


ROUNDING_LEVEL = 1e-12
"""Absolute floor, m at a bearing: a coordinate below it is at rounding level in any run."""

NEGLIGIBLE_FRACTION = 1e-4
"""A coordinate whose motion at the bearings stays below this fraction of the run's largest
bearing displacement (e.g. the yc or the tilt of a translation step, a coupling of the
second order) is labelled "at rounding level" instead of plotted: at 1e-4 of the motion
it is a fraction of a pixel on any axis that shows the motion, and what a plot of it
shows is noise."""


def rounding_threshold(result) -> float:
    """The level, in m at a bearing, below which a coordinate of ``result`` counts as
    rounding: :data:`NEGLIGIBLE_FRACTION` of the run's largest bearing-axis displacement
    (finite samples), at least :data:`ROUNDING_LEVEL`."""
    d = np.asarray(result.displacements, dtype=float)
    d = d[np.isfinite(d)]
    largest = float(np.max(np.abs(d), initial=0.0))
    return max(ROUNDING_LEVEL, NEGLIGIBLE_FRACTION * largest)


def _at_bearing(result, name: str) -> float:
    """m at the farther bearing per unit of the coordinate ``name`` (1 for a translation,
    the longer lever arm for a tilt)."""
    return tilt_lever(result.config) if name in ("theta", "phi") else 1.0


def at_rounding_level(result, name: str) -> bool:
    """Whether the coordinate ``name`` (``xc``, ``yc``, ``theta``, ``phi``) of ``result``
    stays below :func:`rounding_threshold` at the bearings (and is finite throughout)."""
    x = np.asarray(result.states[:, COORDINATES[name]], dtype=float)
    if not np.all(np.isfinite(x)):
        return False
    return bool(np.max(np.abs(x), initial=0.0) * _at_bearing(result, name)
                < rounding_threshold(result))


def _rounding_text(result, names, unit, sep=" ") -> str:
    """'xc and yc stay at rounding level (< 0.00052 µm, 0.0001 of the largest bearing
    displacement)': the level in the plot's unit (µm, or µrad for tilts); ``sep`` between
    its parts ("\\n": a note in the middle of an axes, which must fit its width)."""
    threshold = rounding_threshold(result)
    level = threshold / _at_bearing(result, names[0]) * 1e6
    basis = (f"{NEGLIGIBLE_FRACTION:g} of the largest{sep}bearing displacement"
             if threshold > ROUNDING_LEVEL else "the absolute floor")
    return (f"{' and '.join(names)} stay{'s' if len(names) == 1 else ''} at rounding level"
            f"{sep}(< {level:.2g} {unit}, {basis})")


def _rounding_note(ax, result, names, unit):
    ax.text(0.5, 0.5, _rounding_text(result, names, unit, sep="\n"), transform=ax.transAxes,
            ha="center", va="center", fontsize=9, color="0.35", multialignment="center")


def _few_ticks(ax, n=6, y=True):
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(n))
    if y:
        ax.yaxis.set_major_locator(MaxNLocator(5))


def _signals(ax, result, names, unit, ylabel):
    """Plot the coordinates ``names`` of ``result`` that are more than rounding noise (in
    ``unit``: µm or µrad); name the rest (:func:`at_rounding_level`)."""
    t = result.t
    quiet = [name for name in names if at_rounding_level(result, name)]
    shown = [name for name in names if name not in quiet]
    for name in shown:
        ax.plot(t, result.states[:, COORDINATES[name]] * 1e6, label=name)
    if shown:
        ax.legend(loc="upper right", fontsize=8)
        _few_ticks(ax)
    else:
        ax.set_yticks([])
    if quiet:
        if shown:
            ax.set_title(_rounding_text(result, quiet, unit), fontsize=8, color="0.35",
                         loc="left")
        else:
            _rounding_note(ax, result, quiet, unit)
    ax.set_ylabel(f"{ylabel} [{unit}]")


def plot_response(result, title: str | None = None) -> Figure:
    """Time responses of the four coordinates and currents, and the centre-of-mass orbit.

    A coordinate that stays at rounding level (:func:`at_rounding_level`: its motion at
    the bearings below :data:`NEGLIGIBLE_FRACTION` of the run's largest bearing
    displacement, e.g. the tilt of a translation step or the translation of a tilt step)
    is named as such, with that level, instead of plotted.

    Parameters
    ----------
    result : SimulationResult
    title : str, optional
    """
    fig = _figure(11, 6.5)
    gs = fig.add_gridspec(3, 2, width_ratios=[1.6, 1])
    t = result.t
    ax_tr = fig.add_subplot(gs[0, 0])
    ax_rot = fig.add_subplot(gs[1, 0], sharex=ax_tr)
    ax_i = fig.add_subplot(gs[2, 0], sharex=ax_tr)
    ax_orbit = fig.add_subplot(gs[:, 1])
    s = result.states
    _signals(ax_tr, result, ("xc", "yc"), "µm", "displacement")
    _signals(ax_rot, result, ("theta", "phi"), "µrad", "tilt")
    for j, name in enumerate(("i1 (xA)", "i2 (xB)", "i3 (yA)", "i4 (yB)")):
        ax_i.plot(t, s[:, S_I1 + j], label=name, lw=1)
    ax_i.set_ylabel("control current [A]")
    ax_i.set_xlabel("time [s]")
    ax_i.legend(loc="upper right", fontsize=8, ncols=2)
    _few_ticks(ax_i)
    for ax in (ax_tr, ax_rot, ax_i):
        ax.grid(True, alpha=0.3)
    for ax in (ax_tr, ax_rot):
        _few_ticks(ax, y=False)
    for ax in (ax_tr, ax_rot):
        ax.tick_params(labelbottom=False)
    ax_orbit.set_title("centre-of-mass trajectory")
    if at_rounding_level(result, "xc") and at_rounding_level(result, "yc"):
        ax_orbit.set_xticks([])
        ax_orbit.set_yticks([])
        _rounding_note(ax_orbit, result, ["xc", "yc"], "µm")
    else:
        ax_orbit.plot(s[:, S_XC] * 1e6, s[:, S_YC] * 1e6, lw=0.8)
        ax_orbit.plot(s[0, S_XC] * 1e6, s[0, S_YC] * 1e6, "go", label="start")
        ax_orbit.plot(s[-1, S_XC] * 1e6, s[-1, S_YC] * 1e6, "rs", label="end")
        ax_orbit.set_aspect("equal", adjustable="datalim")
        ax_orbit.grid(True, alpha=0.3)
        ax_orbit.legend(fontsize=8)
        _few_ticks(ax_orbit, 5)
    ax_orbit.set_xlabel("xc [µm]")
    ax_orbit.set_ylabel("yc [µm]")
    ind = result.indices
    status = "stable" if ind.stable else (
        f"touchdown at {ind.touchdown_time:.4f} s ({ind.touchdown_axis})"
        if ind.touchdown_time is not None else "unstable")
    fig.suptitle(f"{title or result.scenario.label()} - {status}")
    return fig


def plot_pole_zero(groups, title: str) -> Figure:
    """Pole-zero map.

    Parameters
    ----------
    groups : list of (label, poles, zeros)
        Poles and zeros in 1/s; each group gets its own colour (x: pole, o: zero).
    title : str
    """
    fig = _figure(6.5, 5)
    ax = fig.add_subplot()
    for k, (label, poles, zeros) in enumerate(groups):
        color = f"C{k}"
        poles = np.asarray(poles, dtype=complex)
        zeros = np.asarray(zeros, dtype=complex)
        if poles.size:
            ax.plot(poles.real, poles.imag, "x", ms=9, mew=2, color=color,
                    label=f"{label}: poles")
        if zeros.size:
            ax.plot(zeros.real, zeros.imag, "o", ms=8, mfc="none", color=color,
                    label=f"{label}: zeros")
    ax.axvline(0, color="k", lw=0.8)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xscale("symlog", linthresh=10)
    ax.set_xlabel("real part [1/s] (symmetric log scale)")
    ax.set_ylabel("imaginary part [rad/s]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_compare(results, labels, coordinate: str, title: str) -> Figure:
    """One coordinate of several runs against time (e.g. printed vs consistent torque sign)."""
    fig = _figure(8, 4)
    ax = fig.add_subplot()
    scale, unit = _SCALE[coordinate]
    idx = COORDINATES[coordinate]
    stable = [np.max(np.abs(r.states[:, idx])) for r in results if r.indices.stable]
    bound = 3.0 * max(stable) * scale if stable and max(stable) > 0 else None
    for res, label in zip(results, labels):
        y = res.states[:, idx] * scale
        status = ""
        if not res.indices.stable:
            status = " (unstable" + (", leaves the plot)" if bound is not None
                                     and np.max(np.abs(y)) > bound else ")")
        ax.plot(res.t, y, label=label + status)
    if bound is not None and any(not r.indices.stable for r in results):
        # a diverging run would flatten the stable ones: keep their scale
        ax.set_ylim(-bound, bound)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{coordinate} [{unit}]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    _few_ticks(ax)
    return fig


def plot_rotor_poles(groups, title: str) -> Figure:
    """Closed-loop poles of the 16-state rotor, several model variants or speeds."""
    return plot_pole_zero([(label, poles, []) for label, poles in groups], title)


def plot_bearing_models(t_exact, x_exact, t_simpl, x_simpl, title: str) -> Figure:
    """1-DOF step response of the exact two-coil model (eq. 11) against eq. 12."""
    fig = _figure(8, 4)
    ax = fig.add_subplot()
    ax.plot(t_exact, np.asarray(x_exact) * 1e6, label="exact two-coil model (eq. 11)")
    ax.plot(t_simpl, np.asarray(x_simpl) * 1e6, "--", label="simplified model (eq. 12)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("x [µm]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    _few_ticks(ax)
    return fig


def plot_capacity(bias_currents, loads, operating_load: float, configured_bias: float) -> Figure:
    """Largest static load held stably (N) against bias current (A)."""
    fig = _figure(7, 4)
    ax = fig.add_subplot()
    ax.plot(bias_currents, loads, "o-", label="largest static load held")
    if operating_load > 0:
        ax.axhline(operating_load, color="C3", ls="--",
                   label=f"operating load {operating_load:g} N")
    ax.axvline(configured_bias, color="k", lw=0.8, ls=":",
               label=f"configured bias {configured_bias:g} A")
    ax.set_xlabel("bias current I0 [A]")
    ax.set_ylabel("static load [N]")
    ax.set_title("Load capacity against bias current (controller unchanged)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig
