"""Campbell diagram: the linearised closed-loop rotor's modes against the spin speed.

At each speed the closed-loop matrix of the compiled model (:func:`ambrotor.model.linear.
closed_loop_matrix`, centred equilibrium) is split into its whirling modes
(:mod:`ambrotor.analysis.whirl`: complex coordinates, whirl index and mode shape, the
derivation in its docstring); the figure is drawn by :mod:`ambrotor.analysis.campbell_plot`.

Modes are tracked from speed to speed by matching eigenvectors (modal assurance
criterion) and eigenvalues (:func:`scipy.optimize.linear_sum_assignment`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..cases.scenarios import Scenario
from ..config.errors import ConfigError
from ..config.review import STANDSTILL_MAX_SPEED_RPM
from ..model.layout import P_A, P_B, P_NMODES, P_OMEGA
from ..model.linear import closed_loop_matrix
from ..sim.pack import pack_run
from .campbell_plot import plot_campbell

# the modes of one matrix (X_ROWS, Y_ROWS and plane_rows stay importable from here)
from .whirl import X_ROWS as X_ROWS
from .whirl import Y_ROWS as Y_ROWS
from .whirl import (
    complex_coordinates,
    modal_analysis,
    mode_shape,
    whirl_index,
    whirl_label,
)
from .whirl import plane_rows as plane_rows

__all__ = [
    "CampbellResult", "campbell", "campbell_from_matrices", "complex_coordinates",
    "modal_analysis", "mode_shape", "whirl_index", "whirl_label", "report_data",
    "DEFAULT_MAX_SPEED_RPM",
    "SPEED_MARGIN",
]

DEFAULT_MAX_SPEED_RPM = STANDSTILL_MAX_SPEED_RPM
"""Maximum operating speed of a rotor configured at standstill without
``review.max_speed_rpm``, rpm (24 000). Otherwise the diagram's maximum speed is the
configuration's (:attr:`ambrotor.config.MachineConfig.max_speed_rpm`); it runs to
:data:`SPEED_MARGIN` times it."""
SPEED_MARGIN = 1.2
"""The diagram covers 0 .. SPEED_MARGIN x the maximum operating speed."""
DEFAULT_POINTS = 121


def _match(lam0, vec0, lam1, vec1) -> np.ndarray:
    """Order of the modes (lam1, vec1) that continues (lam0, vec0)."""
    from scipy.optimize import linear_sum_assignment

    mac = np.abs(vec0.conj().T @ vec1) ** 2  # unit vectors: modal assurance criterion
    dist = np.abs(lam0[:, None] - lam1[None, :]) / (
        np.abs(lam0)[:, None] + np.abs(lam1)[None, :] + 1e-300)
    _, cols = linear_sum_assignment((1.0 - mac) + dist)
    return cols


@dataclass
class CampbellResult:
    """Tracked modes of the closed-loop rotor over a speed range.

    Attributes
    ----------
    speed_rpm : ndarray, shape (n,)
        Spin speeds, rpm.
    eigenvalues : ndarray, shape (n, 8), complex
        Eigenvalue of each tracked mode at each speed, 1/s (Im > 0: forward whirl).
    whirl_index : ndarray, shape (n, 8)
        :func:`whirl_index` of each mode (+1 forward, -1 backward, 0 non-oscillating).
    names : list of str
        Mode names (shape and number, e.g. ``conical 2``), numbered at the first speed.
    shapes : list of str
        ``cylindrical`` or ``conical`` per mode (at the first speed).
    max_real_part : ndarray, shape (n,)
        Largest real part of all closed-loop eigenvalues at each speed, 1/s.
    instability_speed_rpm : float or None
        Lowest speed at which a mode has a positive real part (refined between grid
        points); None when stable over the whole range.
    max_speed_rpm : float
        The maximum operating speed the range was built from, rpm.
    label : str
        Configuration and model variant.
    """

    speed_rpm: np.ndarray
    eigenvalues: np.ndarray
    whirl_index: np.ndarray
    names: list
    shapes: list
    max_real_part: np.ndarray
    instability_speed_rpm: float | None
    max_speed_rpm: float = DEFAULT_MAX_SPEED_RPM
    label: str = ""
    critical: list = field(default_factory=list)

    @property
    def frequency_hz(self) -> np.ndarray:
        """Damped natural frequency |Im lambda| / (2 pi) of each mode, Hz, shape (n, 8)."""
        return np.abs(self.eigenvalues.imag) / (2.0 * math.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """Damping ratio -Re lambda / |lambda| of each mode, shape (n, 8)."""
        mag = np.abs(self.eigenvalues)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(mag > 0, -self.eigenvalues.real / mag, 0.0)

    @property
    def whirl(self) -> np.ndarray:
        """``forward``, ``backward`` or ``none`` (non-oscillating) per mode, shape (n, 8)."""
        return np.array([[whirl_label(complex(v)) for v in row] for row in self.eigenvalues],
                        dtype=object)

    @property
    def stable(self) -> np.ndarray:
        """Whether every closed-loop eigenvalue has a negative real part, per speed."""
        return self.max_real_part < 0.0

    def at(self, speed_rpm: float) -> int:
        """Index of the grid speed closest to ``speed_rpm``."""
        return int(np.argmin(np.abs(self.speed_rpm - speed_rpm)))

    def modes(self) -> list[dict]:
        """Every mode at every speed: speed_rpm, mode, shape, frequency_hz, damping_ratio,
        whirl, whirl_index and eigenvalue ([re, im], 1/s)."""
        f, z, w = self.frequency_hz, self.damping_ratio, self.whirl
        out = []
        for i, s in enumerate(self.speed_rpm):
            for k, name in enumerate(self.names):
                lam = self.eigenvalues[i, k]
                out.append({"speed_rpm": float(s), "mode": name, "shape": self.shapes[k],
                            "frequency_hz": float(f[i, k]), "damping_ratio": float(z[i, k]),
                            "whirl": str(w[i, k]),
                            "whirl_index": float(self.whirl_index[i, k]),
                            "eigenvalue": [float(lam.real), float(lam.imag)]})
        return out

    def to_dict(self) -> dict:
        """JSON-ready: ``modes`` (:meth:`modes`), ``instability_speed_rpm`` (None when
        stable in range), ``critical_speeds`` (forward modes crossing the 1x line),
        the speed range and the largest real part per speed."""
        return {
            "label": self.label,
            "max_speed_rpm": float(self.max_speed_rpm),
            "speed_rpm": [float(s) for s in self.speed_rpm],
            "instability_speed_rpm": (None if self.instability_speed_rpm is None
                                      else float(self.instability_speed_rpm)),
            "max_real_part": [float(v) for v in self.max_real_part],
            "critical_speeds": list(self.critical),
            "modes": self.modes(),
        }

    def plot(self):
        """Campbell diagram (damped frequency vs speed, forward/backward marked, the 1x
        synchronous line) and damping ratio vs speed. Returns a matplotlib Figure."""
        return plot_campbell(self)


def _critical_speeds(result: CampbellResult) -> list[dict]:
    """Speeds where a forward-whirl mode's frequency meets the 1x line (linear interp.)."""
    s = result.speed_rpm
    f = result.frequency_hz
    sync = s / 60.0
    forward = result.eigenvalues.imag > 0
    out = []
    for k, name in enumerate(result.names):
        g = f[:, k] - sync
        for i in range(len(s) - 1):
            if not (forward[i, k] and forward[i + 1, k]):
                continue
            if g[i] == 0.0 or g[i] * g[i + 1] < 0.0:
                t = g[i] / (g[i] - g[i + 1]) if g[i] != g[i + 1] else 0.0
                speed = s[i] + t * (s[i + 1] - s[i])
                zeta = result.damping_ratio[i, k] + t * (
                    result.damping_ratio[i + 1, k] - result.damping_ratio[i, k])
                out.append({"mode": name, "speed_rpm": float(speed),
                            "frequency_hz": float(speed / 60.0),
                            "damping_ratio": float(zeta)})
    return sorted(out, key=lambda c: c["speed_rpm"])


