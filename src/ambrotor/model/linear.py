"""Linear models: the 1-DOF bearing of eqs. 13-15 and the linearised 16-state rotor.

Two routes to the rotor's linear model, kept apart on purpose so each checks the other:

* :func:`rotor_linear_analytic` assembles the matrices from kx, ki, L0 and the kinematics
  (eqs. 13-15 applied to every axis of eqs. 20-23);
* :func:`rotor_jacobians` differentiates the compiled nonlinear right-hand side
  numerically (central differences), at any equilibrium.
"""

from __future__ import annotations

import numpy as np

from .layout import (
    AXES,
    G_CUR,
    G_INT,
    G_POS,
    G_VEL,
    INTEGRAL_ROWS,
    N_KMAT,
    N_SIGNALS,
    N_STATES,
    NB_MAX,
    P_A,
    P_B,
    P_ECC,
    P_FX,
    P_FY,
    P_GAP,
    P_GX,
    P_GY,
    P_I0,
    P_JA,
    P_JR,
    P_K0,
    P_KMAT,
    P_MASS,
    P_OMEGA,
    P_R,
    P_SENSOR_A,
    P_SENSOR_B,
    P_TORQUE_SIGN,
    POSITION_ROWS,
    S_I1,
    S_VPH,
    S_VTH,
    S_WPH,
    S_WTH,
    S_WXC,
    S_WYC,
    VELOCITY_ROWS,
    active_states,
    extend_states,
    n_states,
)
from .magnet import MagnetConstants
from .rotor import closed_loop_rhs, control_voltages, plant_rhs

__all__ = [
    "bearing_plant", "augmented_bearing_plant", "rotor_linear_analytic", "rotor_jacobians",
    "closed_loop_matrix", "signal_matrix", "static_equilibrium", "static_equilibria",
]

def bearing_plant(constants: MagnetConstants, mass: float, resistance: float):
    """State-space matrices of eq. 14, states [x, v, i], input the control voltage.

    Returns
    -------
    A : ndarray, shape (3, 3)
    B : ndarray, shape (3, 1)
    """
    kx, ki, L0 = constants.kx, constants.ki, constants.L0
    A = np.array([[0.0, 1.0, 0.0],
                  [kx / mass, 0.0, -ki / mass],
                  [0.0, kx / ki, -resistance / L0]])
    B = np.array([[0.0], [0.0], [1.0 / L0]])
    return A, B


def augmented_bearing_plant(constants: MagnetConstants, mass: float, resistance: float):
    """Eq. 14 with the integral state w (w' = x) in front: states [w, x, v, i]."""
    A3, B3 = bearing_plant(constants, mass, resistance)
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1:, 1:] = A3
    B = np.vstack([[0.0], B3])
    return A, B


def _kinematics(a: float, b: float) -> np.ndarray:
    """Rows xA, xB, yA, yB as combinations of (xc, yc, theta, phi)."""
    return np.array([[1.0, 0.0, a, 0.0],
                     [1.0, 0.0, -b, 0.0],
                     [0.0, 1.0, 0.0, a],
                     [0.0, 1.0, 0.0, -b]])


