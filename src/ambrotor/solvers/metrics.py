"""Performance indices of a run, accumulated on the fly by the compiled integrators.

One definition serves single runs and batches: the integrators call :func:`update` after
every sample and :func:`finalize` at the end, per run, so indices never depend on whether
the time series was stored.

Definitions (q is the disturbed coordinate, r its set-point, T the run's duration):

* overshoot: (max(sign(r)*q) - |r|)/|r|, step runs only (NaN otherwise), >= 0;
* settling time: first sample time after which |q - r| stays within 2 % of |r| (step), or
  within 2 % of the peak |q| (other scenarios); NaN if it never settles or for unbalance;
* peak displacement: max |q| (m or rad);
* peak current: max |i| over the four control currents (A); with the exact coil model
  (extension rows) also over the four coil-2 current deviations |j|, the largest of the
  eight coils;
* peak power: max R*i^2 over time and the four axes (W, dissipated by one control current);
* orbit amplitude: half the peak-to-peak of x_c over the last 40 % of the run (m);
* stable: no touchdown, finite, and the largest bearing-axis deviation from its set-point
  over the last quarter of the run does not exceed 1.1 times that of the quarter before
  (plus 1 nm, below which motion is numerical noise);
* touchdown time: first sample at which a bearing-axis displacement reaches the clearance
  (NaN: none); touchdown axis: 0..3 for xA, xB, yA, yB, -1 none, 4 non-finite state.
"""

from __future__ import annotations

import numpy as np

from ..model.jit import JIT, JIT_INLINE, is_nan, njit, not_finite
from ..model.kinematics import lever_displacements
from ..model.layout import (
    A_ACTIVE,
    A_ORB_MAX,
    A_ORB_MIN,
    A_PEAK_CURRENT,
    A_PEAK_DISP,
    A_PEAK_POWER,
    A_QMAX,
    A_SETTLE,
    A_T_LAST,
    A_TOUCH_AXIS,
    A_TOUCH_T,
    A_WIN1,
    A_WIN2,
    I_ORBIT,
    I_OVERSHOOT,
    I_PEAK_CURRENT,
    I_PEAK_DISP,
    I_PEAK_POWER,
    I_SETTLE,
    I_STABLE,
    I_TOUCH_AXIS,
    I_TOUCH_T,
    INDEX_NAMES,
    N_ACC,
    N_INDICES,
    N_SPEC,
    N_STATES,
    P_A,
    P_B,
    P_CLEARANCE,
    P_COIL_EXACT,
    P_R,
    P_REF_PH,
    P_REF_TH,
    P_REF_XC,
    P_REF_YC,
    S_I1,
    S_J1,
    S_PH,
    S_TH,
    S_XC,
    S_YC,
    SP_COORD,
    SP_REF,
    SP_RUN,
    SP_SETTLE,
    SP_T_END,
)

# The rows of `spec`, `acc` and `out` are laid out in model.layout (SP_*, A_*, INDEX_NAMES);
# the integrators and the packing name them through this module.
__all__ = [
    "init_flat", "update_flat", "finalize_flat", "init", "update", "finalize", "INDEX_NAMES",
    "N_INDICES", "N_SPEC", "N_ACC", "SP_COORD", "SP_REF", "SP_T_END", "SP_SETTLE", "SP_RUN",
    "A_ACTIVE",
]
TOUCHDOWN_DIVERGED = 4
STABILITY_GROWTH = 1.1
STABILITY_FLOOR = 1e-9  # m


@njit(**JIT_INLINE)
def init_flat(acc, n):
    """Reset the accumulators ``acc`` (N_ACC*n, flattened) of a block of n runs."""
    for k in range(n):
        for j in range(N_ACC):
            acc[j * n + k] = 0.0
        acc[A_QMAX * n + k] = -np.inf
        acc[A_ORB_MAX * n + k] = -np.inf
        acc[A_ORB_MIN * n + k] = np.inf
        acc[A_TOUCH_T * n + k] = np.nan
        acc[A_TOUCH_AXIS * n + k] = -1.0
        acc[A_ACTIVE * n + k] = 1.0


