"""ambrotor: rotors on active magnetic bearings.

Nonlinear model of a rigid rotor (4 DOF, gyroscopic) or a modally reduced flexible one on
four electromagnet pairs with their coil circuits, controller design, compiled simulation,
performance indices, design-review analyses, sweeps, reports and a live design page.

The public API is this module's :data:`__all__`::

    import ambrotor as amb
    config = amb.load_preset("l75")
    result = amb.simulate(config, amb.Scenario("step", "xc", 1e-4))

The package is layered, each subpackage importing only those below it (checked by
import-linter, ``[tool.importlinter]`` in pyproject.toml)::

    cli -> app -> report -> sweep -> analysis -> sim -> control -> cases -> solvers
        -> model -> config -> structure

``cli`` (the ``ambrotor`` command) and ``app`` (the live design page) use only this
top-level API; ``structure`` (shaft elements, disks, modal reduction, ROSS files) is plain
NumPy/SciPy under the configuration, which builds a flexible rotor's shaft from it.

Every name is imported the first time it is used, so that ``import ambrotor`` loads
nothing but this module, ``import ambrotor.cli.daemon`` (the ``ambrotor`` script's first
step, which hands a command to a running daemon) none of the library, and ``ambrotor
--help`` not numba, python-control or dask.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_LAZY = {
    # configuration
    "AmbrotorError": "config", "ConfigError": "config", "MachineConfig": "config",
    "ScenarioError": "config", "dump_config": "config", "load_config": "config",
    "load_preset": "config", "parse_config": "config", "preset_names": "config",
    # control
    "ControllerDesign": "control", "design_controller": "control",
    "dominant_poles": "control", "alternative_designs": "control.design",
    # cases
    "Scenario": "cases.scenarios", "BUILTIN_SCENARIOS": "cases.scenarios",
    "KINDS": "cases.scenarios", "amplitude_unit": "cases.scenarios",
    "COORDINATES": "model.layout", "VARIANT_TORQUE_SIGN": "model.layout",
    # simulation
    "Solver": "sim.simulate", "simulate": "sim.simulate", "simulate_arrays": "sim.simulate",
    "simulate_bearing": "sim.simulate", "SimulationResult": "sim.results",
    "Indices": "sim.results", "BatchResult": "sim.batch", "simulate_batch": "sim.batch",
    "pack_cases": "sim.pack", "pack_run": "sim.pack",
    "rotor_closed_loop_poles": "sim.poles",
    # analyses
    "campbell": "analysis.campbell", "CampbellResult": "analysis.campbell",
    "campbell_summary_rows": ("analysis.campbell", "summary_rows"),
    "CAMPBELL_MAX_SPEED_RPM": ("analysis.campbell", "DEFAULT_MAX_SPEED_RPM"),
    "CAMPBELL_POINTS": ("analysis.campbell", "DEFAULT_POINTS"),
    "CAMPBELL_SPEED_MARGIN": ("analysis.campbell", "SPEED_MARGIN"),
    "sensitivity": "analysis.sensitivity", "nonlinear_sensitivity": "analysis.sensitivity",
    "SensitivityResult": "analysis.sensitivity", "iso_zone": "analysis.sensitivity",
    "runup": "analysis.runup", "RunupResult": "analysis.runup",
    "grade_eccentricity": "analysis.runup",
    "max_static_load": "analysis.capacity", "capacity_vs_bias": "analysis.capacity",
    "confirm_load": "analysis.capacity", "LoadCapacity": "analysis.capacity",
    "stability_limit": "analysis.search", "StabilityLimit": "analysis.search",
    "modes": "analysis.modes", "ModesResult": "analysis.modes",
    "modal_model": "model.flexible", "ShaftConfig": "config", "DiskConfig": "config",
    "review": "analysis.review", "ReviewResult": "analysis.review",
    # sweeps
    "SweepError": "sweep", "SweepInterrupted": "sweep", "SweepSpec": "sweep",
    "SweepPlan": "sweep", "SWEEP_SECTIONS": ("sweep", "SECTIONS"), "parse_sweep": "sweep",
    "read_sweep_file": "sweep", "load_sweep": "sweep", "make_plan": "sweep",
    "run_sweep": "sweep", "compute_table": "sweep", "read_table": "sweep",
    "analyse_sweep": ("sweep", "analyse"), "sweep_jsonable": ("sweep", "jsonable"),
    "LocalEngine": "sweep", "DaskEngine": "sweep",
    # report
    "write_report": "report", "compute_report": "report", "ReportData": "report",
    "start_background_warmup": "sim.warmup", "finish_warmup": "sim.warmup",
}
"""Name -> module under ambrotor (the same name there) or (module, name there)."""

__all__ = [
    "__version__", "MachineConfig", "load_config", "load_preset", "parse_config",
    "dump_config", "preset_names", "AmbrotorError", "ConfigError", "ScenarioError",
    "ControllerDesign", "design_controller", "dominant_poles", "alternative_designs",
    "Scenario", "BUILTIN_SCENARIOS", "KINDS", "amplitude_unit", "COORDINATES",
    "VARIANT_TORQUE_SIGN", "Solver", "simulate", "simulate_arrays", "simulate_bearing",
    "SimulationResult", "Indices", "BatchResult", "simulate_batch", "pack_cases", "pack_run",
    "rotor_closed_loop_poles", "campbell", "CampbellResult", "campbell_summary_rows",
    "CAMPBELL_MAX_SPEED_RPM", "CAMPBELL_POINTS", "CAMPBELL_SPEED_MARGIN", "sensitivity",
    "nonlinear_sensitivity", "SensitivityResult", "iso_zone", "runup", "RunupResult",
    "grade_eccentricity", "max_static_load", "capacity_vs_bias", "confirm_load",
    "LoadCapacity", "stability_limit", "StabilityLimit", "modes", "ModesResult", "modal_model",
    "ShaftConfig", "DiskConfig", "review", "ReviewResult", "SweepError", "SweepInterrupted",
    "SweepSpec", "SweepPlan", "SWEEP_SECTIONS", "parse_sweep", "read_sweep_file", "load_sweep",
    "make_plan", "run_sweep", "compute_table", "read_table", "analyse_sweep", "sweep_jsonable",
    "LocalEngine", "DaskEngine", "write_report", "compute_report", "ReportData",
    "start_background_warmup", "finish_warmup",
]


def __getattr__(name: str):
    """Import a public name of a subpackage the first time it is asked for."""
    target = _LAZY.get(name)
    if target is None:
        raise AttributeError(f"module 'ambrotor' has no attribute {name!r}")
    module, attr = (target, name) if isinstance(target, str) else target
    value = getattr(importlib.import_module(f".{module}", __name__), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))