def campbell_from_matrices(matrix, speeds_rpm, a: float, b: float, *,
                           max_speed_rpm: float | None = None,
                           label: str = "", bending=None) -> CampbellResult:
    """Track the modes of ``matrix(omega)`` over a speed grid.

    Parameters
    ----------
    matrix : callable
        ``matrix(omega)`` -> (m, m) closed-loop matrix at spin speed omega (rad/s), m = 16
        (or 20, 24 with extension states, see :func:`plane_rows`).
    speeds_rpm : array_like
        Increasing speeds, rpm.
    a, b : float
        Bearing distances from the centre of mass, m.
    max_speed_rpm : float, optional
        Recorded in the result (default: the top of the grid).
    label : str
    bending : tuple, optional
        A flexible rotor's (bending modes per plane, mass kg, J_r kg m^2): its modal rows
        close the matrix, and modes dominated by them are named ``bending``.

    Returns
    -------
    CampbellResult
    """
    nb = 0 if bending is None else int(bending[0])
    speeds = np.asarray(speeds_rpm, dtype=float)
    if speeds.ndim != 1 or speeds.size < 2 or np.any(np.diff(speeds) <= 0) or speeds[0] < 0:
        raise ConfigError("speeds: need at least two increasing speeds >= 0 rpm")
    to_rad = math.pi / 30.0
    n = speeds.size
    max_re = np.empty(n)
    vec_prev = None
    shapes: list = []
    for i, s in enumerate(speeds):
        l, v, w = modal_analysis(matrix(s * to_rad), a, b, nb)
        if i == 0:  # number the modes by shape, then size, forward before backward
            modes = l.size  # 8, or 10/12 with extension states
            lam = np.empty((n, modes), dtype=complex)
            index = np.empty((n, modes))
            found = [mode_shape(v[:, k], a, b, bending) for k in range(modes)]
            order = sorted(range(modes), key=lambda k: (found[k] != "cylindrical",
                                                    round(abs(l[k]), 6), -l[k].imag))
            shapes = [found[k] for k in order]
        else:
            order = _match(lam[i - 1], vec_prev, l, v)
        lam[i], vec_prev, index[i] = l[order], v[:, order], w[order]
        max_re[i] = np.max(l.real)
    counts: dict = {}
    names = []
    for sh in shapes:
        counts[sh] = counts.get(sh, 0) + 1
        names.append(f"{sh} {counts[sh]}")

    instability = None
    bad = np.flatnonzero(max_re >= 0.0)
    if bad.size:
        k = int(bad[0])
        if k == 0:
            instability = float(speeds[0])
        else:
            from scipy.optimize import brentq

            def growth(s):
                return float(np.max(modal_analysis(matrix(s * to_rad), a, b, nb)[0].real))

            instability = float(brentq(growth, speeds[k - 1], speeds[k], xtol=0.5))
    result = CampbellResult(speed_rpm=speeds, eigenvalues=lam, whirl_index=index, names=names,
                            shapes=shapes, max_real_part=max_re,
                            instability_speed_rpm=instability,
                            max_speed_rpm=(float(speeds[-1]) if max_speed_rpm is None
                                           else float(max_speed_rpm)),
                            label=label)
    result.critical = _critical_speeds(result)
    return result


