"""Many runs in parallel: RK4 in blocks of :data:`~ambrotor.solvers.stages.BLOCK` runs (SIMD
across the runs of a block) or DOPRI5 one run at a time, the blocks or runs handed out to
the cores on demand (:mod:`ambrotor.solvers.scheduling`)."""

from __future__ import annotations

import math

import numpy as np

from ..model.jit import JIT_SPLICE, layout_control_entries, layout_entries, njit
from ..model.layout import (
    has_extension_rows,
)
from ..model.rotor import gain_structure
from . import metrics
from .dopri5 import dopri5_kernel, dopri5_work
from .rk4 import rk4_block_kernel, rk4_work
from .scheduling import run_guided
from .stages import BLOCK, empty_aligned


@njit(**JIT_SPLICE)
def _rk4_fixed_block(y0, p, spec, lo, n_samples, dt, substeps, sampled, ctl, out, buffers,
                     work, ext, mixed, per_axis):
    """RK4 of runs lo .. lo+BLOCK-1 of a batch, as one block of constant width BLOCK.

    The block is copied into contiguous flat arrays (``buffers``, see
    :func:`block_buffers`; the tail padded with copies of the last run, whose results are
    dropped), so the compiler sees constant strides and vectorises across the runs of the
    block. ``work``: :func:`~ambrotor.solvers.rk4.rk4_work` of the block. ``ext``: the
    state layout, a constant.
    """
    N = y0.shape[1]
    ns = y0.shape[0]
    n_params = p.shape[0]
    yb, pb, sb, acc, ob, rec_y, rec_u = buffers
    n_here = 0
    for k in range(BLOCK):
        src = min(lo + k, N - 1)
        for j in range(ns):
            yb[j * BLOCK + k] = y0[j, src]
        for j in range(n_params):
            pb[j * BLOCK + k] = p[j, src]
        for j in range(metrics.N_SPEC):
            sb[j * BLOCK + k] = spec[j, src]
        n_here = max(n_here, int(math.ceil(spec[metrics.SP_T_END, src] / dt - 1e-9)))
    rk4_block_kernel(yb, pb, sb, acc, min(n_here, n_samples), dt, substeps, sampled, ctl,
                     rec_y, rec_u, work, ext, mixed, per_axis)
    metrics.finalize_flat(sb, acc, ob, BLOCK)
    for k in range(min(BLOCK, N - lo)):
        for j in range(metrics.N_INDICES):
            out[j, lo + k] = ob[j * BLOCK + k]


def block_buffers(ns, n_params):
    """The arrays of one block of the batch (:func:`_rk4_fixed_block`): states, parameters,
    spec, accumulators and indices of BLOCK runs (flat, each on a 64-byte boundary), and
    the empty recording arrays; allocated with NumPy by each thread of the batch, so that
    the compiled entry needs no numba runtime."""
    e = empty_aligned
    return (e(ns * BLOCK), e(n_params * BLOCK), e(metrics.N_SPEC * BLOCK),
            e(metrics.N_ACC * BLOCK), e(metrics.N_INDICES * BLOCK), np.empty((0, ns)),
            np.empty((0, 4)))


@njit(**JIT_SPLICE)
def _dopri5_single(y0, p, spec, i, n_samples, dt, sampled, rtol, atol, out, ext):
    """DOPRI5 of run ``i`` of a batch (state layout ``ext``, a constant); indices into
    column ``i`` of ``out``."""
    y = np.ascontiguousarray(y0[:, i]).reshape(y0.shape[0], 1)
    pb = np.ascontiguousarray(p[:, i]).reshape(-1, 1)
    sb = np.ascontiguousarray(spec[:, i]).reshape(-1, 1)
    n_here = min(int(math.ceil(spec[metrics.SP_T_END, i] / dt - 1e-9)), n_samples)
    acc = np.empty((metrics.N_ACC, 1))
    ob = np.empty((metrics.N_INDICES, 1))
    ns = y0.shape[0]
    K, work = dopri5_work(ns)
    dopri5_kernel(y.reshape(-1), pb.reshape(-1), sb.reshape(-1), acc.reshape(-1), n_here, dt,
                   sampled, rtol, atol, np.empty((0, ns)), np.empty((0, 4)), np.zeros(3), K,
                   work, ext)
    metrics.finalize(sb, acc, ob)
    for j in range(metrics.N_INDICES):
        out[j, i] = ob[j, 0]


