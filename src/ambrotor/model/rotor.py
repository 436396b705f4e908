"""The rigid rotor on four electromagnet pairs: the one compiled right-hand side.

Every path of the package (single runs, batches, linearisation, tests) calls the functions of
this module. They work on a block of ``n`` independent runs at once, one column per run:
states ``y`` of shape ``(ns, n)`` (ns = 16, the states of eq. 24; 24 with the extension
rows of layout: coil-2 currents, derivative filters; 48 with a flexible rotor's bending
modes), parameters ``p`` of shape ``(N_PARAMS, n)``. The kernels
(``*_flat``) take these arrays flattened (row ``j`` of run ``k`` at ``j*n + k``) and the
block width ``n``; the physics of one run is written once, in :func:`_rhs_lane` and
:func:`_control_lane`. When the batch integrator passes a compile-time constant ``n`` the
loop over runs becomes the innermost, unit-stride loop the compiler vectorises (SIMD across
runs); a single run is the block ``n = 1``. The 2-D functions without ``_flat`` wrap the
kernels for callers that hold (rows, n) arrays.

Physics (paper eqs. 20-29 with the corrections of docs/corrections.md):

* Kinematics (eq. 23): x_A = x_c + a*theta, x_B = x_c - b*theta, y_A = y_c + a*phi,
  y_B = y_c - b*phi, with a = b = L/2 for the paper's symmetric rotor. theta and phi are the
  slopes dx/dz and dy/dz of the spin axis; the rotor spins about +z.
* Each bearing axis is the simplified electromagnet pair of eq. 12: coil 1 (gap h + x,
  current I0 + i) pulls toward -x, coil 2 (gap h - x, current I0 - i) toward +x.
* Tilt moments follow from virtual work: M_theta = a*f_A - b*f_B (the consistent sign); the
  ``paper_torque_sign`` variant multiplies them by -1 as printed in eqs. 21c/21d.
* Gyroscopic coupling (eq. 20): J_r*theta'' = M_theta - J_a*omega*phi',
  J_r*phi'' = M_phi + J_a*omega*theta'.
* Unbalance turns with the spin: m*e*omega^2*(cos(omega t), sin(omega t)) (one spin sense),
  a couple unbalance U_c*omega^2*(cos, sin) as a moment on (theta, phi).
* Controller (eq. 19, with the wiring, rate and gain signs corrected): each sensor (at its
  own distance from the centre of mass, by default the bearing's) gives the local
  integral, displacement and rate; with the four control currents they form the 16
  signals of layout.SIGNALS, and the voltages are u = KMAT @ signals. The paper's
  controller, u = K1*w + K2*x + K3*v + K4*i per axis, is the block-diagonal KMAT; LQR and
  modal designs fill it otherwise. The set-point enters the integral only (w' = x - r).
* Exact coil model (optional, eq. 11, ``model.coils = "exact"``): coil 2 of every pair
  has its own circuit, current I0 + j, driven by the bias voltage minus the control
  voltage; the controller reads the control current (i - j)/2.
* Derivative filter (optional, the PID of ``control.method = "pid"``): the controller's
  rate signals are (s - z)/tau with z' = (s - z)/tau on each sensor signal s.
* Flexible rotor (optional, ``[shaft]``, :mod:`ambrotor.model.flexible`): the bending
  modes' coordinates add to the displacements at the bearings and sensors, the bearing
  forces drive the modes, and the reduced gyroscopic matrix couples them to the tilts.
* Amplifier (optional): control voltage limited to +-u_max, control current to +-i_max,
  unipolar coils (a coil current cannot reverse), integrators of a plane held while one of
  its voltages saturates (anti-windup). Without limits the rows hold inf / -inf / 0.
"""

from __future__ import annotations

import math

import numpy as np