@njit(**JIT_INLINE)
def update_flat(t, t_next, y, p, spec, acc, n, ext):
    """Fold the sample at time ``t`` (s) into the accumulators of every active run.

    Flattened arrays of block width ``n`` (see :mod:`ambrotor.model.rotor`). ``t_next`` is
    the time of the following sample (used for the settling time). A run whose bearing-axis
    displacement reaches its clearance, whose state is not finite, or whose duration is
    reached is marked inactive. ``ext``: y has the extension rows (N_STATES_EXT per run);
    the integrators pass it as a constant, so that the 16-row code does not even mention
    rows 16-19: the vectorised loop checks at run time that the arrays it stores to do not
    overlap the ones it reads, and with those rows in its reach, a block whose ``acc`` lay
    just after its 16-row ``y`` in memory took the scalar loop.

    Written without branches (every accumulator is stored, its old value where nothing
    changes): the loop over the runs then vectorises like the right-hand side; with
    branches it stays a scalar loop (docs/performance.md).
    """
    for k in range(n):
        was_active = acc[A_ACTIVE * n + k] != 0.0
        a = p[P_A * n + k]
        b = p[P_B * n + k]
        r = spec[SP_REF * n + k]
        t_end = spec[SP_T_END * n + k]
        xc = y[S_XC * n + k]
        yc = y[S_YC * n + k]
        th = y[S_TH * n + k]
        ph = y[S_PH * n + k]
        # the disturbed coordinate, selected rather than indexed: an indexed load would
        # keep the compiler from vectorising the loop (it cannot bound the index)
        coord = spec[SP_COORD * n + k]
        q = yc if coord == S_YC else xc
        q = th if coord == S_TH else q
        q = ph if coord == S_PH else q
        # local displacements and their deviations from the local set-points (the same
        # lever arms applied to the set-points of the centre and the tilts)
        xa, xb, ya, yb = lever_displacements(xc, yc, th, ph, a, b)
        rxa, rxb, rya, ryb = lever_displacements(
            p[P_REF_XC * n + k], p[P_REF_YC * n + k], p[P_REF_TH * n + k],
            p[P_REF_PH * n + k], a, b)
        dev = max(abs(xa - rxa), abs(xb - rxb), abs(ya - rya), abs(yb - ryb))
        i1 = y[S_I1 * n + k]
        i2 = y[(S_I1 + 1) * n + k]
        i3 = y[(S_I1 + 2) * n + k]
        i4 = y[(S_I1 + 3) * n + k]
        diverged = not_finite(xa + xb + ya + yb + q + i1 + i2 + i3 + i4)
        live = was_active and not diverged  # the indices take this sample
        acc[A_T_LAST * n + k] = t if was_active else acc[A_T_LAST * n + k]
        # touchdown: the first axis (in the order xA, xB, yA, yB) at its clearance
        clearance = p[P_CLEARANCE * n + k]
        axis = 3.0 if abs(yb) >= clearance else -1.0
        axis = 2.0 if abs(ya) >= clearance else axis
        axis = 1.0 if abs(xb) >= clearance else axis
        axis = 0.0 if abs(xa) >= clearance else axis
        axis = float(TOUCHDOWN_DIVERGED) if diverged else axis
        touched = was_active and axis >= 0.0
        acc[A_TOUCH_T * n + k] = t if touched else acc[A_TOUCH_T * n + k]
        acc[A_TOUCH_AXIS * n + k] = axis if touched else acc[A_TOUCH_AXIS * n + k]
        peak = acc[A_PEAK_DISP * n + k]
        peak = abs(q) if (live and abs(q) > peak) else peak
        acc[A_PEAK_DISP * n + k] = peak
        imax = max(abs(i1), abs(i2), abs(i3), abs(i4))
        if ext:
            # exact coil model: coil 2 has a current of its own (flat y with extension rows)
            exact = p[P_COIL_EXACT * n + k] != 0.0
            for c in range(4):
                jc = abs(y[(S_J1 + c) * n + k])
                imax = jc if (exact and jc > imax) else imax
        new_peak_current = live and imax > acc[A_PEAK_CURRENT * n + k]
        acc[A_PEAK_CURRENT * n + k] = (imax if new_peak_current
                                       else acc[A_PEAK_CURRENT * n + k])
        acc[A_PEAK_POWER * n + k] = (p[P_R * n + k] * imax * imax if new_peak_current
                                     else acc[A_PEAK_POWER * n + k])
        step = r != 0.0
        sq = q if r > 0.0 else -q
        qmax = acc[A_QMAX * n + k]
        acc[A_QMAX * n + k] = sq if (live and step and sq > qmax) else qmax
        band = 0.02 * abs(r) if step else 0.02 * peak
        acc[A_SETTLE * n + k] = (t_next if (live and abs(q - r) > band)
                                 else acc[A_SETTLE * n + k])
        in_orbit = live and t >= 0.6 * t_end
        orb_max = acc[A_ORB_MAX * n + k]
        orb_min = acc[A_ORB_MIN * n + k]
        acc[A_ORB_MAX * n + k] = xc if (in_orbit and xc > orb_max) else orb_max
        acc[A_ORB_MIN * n + k] = xc if (in_orbit and xc < orb_min) else orb_min
        last_quarter = t >= 0.75 * t_end
        third_quarter = t >= 0.5 * t_end and not last_quarter
        win2 = acc[A_WIN2 * n + k]
        win1 = acc[A_WIN1 * n + k]
        acc[A_WIN2 * n + k] = dev if (live and last_quarter and dev > win2) else win2
        acc[A_WIN1 * n + k] = dev if (live and third_quarter and dev > win1) else win1
        done = touched or (live and t_next > t_end * (1.0 + 1e-12))
        acc[A_ACTIVE * n + k] = 0.0 if done else acc[A_ACTIVE * n + k]


