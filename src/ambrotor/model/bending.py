"""The flexible rotor's bending modes in the compiled right-hand side.

:func:`bending_at`, shared by the right-hand side, the sensors' sampling and the touchdown
test, adds sum_i phi_i(z) eta_i at the bearings or sensors over the run's kept bending
modes (layout.P_NMODES of them; none for a rigid rotor, where every sum is 0);
:func:`bending_rates` gives the modes' own rates; :func:`modal_propagators`, the exact
solution of each mode's free, damped oscillation over a step (the integrator's linear
part). Arrays are flattened blocks of ``n``
runs (row ``j`` of run ``k`` at ``j*n + k``; a single run is n = 1, k = 0).
"""

from __future__ import annotations

import cmath
import math

from .jit import JIT_INLINE, JIT_KERNEL, njit
from .layout import (
    NB_MAX,
    P_FLEX_A,
    P_FLEX_B,
    P_FLEX_C,
    P_FLEX_CM,
    P_FLEX_G,
    P_FLEX_GPH,
    P_FLEX_GTH,
    P_FLEX_K,
    P_FLEX_U,
    P_FLEX_WT,
    P_FLEX_WX,
    P_FX,
    P_FY,
    P_INV_JR,
    P_NMODES,
    P_OMEGA,
    S_EX,
    S_EY,
    S_VEX,
    S_VEY,
    S_VPH,
    S_VTH,
    S_WPH,
    S_WTH,
    S_WXC,
    S_WYC,
)

__all__ = ["bending_at", "bending_rates", "bending_scratch", "holds_bending", "kept_modes",
           "n_bending",
           "modal_propagators", "N_PROPAGATOR", "PROPAGATOR_SIZE", "ROW_E", "ROW_F", "ROW_Q",
           "ROW_R", "ROW_P1", "ROW_P2", "ROW_P3"]


@njit(**JIT_INLINE)
def holds_bending(rows):
    """Whether a run's ``rows`` state rows hold a flexible rotor's bending modes."""
    return rows > S_EX


@njit(**JIT_INLINE)
def n_bending(p, k, n, rows):
    """Bending modes per plane of run ``k``, 0 unless the state has the flexible rows."""
    if not holds_bending(rows):
        return 0
    return int(p[P_NMODES * n + k])


@njit(**JIT_INLINE)
def bending_at(y, p, k, n, shape_a, shape_b, offset):
    """Bending displacements (m) at the two planes whose mode shapes start at parameter rows
    ``shape_a`` and ``shape_b``: (x_A, x_B, y_A, y_B). ``offset`` 0 reads the modal
    coordinates, ``S_VEX - S_EX`` their rates (then the results are velocities, m/s).
    The sum runs over all NB_MAX rows (a mode the run does not keep has zero shapes): a
    loop of constant length, unrolled, which keeps the loop over the runs around it
    vectorised."""
    xa = 0.0
    xb = 0.0
    ya = 0.0
    yb = 0.0
    for i in range(NB_MAX):  # (every row: a mode the run does not keep has zero shapes)
        fa = p[(shape_a + i) * n + k]
        fb = p[(shape_b + i) * n + k]
        ex = y[(S_EX + offset + i) * n + k]
        ey = y[(S_EY + offset + i) * n + k]
        xa += fa * ex
        xb += fb * ex
        ya += fa * ey
        yb += fb * ey
    return xa, xb, ya, yb


SCRATCH_FA, SCRATCH_FB, SCRATCH_GA, SCRATCH_GB, SCRATCH_HOLD_X, SCRATCH_HOLD_Y = (
    S_EX + j for j in range(6))
"""Rows of the derivative that hold, between the lane and :func:`bending_rates`, a run's
bearing forces f_A, f_B, g_A, g_B (N) and its integrators' hold factors: the first six
bending coordinates' rate rows of the x plane, which :func:`bending_rates` writes last."""

if NB_MAX < 6:  # the scratch rows above must lie in the bending coordinates' rows
    raise ImportError(f"NB_MAX = {NB_MAX}: the bending rates need at least 6 rows")


@njit(**JIT_INLINE)
def bending_scratch(dy, k, n, fA, fB, gA, gB, hold_x, hold_y):
    """Keep run ``k``'s bearing forces and hold factors for :func:`bending_rates` (in the
    rows named by the ``SCRATCH_*`` constants)."""
    dy[SCRATCH_FA * n + k] = fA
    dy[SCRATCH_FB * n + k] = fB
    dy[SCRATCH_GA * n + k] = gA
    dy[SCRATCH_GB * n + k] = gB
    dy[SCRATCH_HOLD_X * n + k] = hold_x
    dy[SCRATCH_HOLD_Y * n + k] = hold_y