from .bending import bending_at, bending_rates, bending_scratch, holds_bending
from .extension import coil2_states, extension_control, extension_rates
from .jit import JIT, JIT_INLINE, JIT_SPLICE, either, layout_entries, njit, when
from .kinematics import lever_displacements
from .layout import (
    N_SIGNALS,
    P_A,
    P_ANTIWINDUP,
    P_B,
    P_COIL_EXACT,
    P_COUPLE,
    P_DERIV_RATE,
    P_ECC,
    P_FLEX_A,
    P_FLEX_B,
    P_FX,
    P_FY,
    P_GAP,
    P_GX,
    P_GY,
    P_I0,
    P_I_FLOOR,
    P_I_MAX,
    P_INJ_OMEGA,
    P_INV_JR,
    P_INV_K0,
    P_INV_MASS,
    P_JA,
    P_K0,
    P_KMAT,
    P_NMODES,
    P_OMEGA,
    P_R,
    P_REF_PH,
    P_REF_TH,
    P_REF_XC,
    P_REF_YC,
    P_SENSOR_A,
    P_SENSOR_B,
    P_TORQUE_SIGN,
    P_U_MAX,
    S_EX,
    S_EY,
    S_I1,
    S_I2,
    S_I3,
    S_I4,
    S_J1,
    S_PH,
    S_TH,
    S_VEX,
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
    has_extension_rows,
)
from .magnet import magnet_force_inv
from .sensors import injection

__all__ = [
    "control_voltages", "plant_rhs", "plant_rhs_phase", "closed_loop_rhs", "local_displacements",
    "unbalance_phase", "control_voltages_flat", "control_voltages_flat_call", "plant_rhs_flat",
    "unbalance_phase_flat", "control_voltages_per_axis_call", "per_axis_gains", "gain_structure",
    "uses_extension",
]


@njit(**JIT_INLINE)
def _axis(K0, inv_K0, h, I0, R, floor, i_max, x, v, i, j, u, exact):
    """Net force (N, toward +x) and current rates (A/s) of one electromagnet pair.

    Coil 1 carries I0 + i at gap h + x and is driven by the bias voltage plus ``u``; coil 2
    carries I0 + j at gap h - x, driven by the bias voltage minus ``u`` (the differential
    drive). ``exact`` = 1.0 (eq. 11): coil 2 has its own circuit, j a state of its own;
    0.0 (eq. 12): j = -i and its rate is returned as 0. (A float blend, not a branch: the
    loop over runs stays free of branches, which keeps it vectorised and quick to compile.)
    A unipolar coil's current stops at ``floor`` = 0 (bipolar: -inf). At the amplifier's
    current limit (|i| >= i_max) a current cannot grow further in magnitude: its rate is 0
    where it has the current's sign (the test written as ``i * di > 0``: fewer vector
    instructions than two signed comparisons).
    """
    g1 = h + x
    g2 = h - x
    inv_g1g2 = 1.0 / (g1 * g2)  # one division gives both inverse gaps
    inv_g1 = g2 * inv_g1g2
    inv_g2 = g1 * inv_g1g2
    c1 = max(I0 + i, floor)
    c2 = max(I0 + exact * j - (1.0 - exact) * i, floor)
    force = magnet_force_inv(K0, c2, inv_g2) - magnet_force_inv(K0, c1, inv_g1)
    di = g1 * inv_K0 * (u - R * i) + v * (I0 + i) * inv_g1
    held = (abs(i) >= i_max) & (i * di > 0.0)
    dj = exact * (g2 * inv_K0 * (-u - R * j) - v * (I0 + j) * inv_g2)
    held_j = (abs(j) >= i_max) & (j * dj > 0.0)
    return force, (0.0 if held else di), (0.0 if held_j else dj)


