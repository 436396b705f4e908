"""Simulation entry points: one run with its time series, or many runs' indices at once.

Both go through the compiled integrators of :mod:`ambrotor.solvers`, which call the one
right-hand side of :mod:`ambrotor.model.rotor`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..cases.scenarios import BUILTIN_SCENARIOS, Scenario
from ..config.errors import ScenarioError
from ..control import design_controller
from ..model.bearing import bearing_params, exact_rhs, simplified_rhs
from ..model.flexible import max_bending_omega
from ..model.layout import P_DERIV_RATE
from ..model.rotor import local_displacements
from ..solvers import (
    C_DELAY,
    C_HALF_RANGE,
    C_LSB,
    C_NOISE,
    C_SEED,
    N_CTL,
    dopri5_run,
    metrics,
    rk4_block,
    run_batch,
)
from .pack import pack_run
from .results import Indices, SimulationResult

__all__ = ["simulate", "simulate_arrays", "resolve_scenario", "Solver"]

_METHODS = {"rk4": 0, "dopri5": 1}


@dataclass(frozen=True)
class Solver:
    """Numerical settings of a run and the sampled controller's hardware.

    Attributes
    ----------
    method : {"rk4", "dopri5"}
    dt : float
        Output period and, when ``sampled``, the controller's sample period, s.
    substeps : int
        RK4 steps per ``dt``.
    sampled : bool
        Zero-order hold of the control voltage over each ``dt``.
    rtol, atol : float
        DOPRI5 tolerances.
    delay : bool
        Sampled control: the voltage computed at a sample is applied one sample later.
    noise_std : float
        Sampled control: standard deviation of the displacement sensors' noise, m.
    adc_bits : int
        Sampled control: ADC resolution (0: no quantisation) over ``adc_range``.
    adc_range : float
        Full input range of the ADC, m (the sensor reads -range/2 .. +range/2).
    seed : int
        Seed of the sensor noise.
    """

    method: str = "rk4"
    dt: float = 1e-4
    substeps: int = 1
    sampled: bool = False
    rtol: float = 1e-8
    atol: float = 1e-12
    delay: bool = False
    noise_std: float = 0.0
    adc_bits: int = 0
    adc_range: float = 0.0
    seed: int = 0

    def control_options(self) -> np.ndarray:
        """The ``ctl`` array of the compiled integrators."""
        ctl = np.zeros(N_CTL)
        ctl[C_DELAY] = 1.0 if self.delay else 0.0
        ctl[C_NOISE] = self.noise_std
        if self.adc_bits > 0:
            ctl[C_LSB] = self.adc_range / 2.0**self.adc_bits
            ctl[C_HALF_RANGE] = 0.5 * self.adc_range
        ctl[C_SEED] = self.seed
        return ctl

    def __post_init__(self):
        if self.method not in _METHODS:
            raise ScenarioError(
                f"method {self.method!r}: unknown; choose one of {', '.join(_METHODS)}")
        if not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt)
                and 0 < self.dt <= 1e-2):
            raise ScenarioError(f"dt = {self.dt!r}: must be a step in (0, 0.01] s")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ScenarioError(f"substeps = {self.substeps!r}: must be an integer >= 1")
        if not (0 < self.rtol < 1 and self.atol > 0):
            raise ScenarioError(
                f"rtol = {self.rtol!r}, atol = {self.atol!r}: need 0 < rtol < 1, atol > 0")
        hardware = self.delay or self.noise_std > 0 or self.adc_bits > 0
        if hardware and not self.sampled:
            raise ScenarioError("delay, sensor noise and ADC quantisation need sampled control "
                                "(simulation.control = 'sampled' or a [sampling] section)")
        if hardware and self.method != "rk4":
            raise ScenarioError("delay, sensor noise and ADC quantisation are modelled with "
                                "method = 'rk4' only")
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0):
            raise ScenarioError(f"noise_std = {self.noise_std!r}: must be >= 0 m")
        if self.adc_bits < 0 or (self.adc_bits > 0 and not self.adc_range > 0):
            raise ScenarioError(f"adc_bits = {self.adc_bits!r}, adc_range = {self.adc_range!r}: "
                                "need bits >= 0 and a positive range")

    @classmethod
    def from_config(cls, config, **overrides) -> "Solver":
        """Settings of ``config.simulation`` and ``config.sampling``; ``overrides`` win."""
        s = config.simulation
        base = dict(method=s.method, dt=s.dt, substeps=s.substeps,
                    sampled=s.control == "sampled", rtol=s.rtol, atol=s.atol)
        if config.sampling is not None:
            c = config.sampling
            base.update(dt=1.0 / c.rate_hz, sampled=True, delay=c.delay,
                        noise_std=c.noise_std, adc_bits=c.adc_bits,
                        adc_range=(2.0 * config.bearing.gap if c.adc_range is None
                                   else c.adc_range),
                        seed=c.seed)
        base.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**base)


def resolve_scenario(scenario) -> Scenario:
    """Accept a :class:`Scenario` or the name of a built-in one."""
    if isinstance(scenario, Scenario):
        return scenario
    if scenario in BUILTIN_SCENARIOS:
        return BUILTIN_SCENARIOS[scenario]
    raise ScenarioError(
        f"scenario {scenario!r}: unknown; built-ins are {', '.join(BUILTIN_SCENARIOS)}")


_RK4_STIFF = 2.5
"""Largest h * (1/tau) of a derivative filter for an RK4 step h: RK4 is stable on the
negative real axis up to h*|lambda| = 2.785."""


def _check_step(p, solver: Solver) -> None:
    """Refuse RK4 steps too long for the fastest derivative filter of the runs ``p``."""
    rate = float(np.max(p[P_DERIV_RATE])) if np.size(p) else 0.0
    h = solver.dt / solver.substeps
    if solver.method == "rk4" and rate * h > _RK4_STIFF:
        need = math.ceil(rate * solver.dt / _RK4_STIFF)
        raise ScenarioError(
            f"the PID's derivative filter ({rate / (2 * math.pi):.4g} Hz) is too fast for "
            f"RK4 steps of {h:.3g} s: use substeps >= {need} (simulation.substeps) or "
            "method 'dopri5'")


_RK4_OSCILLATION = 1.5
"""Largest h * omega of a kept bending mode for an RK4 step h. The integrator solves each
mode's own oscillation exactly (solvers.rk4: an exponential integrator), so no step is
unstable for it; but what the mode drives, the coil currents and forces at the bearings
that follow its oscillation, is integrated at fourth order and needs the oscillation
resolved. Measured on the L75-like example's servo step (0.3 s, sampled at 10 kHz, against
32 sub-steps): at h * omega_max = 1.4 (two sub-steps) the bending coordinates are within
3 % (the rigid-body ones within 1e-9), at 2.8 (one) within 40 % (docs/flexible.md)."""


def stable_substeps(p, solver: Solver) -> int:
    """RK4 sub-steps per ``dt`` that resolve every kept bending mode of the runs ``p``
    (h * omega_max <= 1.5, see :data:`_RK4_OSCILLATION`): ``solver.substeps`` or more."""
    omega = max_bending_omega(p)
    if solver.method != "rk4" or omega == 0.0:
        return solver.substeps
    return max(solver.substeps, math.ceil(omega * solver.dt / _RK4_OSCILLATION - 1e-12))


def _for_bending(p, solver: Solver) -> Solver:
    """``solver`` with the sub-steps its runs' bending modes need (the same if enough)."""
    need = stable_substeps(p, solver)
    return solver if need == solver.substeps else replace(solver, substeps=need)