@njit(**JIT_INLINE)
def kept_modes(p, n):
    """Bending modes per plane of a block of ``n`` runs: the largest of its runs' counts
    (a run that keeps fewer has zero parameters for the others)."""
    nb = 0
    for k in range(n):
        nb = max(nb, int(p[P_NMODES * n + k]))
    return nb


@njit(**JIT_INLINE)
def bending_rates(phase, y, p, dy, n, exponential):
    """The flexible rotor's rows of a block of ``n`` runs (model.flexible), after the lane
    has written the rigid-body rows and :func:`bending_scratch`: the bending modes' rates,
    and what the bending adds to the rigid-body rows (the gyroscopic coupling of the tilts
    to the modes, the integrals of what the sensors read).

    ``exponential``: the integrator solves each mode's own linear part exactly (solvers.rk4,
    with :func:`modal_propagators`), so leave it out: the kept modes' rate rows get N =
    f - A y, A = [[0, 1], [-omega^2, -2 zeta omega]], the rates less their stiffness and
    damping terms (the coordinates' N is 0 and is not written). Computed directly rather
    than as f less A y afterwards: one pass less, and no cancellation of omega^2 eta
    against the forces.

    Passes of their own over the block's kept modes, each a loop over the runs: inside the
    lane, the bending's hundreds of distinct array rows are more than the compiler's
    run-time overlap checks can group, and the whole lane then runs scalar. The rows of
    the modes not kept (up to NB_MAX) get zero rates: their coordinates, which start at
    0, stay 0."""
    nb = kept_modes(p, n)
    # (loops of constant length NB_MAX with the modes not kept skipped, not loops to nb:
    # from a constant trip count the compiler proves that the rows of the loops over the
    # runs do not overlap, and vectorises them)
    for i in range(NB_MAX):
        if i >= nb:
            continue
        for k in range(n):
            fA = dy[SCRATCH_FA * n + k]
            fB = dy[SCRATCH_FB * n + k]
            gA = dy[SCRATCH_GA * n + k]
            gB = dy[SCRATCH_GB * n + k]
            w = p[P_OMEGA * n + k]
            ex = y[(S_EX + i) * n + k]
            ey = y[(S_EY + i) * n + k]
            vex = y[(S_VEX + i) * n + k]
            vey = y[(S_VEY + i) * n + k]
            # gyroscopic: M_x q_x'' + w S q_y' = f_x and M_y q_y'' - w S^T q_x' = f_y over
            # the planes' coordinates (theta, eta_x) and (phi, eta_y); the modes' mutual
            # terms follow below
            gth = p[(P_FLEX_GTH + i) * n + k]
            gph = p[(P_FLEX_GPH + i) * n + k]
            fa = p[(P_FLEX_A + i) * n + k]
            fb = p[(P_FLEX_B + i) * n + k]
            fc = p[(P_FLEX_CM + i) * n + k]
            k2 = p[(P_FLEX_K + i) * n + k]
            c = p[(P_FLEX_C + i) * n + k]
            u = p[(P_FLEX_U + i) * n + k] * (w * w)
            nx = (fa * fA + fb * fB + fc * p[P_FX * n + k] + u * phase[k]
                  - w * gph * y[S_VPH * n + k])
            ny = (fa * gA + fb * gB + fc * p[P_FY * n + k] + u * phase[n + k]
                  + w * gth * y[S_VTH * n + k])
            if exponential:
                dy[(S_VEX + i) * n + k] = nx
                dy[(S_VEY + i) * n + k] = ny
            else:
                dy[(S_VEX + i) * n + k] = nx - c * vex - k2 * ex
                dy[(S_VEY + i) * n + k] = ny - c * vey - k2 * ey
    for k in range(n):
        # what the modes add to the rigid-body rows, summed over every mode in registers
        # (a mode not kept has zero couplings and rows): added to a row once, not once per
        # mode, which would chain each run's sum through memory
        sth = 0.0
        sph = 0.0
        swx = 0.0
        swt = 0.0
        swy = 0.0
        swp = 0.0
        for i in range(NB_MAX):
            ex = y[(S_EX + i) * n + k]
            ey = y[(S_EY + i) * n + k]
            sth += p[(P_FLEX_GTH + i) * n + k] * y[(S_VEY + i) * n + k]
            sph += p[(P_FLEX_GPH + i) * n + k] * y[(S_VEX + i) * n + k]
            wx = p[(P_FLEX_WX + i) * n + k]
            wt = p[(P_FLEX_WT + i) * n + k]
            swx += wx * ex
            swt += wt * ex
            swy += wx * ey
            swp += wt * ey
        wj = p[P_OMEGA * n + k] * p[P_INV_JR * n + k]
        dy[S_VTH * n + k] -= wj * sth
        dy[S_VPH * n + k] += wj * sph
        hold_x = dy[SCRATCH_HOLD_X * n + k]
        hold_y = dy[SCRATCH_HOLD_Y * n + k]
        dy[S_WXC * n + k] += swx * hold_x
        dy[S_WTH * n + k] += swt * hold_x
        dy[S_WYC * n + k] += swy * hold_y
        dy[S_WPH * n + k] += swp * hold_y
    for i in range(NB_MAX):  # the modes' mutual gyroscopic terms
        if i >= nb:
            continue
        for k in range(n):
            # summed over every mode j in registers (see above)
            sx = 0.0
            sy = 0.0
            for j in range(NB_MAX):
                sx += p[(P_FLEX_G + NB_MAX * i + j) * n + k] * y[(S_VEY + j) * n + k]
                sy += p[(P_FLEX_G + NB_MAX * j + i) * n + k] * y[(S_VEX + j) * n + k]
            w = p[P_OMEGA * n + k]
            dy[(S_VEX + i) * n + k] -= w * sx
            dy[(S_VEY + i) * n + k] += w * sy
    if exponential:
        # The coordinates' N is 0 (their rate is all linear part), and the exponential
        # integrator reads only the kept modes' rate rows (solvers.rk4): the coordinate
        # rows, scratch rows among them, and the rows of the modes not kept are left as
        # they are.
        return
    for i in range(NB_MAX):
        if i < nb:
            continue
        for k in range(n):
            dy[(S_VEX + i) * n + k] = 0.0
            dy[(S_VEY + i) * n + k] = 0.0
    for i in range(NB_MAX):  # the coordinates' rates, over the scratch rows last
        for k in range(n):
            dy[(S_EX + i) * n + k] = y[(S_VEX + i) * n + k]
            dy[(S_EY + i) * n + k] = y[(S_VEY + i) * n + k]