@njit(**JIT_INLINE)
def finalize_flat(spec, acc, out, n):
    """Turn accumulators into indices ``out`` (N_INDICES*n); see the module docstring."""
    for k in range(n):
        touch_t = acc[A_TOUCH_T * n + k]
        touched = not is_nan(touch_t)
        r = spec[SP_REF * n + k]
        t_end = spec[SP_T_END * n + k]
        t_last = acc[A_T_LAST * n + k]
        finished = t_last >= t_end * (1.0 - 1e-9)
        growing = (acc[A_WIN2 * n + k]
                   > STABILITY_GROWTH * acc[A_WIN1 * n + k] + STABILITY_FLOOR)
        out[I_STABLE * n + k] = 1.0 if (not touched and finished and not growing) else 0.0
        out[I_TOUCH_T * n + k] = touch_t
        out[I_TOUCH_AXIS * n + k] = acc[A_TOUCH_AXIS * n + k]
        out[I_OVERSHOOT * n + k] = (max(acc[A_QMAX * n + k] / abs(r) - 1.0, 0.0) if r != 0.0
                                    else np.nan)
        settled = (not touched and spec[SP_SETTLE * n + k] != 0.0
                   and acc[A_SETTLE * n + k] <= t_last)
        out[I_SETTLE * n + k] = acc[A_SETTLE * n + k] if settled else np.nan
        out[I_PEAK_DISP * n + k] = acc[A_PEAK_DISP * n + k]
        out[I_PEAK_CURRENT * n + k] = acc[A_PEAK_CURRENT * n + k]
        out[I_PEAK_POWER * n + k] = acc[A_PEAK_POWER * n + k]
        orb_max = acc[A_ORB_MAX * n + k]
        orb_min = acc[A_ORB_MIN * n + k]
        out[I_ORBIT * n + k] = (0.5 * (orb_max - orb_min)
                                if (not touched and orb_max >= orb_min) else np.nan)


@njit(**JIT)
def init(acc):
    """Reset the accumulators ``acc`` (N_ACC, M) of M runs."""
    init_flat(acc.reshape(-1), acc.shape[1])


@njit(**JIT)
def update(t, t_next, y, p, spec, acc):
    """:func:`update_flat` on (rows, M) arrays."""
    update_flat(t, t_next, y.reshape(-1), p.reshape(-1), spec.reshape(-1), acc.reshape(-1),
                y.shape[1], y.shape[0] > N_STATES)


@njit(**JIT)
def finalize(spec, acc, out):
    """:func:`finalize_flat` on (rows, M) arrays: indices into ``out`` (N_INDICES, M)."""
    finalize_flat(spec.reshape(-1), acc.reshape(-1), out.reshape(-1), acc.shape[1])
