"""Compiled pieces shared by the RK4 and DOPRI5 kernels: one right-hand-side evaluation of a
block of runs, the controller outside the stages, the phase rotation, recording, the
metrics update, aligned work arrays, and the batch's block width."""

from __future__ import annotations

import numpy as np

from ..model.jit import JIT_INLINE, JIT_KERNEL, either, njit
from ..model.layout import (
    P_U_MAX,
)
from ..model.rotor import (
    control_voltages_flat,
    control_voltages_flat_call,
    control_voltages_per_axis_call,
    plant_rhs_flat,
)
from . import metrics

BLOCK = 24
"""Runs integrated together in one block of the batch: a compile-time constant, so the
loops over its runs get constant strides and vectorise (24 fills three AVX-512 registers
per quantity). Wider blocks no longer keep a block's parameters (105 rows) in the L1
cache; narrower ones leave vector lanes empty (bench/README.md compares the widths). A
batch of up to 24 runs is one block, on one core, and its padding (copies of its last run)
grows with the block."""


PHASE_RESYNC = 128
"""Steps after which the rotated unbalance phase is recomputed from cos/sin exactly."""


@njit(**JIT_KERNEL)
def stage(phase, y, p, meas, u, sampled, per_axis, dy, n, ext, exponential):
    """One right-hand-side evaluation of a block of ``n`` runs (the controller too, unless
    it is sampled). Compiled as a function of its own for DOPRI5, and inlined once into
    :func:`_rk4_step`: the two places the physics is compiled into the integrators; the
    loops over the runs inside vectorise for any ``n``. ``ext`` as in :func:`_rk4_step`.
    ``per_axis``: every run has per-axis gains; the continuous controller then calls the
    short product, compiled on its own (a second copy inlined here would lengthen the
    compilation of every kernel). ``exponential``: the bending modes' rows without their
    own linear part, for RK4's exponential integrator of them (see
    :func:`~ambrotor.model.rotor.plant_rhs_flat`)."""
    # (sampled a constant in the RK4 kernels: only the control they use is compiled)
    either(sampled, _held, _stage_control, phase, y, p, meas, u, per_axis, n, ext)
    plant_rhs_flat(phase, y, u, p, meas, dy, n, ext, exponential)


@njit(**JIT_INLINE)
def _stage_control(phase, y, p, meas, u, per_axis, n, ext):
    """The continuous controller's voltages at a stage (see :func:`stage`)."""
    either(per_axis, control_voltages_per_axis_call, control_voltages_flat, phase, y, p, meas, u,
           n, ext)


@njit(**JIT_INLINE)
def _held(phase, y, p, meas, u, per_axis, n, ext):
    """The sampled controller's voltages at a stage: held, nothing to compute."""


stage_inline = njit(**JIT_INLINE)(stage.py_func)
""":func:`stage` inlined (into :func:`_rk4_step`)."""


update_metrics = njit(**JIT_KERNEL)(metrics.update_flat.py_func)
""":func:`ambrotor.solvers.metrics.update_flat` compiled once as a function of its own (called once
per output sample: inlining it would cost compile time, not save run time)."""


@njit(**JIT_INLINE)
def rotate_phases(phase, rot, out, n):
    """Advance the phases (cos/sin of the spin, cos/sin of the injection) by the angles
    whose cos/sin are ``rot``."""
    for pair in range(2):
        lo = 2 * pair * n
        for k in range(n):
            c = phase[lo + k]
            s = phase[lo + n + k]
            out[lo + k] = c * rot[lo + k] - s * rot[lo + n + k]
            out[lo + n + k] = s * rot[lo + k] + c * rot[lo + n + k]


@njit(**JIT_INLINE)
def control_block(per_axis, phase, y, p, meas, u, n, ext):
    """Control voltages of a block outside the RK4 stages (the sampled controller, the
    first sample, recording): with the per-axis product where every run of the block has
    per-axis gains (``per_axis``, :func:`~ambrotor.model.rotor.per_axis_gains`; a constant
    where the integrator's entry fixes the gain structure: then only that product is
    compiled)."""
    either(per_axis, control_voltages_per_axis_call, control_voltages_flat_call, phase, y, p,
           meas, u, n, ext)


_control_per_axis_inline = njit(**JIT_INLINE)(control_voltages_per_axis_call.py_func)


@njit(**JIT_INLINE)
def control_block_inline(per_axis, phase, y, p, meas, u, n, ext):
    """:func:`control_block` with the per-axis product inlined: the single run's sampled
    controller, where the call of the compiled product (about 40 words of arguments for 16
    products) costs more than the product itself."""
    either(per_axis, _control_per_axis_inline, control_voltages_flat_call, phase, y, p, meas, u,
           n, ext)


@njit(**JIT_INLINE)
def record(i, y, u, p, rec_y, rec_u, n):
    """Store run 0 of the block as sample ``i`` (when recording): its states and the
    voltages the amplifier applies (the commanded ones, limited to +-u_max)."""
    if i < rec_y.shape[0]:
        u_max = p[P_U_MAX * n]
        for j in range(rec_y.shape[1]):
            rec_y[i, j] = y[j * n]
        for j in range(4):
            rec_u[i, j] = min(max(u[j * n], -u_max), u_max)


@njit(**JIT_INLINE)
def any_active(acc, n):
    for k in range(n):
        if acc[metrics.A_ACTIVE * n + k] != 0.0:
            return True
    return False


def empty_aligned(size, fill=None):
    """A float array of ``size`` elements starting on a 64-byte boundary (a view of a
    slightly longer NumPy allocation), empty or filled with ``fill``. numba and NumPy align
    arrays to 16 or 32 bytes only: every 512-bit load or store of a block row of an array
    starting in the middle of a cache line touches two lines, which costs time in every
    loop of the batch kernel. Allocated in Python: the kernels run without the numba
    runtime and take their work arrays from their callers."""
    buf = np.empty(size + 7)
    skip = (-(buf.ctypes.data // 8)) % 8  # elements to the next 64-byte boundary
    out = buf[skip:skip + size]
    if fill is not None:
        out.fill(fill)
    return out