def _n_samples(duration: float, dt: float) -> int:
    return max(1, int(math.ceil(duration / dt - 1e-9)))


def simulate(config, scenario, *, duration=None, gains=None, solver: Solver | None = None,
             **solver_overrides) -> SimulationResult:
    """Simulate one run and keep its time series.

    Parameters
    ----------
    config : MachineConfig
    scenario : Scenario or str
        A scenario or the name of a built-in (e.g. ``"fig9_step"``).
    duration : float, optional
        Simulated time, s (default: scenario's, else ``config.simulation.duration``).
    gains : array_like, optional
        Controller gains overriding the configuration's.
    solver : Solver, optional
        Numerical settings; default from ``config.simulation``, with ``solver_overrides``
        (``method``, ``dt``, ``substeps``, ``sampled``, ``rtol``, ``atol``) applied.

    Returns
    -------
    SimulationResult
        Samples every ``dt`` until the end of the run or its touchdown.
    """
    scenario = resolve_scenario(scenario)
    solver = solver or Solver.from_config(config, **solver_overrides)
    p, y0, spec = pack_run(config, scenario, gains=gains, duration=duration)
    return run_packed(p, y0, spec, solver, scenario=scenario, config=config)


def run_packed(p, y0, spec, solver: Solver, scenario=None, config=None) -> SimulationResult:
    """One run given as packed arrays (see :func:`ambrotor.sim.pack.pack_cases`), recorded.

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS,)
    y0 : ndarray, shape (ns,)
        Initial state (ns = 16, or 24 with the extension rows, see layout.n_states).
    spec : ndarray, shape (N_SPEC,)
    solver : Solver
    scenario, config : optional
        Stored on the result for labels and reports.
    """
    asked = solver.substeps
    solver = _for_bending(p, solver)
    _check_step(p, solver)
    n = _n_samples(spec[metrics.SP_T_END], solver.dt)
    y = np.array(y0, dtype=float).reshape(-1, 1)
    P = np.ascontiguousarray(p, dtype=float).reshape(-1, 1)
    S = np.ascontiguousarray(spec, dtype=float).reshape(-1, 1)
    acc = np.empty((metrics.N_ACC, 1))
    rec_y = np.empty((n + 1, y.shape[0]))
    rec_u = np.empty((n + 1, 4))
    out = np.empty((metrics.N_INDICES, 1))
    info = {"method": solver.method, "dt": solver.dt, "sampled": solver.sampled}
    if solver.method == "rk4":
        # (the indices in the same compiled call: one entry compiled for a first run)
        rk4_block(y, P, S, n, solver.dt, solver.substeps, solver.sampled,
                  solver.control_options(), acc, rec_y, rec_u, out)
        info["substeps"] = solver.substeps
        if solver.substeps != asked:  # chosen here for the fastest kept bending mode
            info["substeps_for_bending_modes"] = solver.substeps
    else:
        stats = np.zeros(3)
        dopri5_run(y, P, S, n, solver.dt, solver.sampled, solver.rtol, solver.atol, acc,
                   rec_y, rec_u, stats)
        info.update(accepted_steps=int(stats[0]), rejected_steps=int(stats[1]),
                    rhs_evaluations=int(stats[2]))
        metrics.finalize(S, acc, out)
    n_rec = int(round(acc[metrics.A_T_LAST, 0] / solver.dt)) + 1
    t = np.arange(n_rec) * solver.dt
    states = rec_y[:n_rec]
    disp = np.empty((n_rec, 4))
    local_displacements(states, P[:, 0], disp)
    return SimulationResult(t, states, rec_u[:n_rec], disp, Indices.from_array(out[:, 0]),
                            scenario, config, info)