@njit(**JIT_INLINE)
def _per_axis_product(p, u, k, n, s0, s1, s2, s3, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13,
                      s14, s15):
    """The per-axis controller's voltages of run ``k`` from its 16 signals: each voltage
    reads its own axis's four (see :func:`per_axis_gains`), 16 products."""
    r = P_KMAT * n + k  # K[j, j + 4m] at P_KMAT + 17j + 4m
    u[k] = p[r] * s0 + p[r + 4 * n] * s4 + p[r + 8 * n] * s8 + p[r + 12 * n] * s12
    r += 17 * n
    u[n + k] = p[r] * s1 + p[r + 4 * n] * s5 + p[r + 8 * n] * s9 + p[r + 12 * n] * s13
    r += 17 * n
    u[2 * n + k] = (p[r] * s2 + p[r + 4 * n] * s6 + p[r + 8 * n] * s10
                    + p[r + 12 * n] * s14)
    r += 17 * n
    u[3 * n + k] = (p[r] * s3 + p[r + 4 * n] * s7 + p[r + 8 * n] * s11
                    + p[r + 12 * n] * s15)


@njit(**JIT_INLINE)
def _full_product(p, u, k, n, s0, s1, s2, s3, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13,
                  s14, s15):
    """The voltages of run ``k`` from its 16 signals through the whole gain matrix KMAT."""
    for j in range(4):
        r = (P_KMAT + N_SIGNALS * j) * n + k
        u[j * n + k] = (p[r] * s0 + p[r + n] * s1 + p[r + 2 * n] * s2 + p[r + 3 * n] * s3
                        + p[r + 4 * n] * s4 + p[r + 5 * n] * s5 + p[r + 6 * n] * s6
                        + p[r + 7 * n] * s7 + p[r + 8 * n] * s8 + p[r + 9 * n] * s9
                        + p[r + 10 * n] * s10 + p[r + 11 * n] * s11 + p[r + 12 * n] * s12
                        + p[r + 13 * n] * s13 + p[r + 14 * n] * s14 + p[r + 15 * n] * s15)


@njit(**JIT_INLINE)
def _control_lane(phase, y, p, meas, u, k, n, ext, per_axis):
    """Control voltages of run ``k`` (flattened arrays of block width ``n``).

    The controller reads, at each sensor, the local integral, displacement and rate (plus
    the measurement error ``meas`` of the displacement and any injected test signal), and
    the four control currents, and applies the gain matrix KMAT (see layout.SIGNALS).
    ``ext`` (a compile-time constant): the state has the extension rows; then a run with a
    derivative filter reads the filtered rate (s - z)/tau instead of the sensor's rate, and
    with the exact coil model the control current is (i - j)/2, half the difference of
    the two coils' currents. ``per_axis`` (a constant too): the caller knows that KMAT is
    the per-axis controller of the paper (each voltage reads its own axis's four signals;
    see :func:`per_axis_gains`), and the product skips the 48 zero gains.
    """
    a = p[P_SENSOR_A * n + k]
    b = p[P_SENSOR_B * n + k]
    w_x = y[S_WXC * n + k]
    w_t = y[S_WTH * n + k]
    x_c = y[S_XC * n + k]
    x_t = y[S_TH * n + k]
    v_x = y[S_VXC * n + k]
    v_t = y[S_VTH * n + k]
    w_y = y[S_WYC * n + k]
    w_p = y[S_WPH * n + k]
    y_c = y[S_YC * n + k]
    y_p = y[S_PH * n + k]
    v_y = y[S_VYC * n + k]
    v_p = y[S_VPH * n + k]
    # (not through sensor_displacements, which has no integrals and rates)
    m0, m1, m2, m3, d, d_int, d_rate = injection(phase, p, k, n)
    s0, s1, s2, s3 = lever_displacements(w_x, w_y, w_t, w_p, a, b)
    s0 += m0 * d_int
    s1 += m1 * d_int
    s2 += m2 * d_int
    s3 += m3 * d_int
    s4, s5, s6, s7 = lever_displacements(x_c, y_c, x_t, y_p, a, b)
    s4 = s4 + meas[k] + m0 * d
    s5 = s5 + meas[n + k] + m1 * d
    s6 = s6 + meas[2 * n + k] + m2 * d
    s7 = s7 + meas[3 * n + k] + m3 * d
    s8, s9, s10, s11 = lever_displacements(v_x, v_y, v_t, v_p, a, b)
    s8 += m0 * d_rate
    s9 += m1 * d_rate
    s10 += m2 * d_rate
    s11 += m3 * d_rate
    s12 = y[S_I1 * n + k]
    s13 = y[S_I2 * n + k]
    s14 = y[S_I3 * n + k]
    s15 = y[S_I4 * n + k]
    s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15 = when(
        ext, (s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15), extension_control,
        y, p, k, n, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15)
    either(per_axis, _per_axis_product, _full_product, p, u, k, n, s0, s1, s2, s3, s4, s5,
           s6, s7, s8, s9, s10, s11, s12, s13, s14, s15)

