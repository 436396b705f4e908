"""Classical Runge-Kutta (RK4) of the rotor model with a fixed step ``dt`` split into
``substeps``: one run at a time (:func:`rk4_block`, compiled for a block width of one) or,
for the batch, a block of :data:`~ambrotor.solvers.stages.BLOCK` runs in lock-step
(:func:`rk4_block_kernel`). The controller is continuous (voltages at every stage) or
sampled (computed at each multiple of ``dt`` and held, a zero-order hold, with the sensor
errors of :mod:`ambrotor.solvers.hardware`).

A flexible rotor's bending modes are integrated by an exponential integrator with the same
four evaluations of the one right-hand side (ETDRK4, Cox and Matthews 2002): each mode's
own linear part, its stiffness and modal damping (A = [[0, 1], [-omega^2, -2 zeta omega]]),
is solved exactly over the step (:func:`~ambrotor.model.bending.modal_propagators`), and
the rest of its right-hand side, N = f - A y (bearing forces, gyroscopic coupling,
unbalance), is integrated at fourth order; an equilibrium stays one exactly. The rows of
the rigid body, coils and controller keep classical RK4 (A = 0 there, where the two
coincide). A bending mode far above the sampling rate is then neither unstable nor
numerically damped by the step, where classical RK4 needs h omega < 2.8 to stay stable and
damps a free oscillation by about (h omega)^6 / 144 per step."""

from __future__ import annotations

import threading

import numpy as np

from ..model.bending import (
    N_PROPAGATOR,
    PROPAGATOR_SIZE,
    ROW_E,
    ROW_F,
    ROW_P1,
    ROW_P2,
    ROW_P3,
    ROW_Q,
    ROW_R,
    holds_bending,
    kept_modes,
    modal_propagators,
)
from ..model.jit import JIT_INLINE, JIT_KERNEL, JIT_SPLICE, layout_control_entries, njit, when
from ..model.layout import (
    NB_MAX,
    S_EX,
    S_EY,
    S_J1,
    S_VEX,
    S_VEY,
    has_extension_rows,
)
from ..model.rotor import (
    gain_structure,
    per_axis_gains,
    unbalance_phase_flat,
    uses_extension,
)
from . import metrics
from .hardware import C_DELAY, C_LSB, C_NOISE, measure
from .stages import (
    BLOCK,
    PHASE_RESYNC,
    any_active,
    control_block,
    control_block_inline,
    empty_aligned,
    record,
    rotate_phases,
    stage_inline,
    update_metrics,
)


