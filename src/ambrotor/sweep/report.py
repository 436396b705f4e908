"""The sweeps of the design-review report: a stability map over step amplitude and speed,
and a Monte Carlo study of the hardware tolerances (numbers and figures; the report renders
them)."""

from __future__ import annotations

import time

import numpy as np

from ..cases.packing import tilt_lever
from .analysis import analyse, jsonable, stability_map_data
from .plan import make_plan
from .runner import compute_table
from .schema import parse_sweep

REPORT_TOLERANCE = 0.05
REPORT_TOLERANCE_KEYS = ("bearing.gap", "bearing.bias_current", "bearing.turns",
                         "bearing.resistance")
REPORT_MC_CASES = 10_000


def report_specs(config) -> dict:
    """The sweeps of the report: stability maps of a step in xc and in theta over amplitude
    and speed, and a ±5 % tolerance study of the 0.1 mm servo step."""
    clearance = config.bearing.clearance
    lever = tilt_lever(config)  # the farther bearing's (not span/2 for a flexible rotor)
    speed_max = max(30000.0, 1.5 * config.rotor.speed_rpm)
    common = {"duration": 0.3, "chunk": 10000, "worst": 5}
    specs = {}
    for axis, top in (("xc", clearance), ("theta", clearance / lever)):
        specs[f"map_{axis}"] = {
            "sweep": {"name": f"step_speed_{axis}", **common},
            "grid": {"amplitude": {"start": 0.02 * top, "stop": 0.98 * top, "num": 97},
                     "rotor.speed_rpm": {"start": 0.0, "stop": speed_max, "num": 61}},
            "fixed": {"scenario": "step", "axis": axis}}
    specs["tolerances"] = {
        "sweep": {"name": "tolerances", "seed": 1, "worst_by": "overshoot", **common},
        "fixed": {"scenario": "fig9_step"},
        "tolerances": {"n": REPORT_MC_CASES,
                       **{k: {"dist": "uniform", "rel": REPORT_TOLERANCE}
                          for k in REPORT_TOLERANCE_KEYS}}}
    return specs


def _largest_stable(data: dict) -> list:
    """Per speed: the largest amplitude below which every amplitude of the grid is stable."""
    out = []
    frac = data["stable_fraction"]
    for j in range(len(data["y"])):
        col = frac[:, j] >= 1.0
        first_bad = np.flatnonzero(~col)
        i = first_bad[0] if first_bad.size else len(col)
        out.append(None if i == 0 else float(data["x"][i - 1]))
    return out


def report_data(config, progress=None) -> dict:
    """The sweeps section of the design-review report.

    Runs (in memory, on the local engine) the stability maps of a step in xc and in theta
    over step amplitude and speed, and a Monte Carlo study of the fig9 step (0.1 mm in xc)
    with ±5 % uniform tolerances on gap, bias current, turns and resistance (10 000 cases).

    Parameters
    ----------
    config : MachineConfig
    progress : callable, optional
        ``progress(label, done, total)`` after each of the three sweeps.

    Returns
    -------
    dict
        ``results`` (JSON-ready numbers) and ``figures`` (stem -> matplotlib Figure); the
        report renders them.
    """
    from . import plots as sweep_plots  # matplotlib only where figures are drawn

    t0 = time.perf_counter()
    specs = report_specs(config)
    results, figures = {}, {}
    steps = len(specs)
    for n, (key, data) in enumerate(specs.items(), 1):
        plan = make_plan(parse_sweep(data), config)
        plan.validate()
        table = compute_table(plan)
        summary = analyse(plan, table)
        entry = {"cases": summary["cases"], "unstable": summary["unstable"],
                 "stable_fraction": summary["stable_fraction"], "duration_s": 0.3,
                 "description": data}
        if key.startswith("map_"):
            md = stability_map_data(plan, table)
            entry["speed_rpm"] = md["y"].tolist()
            entry["largest_stable_amplitude"] = _largest_stable(md)
            entry["amplitude_unit"] = "m" if md["axis"] in ("xc", "yc") else "rad"
            figures[f"sweep_{key}"] = sweep_plots.plot_stability_map(
                md, title=f"Step in {md['axis']}: stability over amplitude and speed "
                          f"({config.name}, {summary['cases']} runs of 0.3 s)")
        else:
            entry["indices"] = summary["indices"]
            entry["worst"] = summary["worst"]
            entry["tolerance"] = {"dist": "uniform", "rel": REPORT_TOLERANCE,
                                  "keys": list(REPORT_TOLERANCE_KEYS)}
            figures["sweep_tolerance_histograms"] = sweep_plots.plot_histograms(
                table, title=f"0.1 mm step in xc, ±{REPORT_TOLERANCE:.0%} uniform on gap, bias "
                             f"current, turns, resistance ({summary['cases']} cases)",
                indices=("overshoot", "settling_time", "peak_current", "peak_power"))
        results[key] = entry
        if progress is not None:
            progress(f"sweep {key}", n, steps)
    results["wall_time_s"] = time.perf_counter() - t0
    return {"results": jsonable(results), "figures": figures}