@njit(**JIT_INLINE)
def _rhs_lane(phase, y, u, p, meas, dy, k, n, ext, bending):
    """Derivatives of run ``k``: the physics, written once (see the module docstring).

    ``ext`` (a compile-time constant): the state has the extension rows of layout
    (coil-2 currents, derivative filters); they are used where the run's parameters ask
    for them and held constant otherwise. ``bending`` (a constant of each loop over the
    runs that inlines the lane): the rows hold a flexible rotor's bending modes; the lane
    then adds the bending to the air gaps and leaves the bearing forces for
    :func:`~ambrotor.model.bending.bending_rates`, which writes the bending rows.
    """
    inv_m = p[P_INV_MASS * n + k]
    inv_Jr = p[P_INV_JR * n + k]
    a = p[P_A * n + k]
    b = p[P_B * n + k]
    K0 = p[P_K0 * n + k]
    inv_K0 = p[P_INV_K0 * n + k]
    h = p[P_GAP * n + k]
    I0 = p[P_I0 * n + k]
    R = p[P_R * n + k]
    w = p[P_OMEGA * n + k]
    floor = p[P_I_FLOOR * n + k]
    i_max = p[P_I_MAX * n + k]
    u_max = p[P_U_MAX * n + k]
    xc = y[S_XC * n + k]
    yc = y[S_YC * n + k]
    th = y[S_TH * n + k]
    ph = y[S_PH * n + k]
    vxc = y[S_VXC * n + k]
    vyc = y[S_VYC * n + k]
    vth = y[S_VTH * n + k]
    vph = y[S_VPH * n + k]
    # the amplifier: control voltages limited to +-u_max
    u0 = u[k]
    u1 = u[n + k]
    u2 = u[2 * n + k]
    u3 = u[3 * n + k]
    exact, j1, j2, j3, j4 = when(ext, (0.0, 0.0, 0.0, 0.0, 0.0), coil2_states, y, p, k, n)
    xA, xB, yA, yB = lever_displacements(xc, yc, th, ph, a, b)
    vxA, vxB, vyA, vyB = lever_displacements(vxc, vyc, vth, vph, a, b)
    # the bearings' air gaps include the bending
    bxa, bxb, bya, byb = when(bending, (0.0, 0.0, 0.0, 0.0), bending_at, y, p, k, n, P_FLEX_A,
                              P_FLEX_B, 0)
    xA += bxa
    xB += bxb
    yA += bya
    yB += byb
    bxa, bxb, bya, byb = when(bending, (0.0, 0.0, 0.0, 0.0), bending_at, y, p, k, n, P_FLEX_A,
                              P_FLEX_B, S_VEX - S_EX)
    vxA += bxa
    vxB += bxb
    vyA += bya
    vyB += byb
    fA, diA, dj1 = _axis(K0, inv_K0, h, I0, R, floor, i_max, xA, vxA,
                         y[S_I1 * n + k], j1, min(max(u0, -u_max), u_max), exact)
    fB, diB, dj2 = _axis(K0, inv_K0, h, I0, R, floor, i_max, xB, vxB,
                         y[S_I2 * n + k], j2, min(max(u1, -u_max), u_max), exact)
    gA, di3, dj3 = _axis(K0, inv_K0, h, I0, R, floor, i_max, yA, vyA,
                         y[S_I3 * n + k], j3, min(max(u2, -u_max), u_max), exact)
    gB, di4, dj4 = _axis(K0, inv_K0, h, I0, R, floor, i_max, yB, vyB,
                         y[S_I4 * n + k], j4, min(max(u3, -u_max), u_max), exact)
    # anti-windup: a plane's integrators hold while one of its voltages saturates
    aw = p[P_ANTIWINDUP * n + k]
    hold_x = 1.0 - aw * (1.0 if (abs(u0) > u_max or abs(u1) > u_max) else 0.0)
    hold_y = 1.0 - aw * (1.0 if (abs(u2) > u_max or abs(u3) > u_max) else 0.0)
    # unbalance turning with the spin (the gyroscopic terms' sense): static e*omega^2 per unit mass,
    # couple U_c*omega^2 as a moment
    w2 = w * w
    unbalance = p[P_ECC * n + k] * w2
    couple = p[P_COUPLE * n + k] * w2
    cos_wt = phase[k]
    sin_wt = phase[n + k]
    sign = p[P_TORQUE_SIGN * n + k]
    gyro = p[P_JA * n + k] * w
    dy[S_WXC * n + k] = (xc - p[P_REF_XC * n + k]) * hold_x
    dy[S_XC * n + k] = vxc
    dy[S_VXC * n + k] = ((fA + fB + p[P_FX * n + k]) * inv_m + unbalance * cos_wt
                         + p[P_GX * n + k])
    dy[S_WYC * n + k] = (yc - p[P_REF_YC * n + k]) * hold_y
    dy[S_YC * n + k] = vyc
    dy[S_VYC * n + k] = ((gA + gB + p[P_FY * n + k]) * inv_m + unbalance * sin_wt
                         + p[P_GY * n + k])
    dy[S_WTH * n + k] = (th - p[P_REF_TH * n + k]) * hold_x
    dy[S_TH * n + k] = vth
    dy[S_VTH * n + k] = (sign * (a * fA - b * fB) + couple * cos_wt - gyro * vph) * inv_Jr
    dy[S_WPH * n + k] = (ph - p[P_REF_PH * n + k]) * hold_y
    dy[S_PH * n + k] = vph
    dy[S_VPH * n + k] = (sign * (a * gA - b * gB) + couple * sin_wt + gyro * vth) * inv_Jr
    dy[S_I1 * n + k] = diA
    dy[S_I2 * n + k] = diB
    dy[S_I3 * n + k] = di3
    dy[S_I4 * n + k] = di4
    when(ext, None, extension_rates, phase, y, p, meas, dy, k, n, dj1, dj2, dj3, dj4)
    # (the bending's own rows follow in bending_rates, see there)
    when(bending, None, bending_scratch, dy, k, n, fA, fB, gA, gB, hold_x, hold_y)