def _params(config) -> np.ndarray:

    p, _, _ = pack_run(config, Scenario("initial", amplitude=0.0))
    return p


def campbell(config, *, max_speed_rpm: float | None = None,
             points: int = DEFAULT_POINTS, margin: float = SPEED_MARGIN) -> CampbellResult:
    """Campbell diagram of a configuration's closed-loop rotor.

    Parameters
    ----------
    config : MachineConfig
    max_speed_rpm : float, optional
        Maximum operating speed, rpm (default: the configuration's,
        :attr:`~ambrotor.config.MachineConfig.max_speed_rpm`: ``review.max_speed_rpm``
        or the configured ``rotor.speed_rpm``); the grid runs from 0 to ``margin`` times
        it.
    points : int
        Number of evenly spaced speeds of the grid (at least 2); the maximum and the
        configured speed are added to it.
    margin : float
        Factor on the maximum speed (default 1.2).

    Returns
    -------
    CampbellResult

    Raises
    ------
    ConfigError
        If the maximum speed is not a positive number or ``points`` is below 2.
    """
    if max_speed_rpm is None:
        max_speed_rpm = config.max_speed_rpm
    if not (isinstance(max_speed_rpm, (int, float)) and math.isfinite(max_speed_rpm)
            and max_speed_rpm > 0):
        raise ConfigError(f"max speed = {max_speed_rpm!r}: must be a positive number of rpm")
    if not (isinstance(points, (int, np.integer)) and points >= 2):
        raise ConfigError(f"points = {points!r}: need at least 2 speeds")
    if not (math.isfinite(margin) and margin >= 1.0):
        raise ConfigError(f"margin = {margin!r}: must be at least 1")
    p = _params(config)

    def matrix(omega):
        q = p.copy()
        q[P_OMEGA] = omega
        return closed_loop_matrix(q)

    speeds = np.linspace(0.0, margin * max_speed_rpm, int(points))
    # the maximum and the configured speeds on the grid, for the tables
    extra = [s for s in (float(max_speed_rpm), float(config.rotor.speed_rpm))
             if 0.0 < s < speeds[-1] and np.min(np.abs(speeds - s)) > 1e-9 * speeds[-1]]
    speeds = np.unique(np.concatenate([speeds, extra]))
    nb = int(p[P_NMODES])
    return campbell_from_matrices(matrix, speeds, float(p[P_A]), float(p[P_B]),
                                  max_speed_rpm=max_speed_rpm,
                                  label=f"{config.name}, {config.model.variant} model",
                                  bending=(nb, config.rotor.mass, config.rotor.radial_inertia)
                                  if nb else None)



