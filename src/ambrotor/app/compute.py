"""The analyses of one configuration, as plain data for the page.

Pure functions of a configuration (and a scenario): nothing here knows about widgets. The
page calls :func:`response` (the nonlinear run, its indices and the closed-loop poles: a
few milliseconds) on every change and the slow ones afterwards, in two stages:
:func:`pane_results` and :func:`panes` (the Campbell diagram, the sensitivity and the load
capacity: about a third of a second), then :func:`review_rows` (the design review of
``ambrotor report``, ``ambrotor.review``, on those results and the run-up, the sudden
load, the paper's cases and the stability-limit searches: about as long again).
"""

from __future__ import annotations

import math
import time

import numpy as np

try:  # Python 3.11+
    from tomllib import loads as toml_loads  # noqa: F401  (the worker reads configs with it)
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    from tomli import loads as toml_loads  # noqa: F401

import ambrotor as amb

__all__ = ["response", "pane_results", "panes", "campbell_data", "sensitivity_data",
           "capacity_data", "review_rows", "INDEX_ROWS", "ISO_LIMITS"]

ISO_LIMITS = (3.0, 4.0, 5.0)
"""ISO 14839-3 peak sensitivity limits of zones A/B, B/C, C/D (absolute)."""

INDEX_ROWS = (
    # key of Indices.to_dict(), label, unit, scale to the shown unit
    ("stable", "stable", "", None),
    ("overshoot", "overshoot", "%", 100.0),
    ("settling_time", "settling time (2 %)", "ms", 1e3),
    ("peak_displacement", "peak displacement", "µm", 1e6),
    ("peak_current", "peak current", "A", 1.0),
    ("peak_power", "peak power", "W", 1.0),
    ("orbit_amplitude", "orbit amplitude", "µm", 1e6),
    ("touchdown_time", "touchdown time", "ms", 1e3),
    ("touchdown_axis", "touchdown axis", "", None),
)

AXES = ("xA", "xB", "yA", "yB")
CURRENTS = ("i1", "i2", "i3", "i4")


def _finite(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


def response(config, scenario) -> dict:
    """The nonlinear run of ``scenario`` (``ambrotor.simulate``) and the closed-loop poles.

    Returns
    -------
    dict
        ``t_ms``; ``displacement_um`` and ``current_a`` (axis -> array); ``indices`` (the
        dict ``ambrotor simulate --json`` prints, non-finite values as None); ``kind``
        (the scenario's); ``shown`` (the names of the indices that mean something for that
        kind, ``ambrotor.Indices.names_for``: those the page shows); ``poles`` (complex
        array, 1/s); ``seconds`` (time spent).
    """
    t0 = time.perf_counter()
    result = amb.simulate(config, scenario)
    indices = {k: _finite(v) for k, v in result.indices.to_dict().items()}
    poles = np.asarray(amb.modes(config).poles, dtype=complex)
    return {
        "t_ms": result.t * 1e3,
        "displacement_um": {ax: result.displacements[:, j] * 1e6 for j, ax in enumerate(AXES)},
        "current_a": {ax: result[name] for ax, name in zip(AXES, CURRENTS)},
        "indices": indices,
        "kind": scenario.kind,
        "shown": result.indices.names_for(scenario.kind),
        "poles": poles,
        "seconds": time.perf_counter() - t0,
    }


def pane_results(config) -> dict:
    """The library results the slow panes show, computed as the report computes them:
    ``campbell`` (``ambrotor.campbell``: 0 .. 1.2 x the maximum speed, review.max_speed_rpm or
    the set speed, 121 speeds plus the maximum and the set one), ``sensitivity``
    (``ambrotor.sensitivity`` at the set speed),
    ``capacity`` (``ambrotor.max_static_load``)."""
    return {"campbell": amb.campbell(config), "sensitivity": amb.sensitivity(config),
            "capacity": amb.max_static_load(config)}


def panes(config, results=None) -> dict:
    """The slow panes' data: ``campbell``, ``sensitivity``, ``capacity`` (the dicts of
    :func:`campbell_data`, :func:`sensitivity_data`, :func:`capacity_data`) from
    ``results`` (default :func:`pane_results`)."""
    results = pane_results(config) if results is None else results
    return {"campbell": campbell_data(config, results["campbell"]),
            "sensitivity": sensitivity_data(config, results["sensitivity"]),
            "capacity": capacity_data(config, results["capacity"])}


def campbell_data(config, result=None) -> dict:
    """The Campbell diagram (``result``, default ``ambrotor.campbell(config)``) as data:
    ``speed_rpm``, ``frequency_hz`` (mode name -> array), ``whirl`` (mode -> label at the
    top speed), ``instability_speed_rpm``, ``max_speed_rpm`` (the top of the grid),
    ``stable``."""
    res = amb.campbell(config) if result is None else result
    f = res.frequency_hz
    return {"speed_rpm": np.asarray(res.speed_rpm, dtype=float),
            "frequency_hz": {name: f[:, k] for k, name in enumerate(res.names)},
            "whirl": {name: str(res.whirl[-1, k]) for k, name in enumerate(res.names)},
            "instability_speed_rpm": res.instability_speed_rpm,
            "max_speed_rpm": float(res.max_speed_rpm) * amb.CAMPBELL_SPEED_MARGIN,
            "stable": bool(np.all(res.stable))}


def sensitivity_data(config, result=None) -> dict:
    """The sensitivity functions (``result``, default ``ambrotor.sensitivity(config)``) as
    data: ``frequency_hz``, ``magnitude`` (axis -> |S|, absolute), ``peak``, ``zone``
    (axis -> ISO zone), ``worst_zone``, ``stable``, ``speed_rpm``."""
    res = amb.sensitivity(config) if result is None else result
    d = res.to_dict()
    return {"frequency_hz": np.asarray(res.frequency_hz, dtype=float),
            "magnitude": {ax: np.abs(res.response[ax]) for ax in res.response},
            "peak": {ax: _finite(float(res.peak[ax])) for ax in res.peak},
            "zone": dict(res.zone), "worst_zone": d["worst_zone"], "stable": bool(res.stable),
            "speed_rpm": float(res.speed_rpm)}


def capacity_data(config, result=None) -> dict:
    """Largest static load held (``result``, default ``ambrotor.max_static_load(config)``)
    as its ``to_dict``, with the operating load (its magnitude) for comparison, N."""
    d = (amb.max_static_load(config) if result is None else result).to_dict()
    fx, fy = config.load.operating
    d["operating_load"] = math.hypot(fx, fy)
    return d


def review_rows(config, *, campbell=None, sensitivity=None, capacity=None) -> list:
    """The design review of ``ambrotor report`` (``ambrotor.review``) as its list of
    criteria (each a dict: ``key``, ``criterion``, ``value``, ``limit``, ``unit``,
    ``passed``, ``comparison``, ``basis``, ``detail``, ``evidence``: ``results.json``'s
    ``review``).

    The results of :func:`pane_results` may be passed in (``sensitivity``: the one at the
    set speed; the review adds the one at standstill); ``ambrotor.review`` computes the
    rest (the run-up, the sudden load, the paper's cases, the stability-limit searches)
    as the report does, so the verdicts are the report's for the same configuration.
    """
    if sensitivity is not None:
        sensitivity = [sensitivity, amb.sensitivity(config, speed_rpm=0.0)]
    return amb.review(config, campbell=campbell, sensitivity=sensitivity,
                      capacity=capacity).to_list()