@njit(**JIT_INLINE)
def control_voltages_flat(phase, y, p, meas, u, n, ext):
    """Control voltages u (4*n) of a block of ``n`` runs from states y, params p.

    ``phase`` (4*n) holds the unbalance and injection phases (see plant_rhs_flat);
    ``meas`` (4*n) the measurement errors of the four displacement sensors, m; ``ext``
    (a compile-time constant): y has the extension rows (N_STATES_EXT*n) or not
    (N_STATES*n).
    """
    for k in range(n):
        _control_lane(phase, y, p, meas, u, k, n, ext, False)


control_voltages_flat_call = njit(**JIT)(control_voltages_flat.py_func)
""":func:`control_voltages_flat` compiled once as a function of its own (for each state
layout ``ext`` it is called with as a constant), for the call sites outside an
integrator's inner loop: inlining the controller there too would multiply the compile time
without making a run faster."""


@njit(**JIT)
def control_voltages_per_axis_call(phase, y, p, meas, u, n, ext):
    """:func:`control_voltages_flat_call` for a block whose gain matrices are all per axis
    (:func:`per_axis_gains`): 16 products per run instead of 64, the same voltages up to
    rounding (the fast-math flags let the compiler order the sums differently)."""
    for k in range(n):
        _control_lane(phase, y, p, meas, u, k, n, ext, True)


