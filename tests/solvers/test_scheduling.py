"""The batch's scheduler: every item once, in parallel, errors passed on; batches give the
same indices whatever the thread count."""

import sys
import threading
import time

import numba
import numpy as np
import pytest

from ambrotor import Solver, simulate_batch
from ambrotor.solvers import parallel as integrate
from ambrotor.solvers.scheduling import GUIDED_DIVISOR, run_guided


def _ranges(n_items, threads):
    lock = threading.Lock()
    seen = []

    def work(lo, hi):
        with lock:
            seen.append((lo, hi))

    run_guided(work, n_items, threads=threads)
    return sorted(seen)


@pytest.mark.parametrize("n_items", [1, 2, 3, 7, 171, 1000])
@pytest.mark.parametrize("threads", [1, 2, 3, 8])
def test_every_item_is_handed_out_once(n_items, threads):
    spans = _ranges(n_items, threads)
    covered = np.concatenate([np.arange(lo, hi) for lo, hi in spans])
    np.testing.assert_array_equal(covered, np.arange(n_items))
    assert all(hi > lo for lo, hi in spans)


def test_ranges_shrink_towards_the_end():
    spans = _ranges(1000, 2)
    sizes = [hi - lo for lo, hi in spans]
    assert sizes[0] == 1000 // (GUIDED_DIVISOR * 2)
    assert sizes == sorted(sizes, reverse=True)
    assert sizes[-1] == 1


def test_one_thread_or_no_items_run_in_the_caller():
    callers = []
    run_guided(lambda lo, hi: callers.append((threading.get_ident(), lo, hi)), 5, threads=1)
    assert callers == [(threading.get_ident(), 0, 5)]
    run_guided(lambda lo, hi: callers.append("called"), 0, threads=2)
    assert len(callers) == 1


def test_threads_run_at_once():
    # Each thread's first range waits for the other thread's: with only one thread
    # working, the barrier times out and the error reaches the caller.
    barrier = threading.Barrier(2, timeout=20)
    first = set()
    lock = threading.Lock()

    def work(lo, hi):
        with lock:
            new = threading.get_ident() not in first
            first.add(threading.get_ident())
        if new:
            barrier.wait()

    run_guided(work, 16, threads=2)
    assert len(first) == 2


def _failing_in(where):
    """A ``work`` whose first range in the caller (``where`` = "caller") or in the helper
    thread ("helper") raises; each thread's first range waits for the other's, so both
    threads take part, and the one that does not fail lingers, so that the failure is
    recorded before it asks for another range."""
    caller = threading.get_ident()
    barrier = threading.Barrier(2, timeout=20)
    lock = threading.Lock()
    calls = []

    def work(lo, hi):
        me = threading.get_ident()
        with lock:
            first = all(ident != me for ident, _ in calls)
            calls.append((me, lo))
        if first:
            barrier.wait()
            if (me == caller) == (where == "caller"):
                raise ValueError(f"range {lo} in the {where}")
            time.sleep(0.3)

    return work, calls


@pytest.mark.parametrize("where", ["caller", "helper"])
def test_an_error_reaches_the_caller_and_stops_the_hand_out(where):
    work, calls = _failing_in(where)
    with pytest.raises(ValueError, match=f"in the {where}"):
        run_guided(work, 64, threads=2)
    # the two first ranges only: no range is handed out after the failure
    assert len(calls) == 2 and len({ident for ident, _ in calls}) == 2


def test_errors_in_both_threads_are_both_named():
    barrier = threading.Barrier(2, timeout=20)

    def work(lo, hi):
        barrier.wait()
        raise ValueError(f"range {lo}")

    with pytest.raises(ValueError) as info:
        run_guided(work, 64, threads=2)
    others = getattr(info.value, "__notes__", [])
    if sys.version_info >= (3, 11):
        assert len(others) == 1 and "another batch thread raised too" in others[0]
        # the note names the other thread's range (0 and 16: each thread's first range)
        assert {str(info.value), others[0].split("'")[1]} == {"range 0", "range 16"}


def test_batch_kernels_release_the_gil():
    for kernel in (*integrate.RK4_BLOCKS.values(), integrate._dopri5_runs,
                   integrate._dopri5_runs_ext):
        assert kernel.targetoptions.get("nogil") is True


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_batch_indices_do_not_depend_on_the_thread_count(l75, method):
    # several blocks (RK4: 24 runs each), some touching down, so the threads' ranges differ
    n = 3 * integrate.BLOCK + 5 if method == "rk4" else 6
    cases = {"scenario": "impulse", "amplitude": np.geomspace(1e-3, 1.0, n), "duration": 0.02}
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one thread only (NUMBA_NUM_THREADS): nothing to compare")
    solver = Solver(method=method)
    before = numba.get_num_threads()
    try:
        results = []
        for threads in (1, 2):
            numba.set_num_threads(threads)
            results.append(simulate_batch(l75, cases, solver=solver).indices)
    finally:
        numba.set_num_threads(before)
    one, two = results
    assert not one["stable"].all() and one["stable"].any()
    for name in one:
        np.testing.assert_array_equal(one[name], two[name], err_msg=name)