N_PROPAGATOR = 18
"""Rows per bending mode of :func:`modal_propagators`'s output, for the mode's linear part
A = [[0, 1], [-omega^2, -2 zeta omega]] over a step h (phi_k the exponential-integrator
functions, phi_1(z) = (e^z - 1)/z, ...): the 2x2 matrices E = exp(A h) (rows 0-3) and
F = exp(A h/2) (4-7), row-major, then the second columns of Q = (h/2) phi_1(A h/2)
(8-9), R = (F - I) Q (10-11), P1 = h (phi_1 - 3 phi_2 + 4 phi_3)(A h) (12-13),
P2 = 2 h (phi_2 - 2 phi_3)(A h) (14-15) and P3 = h (4 phi_3 - phi_2)(A h) (16-17): these
multiply the modes' N = f - A y, whose coordinate row is 0 (:func:`bending_rates`), so
only their second columns matter."""

PROPAGATOR_SIZE = N_PROPAGATOR * NB_MAX
"""Rows of :func:`modal_propagators`'s output per run."""


@njit(**JIT_INLINE)
def _phi(z):
    """(exp(z), phi_1(z), phi_2(z), phi_3(z)) of a complex z: phi_k(z) = sum_j z^j/(j+k)!,
    by the series where |z| < 1 (the closed forms lose digits there), else by
    phi_1 = (e^z - 1)/z, phi_2 = (phi_1 - 1)/z, phi_3 = (phi_2 - 1/2)/z."""
    ez = cmath.exp(z)
    if abs(z) < 1.0:
        # phi_3 by its series (21 terms: the remainder is below 1e-19 of it), then
        # phi_2 = 1/2 + z phi_3 and phi_1 = 1 + z phi_2
        term = 1.0 / 6.0 + 0.0j
        p3 = term
        for j in range(1, 21):
            term = term * z / (j + 3)
            p3 += term
        p2 = 0.5 + z * p3
        p1 = 1.0 + z * p2
        return ez, p1, p2, p3
    p1 = (ez - 1.0) / z
    p2 = (p1 - 1.0) / z
    p3 = (p2 - 0.5) / z
    return ez, p1, p2, p3


