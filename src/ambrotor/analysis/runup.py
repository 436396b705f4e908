"""Unbalance run-up: the steady orbit of the nonlinear model against the spin speed.

Each speed is one unbalance run of the batch (:func:`ambrotor.sim.batch.simulate_batch`, case
column ``rotor.speed_rpm``): it starts at the static equilibrium under the operating load
and reports ``orbit_amplitude``, half the peak-to-peak of x_c over the last 40 % of the run.
A quasi-static sweep, not a transient through the speeds: each speed is held until the
orbit is steady.

The unbalance is either an eccentricity e (m) or an ISO 21940-11 (formerly ISO 1940-1)
balance quality grade G (mm/s): the permissible residual specific unbalance is
e = G / Omega with Omega the maximum service angular velocity (rad/s), so G 6.3 at
Omega = 1000 rad/s is e = 6.3 um. By default Omega is the configured operating speed and
e is the same at every speed of the run-up (it is a property of the balanced rotor);
``service_speed_rpm="each"`` instead takes Omega as each speed of the sweep (the largest
unbalance that grade G would allow if that speed were the service speed).

Well above the rigid-body modes of the bearings the rotor spins about its centre of mass
and the orbit of the geometric centre approaches e; :func:`linear_orbit` gives the
steady-state orbit of the linearised model at the loaded equilibrium for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config.errors import ConfigError
from ..model.layout import (
    P_COUPLE,
    P_ECC,
    P_FLEX_U,
    P_JR,
    P_NMODES,
    P_OMEGA,
    S_VEX,
    S_VEY,
    S_VPH,
    S_VTH,
    S_VXC,
    S_VYC,
    S_XC,
    active_states,
)
from ..model.linear import closed_loop_matrix
from ..sim.batch import simulate_batch
from ..sim.pack import pack_cases

__all__ = ["RunupResult", "runup", "linear_orbit", "grade_eccentricity", "report_data",
           "DEFAULT_POINTS"]

DEFAULT_POINTS = 25


def grade_eccentricity(grade_mm_s, speed_rpm):
    """ISO 21940-11 permissible residual specific unbalance e = G / Omega.

    Parameters
    ----------
    grade_mm_s : float
        Balance quality grade G, mm/s (e.g. 6.3, 2.5).
    speed_rpm : float or ndarray
        Service speed, rpm (positive).

    Returns
    -------
    float or ndarray
        Eccentricity e, m.
    """
    omega = np.asarray(speed_rpm, dtype=float) * math.pi / 30.0
    return 1e-3 * float(grade_mm_s) / omega


@dataclass
class RunupResult:
    """Orbit amplitude against speed.

    Attributes
    ----------
    speed_rpm : ndarray
        Spin speeds, rpm.
    eccentricity : ndarray
        Eccentricity of each run, m.
    orbit_amplitude : ndarray
        Half the peak-to-peak of x_c in the steady part of each nonlinear run, m.
    linear_orbit_amplitude : ndarray
        The same from the linearised model at the loaded equilibrium, m.
    stable : ndarray of bool
        Whether each nonlinear run stayed clear of touchdown and bounded.
    grade : float or None
        Balance grade G (mm/s) when the unbalance was given that way.
    service_speed_rpm : float or str or None
        Service speed of the grade (rpm), or ``"each"``.
    label : str
    """

    speed_rpm: np.ndarray
    eccentricity: np.ndarray
    orbit_amplitude: np.ndarray
    linear_orbit_amplitude: np.ndarray
    stable: np.ndarray
    grade: float | None = None
    service_speed_rpm: float | str | None = None
    label: str = ""

    @property
    def peak(self) -> tuple[float, float]:
        """Largest orbit amplitude (m) and the speed where it occurs (rpm)."""
        k = int(np.nanargmax(self.orbit_amplitude))
        return float(self.orbit_amplitude[k]), float(self.speed_rpm[k])

    def to_dict(self) -> dict:
        """JSON-ready: the columns (SI, rpm), the grade, the peak orbit."""
        peak, at = self.peak
        return {"label": self.label, "grade_mm_s": self.grade,
                "service_speed_rpm": self.service_speed_rpm,
                "speed_rpm": [float(s) for s in self.speed_rpm],
                "eccentricity_m": [float(e) for e in self.eccentricity],
                "orbit_amplitude_m": [float(o) for o in self.orbit_amplitude],
                "linear_orbit_amplitude_m": [float(o) for o in self.linear_orbit_amplitude],
                "stable": [bool(s) for s in self.stable],
                "peak_orbit_amplitude_m": peak, "peak_speed_rpm": at}

    def plot(self):
        """Orbit amplitude (um) vs speed (rpm), nonlinear and linear, with the eccentricity.
        Returns a matplotlib Figure."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(9, 5), layout="constrained")
        ax = fig.add_subplot()
        s = self.speed_rpm
        ax.plot(s, self.orbit_amplitude * 1e6, "o-", ms=4, label="nonlinear model (batch)")
        ax.plot(s, self.linear_orbit_amplitude * 1e6, "k--", lw=1,
                label="linearised at the loaded equilibrium")
        ax.plot(s, self.eccentricity * 1e6, ":", color="tab:red", label="eccentricity e")
        bad = ~self.stable
        if bad.any():
            ax.plot(s[bad], np.nan_to_num(self.orbit_amplitude[bad]) * 1e6, "rx", ms=8,
                    label="unstable / touchdown")
        ax.set_xlabel("spin speed [rpm]")
        ax.set_ylabel("orbit amplitude of x_c (half peak-to-peak) [µm]")
        what = (f"balance grade G {self.grade:g} mm/s" if self.grade is not None
                else "given eccentricity")
        ax.set_title(f"Unbalance run-up, {what}" + (f" - {self.label}" if self.label else ""))
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        return fig


