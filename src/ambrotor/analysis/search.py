"""Searches that run many cases: the largest stable disturbance amplitude.

The paper found by hand that a 0.1 mm step and a 0.02 m/s impulse are the largest with a
stable response. :func:`stability_limit` finds the limit of this model by k-section: each
round simulates a batch of amplitudes across the current bracket (one compiled batch call),
keeps the sub-interval where stability is lost, and stops when the bracket is narrower than
``rel_tol`` of its lower end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cases.packing import tilt_lever
from ..config.errors import ScenarioError
from ..sim.batch import simulate_batch
from ..sim.pack import pack_run
from ..sim.simulate import Solver, resolve_scenario, simulate_arrays

__all__ = ["StabilityLimit", "stability_limit", "batch_indices"]


@dataclass(frozen=True)
class StabilityLimit:
    """Largest amplitude of a disturbance with a stable response.

    Attributes
    ----------
    kind, axis : str
        The disturbance searched.
    amplitude : float or None
        Largest amplitude found stable (SI: m, rad, m/s or rad/s); None if even the
        smallest tried is unstable.
    first_unstable : float or None
        Smallest amplitude found unstable; None if all tried up to ``upper`` are stable.
    upper : float
        Upper end of the search range.
    unit : str
    cases : int
        Number of simulated runs.
    """

    kind: str
    axis: str
    amplitude: float | None
    first_unstable: float | None
    upper: float
    unit: str
    cases: int

    def to_dict(self) -> dict:
        return dict(kind=self.kind, axis=self.axis, amplitude=self.amplitude,
                    first_unstable=self.first_unstable, upper=self.upper, unit=self.unit,
                    cases=self.cases)


def batch_indices(config, scenarios, *, gains=None, solver: Solver | None = None,
                  duration=None) -> np.ndarray:
    """Indices of many scenarios on one configuration, in one batch call.

    Returns
    -------
    ndarray, shape (N_INDICES, len(scenarios))
    """
    solver = solver or Solver.from_config(config)
    packed = [pack_run(config, s, gains=gains, duration=duration) for s in scenarios]
    p = np.stack([x[0] for x in packed], axis=1)
    y0 = np.stack([x[1] for x in packed], axis=1)
    spec = np.stack([x[2] for x in packed], axis=1)
    return simulate_arrays(p, y0, spec, solver)


BRACKET_INSET = 1e-6
"""The default upper end of a displacement search lies this fraction inside the clearance
(the packing refuses a step or initial displacement that reaches it)."""


def _default_upper(config, kind: str, axis: str) -> float:
    """The amplitude that brings the farther bearing to the clearance: a translation moves
    every bearing by the amplitude, a tilt the farther one by :func:`tilt_lever` times it
    (the levers of the configuration: a flexible rotor's bearings, placed along the shaft,
    need not be at +-span/2 from its centre of mass)."""
    lever = tilt_lever(config) if axis in ("theta", "phi") else 1.0
    reach = config.bearing.clearance / lever
    if kind in ("step", "initial"):
        return reach * (1.0 - BRACKET_INSET)
    # An impulse: a speed that crosses the clearance well within a millisecond.
    return reach / 1e-3


def stability_limit(config, scenario, *, upper=None, lower=None, rel_tol=0.01, points=16,
                    duration=None, solver: Solver | None = None,
                    progress=None) -> StabilityLimit:
    """Largest stable amplitude of a step, initial-displacement or impulse disturbance.

    Parameters
    ----------
    config : MachineConfig
    scenario : Scenario or str
        Its kind and axis are used; its amplitude is searched.
    upper : float, optional
        Upper end of the search (default: for a step or initial displacement, the
        amplitude that brings the farther bearing to the clearance, less
        :data:`BRACKET_INSET` of it: the clearance for a translation, the clearance over
        the longer lever arm for a tilt; for an impulse, the speed that crosses that
        amplitude in 1 ms).
    lower : float, optional
        Lower end (default ``upper * 1e-4``).
    rel_tol : float
        Stop when the bracket is narrower than ``rel_tol`` times its lower end.
    points : int
        Amplitudes per batch (per round).
    progress : callable, optional
        Called as ``progress(round, bracket_lo, bracket_hi)`` after each round.
    """
    scenario = resolve_scenario(scenario)
    if scenario.kind == "unbalance":
        raise ScenarioError("stability_limit: an unbalance run has no amplitude to search")
    if not 0 < rel_tol < 1:
        raise ScenarioError(f"rel_tol = {rel_tol!r}: must be in (0, 1)")
    upper = _default_upper(config, scenario.kind, scenario.axis) if upper is None else upper
    lower = upper * 1e-4 if lower is None else lower
    if not 0 < lower < upper:
        raise ScenarioError(f"search range [{lower!r}, {upper!r}]: need 0 < lower < upper")
    cases = 0

    base = {"scenario": scenario.kind, "axis": scenario.axis, "start": scenario.start}
    if duration is not None or scenario.duration is not None:
        base["duration"] = duration if duration is not None else scenario.duration
    if scenario.load is not None:
        base["load_x"], base["load_y"] = scenario.load

    def stable_at(amplitudes):
        nonlocal cases
        result = simulate_batch(config, {**base, "amplitude": np.asarray(amplitudes)},
                                solver=solver)
        cases += len(amplitudes)
        return result.indices["stable"]

    grid = np.geomspace(lower, upper, points)
    ok = stable_at(grid)
    if ok.all():
        return StabilityLimit(scenario.kind, scenario.axis, float(grid[-1]), None, upper,
                              scenario.unit, cases)
    first_bad = int(np.argmin(ok))
    if first_bad == 0:
        return StabilityLimit(scenario.kind, scenario.axis, None, float(grid[0]), upper,
                              scenario.unit, cases)
    lo, hi = grid[first_bad - 1], grid[first_bad]
    round_ = 0
    while hi - lo > rel_tol * lo:
        round_ += 1
        inner = np.linspace(lo, hi, points + 2)[1:-1]
        ok = stable_at(inner)
        if ok.all():
            lo = inner[-1]
        else:
            k = int(np.argmin(ok))
            hi = inner[k]
            lo = inner[k - 1] if k > 0 else lo
        if progress is not None:
            progress(round_, lo, hi)
    return StabilityLimit(scenario.kind, scenario.axis, float(lo), float(hi), upper,
                          scenario.unit, cases)
