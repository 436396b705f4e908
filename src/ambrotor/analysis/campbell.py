"""Campbell diagram: the linearised closed-loop rotor's modes against the spin speed.

At each speed the closed-loop matrix of the compiled model (:func:`ambrotor.model.linear.
closed_loop_matrix`, centred equilibrium) is split into its whirling modes.

Complex coordinates and whirl
-----------------------------
The rotor spins about +z; x and y are the two radial axes, theta = dx/dz and phi = dy/dz.
A mode's motion of one bearing is x(t) = Re(X e^(lambda t)), y(t) = Re(Y e^(lambda t)) with
lambda = sigma + j*omega_d. The complex position z = x + j*y is

    z(t) = 1/2 (X + jY) e^(lambda t) + 1/2 (conj(X) + j conj(Y)) e^(conj(lambda) t),

a circle turning as e^(+j omega_d t) (counter-clockwise seen from +z: the sense of the spin,
*forward* whirl when omega_d > 0) plus one turning the other way. The forward and backward
contents of a mode are therefore |X + jY|^2 and |X - jY|^2 for omega_d > 0 (swapped for
omega_d < 0); :func:`whirl_index` sums them over both bearings and returns
(forward - backward) / (forward + backward), +1 for a pure forward circle, -1 backward.

The model is isotropic (the same electromagnet, sensor and gains on x and y; gyroscopic
coupling J_r theta'' = M_theta - J_a w phi', J_r phi'' = M_phi + J_a w theta'), so its
matrix commutes with a 90-degree turn about z and the 16 real states reduce to 8 complex
ones z_k = x_k + j y_k (xc + j yc, theta + j phi, their integrals and rates, and the
current pairs i1 + j i3, i2 + j i4): dz/dt = A_c z with A_c = A_xx + j A_yx. Each of the 8
eigenvalues of A_c is one mode; its eigenvector, written back in real coordinates as
(X, Y) = (c, -j c), is a pure circle, so the whirl is the sign of Im(lambda) (index +-1):
the real system's 16 eigenvalues are those of A_c and their conjugates. With the spin
removed A_c is real and every oscillating mode appears as a forward/backward pair of equal
frequency (the x and y planes' identical pairs); with spin the gyroscopic moment splits
the conical pair. A free rigid rotor (no bearing forces) keeps a precession at 0 and a
forward nutation at J_a w / J_r.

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
from ..model.kinematics import lever_displacements
from ..model.layout import (
    N_STATES,
    P_A,
    P_B,
    P_NMODES,
    P_OMEGA,
    S_I1,
    S_I2,
    S_I3,
    S_I4,
    S_PH,
    S_TH,
    S_VPH,
    S_VTH,
    S_VXC,
    S_VYC,
    S_WPH,
    S_WTH,
    S_WXC,
    S_WYC,
    S_XC,
    S_YC,
)
from ..model.linear import closed_loop_matrix
from ..sim.pack import pack_run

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

# x-plane and y-plane rows paired by the 90-degree turn about z: (xc, yc), (theta, phi),
# their integrals and rates, and the currents of the same bearing (A: i1, i3; B: i2, i4).
X_ROWS = (S_WXC, S_XC, S_VXC, S_WTH, S_TH, S_VTH, S_I1, S_I2)
Y_ROWS = (S_WYC, S_YC, S_VYC, S_WPH, S_PH, S_VPH, S_I3, S_I4)
_C_XC = X_ROWS.index(S_XC)   # rows of the complex coordinates
_C_TH = X_ROWS.index(S_TH)


def plane_rows(n_states: int, n_bending: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The x-plane and y-plane rows of a closed-loop matrix over ``n_states`` states:
    :data:`X_ROWS`, :data:`Y_ROWS`, then, for each group of four extension states (coil-2
    currents, filter states: axes xA, xB, yA, yB, see linear.closed_loop_matrix), the
    x axes paired with the y axes of the same bearing; last, for a flexible rotor with
    ``n_bending`` modes per plane, its modal coordinates and rates (eta_x with eta_y)."""
    x, y = list(X_ROWS), list(Y_ROWS)
    flex = n_states - 4 * n_bending
    for g in range(N_STATES, flex, 4):
        x += [g, g + 1]
        y += [g + 2, g + 3]
    for first in (flex, flex + 2 * n_bending):
        x += list(range(first, first + n_bending))
        y += list(range(first + n_bending, first + 2 * n_bending))
    return np.array(x), np.array(y)