def linear_orbit(config, speeds_rpm, eccentricity) -> np.ndarray:
    """Steady unbalance orbit (half peak-to-peak of x_c, m) of the linearised rotor.

    The model is linearised (:func:`ambrotor.model.linear.rotor_jacobians`) at the static
    equilibrium under the operating load, at each speed; the static unbalance e w^2
    (cos w t, sin w t) and the configured couple unbalance drive it.

    Parameters
    ----------
    config : MachineConfig
    speeds_rpm : array_like
        rpm.
    eccentricity : float or array_like
        m, one per speed or one for all.
    """
    speeds = np.atleast_1d(np.asarray(speeds_rpm, dtype=float))
    ecc = np.broadcast_to(np.asarray(eccentricity, dtype=float), speeds.shape)
    packed = pack_cases(config, {"scenario": "unbalance", "rotor.speed_rpm": speeds,
                                 "rotor.eccentricity": ecc})
    out = np.empty(speeds.size)
    for i in range(speeds.size):
        p = packed.p[:, i]
        y_eq = packed.y0[:, i]
        M = closed_loop_matrix(p, y_eq)  # over the active states, the 16 of eq. 24 first
        w = p[P_OMEGA]
        force = np.zeros(M.shape[0], dtype=complex)  # x: cos(wt) = Re(e^jwt), y: sin = Re(-j e^jwt)
        force[S_VXC], force[S_VYC] = p[P_ECC] * w * w, -1j * p[P_ECC] * w * w
        force[S_VTH], force[S_VPH] = (p[P_COUPLE] * w * w / p[P_JR],
                                      -1j * p[P_COUPLE] * w * w / p[P_JR])
        rows = list(active_states(p))  # a flexible rotor: the disks' unbalance on its modes
        for m in range(int(p[P_NMODES])):
            u = p[P_FLEX_U + m] * w * w
            force[rows.index(S_VEX + m)] = u
            force[rows.index(S_VEY + m)] = -1j * u
        resp = np.linalg.solve(1j * w * np.eye(M.shape[0]) - M, force)
        out[i] = abs(resp[S_XC])
    return out