def run_batch(y0, p, spec, n_samples, dt, substeps, sampled, ctl, method, rtol, atol, out):
    """Integrate N independent runs in parallel (``numba.get_num_threads()`` threads, see
    :mod:`ambrotor.solvers.scheduling`) and write their indices.

    Parameters
    ----------
    y0 : ndarray, shape (ns, N)
        Initial states (left untouched; ns as :func:`rk4_block`).
    p : ndarray, shape (N_PARAMS, N)
    spec : ndarray, shape (N_SPEC, N)
    n_samples : int
        Steps of the longest run.
    dt, substeps, sampled, ctl
        As :func:`rk4_block`.
    method : int
        0: RK4 in blocks of :data:`BLOCK` runs; 1: DOPRI5, one run at a time.
    rtol, atol : float
        Tolerances of DOPRI5.
    out : ndarray, shape (N_INDICES, N)
        Output: indices of each run (see :mod:`ambrotor.solvers.metrics`).

    Notes
    -----
    The two methods are separate compiled kernels, so a program that uses one never
    compiles the other. Each is compiled without the GIL and called from
    :func:`ambrotor.solvers.scheduling.run_guided` on ranges of blocks (RK4) or runs (DOPRI5),
    on ``numba.get_num_threads()`` threads.
    """
    ext = has_extension_rows(y0, p)
    if method == 0:
        entry = RK4_BLOCKS[ext, bool(sampled), gain_structure(p, BLOCK)]

        ns = y0.shape[0]

        def work(lo, hi):
            # each call (thread) its own arrays: the entry is the kernel (no numba runtime)
            entry(y0, p, spec, lo, hi, n_samples, dt, substeps, ctl, out,
                  block_buffers(ns, p.shape[0]), rk4_work(BLOCK, ns))

        run_guided(work, (y0.shape[1] + BLOCK - 1) // BLOCK)
    else:
        entry = _dopri5_runs_ext if ext else _dopri5_runs

        def work(lo, hi):
            entry(y0, p, spec, lo, hi, n_samples, dt, sampled, rtol, atol, out)

        run_guided(work, y0.shape[1])


@njit(**JIT_SPLICE)
def _rk4_block_range(y0, p, spec, b0, b1, n_samples, dt, substeps, sampled, ctl, out,
                     buffers, work, ext, mixed, per_axis):
    """RK4 of blocks ``b0 .. b1 - 1`` (runs ``b0 * BLOCK`` on) of a batch (state layout
    ``ext``, control ``sampled``, gain structure ``mixed``, ``per_axis``: constants), with
    the caller's arrays (:func:`block_buffers`, :func:`~ambrotor.solvers.rk4.rk4_work`)."""
    for blk in range(b0, b1):
        _rk4_fixed_block(y0, p, spec, blk * BLOCK, n_samples, dt, substeps, sampled, ctl, out,
                         buffers, work, ext, mixed, per_axis)


@njit(**JIT_SPLICE)
def _dopri5_run_range(y0, p, spec, i0, i1, n_samples, dt, sampled, rtol, atol, out, ext):
    """DOPRI5 of runs ``i0 .. i1 - 1`` of a batch, one at a time (state layout ``ext``)."""
    for i in range(i0, i1):
        _dopri5_single(y0, p, spec, i, n_samples, dt, sampled, rtol, atol, out, ext)


# the entries run_batch calls from its threads, without the GIL (see solvers.scheduling),
# one per state layout (see model.jit.layout_entries)
RK4_BLOCKS = layout_control_entries(_rk4_block_range, globals(), "_rk4_blocks", nogil=True,
                                    _nrt=False)
"""The RK4 entries by (ext, sampled, gain structure) (see
model.jit.layout_control_entries): each the whole block kernel, without the numba runtime
(the caller allocates), so that no compiled layer above it optimises it again."""
_dopri5_runs, _dopri5_runs_ext = layout_entries(_dopri5_run_range, globals(), "_dopri5_runs",
                                                "_dopri5_runs_ext", nogil=True)
