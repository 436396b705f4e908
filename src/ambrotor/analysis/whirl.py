"""Modes of one isotropic closed-loop matrix: complex coordinates, whirl and mode shape.

The Campbell diagram (:mod:`ambrotor.analysis.campbell`, over speed) and the closed-loop
modes at one speed (:mod:`ambrotor.analysis.modes`) split the closed-loop matrix of the
compiled model (:func:`ambrotor.model.linear.closed_loop_matrix`) into its whirling modes
here.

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
"""

from __future__ import annotations

import math

import numpy as np

from ..model.kinematics import lever_displacements
from ..model.layout import (
    N_STATES,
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

__all__ = [
    "X_ROWS", "Y_ROWS", "plane_rows", "complex_coordinates", "modal_analysis", "mode_shape",
    "whirl_index", "whirl_label",
]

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


def whirl_label(lam: complex) -> str:
    """``forward`` (Im > 0), ``backward`` (Im < 0) or ``none`` (non-oscillating) for one
    eigenvalue of the complex-coordinate analysis."""
    if abs(lam.imag) <= _REAL_TOL * max(abs(lam), 1e-300):
        return "none"
    return "forward" if lam.imag > 0 else "backward"
