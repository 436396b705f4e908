"""What the displacement sensors read, in the compiled right-hand side: the local
displacement at each sensor (rigid-body motion, plus a flexible rotor's bending), its
measurement error and an injected test signal d = A sin(Omega t) (ISO 14839-3's
sensitivity measurement). Flattened blocks of ``n`` runs, as in :mod:`ambrotor.model.rotor`.
"""

from __future__ import annotations

from .bending import bending_at, holds_bending
from .jit import JIT_INLINE, njit
from .kinematics import lever_displacements
from .layout import (
    P_FLEX_SA,
    P_FLEX_SB,
    P_INJ_AMP,
    P_INJ_AXIS,
    P_INJ_INV_OMEGA,
    P_INJ_OMEGA,
    P_SENSOR_A,
    P_SENSOR_B,
    S_PH,
    S_TH,
    S_XC,
    S_YC,
)

__all__ = ["injection", "sensor_displacements"]


@njit(**JIT_INLINE)
def injection(phase, p, k, n):
    """The sensor injection d = A sin(Omega t) of run ``k``: the axis masks (1.0 on the
    injected axis), d (m), its integral (m s) and its rate (m/s)."""
    inj_axis = p[P_INJ_AXIS * n + k]
    amp = p[P_INJ_AMP * n + k]
    cos_t = phase[2 * n + k]
    sin_t = phase[3 * n + k]
    d = amp * sin_t
    d_int = amp * (1.0 - cos_t) * p[P_INJ_INV_OMEGA * n + k]
    d_rate = amp * p[P_INJ_OMEGA * n + k] * cos_t
    m0 = 1.0 if inj_axis == 0.0 else 0.0
    m1 = 1.0 if inj_axis == 1.0 else 0.0
    m2 = 1.0 if inj_axis == 2.0 else 0.0
    m3 = 1.0 if inj_axis == 3.0 else 0.0
    return m0, m1, m2, m3, d, d_int, d_rate


@njit(**JIT_INLINE)
def sensor_displacements(phase, y, p, meas, k, n):
    """What the four displacement sensors of run ``k`` read (m): the local displacement at
    each sensor plus its measurement error ``meas`` and any injected test signal."""
    a = p[P_SENSOR_A * n + k]
    b = p[P_SENSOR_B * n + k]
    x_c = y[S_XC * n + k]
    x_t = y[S_TH * n + k]
    y_c = y[S_YC * n + k]
    y_p = y[S_PH * n + k]
    m0, m1, m2, m3, d, _, _ = injection(phase, p, k, n)
    xA, xB, yA, yB = lever_displacements(x_c, y_c, x_t, y_p, a, b)
    if holds_bending(y.shape[0] // n):  # a flexible rotor: the bending at the sensors
        bxa, bxb, bya, byb = bending_at(y, p, k, n, P_FLEX_SA, P_FLEX_SB, 0)
        xA += bxa
        xB += bxb
        yA += bya
        yB += byb
    return (xA + meas[k] + m0 * d, xB + meas[n + k] + m1 * d,
            yA + meas[2 * n + k] + m2 * d, yB + meas[3 * n + k] + m3 * d)
