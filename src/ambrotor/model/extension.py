"""The extension rows of the state in the compiled right-hand side: coil-2 currents (the
exact coil model, eq. 11) and derivative filters (the PID), and what the controller reads
of them and of a flexible rotor's bending. Flattened blocks of ``n`` runs, as in
:mod:`ambrotor.model.rotor`, which calls these through :func:`ambrotor.model.jit.when`.
"""

from __future__ import annotations

from .bending import bending_at, holds_bending
from .jit import JIT_INLINE, njit
from .layout import (
    P_COIL_EXACT,
    P_DERIV_RATE,
    P_FLEX_SA,
    P_FLEX_SB,
    S_EX,
    S_J1,
    S_J2,
    S_J3,
    S_J4,
    S_VEX,
    S_Z1,
    S_Z2,
    S_Z3,
    S_Z4,
)
from .sensors import sensor_displacements

__all__ = ["extension_signals", "extension_control", "coil2_states", "extension_rates"]


# --- the extension rows (coil-2 currents, derivative filters) -----------------------------
# Inlined into the lanes through model.jit.when(ext, ...), so that the 16-row kernels do
# not compile them (numba would compile the code under ``if ext:`` into those too); inlined
# rather than called, because a call per run keeps the loop over the runs from vectorising.
# Per run they blend, without branches (see rotor._axis).

@njit(**JIT_INLINE)
def extension_signals(y, p, k, n, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15):
    """Controller signals s8..s15 of run ``k`` with the extension rows: with a derivative
    filter the rates are (s - z)/tau instead of the sensors' rates; with the exact coil
    model the control currents are (i - j)/2."""
    rate = p[P_DERIV_RATE * n + k]
    f = 1.0 if rate > 0.0 else 0.0
    e = 0.5 * p[P_COIL_EXACT * n + k]
    return (s8 + f * ((s4 - y[S_Z1 * n + k]) * rate - s8),
            s9 + f * ((s5 - y[S_Z2 * n + k]) * rate - s9),
            s10 + f * ((s6 - y[S_Z3 * n + k]) * rate - s10),
            s11 + f * ((s7 - y[S_Z4 * n + k]) * rate - s11),
            s12 - e * (s12 + y[S_J1 * n + k]), s13 - e * (s13 + y[S_J2 * n + k]),
            s14 - e * (s14 + y[S_J3 * n + k]), s15 - e * (s15 + y[S_J4 * n + k]))


@njit(**JIT_INLINE)
def extension_control(y, p, k, n, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15):
    """Controller signals s4..s15 of run ``k`` with the extension rows: what the sensors
    read of a flexible rotor's bending (the integrals hold it already), then
    :func:`extension_signals`."""
    if holds_bending(y.shape[0] // n):
        bxa, bxb, bya, byb = bending_at(y, p, k, n, P_FLEX_SA, P_FLEX_SB, 0)
        s4 += bxa
        s5 += bxb
        s6 += bya
        s7 += byb
        bxa, bxb, bya, byb = bending_at(y, p, k, n, P_FLEX_SA, P_FLEX_SB, S_VEX - S_EX)
        s8 += bxa
        s9 += bxb
        s10 += bya
        s11 += byb
    s8, s9, s10, s11, s12, s13, s14, s15 = extension_signals(
        y, p, k, n, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15)
    return s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15


@njit(**JIT_INLINE)
def coil2_states(y, p, k, n):
    """(exact, j1, j2, j3, j4) of run ``k``: the exact-coil flag (1.0 or 0.0) and the
    coil-2 current deviations, A."""
    return (p[P_COIL_EXACT * n + k], y[S_J1 * n + k], y[S_J2 * n + k], y[S_J3 * n + k],
            y[S_J4 * n + k])


@njit(**JIT_INLINE)
def extension_rates(phase, y, p, meas, dy, k, n, dj1, dj2, dj3, dj4):
    """Derivatives of the extension rows of run ``k``: the coil-2 current rates, and the
    filters' z' = (s - z)/tau on what each sensor reads (0: held)."""
    dy[S_J1 * n + k] = dj1
    dy[S_J2 * n + k] = dj2
    dy[S_J3 * n + k] = dj3
    dy[S_J4 * n + k] = dj4
    rate = p[P_DERIV_RATE * n + k]
    s4, s5, s6, s7 = sensor_displacements(phase, y, p, meas, k, n)
    dy[S_Z1 * n + k] = (s4 - y[S_Z1 * n + k]) * rate
    dy[S_Z2 * n + k] = (s5 - y[S_Z2 * n + k]) * rate
    dy[S_Z3 * n + k] = (s6 - y[S_Z3 * n + k]) * rate
    dy[S_Z4 * n + k] = (s7 - y[S_Z4 * n + k]) * rate