@njit(**JIT_INLINE)
def _matrix(f, alpha, wd, omega2, out, at, n, column):
    """f(A) of the 2x2 A = [[0, 1], [-omega2, -2 alpha]] from f at its eigenvalue
    -alpha + i wd: f(A) = Re f I + Im f / wd (A + alpha I) (A real, f real on the real
    axis), into out[at], out[at + n], out[at + 2n], out[at + 3n] (row-major); ``column``:
    its second column only, into out[at], out[at + n]."""
    fr = f.real
    fi = f.imag / wd
    if column:
        out[at] = fi
        out[at + n] = fr - fi * alpha
        return
    out[at] = fr + fi * alpha
    out[at + n] = fi
    out[at + 2 * n] = -fi * omega2
    out[at + 3 * n] = fr - fi * alpha


ROW_E, ROW_F, ROW_Q, ROW_R, ROW_P1, ROW_P2, ROW_P3 = 0, 4, 8, 10, 12, 14, 16
"""First row of each of E, F (whole matrices) and Q, R, P1, P2, P3 (second columns) in a
mode's :data:`N_PROPAGATOR` rows (the integrator, solvers.rk4, reads them by these)."""

PROPAGATOR_ROWS = (ROW_E, ROW_F, ROW_Q, ROW_R, ROW_P1, ROW_P2, ROW_P3)
"""The same, in the order :func:`modal_propagators` computes them."""


@njit(**JIT_KERNEL)
def modal_propagators(p, h, out, n):
    """The linear part of each kept bending mode (its stiffness and modal damping) solved
    exactly over a step ``h`` (s), for the integrator (solvers.rk4) to integrate only the
    rest (bearing forces, gyroscopic coupling, unbalance) numerically: an exponential
    integrator, stable and free of numerical damping for any h omega.

    ``out`` (PROPAGATOR_SIZE * n): for mode i of run k, rows N_PROPAGATOR*i + 0..17 (see
    :data:`N_PROPAGATOR`). A mode the run does not keep gets A = 0 (E = F = I, and the
    columns of Q = h/2 I, R = 0, P1 = P3 = h/6 I, P2 = h/3 I: classical RK4); its rows,
    0 from the start, stay 0. The modal damping ratio is below 1 (the configuration's
    bound): the eigenvalues are -alpha +- i wd, wd > 0."""
    for k in range(n):
        nb = int(p[P_NMODES * n + k])
        for i in range(NB_MAX):
            at = N_PROPAGATOR * i * n + k
            if i < nb:
                omega2 = p[(P_FLEX_K + i) * n + k]
                c = p[(P_FLEX_C + i) * n + k]
                alpha = 0.5 * c
                wd = math.sqrt(max(omega2 - alpha * alpha, 1e-24 * omega2))
                z = complex(-alpha * h, wd * h)
                ez, p1, p2, p3 = _phi(z)
                ez2, q1, _, _ = _phi(0.5 * z)
                q = 0.5 * h * q1
                scalars = (ez, ez2, q, (ez2 - 1.0) * q, h * (p1 - 3.0 * p2 + 4.0 * p3),
                           2.0 * h * (p2 - 2.0 * p3), h * (4.0 * p3 - p2))
                for m in range(7):
                    _matrix(scalars[m], alpha, wd, omega2, out,
                            at + PROPAGATOR_ROWS[m] * n, n, m >= 2)
            else:
                diag = (1.0, 1.0, 0.5 * h, 0.0, h / 6.0, h / 3.0, h / 6.0)
                for m in range(2):
                    out[at + PROPAGATOR_ROWS[m] * n] = diag[m]
                    out[at + (PROPAGATOR_ROWS[m] + 1) * n] = 0.0
                    out[at + (PROPAGATOR_ROWS[m] + 2) * n] = 0.0
                    out[at + (PROPAGATOR_ROWS[m] + 3) * n] = diag[m]
                for m in range(2, 7):
                    out[at + PROPAGATOR_ROWS[m] * n] = 0.0
                    out[at + (PROPAGATOR_ROWS[m] + 1) * n] = diag[m]