def rotor_linear_analytic(p: np.ndarray):
    """Linear rotor about the centred equilibrium from kx, ki and L0 (eqs. 13-15).

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS,)
        Parameters of one run (see :func:`ambrotor.sim.pack.pack_run`).

    Returns
    -------
    A : ndarray, shape (16, 16)
        Open-loop matrix (voltages held at zero).
    B : ndarray, shape (16, 4)
        Input matrix of the four control voltages, A/(V s).
    K : ndarray, shape (4, 16)
        State feedback u = K y of the controller.
    """
    m, Jr, Ja, w = p[P_MASS], p[P_JR], p[P_JA], p[P_OMEGA]
    a, b, s = p[P_A], p[P_B], p[P_TORQUE_SIGN]
    K0, h, I0, R = p[P_K0], p[P_GAP], p[P_I0], p[P_R]
    kx, ki, L0 = 2 * K0 * I0**2 / h**3, 2 * K0 * I0 / h**2, K0 / h
    T = _kinematics(a, b)
    # generalised forces (Fx, Fy, M_theta, M_phi) from axis forces (fxA, fxB, fyA, fyB)
    G = np.diag([1.0, 1.0, s, s]) @ T.T
    inertia = np.array([m, m, Jr, Jr])
    A = np.zeros((N_STATES, N_STATES))
    for c in range(4):
        A[INTEGRAL_ROWS[c], POSITION_ROWS[c]] = 1.0
        A[POSITION_ROWS[c], VELOCITY_ROWS[c]] = 1.0
    currents = S_I1 + np.arange(4)
    for c in range(4):
        for ax in range(4):
            for q in range(4):
                A[VELOCITY_ROWS[c], POSITION_ROWS[q]] += G[c, ax] * kx * T[ax, q] / inertia[c]
            A[VELOCITY_ROWS[c], currents[ax]] += -G[c, ax] * ki / inertia[c]
    A[S_VTH, S_VPH] += -Ja * w / Jr
    A[S_VPH, S_VTH] += Ja * w / Jr
    for ax in range(4):
        A[currents[ax], currents[ax]] = -R / L0
        for q in range(4):
            A[currents[ax], VELOCITY_ROWS[q]] = (kx / ki) * T[ax, q]
    B = np.zeros((N_STATES, 4))
    B[currents, np.arange(4)] = 1.0 / L0
    gain_matrix = p[P_KMAT:P_KMAT + N_KMAT].reshape(len(AXES), N_SIGNALS)
    K = gain_matrix @ signal_matrix(p[P_SENSOR_A], p[P_SENSOR_B])
    return A, B, K


def signal_matrix(sensor_a: float, sensor_b: float) -> np.ndarray:
    """The 16 x 16 matrix taking states (eq. 24 order) to the controller's signals
    (layout.SIGNALS): local integrals, displacements and rates at the sensors (distances
    ``sensor_a``, ``sensor_b`` from the centre of mass, m), then the control currents."""
    T = _kinematics(sensor_a, sensor_b)
    S = np.zeros((N_SIGNALS, N_STATES))
    for first, rows in ((G_INT, INTEGRAL_ROWS), (G_POS, POSITION_ROWS), (G_VEL, VELOCITY_ROWS)):
        for ax in range(len(AXES)):
            for q in range(4):
                S[first + ax, rows[q]] = T[ax, q]
    for ax in range(len(AXES)):
        S[G_CUR + ax, S_I1 + ax] = 1.0
    return S


# m s, m, m/s (rad...), A; the extension rows: A (coil 2), m (filters)
_STEP = np.array([1e-9, 1e-9, 1e-7] * 4 + [1e-6] * 4 + [1e-6] * 4 + [1e-9] * 4
                 + [1e-9] * (2 * NB_MAX) + [1e-7] * (2 * NB_MAX))


def rotor_jacobians(p: np.ndarray, y_eq: np.ndarray | None = None, u_eq: np.ndarray | None = None):
    """Numerical Jacobians of the compiled rotor model by central differences.

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS,)
    y_eq : ndarray, shape (ns,), optional
        Operating point (default: centred, zero currents).
    u_eq : ndarray, shape (4,), optional
        Voltages at the operating point (default: zero).

    Returns
    -------
    A, B, K : ndarray
        d(plant)/dy (ns, ns), d(plant)/du (ns, 4) and d(controller)/dy (4, ns), over all
        the state rows of ``p`` (ns = layout.n_states(p): 16, or 24 with the extension
        rows; see :func:`closed_loop_matrix` for the active states only).
    """
    n = n_states(np.asarray(p))
    y_eq = np.zeros(n) if y_eq is None else np.asarray(y_eq, dtype=float)
    u_eq = np.zeros(4) if u_eq is None else np.asarray(u_eq, dtype=float)
    # All perturbed states in one block of 2n columns (+ 8 for the voltages).
    cols = 2 * n + 8
    Y = np.repeat(y_eq[:, None], cols, axis=1)
    U = np.repeat(u_eq[:, None], cols, axis=1)
    for j in range(n):
        Y[j, 2 * j] += _STEP[j]
        Y[j, 2 * j + 1] -= _STEP[j]
    du = 1e-3  # V
    for j in range(4):
        U[j, 2 * n + 2 * j] += du
        U[j, 2 * n + 2 * j + 1] -= du
    P = np.repeat(np.asarray(p, dtype=float)[:, None], cols, axis=1)
    F = np.empty((n, cols))
    plant_rhs(0.0, Y, U, P, F)
    V = np.empty((4, cols))
    control_voltages(Y, P, V)
    step = _STEP[:n]
    A = (F[:, 0:2 * n:2] - F[:, 1:2 * n:2]) / (2 * step)
    B = (F[:, 2 * n::2] - F[:, 2 * n + 1::2]) / (2 * du)
    K = (V[:, 0:2 * n:2] - V[:, 1:2 * n:2]) / (2 * step)
    return A, B, K