def simulate_arrays(p, y0, spec, solver: Solver) -> np.ndarray:
    """Indices of N runs given as packed arrays (the batch path).

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS, N)
    y0 : ndarray, shape (ns, N)
        Initial states (ns: layout.n_states of ``p``).
    spec : ndarray, shape (N_SPEC, N)
    solver : Solver

    Returns
    -------
    ndarray, shape (N_INDICES, N)
        Rows named by :data:`ambrotor.solvers.metrics.INDEX_NAMES`.
    """
    p = np.ascontiguousarray(p, dtype=float)
    y0 = np.ascontiguousarray(y0, dtype=float)
    spec = np.ascontiguousarray(spec, dtype=float)
    N = p.shape[1]
    out = np.empty((metrics.N_INDICES, N))
    if N == 0:
        return out
    solver = _for_bending(p, solver)
    _check_step(p, solver)
    n = _n_samples(float(spec[metrics.SP_T_END].max()), solver.dt)
    run_batch(y0, p, spec, n, solver.dt, solver.substeps, solver.sampled,
              solver.control_options(), _METHODS[solver.method], solver.rtol, solver.atol, out)
    return out


def design_gains(config) -> np.ndarray:
    """The controller gains of a configuration (given or placed)."""
    return design_controller(config).gains


_BEARING_MAX_EVALUATIONS = 200_000


def simulate_bearing(config, *, exact: bool, step: float = 1e-4, duration: float = 0.3,
                     gains=None, rtol: float = 1e-9, atol: float = 1e-13):
    """Servo step of the 1-DOF bearing (design mass), exact (eq. 11) or simplified (eq. 12).

    A secondary path (two small models, not the rotor): integrated by scipy's ``solve_ivp``
    (LSODA) on the compiled right-hand sides of :mod:`ambrotor.model.bearing`.

    Parameters
    ----------
    config : MachineConfig
    exact : bool
        Two coil circuits (eq. 11) or one (eq. 12).
    step : float
        Set-point step, m.
    duration : float
        s.

    Returns
    -------
    t : ndarray
        s.
    y : ndarray, shape (n, 4) or (n, 5)
        States [w, x, v, i] (simplified) or [w, x, v, i1, i2] (exact), up to the end or
        to a touchdown (|x| reaching the clearance).
    """
    from scipy.integrate import solve_ivp


    design = design_controller(config)
    gains = design.gains if gains is None else gains
    p = bearing_params(design.design_mass, design.constants.K0, config.bearing.gap,
                       config.bearing.bias_current, config.bearing.resistance, gains,
                       reference=step)
    rhs = exact_rhs if exact else simplified_rhs
    n = 5 if exact else 4

    evaluations = 0

    def f(t, y):
        nonlocal evaluations
        evaluations += 1
        if evaluations > _BEARING_MAX_EVALUATIONS:
            raise ScenarioError(
                f"1-DOF bearing step of {step!r} m: the integrator stalled (more than "
                f"{_BEARING_MAX_EVALUATIONS} evaluations); the response is near touchdown")
        dy = np.empty(n)
        rhs(t, y, p, dy)
        return dy

    clearance = config.bearing.clearance

    def touchdown(t, y):
        return clearance - abs(y[1])

    touchdown.terminal = True
    t_eval = np.linspace(0.0, duration, 1501)
    sol = solve_ivp(f, (0.0, duration), np.zeros(n), method="LSODA", t_eval=t_eval,
                    rtol=rtol, atol=atol, events=touchdown)
    return sol.t, sol.y.T