@njit(**JIT_INLINE)
def per_axis_gains(p, n):
    """True when every run of the block of ``n`` has the paper's per-axis controller:
    voltage j reads only the integral, displacement, rate and current of axis j (KMAT[j, m]
    is 0 wherever m % 4 != j)."""
    for j in range(4):
        for m in range(N_SIGNALS):
            if m % 4 != j:
                for k in range(n):
                    if p[(P_KMAT + N_SIGNALS * j + m) * n + k] != 0.0:
                        return False
    return True


def gain_structure(p, block: int) -> str:
    """The gain structure (model.jit.GAINS) of runs integrated in blocks of ``block``: the
    :func:`per_axis_gains` test, made for each block here in Python, so that an integrator
    compiles only the product its blocks use.

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS, N)
        Parameters of the runs, integrated in blocks of ``block`` runs in their order (the
        last block padded with copies of the last run, as the batch does).
    block : int
        Runs per block (1: one run at a time).

    Returns
    -------
    str
        ``"per_axis"`` when every block has per-axis gains, ``"full"`` when none has,
        ``"mixed"`` otherwise (the kernels then choose per block, at run time).
    """
    kmat = np.asarray(p)[P_KMAT:P_KMAT + 4 * N_SIGNALS].reshape(4, N_SIGNALS, -1)
    off_axis = np.arange(N_SIGNALS)[None, :] % 4 != np.arange(4)[:, None]
    per_run = ~np.any(kmat[off_axis] != 0.0, axis=0)
    n = per_run.shape[0]
    if n == 0:
        return "full"
    pad = (-n) % block
    runs = np.concatenate([per_run, np.repeat(per_run[-1:], pad)])
    per_block = runs.reshape(-1, block).all(axis=1)
    if per_block.all():
        return "per_axis"
    return "mixed" if per_block.any() else "full"