def closed_loop_matrix(p: np.ndarray, y_eq: np.ndarray | None = None,
                       jacobians=None) -> np.ndarray:
    """Closed-loop matrix A + B K of the rotor (numerical), over its active states.

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS,)
    y_eq : ndarray, shape (ns,), optional
        Operating point (default: centred, zero currents); the voltages there follow.
    jacobians : tuple, optional
        (A, B, K) of :func:`rotor_jacobians` at that point, if already computed.

    Returns
    -------
    ndarray, shape (m, m)
        Over the states of layout.active_states(p): the 16 of eq. 24 first (same indices),
        then the coil-2 currents of the exact coil model and the derivative-filter states,
        where the run has them (m = 16, 20 or 24).
    """
    if jacobians is None:
        u_eq = None
        if y_eq is not None:
            u_eq = np.empty((4, 1))
            control_voltages(np.array(y_eq, dtype=float).reshape(-1, 1),
                             np.array(p, dtype=float).reshape(-1, 1), u_eq)
            u_eq = u_eq[:, 0]
        jacobians = rotor_jacobians(p, y_eq, u_eq)
    A, B, K = jacobians
    rows = active_states(p)
    return (A + B @ K)[np.ix_(rows, rows)]


# Typical magnitudes of the states: the equilibrium solver works on scaled residuals.
# per state row: the scale that makes its rate's residual comparable (rates of positions
# and integrals in m/s and m, of velocities in m/s^2, of currents in A/s, of the filters
# in m/s; of the bending modes' coordinates, kg^0.5 m/s, and rates, kg^0.5 m/s^2)
_RESIDUAL_SCALE = np.array([1e4, 1e4, 1.0] * 4 + [1.0] * 8 + [1e4] * 4
                           + [1e4] * (2 * NB_MAX) + [1.0] * (2 * NB_MAX))


def static_equilibrium(p: np.ndarray) -> np.ndarray:
    """Closed-loop equilibrium under the constant loads and gravity of ``p``.

    The unbalance is left out (it is periodic). Solved on the compiled right-hand side
    with :func:`scipy.optimize.root` from the centred state.

    Returns
    -------
    ndarray, shape (ns,)
        The equilibrium state (ns = layout.n_states(p)).

    Raises
    ------
    ValueError
        If no equilibrium is found (the load exceeds what the bearing can hold).
    """
    from scipy.optimize import root


    P = np.array(p, dtype=float).reshape(-1, 1)
    P[P_ECC] = 0.0
    ns = n_states(P)
    dy = np.empty((ns, 1))
    u = np.empty((4, 1))
    rows = active_states(P[:, 0])
    y = np.zeros(ns)

    def residual(x):
        # solved over the active states only: the others are constant (zero rows)
        y[rows] = x
        closed_loop_rhs(0.0, y.reshape(-1, 1).copy(), P, u, dy)
        return dy[rows, 0] * _RESIDUAL_SCALE[rows]

    sol = root(residual, np.zeros(len(rows)), method="hybr", options={"xtol": 1e-13})
    # Judged by the residual: near the solution the solver may report slow progress when
    # only rounding (about 1e-17) is left.
    if not np.all(np.isfinite(sol.x)) or np.abs(residual(sol.x)).max() > 1e-8:
        raise ValueError(f"no static equilibrium found ({sol.message})")
    residual(sol.x)
    return y.copy()