@njit(**JIT_KERNEL)
def _rk4_step(y, p, meas, u, sampled, per_axis, h, ph, rot, phs, kst, incr, ytmp, frozen, lin,
              n, ext):
    """One RK4 step of length ``h`` of a block of ``n`` runs, in place: the physics
    (:func:`stage`, inlined once in the loop over the four stages) compiled as a function
    of its own, called once per step. The kernels pass ``n`` as a constant (1 or BLOCK), so
    numba compiles one copy per block width: the n = 1 copy is straight-line code, much
    quicker than a loop over a run-time n. ``ext`` (a constant
    too, so that each state layout gets its own compiled copy): the states have the
    extension rows (N_STATES_EXT per run, or N_STATES_FLEX with a flexible rotor's
    bending modes) or not (N_STATES); the row count is the work arrays'. ``ph`` (12n)
    holds the phases
    at the start, middle and end of the step; the start's are given, the others follow by
    the rotation ``rot`` and the end's become the next start's. Runs whose ``frozen`` flag
    is 0 keep their state. ``per_axis``: every run of the block has per-axis gains (see
    :func:`stage`). ``lin``: the bending modes' propagators over ``h``
    (:func:`~ambrotor.model.bending.modal_propagators`) and their scratch rows, used where
    the rows include them (the exponential integrator of those rows, module docstring)."""
    size = kst.shape[0]  # ns * n: the work arrays hold the block's rows (16, 24 or 48)
    ns = size // n
    # the rows hold bending modes (exponential integrator); the bending passes go through
    # model.jit.when, so that the kernels without the extension rows do not compile them
    bending = when(ext, False, holds_bending, ns)
    nb = when(ext, 0, kept_modes, p, n)
    # the rows of classical RK4: a flexible rotor's rigid-body, coil and controller rows,
    # less the extension rows where no run uses them (held: rates 0, see
    # model.rotor._plant_rhs_bending), or all
    rows = size
    if bending:
        rows = (S_EX if uses_extension(p, n) else S_J1) * n
    ph1 = ph[:4 * n]
    ph2 = ph[4 * n:8 * n]
    ph3 = ph[8 * n:]
    rotate_phases(ph1, rot, ph2, n)
    rotate_phases(ph2, rot, ph3, n)
    for stage in range(4):
        # One pass over the previous stage's derivative both forms this stage's state and
        # adds it to the increment (two passes cost measurably more); stage 1 reads y.
        if stage > 0:
            c = RK4_NODE[stage] * h
            w = RK4_WEIGHT[stage - 1] * h
            for j in range(rows):
                # (k read once: the compiler cannot tell that the store to ytmp leaves
                # kst unchanged, and would load it again)
                k = kst[j]
                ytmp[j] = y[j] + c * k
                incr[j] = incr[j] + w * k if stage > 1 else w * k
            when(ext, None, _modal_stage_if, bending, stage, y, kst, ytmp, incr, lin, n, nb)
        # phases of the stage: rows of ph (start, half and end of the step)
        row = 4 * n * (0 if stage == 0 else (1 if stage < 3 else 2))
        for j in range(4 * n):
            phs[j] = ph[row + j]
        # (the bending rows' derivative without the modes' linear part: exponential)
        stage_inline(phs, y if stage == 0 else ytmp, p, meas, u, sampled, per_axis, kst, n,
                      ext, bending)
    w = RK4_WEIGHT[3] * h
    when(ext, None, _modal_update_if, bending, y, kst, incr, lin, frozen, n, nb)
    # Runs frozen (finished or touched down) keep their state; while none is, the update
    # needs no per-run choice.
    all_active = True
    for k in range(n):
        all_active = all_active and frozen[k] != 0.0
    if all_active:
        for j in range(rows):
            y[j] = y[j] + (incr[j] + w * kst[j])
    else:
        for j in range(rows // n):
            for k in range(n):
                m = j * n + k
                y[m] = y[m] + (incr[m] + w * kst[m]) if frozen[k] != 0.0 else y[m]
    for j in range(4 * n):
        ph1[j] = ph3[j]


# The bending rows' passes are inlined into the step: they are reached through
# model.jit.when on the layout, so the kernels without the extension rows do not compile
# them at all. (As calls of their own, once per stage, they cost a single run 6 % and
# the batch 2 %: A/B, one thread, the L75-like example, 2026-12-22.)

@njit(**JIT_INLINE)
def _mode_rows(i, plane, n):
    """Offsets of the coordinate and rate rows of bending mode ``i`` in ``plane`` (0: x)."""
    if plane == 0:
        return (S_EX + i) * n, (S_VEX + i) * n
    return (S_EY + i) * n, (S_VEY + i) * n


@njit(**JIT_INLINE)
def _mat(lin, at, n, k, xe, xv):
    """The 2x2 matrix of ``lin`` at rows at..at+3 (run ``k``) times (xe, xv)."""
    return (lin[at + k] * xe + lin[at + n + k] * xv,
            lin[at + 2 * n + k] * xe + lin[at + 3 * n + k] * xv)


@njit(**JIT_INLINE)
def _col(lin, at, n, k, xv):
    """The column of ``lin`` at rows at, at+1 (run ``k``) times xv: a propagator times
    N = (0, xv) (see :data:`~ambrotor.model.bending.N_PROPAGATOR`)."""
    return lin[at + k] * xv, lin[at + n + k] * xv


@njit(**JIT_INLINE)
def _stage_plane(stage, y, kst, ytmp, incr, lin, n, k, r, e, v, g):
    """One plane of :func:`_modal_stage` for run ``k``: the mode's propagators at row
    ``r``, its coordinate and rate rows ``e``, ``v``, its scratch rows of g at ``g``."""
    nv = kst[v + k]
    if stage == 3:
        ee, ev = _mat(lin, r + ROW_E * n, n, k, y[e + k], y[v + k])
        qe, qv = _col(lin, r + ROW_Q * n, n, k, nv)
        ytmp[e + k] = ee + lin[g + k] + 2.0 * qe
        ytmp[v + k] = ev + lin[g + n + k] + 2.0 * qv
    else:
        fe, fv = _mat(lin, r + ROW_F * n, n, k, y[e + k], y[v + k])
        qe, qv = _col(lin, r + ROW_Q * n, n, k, nv)
        ytmp[e + k] = fe + qe
        ytmp[v + k] = fv + qv
    if stage == 1:
        ie, iv = _col(lin, r + ROW_P1 * n, n, k, nv)
        incr[e + k] = ie
        incr[v + k] = iv
        ge, gv = _col(lin, r + ROW_R * n, n, k, nv)
        lin[g + k] = ge
        lin[g + n + k] = gv
    else:
        ie, iv = _col(lin, r + ROW_P2 * n, n, k, nv)
        incr[e + k] += ie
        incr[v + k] += iv


@njit(**JIT_INLINE)
def _modal_stage(stage, y, kst, ytmp, incr, lin, n, nb):
    """The bending rows of the next stage's state and of the increment (ETDRK4 of Cox and
    Matthews; E, F, Q, R, P1, P2 of :func:`~ambrotor.model.bending.modal_propagators`,
    N_n, N_a, N_b the stages' ``kst``, whose coordinate rows are 0): stage 1:
    a = F y + Q N_n, incr = P1 N_n (and g = R N_n kept); stage 2: b = F y + Q N_a,
    incr += P2 N_a; stage 3: c = E y + g + 2 Q N_b (= F a + Q (2 N_b - N_n)),
    incr += P2 N_b. One loop over the runs per mode, both planes in it."""
    for i in range(NB_MAX):  # (constant length: see bending.bending_rates)
        if i >= nb:
            continue
        r = N_PROPAGATOR * i * n
        ex, vx = _mode_rows(i, 0, n)
        ey, vy = _mode_rows(i, 1, n)
        gx = (PROPAGATOR_SIZE + 4 * i) * n  # the scratch rows of g
        gy = gx + 2 * n
        # (a loop per stage: the stage a constant in each, no choice inside the loop)
        if stage == 1:
            for k in range(n):
                _stage_plane(1, y, kst, ytmp, incr, lin, n, k, r, ex, vx, gx)
                _stage_plane(1, y, kst, ytmp, incr, lin, n, k, r, ey, vy, gy)
        elif stage == 2:
            for k in range(n):
                _stage_plane(2, y, kst, ytmp, incr, lin, n, k, r, ex, vx, gx)
                _stage_plane(2, y, kst, ytmp, incr, lin, n, k, r, ey, vy, gy)
        else:
            for k in range(n):
                _stage_plane(3, y, kst, ytmp, incr, lin, n, k, r, ex, vx, gx)
                _stage_plane(3, y, kst, ytmp, incr, lin, n, k, r, ey, vy, gy)


@njit(**JIT_INLINE)
def _modal_update(y, kst, incr, lin, frozen, n, nb):
    """The bending rows at the end of the step: E y + incr + P3 N_c, for the runs not
    frozen."""
    for i in range(NB_MAX):  # (constant length: see bending.bending_rates)
        if i >= nb:
            continue
        r = N_PROPAGATOR * i * n
        for plane in range(2):
            e, v = _mode_rows(i, plane, n)
            for k in range(n):
                ye = y[e + k]
                yv = y[v + k]
                ee, ev = _mat(lin, r + ROW_E * n, n, k, ye, yv)
                pe, pv = _col(lin, r + ROW_P3 * n, n, k, kst[v + k])
                active = frozen[k] != 0.0
                y[e + k] = ee + incr[e + k] + pe if active else ye
                y[v + k] = ev + incr[v + k] + pv if active else yv


@njit(**JIT_INLINE)
def _modal_stage_if(bending, stage, y, kst, ytmp, incr, lin, n, nb):
    if bending:
        _modal_stage(stage, y, kst, ytmp, incr, lin, n, nb)


@njit(**JIT_INLINE)
def _modal_update_if(bending, y, kst, incr, lin, frozen, n, nb):
    if bending:
        _modal_update(y, kst, incr, lin, frozen, n, nb)


_rk4_step_inline = njit(**{**JIT_KERNEL, "inline": "always"})(_rk4_step.py_func)
""":func:`_rk4_step` inlined (into the single-run kernel)."""


MODAL_WORK = PROPAGATOR_SIZE + 4 * NB_MAX
"""Rows per run of the bending modes' work array: their propagators, then g = R N_n of
each mode and plane (see :func:`_modal_stage`)."""


RK4_NODE = (0.0, 0.5, 0.5, 1.0)
"""Fraction of the step at which each RK4 stage is evaluated."""


RK4_WEIGHT = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


@njit(**JIT_INLINE)
def _propagators_if_bending(p, h, lin, ns, n):
    """The bending modes' propagators over a step ``h`` where the ``ns`` rows hold them."""
    if holds_bending(ns):
        modal_propagators(p, h, lin, n)


@njit(**JIT_INLINE)
def _sample(sample_control, measuring, delayed, per_axis, ph1, y, p, spec, ctl, i, meas, u,
            u_next, n, ext):
    """The sampled controller at sample ``i`` (see :func:`_rk4_core`): it reads the sensors
    once per period and holds its output (one period later with a computation delay)."""
    if measuring:
        measure(y, p, spec, ctl, i, meas, n)
    if delayed:
        for j in range(4 * n):
            u[j] = u_next[j]
    # (without a delay straight into the held voltages: no copy)
    sample_control(per_axis, ph1, y, p, meas, u_next if delayed else u, n, ext)


@njit(**JIT_SPLICE)
def _rk4_core(step_fn, sample_control, y, p, spec, acc, n, n_samples, dt, substeps, sampled,
              ctl, rec_y, rec_u, work, ext, mixed, per_axis):
    """Fixed-step RK4 of a block of ``n`` runs on flattened arrays (see rk4_block).

    The sample loop around ``step_fn`` (one RK4 step, the physics): the sampled
    controller, sensor errors, metrics and recording once per sample. Inlined into the
    single-run and block kernels, which pass the step and the sampled controller
    (``sample_control``, the voltages computed once per sample): the block kernel calls
    :func:`_rk4_step`, compiled on its own, and :func:`control_block`, which calls the
    controller's compiled products; the single run inlines its step
    (:data:`_rk4_step_inline`) and the per-axis product of its sampled controller
    (:func:`control_block_inline`; the full product, the first sample and recording still call
    the compiled ones), because at n = 1 a call itself, about 80 words of arguments
    per step and 40 per sample, is a noticeable share of the run (the block kernel's
    compilation and speed are not affected). ``ext``: the state layout, a constant (see
    :func:`_rk4_step`).
    """
    h = dt / substeps
    # work (see rk4_work): separate arrays, so that the compiler can tell them apart and
    # vectorise the loops over the runs (views of one array defeat its alias analysis)
    kst, incr, ytmp, u, u_next, meas, ph, phs, rot, frozen, lin = work
    when(ext, None, _propagators_if_bending, p, h, lin, kst.shape[0] // n, n)
    ph1 = ph[:4 * n]  # phases at the start of the step (ph holds start, middle, end)
    for j in range(4 * n):
        u[j] = 0.0
        u_next[j] = 0.0
        meas[j] = 0.0
    unbalance_phase_flat(0.5 * h, p, rot, n)  # rotation by half a step
    unbalance_phase_flat(0.0, p, ph1, n)
    recording = rec_y.shape[0] > 0
    delayed = ctl[C_DELAY] != 0.0
    measuring = ctl[C_NOISE] > 0.0 or ctl[C_LSB] > 0.0
    metrics.init_flat(acc, n)
    # the gain structure (constants, model.jit.GAINS): the product every block uses, or
    # one chosen for this block
    per_axis = when(mixed, per_axis, per_axis_gains, p, n)
    if not (sampled and delayed):
        # (with a computation delay nothing is computed yet: the amplifier holds the bias)
        control_block(per_axis, ph1, y, p, meas, u, n, ext)
    update_metrics(0.0, dt, y, p, spec, acc, n, ext)
    step = 0
    # (the sample number a run-time integer, as below: a literal 0 compiled record twice)
    record(step, y, u, p, rec_y, rec_u, n)
    for i in range(n_samples):
        if step % PHASE_RESYNC == 0:
            unbalance_phase_flat(step * h, p, ph1, n)
        # (sampled: a constant, so a continuous run does not compile the sampled controller)
        when(sampled, None, _sample, sample_control, measuring, delayed, per_axis, ph1, y, p,
             spec, ctl, i, meas, u, u_next, n, ext)
        for k in range(n):
            # 0 for runs that finished or touched down: their state stays frozen, so no
            # NaN of theirs reaches a neighbour.
            frozen[k] = acc[metrics.A_ACTIVE * n + k]
        for s in range(substeps):
            if step % PHASE_RESYNC == 0:
                unbalance_phase_flat(step * h, p, ph1, n)
            step += 1
            step_fn(y, p, meas, u, sampled, per_axis, h, ph, rot, phs, kst, incr, ytmp,
                    frozen, lin, n, ext)
        if recording and not sampled:
            control_block(per_axis, ph1, y, p, meas, u, n, ext)
        t1 = (i + 1) * dt
        update_metrics(t1, t1 + dt, y, p, spec, acc, n, ext)
        record(i + 1, y, u, p, rec_y, rec_u, n)
        if not any_active(acc, n):
            break


def rk4_block(y, p, spec, n_samples, dt, substeps, sampled, ctl, acc, rec_y, rec_u, out=None):
    """Integrate a block of runs with fixed-step RK4 from t = 0.

    Parameters
    ----------
    y : ndarray, shape (ns, M)
        Initial states (C-contiguous; ns = N_STATES, or N_STATES_EXT with the extension
        rows); overwritten with the final (or touchdown) states.
    p : ndarray, shape (N_PARAMS, M)
        Parameters of each run.
    spec : ndarray, shape (N_SPEC, M)
        Disturbance description of each run (see :mod:`ambrotor.solvers.metrics`).
    n_samples : int
        Number of steps ``dt`` to take at most (the longest run).
    dt : float
        Output and controller sample period, s.
    substeps : int
        RK4 steps per ``dt``.
    sampled : bool
        Hold the control voltage over each ``dt`` (sampled controller) instead of
        evaluating it at every stage.
    ctl : ndarray, shape (N_CTL,)
        Options of the sampled controller: computation delay, sensor noise, ADC step and
        range, seed (see the ``C_*`` indices); ignored for continuous control.
    acc : ndarray, shape (N_ACC, M)
        Metric accumulators, initialised here.
    rec_y, rec_u : ndarray, shape (n_rec, ns) and (n_rec, 4)
        Recorded states and voltages of the first run at every sample (n_rec may be 0).
    out : ndarray, shape (N_INDICES, M), optional
        Output: the runs' indices (:func:`ambrotor.solvers.metrics.finalize`), computed in
        the same compiled call.

    Notes
    -----
    The work arrays are allocated here, with NumPy (kept per thread, :func:`_single_work`),
    and the compiled entry is the kernel itself, without the numba runtime: an entry that
    allocated them would be a compiled layer of its own above the kernel, and numba
    optimises and generates machine code again for everything it links in (about 0.8 s of
    a first run with an empty cache).
    """
    entry = RK4_COLUMNS[has_extension_rows(y, p), bool(sampled), gain_structure(p, 1)]
    if out is None:
        out = np.empty((metrics.N_INDICES, y.shape[1]))
    work, single = _single_work(y.shape[0], p.shape[0], spec.shape[0], acc.shape[0])
    entry(y, p, spec, n_samples, dt, substeps, ctl, acc, rec_y, rec_u, out, work, single)


_SINGLE_WORK = threading.local()


def _single_work(ns, n_params, n_spec, n_acc):
    """The single run's work arrays (:func:`rk4_work` for one run, and one run's state,
    parameters, spec, accumulators and indices), kept per thread and shape: allocating
    them at every call cost about 50 us, 2 % of a 1 s run. The rows the kernel reads
    before writing (see :func:`rk4_work`) are zeroed again at each call."""
    cache = _SINGLE_WORK.__dict__
    key = (ns, n_params, n_spec, n_acc)
    held = cache.get(key)
    if held is None:
        held = cache[key] = (rk4_work(1, ns), (np.empty(ns), np.empty(n_params),
                                                np.empty(n_spec), np.empty(n_acc),
                                                np.empty(metrics.N_INDICES)))
    else:
        for a in held[0][:3]:
            a.fill(0.0)
    return held


@njit(**JIT_SPLICE)
def _rk4_columns(y, p, spec, n_samples, dt, substeps, sampled, ctl, acc, rec_y, rec_u, out,
                 work, single, ext, mixed, per_axis):
    """:func:`rk4_block` for the state layout ``ext``, the control ``sampled`` and the gain
    structure ``mixed``, ``per_axis`` (constants, model.jit.GAINS); ``work``
    (:func:`rk4_work`) and ``single`` (one run's state, parameters, spec, accumulators and
    indices) allocated by the caller."""
    # One run at a time, compiled for a block width of exactly one (the batch has its own
    # copy for BLOCK runs); only the first run is recorded.
    ns = y.shape[0]
    yk, pk, sk, acck, ok = single
    for k in range(y.shape[1]):
        # element loops, not slice copies: a slice assignment compiles numba's shape-check
        # and error-message code, seconds of an empty-cache first run
        for j in range(ns):
            yk[j] = y[j, k]
        for j in range(p.shape[0]):
            pk[j] = p[j, k]
        for j in range(spec.shape[0]):
            sk[j] = spec[j, k]
        n_rec = rec_y.shape[0] if k == 0 else 0
        _rk4_core(_rk4_step_inline, control_block_inline, yk, pk, sk, acck, 1, n_samples, dt,
                  substeps, sampled, ctl, rec_y[:n_rec], rec_u[:n_rec], work, ext, mixed,
                  per_axis)
        metrics.finalize_flat(sk, acck, ok, 1)
        for j in range(ns):
            y[j, k] = yk[j]
        for j in range(acc.shape[0]):
            acc[j, k] = acck[j]
        for j in range(metrics.N_INDICES):
            out[j, k] = ok[j]


RK4_COLUMNS = layout_control_entries(_rk4_columns, globals(), "_rk4_columns", _nrt=False)
"""The single-run entries by (ext, sampled, gain structure): a run compiles only its
layout's, its control's and its gains' code. Each is the whole kernel (the sample loop and
the inlined step spliced into it), without the numba runtime."""


def rk4_work(n, ns):
    """Work arrays of :func:`_rk4_core` for a block of ``n`` runs of ``ns`` states: stage
    derivative, increment and stage state (ns*n each), held and next voltages, measurement
    errors (4n), phases at the start, middle and end of a step (12n), the stage's phases,
    the rotation by half a step (4n), frozen flags (n), the bending modes' propagators
    and the scratch rows of its stages (MODAL_WORK*n with a flexible rotor's rows, else 1).
    Each a separate allocation (so that the compiler can tell them apart), starting on a
    64-byte boundary (:func:`~ambrotor.solvers.stages.empty_aligned`)."""
    size = ns * n
    e = empty_aligned
    # zeros: the rows of bending modes the block does not keep are never written (the
    # modal passes visit only the kept ones) but are read, times zero mode shapes
    kst, incr, ytmp = e(size, 0.0), e(size, 0.0), e(size, 0.0)
    return (kst, incr, ytmp, e(4 * n), e(4 * n), e(4 * n), e(12 * n), e(4 * n),
            e(4 * n), e(n), e(MODAL_WORK * n if holds_bending.py_func(ns) else 1))


@njit(**JIT_SPLICE)
def rk4_block_kernel(y, p, spec, acc, n_samples, dt, substeps, sampled, ctl, rec_y, rec_u,
                     work, ext, mixed, per_axis):
    """:func:`_rk4_core` for a block of exactly BLOCK runs (rec_y, rec_u: empty), spliced
    into the batch's entries (solvers.parallel), which are the kernel itself."""
    _rk4_core(_rk4_step, control_block, y, p, spec, acc, BLOCK, n_samples, dt, substeps,
              sampled, ctl, rec_y, rec_u, work, ext, mixed, per_axis)
