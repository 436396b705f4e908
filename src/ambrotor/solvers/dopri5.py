"""Adaptive Dormand-Prince 5(4) of one run, landing on every output sample ``k*dt``, with a
continuous or sampled controller (:func:`dopri5_run`)."""

from __future__ import annotations

import math

import numpy as np

from ..model.jit import JIT, JIT_INLINE, JIT_KERNEL, JIT_SPLICE, layout_entries, njit, not_finite
from ..model.layout import (
    N_STATES,
    N_STATES_EXT,
    P_COIL_EXACT,
    P_DERIV_RATE,
    P_NMODES,
    has_extension_rows,
)
from ..model.rotor import (
    per_axis_gains,
    unbalance_phase_flat,
)
from . import metrics
from .stages import control_block, record, stage, update_metrics
from .touchdown import past_clearance, time_to_clearance

# Dormand-Prince 5(4) tableau (Hairer, Norsett & Wanner, Solving ODEs I, table 5.2).
DOPRI5_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])


DOPRI5_A = np.array([
    [0, 0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])


DOPRI5_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])


DOPRI5_E = DOPRI5_B - np.array(
    [5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])


# Dense output of DOPRI5 (Hairer, Norsett & Wanner, Solving ODEs I, section II.6).
DOPRI5_D = np.array([-12715105075 / 11282082432, 0.0, 87487479700 / 32700410799,
                     -10690763975 / 1880347072, 701980252875 / 199316789632,
                     -1453857185 / 822651844, 69997945 / 29380423])


DOPRI5_WORK_EXTRA = 12
"""Length of the DOPRI5 work array (besides the stage derivatives K) beyond 3 states."""


DOPRI5_H_STUCK = 1e-10
"""s: a DOPRI5 step this short that still fails is stuck (at the singular gap)."""


@njit(**JIT_INLINE)
def _dopri5_core(y, p, spec, acc, n_samples, dt, sampled, rtol, atol, rec_y, rec_u, stats,
                 K, work, ext):
    """Adaptive Dormand-Prince 5(4) of one run on flattened arrays (see dopri5_run).

    One inlined copy of the right-hand side serves the seven stages; the first stage is
    evaluated in the same loop when it cannot be taken from the last one (the start, and a
    sample instant of a sampled controller, where the held voltage changes). ``ext``: the
    state layout, a constant (see :func:`_rk4_step`).
    """
    n_states = y.shape[0]
    # K (7, n_states): the stage derivatives; work (see dopri5_work): stage, new and output
    # states, phases, voltages, measurement errors
    ytmp = work[:n_states]
    ynew = work[n_states:2 * n_states]
    yout = work[2 * n_states:3 * n_states]
    phase = work[3 * n_states:3 * n_states + 4]
    u = work[3 * n_states + 4:3 * n_states + 8]
    meas = work[3 * n_states + 8:3 * n_states + 12]
    for j in range(4):
        u[j] = 0.0
        meas[j] = 0.0
    # The error norm averages over the rows this run uses: extension rows it does not use
    # stay constant (no error), and counting them would loosen its tolerance by the share
    # they have, making its steps depend on the layout its batch neighbours need. (The rule
    # of layout.active_states, counted here: that function builds a list, which a kernel
    # without the numba runtime cannot.)
    n_used = N_STATES
    if ext:
        n_used += (4 if p[P_COIL_EXACT] != 0.0 else 0) + (4 if p[P_DERIV_RATE] > 0.0 else 0)
        if n_states > N_STATES_EXT:  # a flexible rotor: its kept modes' four rows each
            n_used += 4 * int(p[P_NMODES])
    metrics.init_flat(acc, 1)
    per_axis = per_axis_gains(p, 1)
    unbalance_phase_flat(0.0, p, phase, 1)
    control_block(per_axis, phase, y, p, meas, u, 1, ext)
    update_metrics(0.0, dt, y, p, spec, acc, 1, ext)
    record(0, y, u, p, rec_y, rec_u, 1)
    t_end = n_samples * dt
    t = 0.0
    h = min(dt, 1e-4)
    accepted = 0
    rejected = 0
    evals = 0
    first_stage = 0  # 0: K[0] must be evaluated; 1: K[0] is the last stage of the step before
    n_out = 1  # next output sample index
    while n_out <= n_samples and acc[metrics.A_ACTIVE] != 0.0:
        t_limit = n_out * dt if sampled else t_end
        h = min(h, t_limit - t)
        for s in range(first_stage, 7):
            for j in range(n_states):
                acc_s = y[j]
                for r in range(s):
                    acc_s += h * DOPRI5_A[s, r] * K[r, j]
                ytmp[j] = acc_s
            unbalance_phase_flat(t + DOPRI5_C[s] * h, p, phase, 1)
            stage(phase, ytmp, p, meas, u, sampled, per_axis, K[s], 1, ext, False)
        evals += 7 - first_stage
        first_stage = 1
        err = 0.0
        for j in range(n_states):
            inc = 0.0
            e = 0.0
            for s in range(7):
                inc += DOPRI5_B[s] * K[s, j]
                e += DOPRI5_E[s] * K[s, j]
            ynew[j] = y[j] + h * inc
            scale = atol + rtol * max(abs(y[j]), abs(ynew[j]))
            err += (h * e / scale) ** 2
        err = math.sqrt(err / n_used)
        # A step that ends (finite) past a clearance holds the touchdown: accuracy after it
        # does not matter, and at the singular gap the error estimate overflows, so that the
        # error control would shrink the step for ever.
        total = 0.0
        for j in range(n_states):
            total += ynew[j]
        final = past_clearance(ynew, p) and not not_finite(total)
        if not final and (not_finite(err) or err > 1.0) and h < DOPRI5_H_STUCK:
            # The error control is stuck against the singular gap (how close it gets
            # depends on round-off): finish the approach to the clearance with one explicit
            # Euler step along the current derivative, if the rotor is heading there.
            hc = time_to_clearance(y, K[0], p)
            if hc < dt:
                for j in range(n_states):
                    ynew[j] = y[j] + hc * K[0, j]
                final = True
        if not final and not_finite(err) and h > 1e-12:
            rejected += 1
            h *= 0.2
            continue
        if not final and err > 1.0 and h > 1e-12:
            rejected += 1
            h *= max(0.2, 0.9 * err ** -0.2)
            continue
        final = final or not_finite(err)
        if final:
            # Touchdown, or divergence even at a tiny step: the next output sample gets the
            # state at the end of the step (below), which the metrics report.
            t_new = n_out * dt
        else:
            accepted += 1
            t_new = t + h
        # Output samples inside (t, t_new]: the dense output of the accepted step.
        crossed = False
        while n_out <= n_samples and n_out * dt <= t_new * (1.0 + 1e-13):
            if final:
                for j in range(n_states):
                    yout[j] = ynew[j]
            else:
                theta = (n_out * dt - t) / h
                th1 = 1.0 - theta
                for j in range(n_states):
                    ydiff = ynew[j] - y[j]
                    bspl = h * K[0, j] - ydiff
                    r5 = 0.0
                    for s in range(7):
                        r5 += DOPRI5_D[s] * K[s, j]
                    r4 = ydiff - h * K[6, j] - bspl
                    yout[j] = y[j] + theta * (ydiff + th1 * (bspl + theta * (r4 + th1 * h * r5)))
            if not sampled and _recorded(rec_y, n_out):
                unbalance_phase_flat(n_out * dt, p, phase, 1)
                control_block(per_axis, phase, yout, p, meas, u, 1, ext)
            update_metrics(n_out * dt, (n_out + 1) * dt, yout, p, spec, acc, 1, ext)
            record(n_out, yout, u, p, rec_y, rec_u, 1)
            n_out += 1
            crossed = True
            if final:
                break
        if final:
            break
        for j in range(n_states):
            y[j] = ynew[j]
            K[0, j] = K[6, j]  # first same as last
        t = t_new
        if sampled and crossed:
            # A sample instant: the controller reads the state; stage 1 is evaluated anew.
            unbalance_phase_flat(t, p, phase, 1)
            control_block(per_axis, phase, y, p, meas, u, 1, ext)
            first_stage = 0
        factor = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
        h *= factor
    stats[0] = accepted
    stats[1] = rejected
    stats[2] = evals