def static_equilibria(p: np.ndarray) -> np.ndarray:
    """Closed-loop equilibria of many runs (columns of ``p``) under their constant loads.

    With integral action every bearing axis returns to its set-point (x = 0), where the
    differential force is exactly -ki*i; the currents that carry the load and the integral
    states that hold them then follow in closed form. Each column is checked on the compiled
    right-hand side; any column where that does not hold (no integral action, other model)
    is solved by :func:`static_equilibrium`.

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS, N)

    Returns
    -------
    ndarray, shape (ns, N)
        ns = layout.n_states(p).

    Raises
    ------
    ValueError
        If a column has no equilibrium; the message names the first such column.
    """
    p = np.ascontiguousarray(p, dtype=float)
    n = p.shape[1]
    a, b = p[P_A], p[P_B]
    sa, sb = p[P_SENSOR_A], p[P_SENSOR_B]
    ki = 2.0 * p[P_K0] * p[P_I0] / p[P_GAP] ** 2
    # integral and current gains of axis 0 (exact for the same feedback on every axis;
    # other controllers fall through to the solver below)
    K1, K4, R = p[P_KMAT], p[P_KMAT + 12], p[P_R]
    y = np.zeros((N_STATES, n))
    with np.errstate(divide="ignore", invalid="ignore"):
        for total, w_c, w_t, i_a, i_b in (
            (p[P_FX] + p[P_MASS] * p[P_GX], S_WXC, S_WTH, S_I1, S_I1 + 1),
            (p[P_FY] + p[P_MASS] * p[P_GY], S_WYC, S_WPH, S_I1 + 2, S_I1 + 3),
        ):
            cur_a = total * b / ((a + b) * ki)
            cur_b = total * a / ((a + b) * ki)
            w_a = (R - K4) * cur_a / K1
            w_b = (R - K4) * cur_b / K1
            y[i_a], y[i_b] = cur_a, cur_b
            y[w_t] = (w_a - w_b) / (sa + sb)
            y[w_c] = w_a - sa * y[w_t]
    y = extend_states(y, p)
    P = p.copy()
    P[P_ECC] = 0.0
    dy = np.empty_like(y)
    u = np.empty((4, n))
    closed_loop_rhs(0.0, np.nan_to_num(y), P, u, dy)
    residual = np.abs(dy * _RESIDUAL_SCALE[:y.shape[0], None]).max(axis=0)
    for k in np.flatnonzero(~(residual < 1e-8)):
        try:
            y[:, k] = static_equilibrium(p[:, k])
        except ValueError as err:
            raise ValueError(f"case {k}: {err}") from None
    return y


def sampled_closed_loop(p: np.ndarray, period: float, delay: bool = False) -> np.ndarray:
    """Eigenvalues (as continuous-time rates, 1/s) of the closed loop linearised at the
    centre with the controller sampled every ``period`` s and its voltage held (zero-order
    hold), with or without a computation ``delay`` of one period.

    The plant's Jacobians over the active states are discretised exactly (the matrix
    exponential of [[A, B], [0, 0]] period, giving x' = Phi x + Gamma u) and closed by the
    controller's: u = K x at once, or with the delay u_next = K x, u held meanwhile (the
    loop's state then includes the held voltages: four eigenvalues more). Each discrete
    eigenvalue mu is returned as log(mu)/period (real part: growth rate; mu = 0 gives
    -inf).
    """
    from scipy.linalg import expm

    A, B, K = rotor_jacobians(p)
    rows = active_states(p)
    A, B, K = A[np.ix_(rows, rows)], B[rows], K[:, rows]
    n = A.shape[0]
    M = np.zeros((n + B.shape[1], n + B.shape[1]))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * period)
    Phi, Gamma = E[:n, :n], E[:n, n:]
    if delay:
        m = K.shape[0]
        loop = np.block([[Phi, Gamma], [K, np.zeros((m, m))]])
    else:
        loop = Phi + Gamma @ K
    mu = np.linalg.eigvals(loop).astype(complex)
    with np.errstate(divide="ignore"):
        return np.log(mu) / period