def runup(config, speeds_rpm=None, *, eccentricity: float | None = None,
          grade: float | None = None, service_speed_rpm=None, duration: float | None = None,
          max_speed_rpm: float | None = None, points: int = DEFAULT_POINTS,
          solver=None) -> RunupResult:
    """Unbalance orbit of the nonlinear model over a range of speeds.

    Parameters
    ----------
    config : MachineConfig
    speeds_rpm : array_like, optional
        Speeds, rpm (default: ``points`` speeds from 0 to 1.2 x ``max_speed_rpm``).
    eccentricity : float, optional
        Static unbalance e, m (default: the configured ``rotor.eccentricity``). Not with
        ``grade``.
    grade : float, optional
        ISO 21940-11 balance grade G, mm/s: e = G / Omega (see the module docstring).
    service_speed_rpm : float or "each", optional
        Service speed of the grade, rpm (default: the configured ``rotor.speed_rpm``);
        ``"each"``: every speed of the sweep is its own service speed.
    duration : float, optional
        Simulated time per speed, s (default: the configuration's).
    max_speed_rpm : float, optional
        Maximum operating speed of the default grid, rpm (default: the configuration's,
        :attr:`~ambrotor.config.MachineConfig.max_speed_rpm`).
    points : int
        Number of speeds of the default grid.
    solver : Solver, optional

    Returns
    -------
    RunupResult

    Raises
    ------
    ConfigError
        Both or invalid unbalance inputs; an eccentricity that reaches the gap.
    """
    if speeds_rpm is None:
        if max_speed_rpm is None:
            max_speed_rpm = config.max_speed_rpm
        if not (math.isfinite(max_speed_rpm) and max_speed_rpm > 0):
            raise ConfigError(f"max speed = {max_speed_rpm!r}: must be a positive number of rpm")
        if int(points) < 2:
            raise ConfigError(f"points = {points!r}: need at least 2 speeds")
        speeds = np.linspace(0.0, 1.2 * max_speed_rpm, int(points))
    else:
        speeds = np.atleast_1d(np.asarray(speeds_rpm, dtype=float))
        if speeds.ndim != 1 or not np.all(np.isfinite(speeds)) or np.any(speeds < 0):
            raise ConfigError("speeds: must be numbers of rpm >= 0")
    if eccentricity is not None and grade is not None:
        raise ConfigError("give either an eccentricity or a balance grade, not both")
    service = None
    if grade is not None:
        if not (math.isfinite(grade) and grade > 0):
            raise ConfigError(f"balance grade = {grade!r}: must be a positive number of mm/s")
        if service_speed_rpm == "each":
            service = "each"
            with np.errstate(divide="ignore"):
                ecc = np.where(speeds > 0, grade_eccentricity(grade, np.where(
                    speeds > 0, speeds, 1.0)), 0.0)
        else:
            service = float(config.rotor.speed_rpm if service_speed_rpm is None
                            else service_speed_rpm)
            if not (math.isfinite(service) and service > 0):
                raise ConfigError(f"service speed = {service_speed_rpm!r}: must be a "
                                  "positive number of rpm")
            ecc = np.full(speeds.size, grade_eccentricity(grade, service))
    else:
        e = float(config.rotor.eccentricity if eccentricity is None else eccentricity)
        if not (math.isfinite(e) and e >= 0):
            raise ConfigError(f"eccentricity = {eccentricity!r}: must be a number of m >= 0")
        ecc = np.full(speeds.size, e)
    cases = {"scenario": "unbalance", "rotor.speed_rpm": speeds, "rotor.eccentricity": ecc}
    if duration is not None:
        cases["duration"] = duration
    batch = simulate_batch(config, cases, solver=solver)
    linear = linear_orbit(config, speeds, ecc)
    return RunupResult(speed_rpm=speeds, eccentricity=np.asarray(batch.columns[
        "rotor.eccentricity"], dtype=float), orbit_amplitude=batch.indices["orbit_amplitude"],
        linear_orbit_amplitude=linear, stable=batch.indices["stable"], grade=grade,
        service_speed_rpm=service, label=f"{config.name}, {config.model.variant} model")


def report_data(config, *, grade: float | None = None) -> dict:
    """The run-up part of the report: the configured eccentricity over 0 to 1.2 times
    the configuration's maximum speed (:attr:`~ambrotor.config.MachineConfig.max_speed_rpm`,
    28 800 rpm for the l75 preset), numbers and figure (the report renders them).

    Parameters
    ----------
    config : MachineConfig
    grade : float, optional
        Use an ISO 21940-11 balance grade (mm/s) at the configured speed instead.

    Returns
    -------
    dict
        ``result`` (the :class:`RunupResult`), ``results`` (:meth:`RunupResult.to_dict`
        with the orbit at the configured speed and the orbit over the eccentricity at the
        top speed) and ``figures`` ({``runup``: Figure}).
    """
    res = runup(config, grade=grade)
    data = res.to_dict()
    i_op = int(np.argmin(np.abs(res.speed_rpm - config.rotor.speed_rpm)))
    ratio = res.orbit_amplitude[-1] / res.eccentricity[-1] if res.eccentricity[-1] > 0 else math.nan
    data["orbit_over_eccentricity_at_top_speed"] = float(ratio)
    data["operating_speed_rpm"] = float(res.speed_rpm[i_op])
    data["operating_orbit_amplitude_m"] = float(res.orbit_amplitude[i_op])
    return {"result": res, "results": data, "figures": {"runup": res.plot()}}