_ISOTROPY_TOL = 1e-6      # relative anisotropy accepted as round-off of the Jacobian
_REAL_TOL = 1e-7          # |Im| / |lambda| below this: a non-oscillating mode


def whirl_index(vector, eigenvalue, a: float, b: float) -> float:
    """Forward/backward content of one mode from the x/y components of its mode shape.

    Parameters
    ----------
    vector : array_like, shape (16,)
        Complex eigenvector in the real state coordinates (eq. 24 order).
    eigenvalue : complex
        Its eigenvalue lambda, 1/s.
    a, b : float
        Distances of bearings A (at +z) and B (at -z) from the centre of mass, m.

    Returns
    -------
    float
        (F - B) / (F + B) in [-1, 1], F and B the squared amplitudes of the circles turning
        with and against the spin at the bearings (module docstring); 0 for a
        non-oscillating mode (Im lambda = 0) or a planar one.
    """
    v = np.asarray(vector, dtype=complex)
    omega_d = float(np.imag(eigenvalue))
    if abs(omega_d) <= _REAL_TOL * max(abs(eigenvalue), 1e-300):
        return 0.0
    forward = backward = 0.0
    xa, xb, ya, yb = lever_displacements.py_func(v[S_XC], v[S_YC], v[S_TH], v[S_PH], a, b)
    for X, Y in ((xa, ya), (xb, yb)):
        forward += abs(X + 1j * Y) ** 2
        backward += abs(X - 1j * Y) ** 2
    total = forward + backward
    if total == 0.0:
        return 0.0
    return math.copysign(1.0, omega_d) * (forward - backward) / total


def complex_coordinates(A: np.ndarray, n_bending: int = 0) -> tuple[np.ndarray, float]:
    """The m/2 x m/2 complex matrix of an isotropic m-state rotor (module docstring).

    Parameters
    ----------
    A : ndarray, shape (m, m)
        Real closed-loop matrix, 1/s (and unit ratios of the states): m = 16, or 20/24
        with extension states (:func:`plane_rows`).

    Returns
    -------
    A_c : ndarray, shape (m/2, m/2), complex
        A_xx + j A_yx in the coordinates x_k + j y_k of :data:`X_ROWS`, :data:`Y_ROWS`.
    anisotropy : float
        Largest |A_yy - A_xx| and |A_xy + A_yx| entry relative to the entry's size: 0 for
        an isotropic rotor.

    Raises
    ------
    ValueError
        If the matrix is not isotropic (the x and y planes differ beyond round-off).
    """
    A = np.asarray(A, dtype=float)
    ix, iy = plane_rows(A.shape[0], n_bending)
    Axx, Axy = A[np.ix_(ix, ix)], A[np.ix_(ix, iy)]
    Ayx, Ayy = A[np.ix_(iy, ix)], A[np.ix_(iy, iy)]
    # entry by entry, relative to the entry's own size (a 1 % stiffer x axis must show even
    # though the current-loop entries dwarf the mechanical ones); entries below 1e-9 of the
    # largest count as zero
    floor = 1e-9 * max(np.abs(A).max(), 1e-300)
    scale_d = np.maximum(np.maximum(np.abs(Axx), np.abs(Ayy)), floor)
    scale_o = np.maximum(np.maximum(np.abs(Axy), np.abs(Ayx)), floor)
    anisotropy = max(float(np.max(np.abs(Ayy - Axx) / scale_d)),
                     float(np.max(np.abs(Axy + Ayx) / scale_o)))
    if anisotropy > _ISOTROPY_TOL:
        raise ValueError(f"the rotor's linear model is not isotropic (relative anisotropy "
                         f"{anisotropy:.3g}); whirl by complex coordinates needs identical "
                         f"x and y axes")
    # the isotropic part (averaging removes the finite-difference noise of the Jacobian)
    A_c = 0.5 * (Axx + Ayy) + 0.5j * (Ayx - Axy)
    return A_c, float(anisotropy)