@njit(**JIT_INLINE)
def plant_rhs_flat(phase, y, u, p, meas, dy, n, ext, exponential):
    """Derivatives dy of a block of ``n`` runs for held voltages u (4*n).

    ``phase`` (4*n) holds cos(omega t), sin(omega t) (the unbalance phase) and
    cos(Omega t), sin(Omega t) (the phase of a sensor injection) of each run: the only way
    time enters the model (the integrators advance them by rotation instead of calling
    trigonometric functions at every stage). ``meas`` (4*n): the sensors' measurement
    errors (m), read by the derivative filters; ``ext``: as :func:`control_voltages_flat`.
    ``exponential``: for an integrator that solves the bending modes' own linear part
    exactly, their rows without it (:func:`~ambrotor.model.bending.bending_rates`).
    """
    if when(ext, False, holds_bending, y.shape[0] // n):  # a flexible rotor
        when(ext, None, _plant_rhs_bending, phase, y, u, p, meas, dy, n, exponential)
    else:
        for k in range(n):
            _rhs_lane(phase, y, u, p, meas, dy, k, n, ext, False)


@njit(**JIT_INLINE)
def _plant_rhs_bending(phase, y, u, p, meas, dy, n, exponential):
    """:func:`plant_rhs_flat` of a flexible rotor's block: the lanes, then the bending rows
    (:func:`~ambrotor.model.bending.bending_rates`). A flexible rotor's rows always include
    the extension rows; where no run of the block uses them (no exact coil model, no
    derivative filter) the lanes skip them, and their rates are 0, as the extension's
    blend would give."""
    if uses_extension(p, n):
        for k in range(n):
            _rhs_lane(phase, y, u, p, meas, dy, k, n, True, True)
    else:
        for k in range(n):
            _rhs_lane(phase, y, u, p, meas, dy, k, n, False, True)
        for row in range(S_J1, S_EX):  # the coil-2 currents' and filters' rows: held
            for k in range(n):
                dy[row * n + k] = 0.0
    bending_rates(phase, y, p, dy, n, exponential)


@njit(**JIT_INLINE)
def uses_extension(p, n):
    """Whether a run of the block of ``n`` uses the extension rows (the exact coil model or
    a derivative filter)."""
    used = False
    for k in range(n):
        used = used or p[P_COIL_EXACT * n + k] != 0.0 or p[P_DERIV_RATE * n + k] > 0.0
    return used


@njit(**JIT_INLINE)
def unbalance_phase_flat(t, p, phase, n):
    """Phases at time t (s) of each of ``n`` runs into ``phase`` (4*n): cos and sin of
    omega*t (spin) and of Omega*t (sensor injection)."""
    for k in range(n):
        wt = p[P_OMEGA * n + k] * t
        phase[k] = math.cos(wt)
        phase[n + k] = math.sin(wt)
        ot = p[P_INJ_OMEGA * n + k] * t
        phase[2 * n + k] = math.cos(ot)
        phase[3 * n + k] = math.sin(ot)


# The 2-D wrappers' compiled entries, one per layout (a program compiles only the one it
# uses; the layout is a constant in each, so the other's code is not even generated). They
# take one column at a time, as a block of width 1: the physics compiled for the single
# run (plant_rhs_flat, control_voltages_flat_call with n = 1) then serves them too, where
# a run-time block width compiled all of it once more (3-10 s of a report's first run).
@njit(**JIT_SPLICE)
def _control_2d(y, p, u, t, ext):
    ns = y.shape[0]
    n_params = p.shape[0]
    phase = np.empty(4)
    yk = np.empty(ns)
    pk = np.empty(n_params)
    meas = np.zeros(4)
    uk = np.empty(4)
    for k in range(y.shape[1]):
        for j in range(ns):
            yk[j] = y[j, k]
        for j in range(n_params):
            pk[j] = p[j, k]
        unbalance_phase_flat(t, pk, phase, 1)
        control_voltages_flat_call(phase, yk, pk, meas, uk, 1, ext)
        for j in range(4):
            u[j, k] = uk[j]


_control_2d_base, _control_2d_ext = layout_entries(_control_2d, globals(), "_control_2d_base",
                                                   "_control_2d_ext")


@njit(**JIT_SPLICE)
def _plant_2d(phase, y, u, p, dy, ext):
    ns = y.shape[0]
    n_params = p.shape[0]
    phk = np.empty(4)
    yk = np.empty(ns)
    uk = np.empty(4)
    pk = np.empty(n_params)
    meas = np.zeros(4)
    dk = np.empty(ns)
    for k in range(y.shape[1]):
        for j in range(4):
            phk[j] = phase[j, k]
            uk[j] = u[j, k]
        for j in range(ns):
            yk[j] = y[j, k]
        for j in range(n_params):
            pk[j] = p[j, k]
        plant_rhs_flat(phk, yk, uk, pk, meas, dk, 1, ext, False)
        for j in range(ns):
            dy[j, k] = dk[j]


_plant_2d_base, _plant_2d_ext = layout_entries(_plant_2d, globals(), "_plant_2d_base",
                                               "_plant_2d_ext")


def control_voltages(y, p, u, t=0.0):
    """State-feedback control voltages of the four axes (ideal sensors).

    Parameters
    ----------
    y : ndarray, shape (ns, M)
        States (eq. 24 order; ns = 16, or 24 with the extension rows), C-contiguous.
    p : ndarray, shape (N_PARAMS, M)
        Parameters.
    u : ndarray, shape (4, M)
        Output: control voltages of axes xA, xB, yA, yB, V.
    t : float
        Time, s (phase of a sensor injection, if any).
    """
    (_control_2d_ext if has_extension_rows(y, p) else _control_2d_base)(y, p, u, float(t))


def plant_rhs_phase(phase, y, u, p, dy):
    """Time derivative of the rotor-and-coils states for given control voltages.

    Parameters
    ----------
    phase : ndarray, shape (4, M)
        cos(omega t), sin(omega t), cos(Omega t), sin(Omega t) of each run (unbalance and
        injection phases).
    y : ndarray, shape (ns, M)
        States (ns = 16, or 24 with the extension rows).
    u : ndarray, shape (4, M)
        Control voltages of axes xA, xB, yA, yB, V (held or continuous).
    p : ndarray, shape (N_PARAMS, M)
        Parameters.
    dy : ndarray, shape (ns, M)
        Output: derivatives.
    """
    (_plant_2d_ext if has_extension_rows(y, p) else _plant_2d_base)(phase, y, u, p, dy)


def unbalance_phase(t, p, phase):
    """Unbalance and injection phases of each run into ``phase`` (4, M); t in s.
    (:func:`unbalance_phase_flat` run by Python, on whole rows: nothing to compile.)"""
    m = p.shape[1]
    flat = np.empty(4 * m)
    unbalance_phase_flat.py_func(float(t), np.ascontiguousarray(p).reshape(-1), flat, m)
    phase[...] = flat.reshape(4, m)


def plant_rhs(t, y, u, p, dy):
    """:func:`plant_rhs_phase` at time ``t`` (s): computes the unbalance phase first."""
    phase = np.empty((4, y.shape[1]))
    unbalance_phase(float(t), p, phase)
    plant_rhs_phase(phase, y, u, p, dy)


def closed_loop_rhs(t, y, p, u, dy):
    """Derivative with continuous state feedback: ``control_voltages`` then ``plant_rhs``.

    ``u`` (shape (4, M)) is scratch space that holds the voltages on return.
    """
    control_voltages(y, p, u, t)
    plant_rhs(t, y, u, p, dy)


def local_displacements(states, p, out):
    """Local displacements x_A, x_B, y_A, y_B (m) of a recorded time series.

    Parameters
    ----------
    states : ndarray, shape (n_samples, ns)
        States of one run, one row per sample.
    p : ndarray, shape (N_PARAMS,)
        Parameters of the run.
    out : ndarray, shape (n_samples, 4)
        Output.

    Notes
    -----
    The loop is compiled (:func:`_local_displacements`): with NumPy on the columns
    (tried) it took 0.1 ms for the 10 001 samples of a 1 s run against 0.02 ms, 3 % of
    the run. The count of bending modes (:func:`~ambrotor.model.bending.n_bending`) is
    read here, with :func:`~ambrotor.model.bending.holds_bending`'s Python function: no
    compilation of those two for it (0.2 s of a first run).
    """
    nb = int(p[P_NMODES]) if holds_bending.py_func(states.shape[1]) else 0
    _local_displacements(states, p, out, nb)


@njit(**JIT)
def _local_displacements(states, p, out, nb):
    """:func:`local_displacements` with ``nb`` bending modes per plane."""
    a = p[P_A]
    b = p[P_B]
    for i in range(states.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = lever_displacements(
            states[i, S_XC], states[i, S_YC], states[i, S_TH], states[i, S_PH], a, b)
        for j in range(nb):  # the bending at the bearings (flexible rotor)
            out[i, 0] += p[P_FLEX_A + j] * states[i, S_EX + j]
            out[i, 1] += p[P_FLEX_B + j] * states[i, S_EX + j]
            out[i, 2] += p[P_FLEX_A + j] * states[i, S_EY + j]
            out[i, 3] += p[P_FLEX_B + j] * states[i, S_EY + j]