@njit(**JIT_INLINE)
def _recorded(rec_y, i):
    """Whether sample ``i`` is recorded."""
    return i < rec_y.shape[0]


def dopri5_run(y, p, spec, n_samples, dt, sampled, rtol, atol, acc, rec_y, rec_u, stats):
    """Integrate one run (M = 1) with adaptive Dormand-Prince 5(4).

    Continuous control: steps are chosen by the error control alone and the output samples
    ``k*dt`` (metrics, recording) are read from the 4th-order dense output. Sampled control:
    steps land on every sample instant, where the held voltage changes. Arguments as
    :func:`rk4_block` (arrays of shape (rows, 1)), plus ``rtol``, ``atol`` (tolerances,
    relative and in state units) and ``stats`` (output: accepted steps, rejected steps,
    right-hand-side evaluations). A step is accepted when the root mean square, over the
    rows the run uses (layout.active_states), of each row's error estimate divided by
    ``atol + rtol * |y|`` is at most 1.
    """
    entry = _dopri5_2d_ext if has_extension_rows(y, p) else _dopri5_2d_base
    entry(y, p, spec, n_samples, dt, sampled, rtol, atol, acc, rec_y, rec_u, stats)


@njit(**JIT_SPLICE)
def _dopri5_2d(y, p, spec, n_samples, dt, sampled, rtol, atol, acc, rec_y, rec_u, stats, ext):
    """:func:`dopri5_run` for the state layout ``ext`` (a constant)."""
    K, work = dopri5_work(y.shape[0])
    dopri5_kernel(y.reshape(-1), p.reshape(-1), spec.reshape(-1), acc.reshape(-1), n_samples,
                   dt, sampled, rtol, atol, rec_y, rec_u, stats, K, work, ext)


_dopri5_2d_base, _dopri5_2d_ext = layout_entries(_dopri5_2d, globals(), "_dopri5_2d_base",
                                                 "_dopri5_2d_ext")


@njit(**JIT)
def dopri5_work(ns):
    """Work arrays of :func:`_dopri5_core` for one run of ``ns`` states: the stage
    derivatives K (7, ns), and the stage, new and output states (ns each) followed by the
    phases, voltages and measurement errors (DOPRI5_WORK_EXTRA)."""
    return np.empty((7, ns)), np.empty(3 * ns + DOPRI5_WORK_EXTRA)


@njit(**JIT_KERNEL)
def dopri5_kernel(y, p, spec, acc, n_samples, dt, sampled, rtol, atol, rec_y, rec_u, stats,
                   K, work, ext):
    """:func:`_dopri5_core` without reference counting (see model.jit)."""
    _dopri5_core(y, p, spec, acc, n_samples, dt, sampled, rtol, atol, rec_y, rec_u, stats,
                 K, work, ext)