def summary_rows(result: CampbellResult, speeds_rpm) -> list[dict]:
    """Per mode: frequency (Hz), damping ratio and whirl at the grid speeds nearest to
    ``speeds_rpm``."""
    rows = []
    idx = [result.at(s) for s in speeds_rpm]
    for k, name in enumerate(result.names):
        row = {"mode": name}
        for i in idx:
            row[f"{result.speed_rpm[i]:.0f}"] = {
                "frequency_hz": float(result.frequency_hz[i, k]),
                "damping_ratio": float(result.damping_ratio[i, k]),
                "whirl": whirl_label(complex(result.eigenvalues[i, k]))}
        rows.append(row)
    return rows


def report_data(config, *, max_speed_rpm: float | None = None) -> dict:
    """The Campbell part of the report: numbers and figure (the report renders them), over
    0 to 1.2 times the maximum speed (default the configuration's,
    :attr:`~ambrotor.config.MachineConfig.max_speed_rpm`).

    Returns
    -------
    dict
        ``result`` (the :class:`CampbellResult`), ``results`` (JSON-ready: the
        :meth:`CampbellResult.to_dict` summary without the per-speed mode list, plus the
        modes at 0 rpm, the configured speed and the top of the range, and the speed
        margin) and ``figures`` ({``campbell``: Figure}).
    """
    res = campbell(config, max_speed_rpm=max_speed_rpm)
    speeds = [0.0, float(config.rotor.speed_rpm), float(res.speed_rpm[-1])]
    data = res.to_dict()
    data.pop("modes")
    data["table"] = summary_rows(res, speeds)
    data["table_speeds_rpm"] = [float(res.speed_rpm[res.at(s)]) for s in speeds]
    data["speed_margin"] = float(SPEED_MARGIN)
    return {"result": res, "results": data, "figures": {"campbell": res.plot()}}