def _to_real(c: np.ndarray, n_bending: int = 0) -> np.ndarray:
    """Complex-coordinate vectors (m/2, k) as m-state vectors (X, Y) = (c, -j c)."""
    ix, iy = plane_rows(2 * c.shape[0], n_bending)
    v = np.zeros((2 * c.shape[0],) + c.shape[1:], dtype=complex)
    v[ix] = c
    v[iy] = -1j * c
    return v


def modal_analysis(A: np.ndarray, a: float, b: float, n_bending: int = 0):
    """Modes of one isotropic closed-loop matrix.

    Parameters
    ----------
    A : ndarray, shape (16, 16)
    a, b : float
        Bearing distances from the centre of mass, m (for the whirl index and the shape).

    Returns
    -------
    eigenvalues : ndarray, shape (8,), complex
        One eigenvalue per mode, 1/s; Im > 0 forward whirl, Im < 0 backward.
    vectors : ndarray, shape (8, 8), complex
        Unit eigenvectors in the complex coordinates (columns).
    index : ndarray, shape (8,)
        :func:`whirl_index` of each mode, computed on its 16-state eigenvector.
    """
    A_c, _ = complex_coordinates(A, n_bending)
    lam, vec = np.linalg.eig(A_c)
    vec = vec / np.linalg.norm(vec, axis=0)
    real = _to_real(vec, n_bending)
    index = np.array([whirl_index(real[:, k], lam[k], a, b) for k in range(lam.size)])
    return lam, vec, index


def mode_shape(vec: np.ndarray, a: float, b: float, bending=None) -> str:
    """``cylindrical`` when both bearings move in phase, ``conical`` in opposition;
    ``bending`` when a flexible rotor's mode has more kinetic energy in its bending
    coordinates than in the rigid-body motion (``bending``: (modes, mass, J_r))."""
    if bending is not None and bending[0] > 0:
        nb, mass, jr = bending
        first = vec.shape[0] - 2 * nb  # the modal coordinates, then their rates
        flexible = float(np.sum(np.abs(vec[first:first + nb]) ** 2))
        rigid = mass * abs(vec[_C_XC]) ** 2 + jr * abs(vec[_C_TH]) ** 2
        if flexible > rigid:
            return "bending"
    # a complex coordinate x + jy moves by the lever law of one plane: the x plane's
    xa, xb, _, _ = lever_displacements.py_func(vec[_C_XC], 0.0, vec[_C_TH], 0.0, a, b)
    return "cylindrical" if abs(xa + xb) >= abs(xa - xb) else "conical"


def _match(lam0, vec0, lam1, vec1) -> np.ndarray:
    """Order of the modes (lam1, vec1) that continues (lam0, vec0)."""
    from scipy.optimize import linear_sum_assignment

    mac = np.abs(vec0.conj().T @ vec1) ** 2  # unit vectors: modal assurance criterion
    dist = np.abs(lam0[:, None] - lam1[None, :]) / (
        np.abs(lam0)[:, None] + np.abs(lam1)[None, :] + 1e-300)
    _, cols = linear_sum_assignment((1.0 - mac) + dist)
    return cols


def whirl_label(lam: complex) -> str:
    """``forward`` (Im > 0), ``backward`` (Im < 0) or ``none`` (non-oscillating) for one
    eigenvalue of the complex-coordinate analysis."""
    if abs(lam.imag) <= _REAL_TOL * max(abs(lam), 1e-300):
        return "none"
    return "forward" if lam.imag > 0 else "backward"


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
