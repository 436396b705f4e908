"""Benchmark of the compiled ambrotor simulator against scipy, NumPy and JAX baselines.

Usage::

    python bench/run_bench.py --wait-idle 60   # full mode (batch N = 10000, fresh-cache
                                               # compile and SIMD check): ~10 minutes
    python bench/run_bench.py --quick          # batch N = 2000, no compile measurement,
                                               # under two minutes once compiled

Prints the tables and writes ``bench/results.json`` (atomically). What each number means is
described in ``bench/README.md``. Only one heavy process runs at a time: the subprocess
measurements (start-up, compile time) run after the in-process ones, one after another.
The 1-minute load average is recorded before and after every measurement and printed with
its result: this is a shared 2-core machine.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

import accuracy  # noqa: E402  (bench/accuracy.py)
import baselines  # noqa: E402  (bench/baselines.py)
import hostinfo  # noqa: E402  (bench/hostinfo.py)

baselines.request_host_devices()  # two XLA CPU devices for the JAX baseline (before import)
from accuracy import active_state_mask, scaled_error  # noqa: E402

import ambrotor  # noqa: E402
from ambrotor import (  # noqa: E402
    BUILTIN_SCENARIOS,  # noqa: E402
    Solver,
    pack_cases,  # noqa: E402
    pack_run,  # noqa: E402
    simulate,
    simulate_arrays,
    simulate_batch,  # noqa: E402
)
from ambrotor.model.layout import N_STATES  # noqa: E402
from ambrotor.solvers import (  # noqa: E402
    BLOCK,
    metrics,  # noqa: E402
    rk4_block,
)

DT = 1e-4
SINGLE_DURATION = 1.0
BATCH_DURATION = 0.3
BASELINE_REPEATS = 9
"""Repeats of each batch baseline, each bracketed by two of our calls (median of the
per-repeat ratios). Short repeats: three repeats of all 3000 steps, 16-19 s each, gave
ratios spread over up to 30 % within one run (the VM drifted during a repeat, unseen by
our calls around it); see bench/README.md, "The protocol"."""
BASELINE_STEPS = 1000
"""Steps timed per baseline repeat in the full mode (scaled to the run's 3000)."""
SCENARIO = "fig9_step"
REF_RTOL, REF_ATOL = 1e-10, 1e-14
LADDER = [10.0 ** (-k / 2) for k in range(8, 25)]  # rtol 1e-4 ... 1e-12, half decades

TARGETS = {
    "single_ms_per_simulated_s": ("<", 3.0),
    "single_speedup_vs_scipy": (">=", 50.0),
    "batch_runs_per_s": (">=", 10000.0),
    "batch_speedup_vs_numpy": (">=", 25.0),
    # against the strong (expert-form) JAX baseline: issue 19's goal; the first benchmark's
    # 10x was set against the naive jit(vmap(RK4)) one, which the strong one replaced
    "batch_speedup_vs_jax": (">=", 3.0),
}

# --------------------------------------------------------------------------------------
# Floating-point operations of ONE evaluation of _control_lane + _rhs_lane (one run),
# counted by hand from src/ambrotor/model/rotor.py (_rhs_lane, _axis, _control_lane) and
# magnet.py (magnet_force_inv) *as written* (no common subexpression elimination or
# hoisting assumed; e.g. I0 + i is written twice per axis and counted twice). Five kernel
# generations are counted (A-E below); the one measured is recognised by its parameter
# layout and the functions it has (KERNEL).
#
# (A) "per-axis gains" (commit 5e004ca: u = K1*w + K2*x + K3*v + K4*i per axis)
#
#   part                                          add/sub  mul  div
#   _control_lane, per axis (x4):
#     3 lever terms (w+a*wt, x+a*xt, v+a*vt)         3      3
#     4 gain products, 3 sums                        3      4
#     -> 4 axes                                     24     28
#   _rhs_lane:
#     inv_m = 1/m, inv_Jr = 1/Jr, inv_K0 = 1/K0                    3
#     local x and v of the 4 axes (xc + a*th, ...)   8      8
#     _axis (x4): g1 = h+x, g2 = h-x                 2
#       inv_g1g2 = 1/(g1*g2), inv_g1, inv_g2                3    1
#       two magnet_force_inv (I0-+i, b = c*inv,      2      8
#         0.5*K0*b*b)
#       force difference                             1
#       g1*inv_K0*(u-R*i) + v*(I0+i)*inv_g1           3      5
#       -> 4 axes                                   32     64    4
#     unbalance e*w*w, gyro Ja*w                            3
#     4 integral rows (q - ref)                      4
#     accelerations of xc, yc ((fA+fB+F)*inv_m       8      4
#       + unbalance*phase + g)
#     angular accelerations (sign*(a*fA-b*fB)        4     10
#       -+ gyro*v, *inv_Jr)
#   total                                           80    117    7     = 204
#
# (B) "gain matrix" (commit 6694245: sensors at their own positions, u = KMAT @ 16 signals,
#     sensor injection, amplifier limits, anti-windup, couple unbalance)
#
#   _control_lane:
#     injection d = A*sin, d_int = A*(1-cos)/max(W,.), d_rate = A*W*cos
#                                                    1      4    1
#     12 sensor signals (lever term, injection mask x injection, + measurement error
#       on the 4 displacements)                     28     24
#     KMAT @ s: 4 x (16 products, 15 sums)          60     64
#     -> control                                    89     92    1
#   _rhs_lane: as (A) plus the anti-windup holds (1 - aw*flag, x2; integral rows x hold,
#     x4), w2 = w*w shared by the static and the couple unbalance, couple*cos/sin in the
#     angular accelerations
#     -> plant                                      60     98    7
#   total                                          149    190    8     = 347
#
# (C) "derived inverses" (commit 9ed02cc: as (B), with 1/m, 1/Jr, 1/K0 and 1/W of the
#     injection read from derived parameter rows instead of divided at every evaluation)
#   total                                          149    191    4     = 344
# (D) "per-axis product" (commit c9f6e4a: as (C); the sampled controller of a block whose
#     runs all have per-axis gains, as the preset's, takes the 4 x (4 products, 3 sums)
#     that can be non-zero instead of 4 x (16, 15): the controller 41 add/sub + 45 mul = 86
#     instead of 182 in the sampled step; continuous control still uses the full product)
# (E) "per-axis product, continuous too" (94a7a43): as (D), and the continuous
#     controller at every stage takes the short product as well: a continuous
#     step 4 x (162 + 86) + 12 = 1004 instead of 1388
#   (not counted: the min/max of the voltage clamp and the coil-current floor, the
#   comparisons of the current limit, anti-windup and injection masks: 0 flops here.)
#
# All: no trigonometric call; the unbalance phase is advanced by rotation, 2 rotations per
# step (4 mul + 2 add each) = 12 flops per step and run (the exact cos/sin every 128 steps
# is neglected). Every add, multiply and division counts as one flop. The RK4 combinations
# (as solvers.rk4._rk4_step does them since 6806aa6, per state: stage argument and
# increment 2 + 1, 2 + 2, 2 + 2, final update 3 = 14; x 16 states = 224 per step and run,
# the step fractions hoisted) and the metric updates are NOT in the headline count, so
# achieved_gflops is a lower bound of the arithmetic executed; achieved_gflops_incl_rk4
# adds the 224.
# --------------------------------------------------------------------------------------
FLOPS_TABLES = {
    "per-axis gains (5e004ca)": {"add": 80, "mul": 117, "div": 7, "trig": 0},
    "gain matrix (6694245)": {"add": 149, "mul": 190, "div": 8, "trig": 0},
    "derived inverses (9ed02cc)": {"add": 149, "mul": 191, "div": 4, "trig": 0},
    "per-axis product (c9f6e4a)": {"add": 149, "mul": 191, "div": 4, "trig": 0},
    "per-axis product, continuous too (94a7a43)": {"add": 149, "mul": 191, "div": 4, "trig": 0},
}
from ambrotor.model import layout as _layout  # noqa: E402
from ambrotor.model import rotor as _rotor  # noqa: E402
from ambrotor.solvers import stages as _stages  # noqa: E402

KERNEL = ("per-axis product, continuous too (94a7a43)"
          if "per_axis" in _stages.stage.py_func.__code__.co_varnames
          else "per-axis product (c9f6e4a)" if hasattr(_rotor, "per_axis_gains")
          else "derived inverses (9ed02cc)" if hasattr(_layout, "P_INV_MASS")
          else "gain matrix (6694245)" if hasattr(_layout, "P_KMAT")
          else "per-axis gains (5e004ca)")
FLOPS_TABLE = FLOPS_TABLES[KERNEL]
FLOPS_PER_RHS = sum(FLOPS_TABLE.values())
# The controller's share: (A) 24 add + 28 mul = 52; (B) 89 add/sub + 92 mul + 1 div = 182;
# (C) the same with the division by the injection frequency replaced by a multiplication
# by its derived inverse: 182 (the plant the other 162). A sampled controller is
# evaluated once per step, the plant at each of the four stages.
FLOPS_CONTROL = {"per-axis gains (5e004ca)": 52, "gain matrix (6694245)": 182,
                 "derived inverses (9ed02cc)": 182, "per-axis product (c9f6e4a)": 182,
                 "per-axis product, continuous too (94a7a43)": 182}[KERNEL]
# (D), (E): the controller of the benchmark's blocks (the preset's per-axis gains)
PER_AXIS = KERNEL.startswith("per-axis product")
FLOPS_CONTROL_SAMPLED = 86 if PER_AXIS else FLOPS_CONTROL
FLOPS_CONTROL_CONTINUOUS = (86 if KERNEL == "per-axis product, continuous too (94a7a43)"
                            else FLOPS_CONTROL)
PHASE_FLOPS_PER_STEP = 12
FLOPS_PER_STEP = (4 * (FLOPS_PER_RHS - FLOPS_CONTROL + FLOPS_CONTROL_CONTINUOUS)
                  + PHASE_FLOPS_PER_STEP)
FLOPS_PER_STEP_SAMPLED = (4 * (FLOPS_PER_RHS - FLOPS_CONTROL) + FLOPS_CONTROL_SAMPLED
                          + PHASE_FLOPS_PER_STEP)
RK4_COMBINE_FLOPS_PER_STEP = 224


# --------------------------------------------------------------------------------------
def median_time(fn, repeats):
    """Median wall time (s) of ``repeats`` calls of ``fn``, all times, last return value."""
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), times, out


def machine_info():
    model, mhz, flags = platform.processor() or "unknown", None, set()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                key, _, val = line.partition(":")
                key = key.strip()
                if key == "model name" and model in ("unknown", "", "x86_64"):
                    model = val.strip()
                elif key == "cpu MHz" and mhz is None:
                    mhz = float(val)
                elif key == "flags" and not flags:
                    flags = set(val.split())
    except OSError:
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    if "avx512f" in flags:
        isa, per_cycle = "AVX-512 + FMA (2 FMA units x 8 doubles x 2)", 32
    elif "avx2" in flags and "fma" in flags:
        isa, per_cycle = "AVX2 + FMA (2 FMA units x 4 doubles x 2)", 16
    else:
        isa, per_cycle = "SSE2 (2 doubles x 2 units)", 4
    ghz = (mhz or 2000.0) / 1000.0
    return {
        "cpu_model": model,
        "cores": cores,
        "clock_ghz_assumed": ghz,
        "isa_assumed": isa,
        "double_flops_per_cycle_per_core": per_cycle,
        "peak_gflops": per_cycle * ghz * cores,
        "peak_gflops_avx2": 16 * ghz * cores,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "cpu": hostinfo.cpu_info(),  # model and the avx2 / avx512f / fma flags
    }


def source_info():
    """Which ambrotor is measured: its path, and whether its sources are the repository's
    HEAD (compared file by file with ``git show HEAD:src/ambrotor/...``)."""
    pkg = Path(ambrotor.__file__).resolve().parent
    info = {"ambrotor_path": str(pkg)}
    try:
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return info
    info["repo_head"] = head
    differ, missing = [], []
    for f in sorted(pkg.rglob("*")):
        if f.suffix not in (".py", ".toml") or "__pycache__" in f.parts:
            continue
        rel = "src/ambrotor/" + f.relative_to(pkg).as_posix()
        r = subprocess.run(["git", "-C", str(REPO), "show", f"HEAD:{rel}"],
                           capture_output=True)
        if r.returncode != 0:
            missing.append(rel)
        elif hashlib.sha256(r.stdout).digest() != hashlib.sha256(f.read_bytes()).digest():
            differ.append(rel)
    info["sources_match_head"] = not differ and not missing
    info["files_differing_from_head"] = differ
    info["files_not_in_head"] = missing
    # the most recent of the last 30 commits whose src/ambrotor equals the measured sources
    blobs = {}
    for f in sorted(pkg.rglob("*")):
        if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts:
            data = f.read_bytes()
            blobs["src/ambrotor/" + f.relative_to(pkg).as_posix()] = hashlib.sha1(
                b"blob %d\0" % len(data) + data).hexdigest()
    info["sources_match_commit"] = None
    revs = subprocess.run(["git", "-C", str(REPO), "rev-list", "-n", "30", "HEAD"],
                          capture_output=True, text=True).stdout.split()
    for rev in revs:
        tree = subprocess.run(["git", "-C", str(REPO), "ls-tree", "-r", rev, "src/ambrotor"],
                              capture_output=True, text=True).stdout.splitlines()
        at = {line.split("\t")[1]: line.split()[2] for line in tree
              if line.split("\t")[1].endswith((".py", ".toml"))}
        if at == blobs:
            info["sources_match_commit"] = rev
            break
    info["kernel"] = KERNEL
    return info


def loadavg():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def load1():
    la = loadavg()
    return la[0] if la else None


def rel_diff_runs(a, b):
    """Max relative difference of final states of many runs, shape (K, 16): each state
    column is scaled by its largest |value| over the runs of ``b``; states that only hold
    round-off in ``b`` (see accuracy.active_state_mask) are reported apart, as the largest
    absolute difference."""
    scale = np.abs(b).max(axis=0)
    mask = active_state_mask(scale)
    rest = float(np.abs(a[:, ~mask] - b[:, ~mask]).max()) if (~mask).any() else 0.0
    return float((np.abs(a - b)[:, mask] / scale[mask]).max()), rest


def fmt(x, unit="", digits=3):
    if x is None:
        return "n/a"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}{unit}"


def print_table(log, header, rows, widths):
    log("")
    line = "".join(f"{h:<{w}}" if i == 0 else f"{h:>{w}}" for i, (h, w) in
                   enumerate(zip(header, widths)))
    log(line)
    log("-" * len(line))
    for r in rows:
        log("".join(f"{c:<{w}}" if i == 0 else f"{c:>{w}}" for i, (c, w) in
                    enumerate(zip(r, widths))))


def loosest(ladder, run, target, log, label):
    """First (loosest) rtol of ``ladder`` whose ``run(rtol) -> (error, info)`` error is no
    larger than ``target``; returns (rtol, error, info, tried). Falls back to the tightest."""
    tried = []
    steps = []
    found = False
    for rtol in ladder:
        err, info = run(rtol)
        tried.append({"rtol": rtol, "error": err, **{k: v for k, v in info.items()
                                                      if not isinstance(v, np.ndarray)}})
        steps.append(f"{rtol:.0e}:{err:.1e}")
        if err <= target:
            found = True
            break
    log(f"    {label} ladder (rtol:error, target {target:.2e}): " + " ".join(steps)
        + ("" if found else "  -- NOT matched, tightest used"))
    return rtol, err, info, tried, found


# --------------------------------------------------------------------------------------
# 1a. single run, sampled control (zero-order hold at 10 kHz)
# --------------------------------------------------------------------------------------
def scipy_problem(cfg, scale, mask):
    """Parameters and initial state of the single-run scenario for the scipy baselines, and
    their absolute tolerance per state for a relative one: rtol times the state's scale
    (the reference's max |x|), the smallest moving scale for states that do not move."""
    p, y0, _ = pack_run(cfg, BUILTIN_SCENARIOS[SCENARIO], duration=SINGLE_DURATION)
    floor = scale[mask].min()
    return p, y0, lambda rtol: rtol * np.where(mask, scale, floor)


def bench_single_sampled(cfg, quick, log):
    repeats = 5 if quick else 9
    sp_repeats = 3
    la0 = load1()
    n = int(round(SINGLE_DURATION / DT))

    def ours():
        return simulate(cfg, SCENARIO, duration=SINGLE_DURATION, sampled=True)

    def dop_default():
        return simulate(cfg, SCENARIO, duration=SINGLE_DURATION, method="dopri5", sampled=True)

    def dop_ref():
        return simulate(cfg, SCENARIO, duration=SINGLE_DURATION, method="dopri5", sampled=True,
                        rtol=REF_RTOL, atol=REF_ATOL)

    for f in (ours, dop_default, dop_ref):
        f()  # warm-up: loads/compiles the code
    t_ours, times_ours, res = median_time(ours, repeats)
    t_dd, times_dd, res_dd = median_time(dop_default, repeats)
    t_ref, times_ref, ref = median_time(dop_ref, 3)
    assert res.states.shape == ref.states.shape == (n + 1, N_STATES)
    scale = np.abs(ref.states).max(axis=0)
    mask = active_state_mask(scale)
    err_ours = scaled_error(res.states, ref.states, scale, mask)
    err_dd = scaled_error(res_dd.states, ref.states, scale, mask)
    # the reference's own accuracy: RK4 with 16 substeps per sample (error ~16^-4 of ours)
    rk16 = simulate(cfg, SCENARIO, duration=SINGLE_DURATION, sampled=True, substeps=16)
    err_ref_check = scaled_error(rk16.states, ref.states, scale, mask)
    log(f"    ours RK4 sampled: {t_ours * 1e3:.2f} ms, error {err_ours:.2e}; DOPRI5 sampled "
        f"default tol {t_dd * 1e3:.2f} ms, error {err_dd:.2e}; reference "
        f"{t_ref * 1e3:.2f} ms ({ref.info['accepted_steps']} steps); RK4 x16 substeps vs "
        f"reference {err_ref_check:.1e}  [load {load1()}]")

    p, y0, atol_of = scipy_problem(cfg, scale, mask)

    def run_sp(rtol, tuned=False):
        states, nfev, ok = baselines.solve_scipy_zoh(p, y0, n, DT, rtol, atol_of(rtol),
                                                     first_step_interval=tuned)
        err = scaled_error(states, ref.states, scale, mask) if ok else math.inf
        return err, {"nfev": nfev, "ok": ok, "states": states}

    rtol, err_sp, info_sp, tried, matched = loosest(LADDER, run_sp, err_ours, log,
                                                    "scipy ZOH RK45")
    t_sp, times_sp, _ = median_time(lambda: baselines.solve_scipy_zoh(
        p, y0, n, DT, rtol, atol_of(rtol)), sp_repeats)
    err_tuned, info_tuned = run_sp(rtol, tuned=True)
    t_sp_tuned, times_sp_tuned, _ = median_time(lambda: baselines.solve_scipy_zoh(
        p, y0, n, DT, rtol, atol_of(rtol), first_step_interval=True), sp_repeats)
    # the faster scipy variant that meets the accuracy is the baseline (conservative)
    cands = [(t_sp, "default first step")]
    if err_tuned <= err_ours:
        cands.append((t_sp_tuned, "first_step = dt"))
    t_best, best_variant = min(cands)
    # Ours again after the scipy baselines (seconds later), the time being the median of
    # both sets: 9 back-to-back calls of a few ms sample one instant of a VM whose speed
    # changes by up to 2.4x for seconds at a time (one set alone once read 2.5x the time
    # the same code took in a separate process minutes later).
    t_before, times_before = t_ours, times_ours
    _, times_after, _ = median_time(ours, repeats)
    times_ours = times_before + times_after
    t_ours = float(np.median(times_ours))
    la1 = load1()
    log(f"    scipy ZOH ({n} solve_ivp calls, rtol {rtol:.0e}): {t_sp:.3f} s, "
        f"first_step=dt {t_sp_tuned:.3f} s; ours after it {np.median(times_after) * 1e3:.2f} "
        f"ms, median of both sets {t_ours * 1e3:.2f} ms  [load {la1}]")
    return {
        "duration_s": SINGLE_DURATION, "samples": n, "dt": DT,
        "ours_s": t_ours, "ours_times_s": times_ours, "ours_before_scipy_s": t_before,
        "ours_after_scipy_s": float(np.median(times_after)),
        "ours_ms_per_simulated_s": 1e3 * t_ours / SINGLE_DURATION,
        "ours_rhs_evaluations": 4 * n,
        "ours_error": err_ours,
        "dopri5_default_s": t_dd, "dopri5_default_error": err_dd,
        "dopri5_default_info": res_dd.info,
        "reference": f"ours DOPRI5 sampled rtol={REF_RTOL:g} atol={REF_ATOL:g}",
        "reference_s": t_ref, "reference_info": ref.info,
        "reference_check_rk4_16_substeps_error": err_ref_check,
        "active_states": [int(j) for j in np.flatnonzero(mask)],
        "scipy_rtol": rtol, "scipy_atol": "rtol * per-state max |x| of the reference",
        "scipy_matched": matched,
        "scipy_error": err_sp, "scipy_nfev": info_sp["nfev"], "scipy_calls": n,
        "scipy_ladder": tried,
        "scipy_s": t_sp, "scipy_times_s": times_sp,
        "scipy_first_step_dt_s": t_sp_tuned, "scipy_first_step_dt_times_s": times_sp_tuned,
        "scipy_first_step_dt_error": err_tuned, "scipy_first_step_dt_nfev": info_tuned["nfev"],
        "scipy_baseline_variant": best_variant, "scipy_baseline_s": t_best,
        "speedup_vs_scipy": t_best / t_ours,
        "speedup_vs_scipy_default_first_step": t_sp / t_ours,
        "dopri5_default_speedup_vs_scipy": t_best / t_dd,
        "scipy_timed_duration_s": SINGLE_DURATION, "scipy_scaled": False,
        "repeats": repeats, "scipy_repeats": sp_repeats,
        "spread_s": {"ours_rk4": spread(times_ours), "ours_dopri5_default": spread(times_dd),
                     "reference": spread(times_ref), "scipy_zoh": spread(times_sp),
                     "scipy_zoh_first_step_dt": spread(times_sp_tuned)},
        "package_indices": res.indices.to_dict(),
        "load_start": la0, "load_end": la1,
    }


# --------------------------------------------------------------------------------------
# 1b. single run, continuous control
# --------------------------------------------------------------------------------------
def bench_single_continuous(cfg, quick, log):
    repeats = 5 if quick else 9
    la0 = load1()
    n = int(round(SINGLE_DURATION / DT))
    run = lambda **kw: simulate(cfg, SCENARIO, duration=SINGLE_DURATION, **kw)  # noqa: E731
    ref = run(method="dopri5", rtol=REF_RTOL, atol=REF_ATOL)
    run()
    run(method="dopri5")
    scale = np.abs(ref.states).max(axis=0)
    mask = active_state_mask(scale)
    err = lambda r: scaled_error(r.states, ref.states, scale, mask)  # noqa: E731

    t_ref, times_ref, _ = median_time(lambda: run(method="dopri5", rtol=REF_RTOL,
                                                  atol=REF_ATOL), 3)
    t_rk4, times_rk4, res_rk4 = median_time(lambda: run(), repeats)
    t_dd, times_dd, res_dd = median_time(lambda: run(method="dopri5"), repeats)
    err_rk4, err_dd = err(res_rk4), err(res_dd)
    # our DOPRI5 at the loosest rtol (atol kept at the default 1e-12) matching RK4's error
    d_rtol, err_dm, _, d_tried, d_matched = loosest(
        LADDER, lambda r: (err(run(method="dopri5", rtol=r)), {}), err_rk4, log, "ours DOPRI5")
    t_dm, times_dm, res_dm = median_time(lambda: run(method="dopri5", rtol=d_rtol), repeats)
    log(f"    ours: RK4 {t_rk4 * 1e3:.2f} ms (error {err_rk4:.2e}); DOPRI5 default "
        f"{t_dd * 1e3:.2f} ms (error {err_dd:.2e}, {res_dd.info['rhs_evaluations']} rhs); "
        f"DOPRI5 rtol {d_rtol:.0e} {t_dm * 1e3:.2f} ms (error {err_dm:.2e})  [load {load1()}]")

    p, y0, atol_of = scipy_problem(cfg, scale, mask)

    def run_sp(rtol):
        sol = baselines.solve_scipy(p, y0, SINGLE_DURATION, rtol, atol_of(rtol), t_eval=ref.t)
        if not sol.success or sol.y.shape[1] != len(ref.t):
            return math.inf, {"nfev": int(sol.nfev), "ok": False}
        return scaled_error(sol.y.T, ref.states, scale, mask), {"nfev": int(sol.nfev),
                                                                 "ok": True, "ys": sol.y.T}

    scipy = {}
    for label, target in (("rk4", err_rk4), ("dopri5_default", err_dd)):
        rtol, e, info, tried, matched = loosest(LADDER, run_sp, target, log,
                                                f"scipy RK45 (vs ours {label})")
        t_sp, times_sp, sol = median_time(
            lambda: baselines.solve_scipy(p, y0, SINGLE_DURATION, rtol, atol_of(rtol)), 3)
        scipy[label] = {"rtol": rtol, "error": e, "matched": matched, "ladder": tried,
                        "s": t_sp, "times_s": times_sp, "nfev": int(sol.nfev),
                        "steps": int(len(sol.t) - 1),
                        "final_error_timed": scaled_error(sol.y[:, -1], ref.states[-1],
                                                          scale, mask),
                        "ys": info.get("ys")}
    # for scale only (not accuracy-matched): scipy forced onto steps <= dt
    r0 = scipy["rk4"]["rtol"]
    t_grid, times_grid, sol_grid = median_time(lambda: baselines.solve_scipy(
        p, y0, SINGLE_DURATION, r0, atol_of(r0), max_step=DT), 3)

    pairs = {
        "rk4": (t_rk4, scipy["rk4"]["s"]),
        "dopri5_default": (t_dd, scipy["dopri5_default"]["s"]),
        "dopri5_matched_to_rk4": (t_dm, scipy["rk4"]["s"]),
    }
    speedups = {k: t_sp / t_o for k, (t_o, t_sp) in pairs.items()}
    best = max(speedups, key=speedups.get)

    # indices of the disturbed coordinate from the sampled trajectories
    r = BUILTIN_SCENARIOS[SCENARIO].resolved_amplitude

    def idx(states):
        xc = states[:, 1]
        return {"overshoot": float(xc.max() / r - 1.0),
                "peak_displacement": float(np.abs(xc).max()),
                "peak_current": float(np.abs(states[:, 12:16]).max())}

    i_ref = idx(ref.states)
    index_err = {name: {k: abs(v - i_ref[k]) / abs(i_ref[k]) for k, v in idx(st).items()}
                 for name, st in (("ours_rk4", res_rk4.states), ("ours_dopri5_default",
                                                                 res_dd.states),
                                  ("scipy_at_rk4", scipy["rk4"]["ys"]),
                                  ("scipy_at_dopri5_default", scipy["dopri5_default"]["ys"]))
                 if st is not None}
    for v in scipy.values():
        v.pop("ys")
    la1 = load1()
    log(f"    scipy RK45: at RK4's error {scipy['rk4']['s'] * 1e3:.1f} ms (rtol "
        f"{scipy['rk4']['rtol']:.0e}), at DOPRI5's {scipy['dopri5_default']['s'] * 1e3:.1f} ms"
        f" (rtol {scipy['dopri5_default']['rtol']:.0e})  [load {la1}]")
    return {
        "duration_s": SINGLE_DURATION, "dt": DT,
        "reference": f"ours DOPRI5 continuous rtol={REF_RTOL:g} atol={REF_ATOL:g}",
        "reference_s": t_ref, "reference_info": ref.info,
        "active_states": [int(j) for j in np.flatnonzero(mask)],
        "rk4_s": t_rk4, "rk4_times_s": times_rk4, "rk4_error": err_rk4,
        "rk4_rhs_evaluations": 4 * n,
        "dopri5_default_s": t_dd, "dopri5_default_times_s": times_dd,
        "dopri5_default_error": err_dd, "dopri5_default_info": res_dd.info,
        "dopri5_matched_rtol": d_rtol, "dopri5_matched_atol": 1e-12,
        "dopri5_matched_s": t_dm, "dopri5_matched_times_s": times_dm,
        "dopri5_matched_error": err_dm, "dopri5_matched_info": res_dm.info,
        "dopri5_matched_found": d_matched, "dopri5_ladder": d_tried,
        "scipy": scipy,
        "scipy_max_step_dt_s": t_grid, "scipy_max_step_dt_nfev": int(sol_grid.nfev),
        "speedups": speedups, "best": best,
        "best_ms_per_simulated_s": 1e3 * pairs[best][0] / SINGLE_DURATION,
        "best_speedup_vs_scipy": speedups[best],
        "fastest_ours_ms_per_simulated_s": 1e3 * min(t_rk4, t_dd, t_dm) / SINGLE_DURATION,
        "index_rel_err_vs_ref": index_err,
        "package_indices_rk4": res_rk4.indices.to_dict(),
        "repeats": repeats,
        "spread_s": {"ours_rk4": spread(times_rk4), "ours_dopri5_default": spread(times_dd),
                     "ours_dopri5_matched": spread(times_dm), "reference": spread(times_ref),
                     **{f"scipy_{k}": spread(v["times_s"]) for k, v in scipy.items()},
                     "scipy_max_step_dt": spread(times_grid)},
        "load_start": la0, "load_end": la1,
    }


# --------------------------------------------------------------------------------------
# 2. batch
# --------------------------------------------------------------------------------------
def batch_cases(N):
    return {"scenario": "step", "amplitude": np.geomspace(1e-6, 2e-4, N),
            "duration": BATCH_DURATION}


def rk4_block_call(y, P, S, n_steps, sampled=False):
    """``rk4_block`` (continuous or sampled control, dt = DT, no recording) on (rows, M)
    arrays; ``y`` is overwritten with the final states. Works with both kernel
    generations (the newer one takes the sampled controller's options ``ctl``)."""
    acc = np.empty((metrics.N_ACC, y.shape[1]))
    ctl = (Solver(dt=DT).control_options(),) if hasattr(Solver, "control_options") else ()
    rk4_block(y, P, S, n_steps, DT, 1, sampled, *ctl, acc, np.empty((0, N_STATES)),
              np.empty((0, 4)))
    return y


def ours_final_states(P, Y, S, cols, n_steps, sampled=False):
    """Final states of the columns ``cols`` through the compiled ``rk4_block`` (the same
    _rk4_core that run_batch uses; ``simulate_arrays`` returns indices only)."""
    y = np.ascontiguousarray(Y[:, cols])
    rk4_block_call(y, np.ascontiguousarray(P[:, cols]), np.ascontiguousarray(S[:, cols]),
                   n_steps, sampled)
    return y.T.copy()


def spread(values):
    """Median, repeats and spread (min, max, quartiles) of a list of numbers."""
    v = np.asarray(values, dtype=float)
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return {"median": float(med), "repeats": int(v.size), "min": float(v.min()),
            "max": float(v.max()), "q1": float(q1), "q3": float(q3)}


def bench_batch(cfg, quick, log, sampled):
    """N runs of 0.3 s: ours (simulate_batch, and simulate_arrays on the packed arrays)
    against a vectorised NumPy RK4, the JAX RK4 written for speed (sharded over two host
    devices, in chunks) and the naive jax.vmap of a jitted per-run RK4, all with the
    controller of ``sampled``: True, the sampled controller at the 10 kHz control rate (the
    voltage computed once per step and held, as in the single-run headline; the baselines
    hold it the same way), False, continuous control (the voltage evaluated at every RK4
    stage). Every baseline repeat is bracketed by two of our calls; wall and CPU time
    (``time.process_time``, all threads) of every call are kept. The final states of a
    subset of runs are checked against ours."""
    import numba

    N = 2000 if quick else 10000
    n_steps = int(round(BATCH_DURATION / DT))
    solver = Solver(method="rk4", dt=DT, sampled=sampled)
    cases = batch_cases(N)
    ours_cores = int(numba.get_num_threads())
    res = {"N": N, "steps": n_steps, "duration_s": BATCH_DURATION, "sampled": sampled,
           "cases": "{'scenario': 'step', 'amplitude': geomspace(1e-6, 2e-4, N), "
                    "'duration': 0.3}", "load_start": load1(), "ours_cores": ours_cores}

    simulate_batch(cfg, batch_cases(64), solver=solver)  # warm-up (cache load, threads)
    t_pack, times_pack, packed = median_time(lambda: pack_cases(cfg, cases), 3)
    P, Y, S = packed.p, packed.y0, packed.spec
    t_raw, times_raw, out = median_time(lambda: simulate_arrays(P, Y, S, solver), 3)
    # Ours (simulate_batch) is timed right before and after every repeat of a baseline:
    # this VM's speed drifts over minutes, and each ratio then compares times taken under
    # the same conditions (the median of the per-repeat ratios is the speedup).
    ours_times, ours_cpu, last = [], [], {}

    def ours():
        c0, t0 = time.process_time(), time.perf_counter()
        last["result"] = simulate_batch(cfg, cases, solver=solver)
        ours_times.append(time.perf_counter() - t0)
        ours_cpu.append(time.process_time() - c0)

    def bracketed(baseline, scale=1.0, repeats=BASELINE_REPEATS, cores=1):
        """``repeats`` repeats of ``baseline`` (times x ``scale``), each between two of our
        calls (ours is timed once more first, right before). Per repeat: the wall ratio
        (its wall time / the mean of our two around it), the CPU ratio (the same with CPU
        times) and the per-core ratio (wall x ``cores`` / (our wall x our cores))."""
        times, cpus, ratios, cpu_ratios, per_core = [], [], [], [], []
        ours()
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            baseline()
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            ours()
            w_ours = 0.5 * (ours_times[-2] + ours_times[-1])
            c_ours = 0.5 * (ours_cpu[-2] + ours_cpu[-1])
            ratios.append(times[-1] * scale / w_ours)
            cpu_ratios.append(cpus[-1] * scale / c_ours)
            per_core.append(times[-1] * scale * cores / (w_ours * ours_cores))
        return {"times": times, "cpu": cpus, "ratios": ratios, "cpu_ratios": cpu_ratios,
                "per_core": per_core}

    def row(name, b, scale, cores, timed_steps):
        """The summary of one baseline row (``details.batch.rows``)."""
        w = np.asarray(b["times"]) * scale
        c = np.asarray(b["cpu"]) * scale
        return {"name": name, "cores_used": cores, "timed_steps": timed_steps,
                "scale": scale, "wall_s": spread(w), "cpu_s": spread(c),
                "runs_per_s_wall": N / float(np.median(w)),
                "runs_per_s_cpu": N / float(np.median(c)),
                "cpu_over_wall": spread(c / w),
                "speedup": spread(b["ratios"]), "speedup_cpu": spread(b["cpu_ratios"]),
                "speedup_per_core": spread(b["per_core"])}

    ours()
    br = last["result"]
    same = all(np.array_equal(np.asarray(br.indices[name], dtype=float), out[j],
                              equal_nan=True) for j, name in enumerate(metrics.INDEX_NAMES))
    res.update(pack_s=t_pack, pack_times_s=times_pack, batch_wall_time_s_reported=br.wall_time_s,
               raw_s=t_raw, raw_times_s=times_raw, raw_runs_per_s=N / t_raw,
               batch_and_raw_indices_identical=bool(same),
               ours_all_stable=bool(np.all(br.indices["stable"])),
               ours_touchdowns=int(np.sum(br.indices["touchdown_axis"] >= 0)))
    log(f"    ours: simulate_batch N={N} {ours_times[0]:.3f} s (packing {t_pack:.3f} s), "
        f"simulate_arrays {t_raw:.3f} s; all stable: {res['ours_all_stable']}, "
        f"indices identical: {same}  [load {load1()}]")

    K = 64
    cols = np.unique(np.linspace(0, N - 1, K).round().astype(int))
    y_ours = ours_final_states(P, Y, S, cols, n_steps, sampled)
    rows = {}

    # Baseline A: vectorised NumPy RK4 over the same N runs. Fixed-step RK4 costs exactly
    # steps x (cost of one step), so the baselines are timed over a third of the steps
    # (quick mode: a tenth) and scaled: shorter repeats, each bracketed by our calls, and
    # more of them (see BASELINE_REPEATS). The full mode also times one full-length repeat,
    # bracketed the same way: the check that the scaling holds.
    base_steps = 300 if quick else BASELINE_STEPS
    scale = n_steps / base_steps
    Pn, Yn = P.T.copy(), Y.T.copy()  # (N, N_PARAMS), (N, 16)
    baselines.rk4_numpy(Yn[:16], Pn[:16], 2, DT, sampled=sampled)  # warm-up
    b_np = bracketed(lambda: baselines.rk4_numpy(Yn, Pn, base_steps, DT, sampled=sampled),
                     scale, cores=1)
    times_np, ratios_np = b_np["times"], b_np["ratios"]
    rows["numpy"] = row("numpy RK4 (one core)", b_np, scale, 1, base_steps)
    t_np = float(np.median(times_np))
    t_np_full = t_np * scale
    res.update(numpy_timed_steps=base_steps, numpy_s_measured=t_np, numpy_times_s=times_np,
               numpy_cpu_times_s=b_np["cpu"],
               numpy_s=t_np_full, numpy_runs_per_s=N / t_np_full,
               numpy_speedup=float(np.median(ratios_np)), numpy_speedup_per_repeat=ratios_np,
               numpy_speedup_raw=t_np_full / t_raw)
    log(f"    numpy: {base_steps} steps in {t_np:.3f} s (median of {len(times_np)}) -> "
        f"{t_np_full:.2f} s for {n_steps}; ratios to ours around each: "
        f"{', '.join(f'{r:.1f}' for r in ratios_np)}  [load {load1()}]")
    if base_steps != n_steps and not quick:
        b_full = bracketed(lambda: baselines.rk4_numpy(Yn, Pn, n_steps, DT, sampled=sampled),
                           repeats=1, cores=1)
        times_full, ratio_full = b_full["times"], b_full["ratios"]
        res.update(numpy_full_length_s=times_full[0],
                   numpy_full_length_over_scaled=times_full[0] / t_np_full,
                   numpy_speedup_full_length=ratio_full[0])
        log(f"    numpy, one full-length repeat ({n_steps} steps): {times_full[0]:.2f} s, "
            f"{times_full[0] / t_np_full:.3f} x the scaled median; its ratio to ours "
            f"around it {ratio_full[0]:.1f}  [load {load1()}]")
    y_np = baselines.rk4_numpy(Yn[cols], Pn[cols], n_steps, DT, sampled=sampled)
    d_np, d_np_zero = rel_diff_runs(y_np, y_ours)
    res.update(numpy_max_rel_diff=d_np, numpy_max_abs_diff_noise_states=d_np_zero)
    log(f"    numpy final states ({len(cols)} runs, {n_steps} steps) vs ours: max rel diff "
        f"{d_np:.2e}")

    res["jax"] = None
    res["jax_naive"] = None
    if baselines.jax_available():
        import jax

        # Baseline B: the JAX RK4 written for speed (16 separate state arrays, phase by
        # rotation, the runs split over the host devices, chunks of JAX_CHUNK runs).
        f = baselines.make_jax_rk4_sharded(DT, sampled=sampled)
        t0 = time.perf_counter()
        f(Yn, Pn, base_steps)  # compile (or load from JAX's cache), excluded from timing
        t_compile = time.perf_counter() - t0
        b_jax = bracketed(lambda: f(Yn, Pn, base_steps), scale, cores=f.devices)
        rows["jax"] = row(f"jax sharded RK4 ({f.devices} devices, chunk {f.chunk})", b_jax,
                          scale, f.devices, base_steps)
        t_jax = float(np.median(b_jax["times"])) * scale
        y_jax = f(Yn, Pn, n_steps)[cols]  # all N runs, all steps; the same compiled code
        d_jax, d_jax_zero = rel_diff_runs(y_jax, y_ours)
        res["jax"] = {"version": jax.__version__, "devices": [str(d) for d in jax.devices()],
                      "devices_used": f.devices, "chunk": f.chunk,
                      "compile_plus_first_run_s": t_compile, "timed_steps": base_steps}
        res.update(jax_s=t_jax, jax_times_s=b_jax["times"], jax_cpu_times_s=b_jax["cpu"],
                   jax_runs_per_s=N / t_jax,
                   jax_speedup=float(np.median(b_jax["ratios"])),
                   jax_speedup_per_repeat=b_jax["ratios"],
                   jax_speedup_raw=t_jax / t_raw,
                   jax_max_rel_diff=d_jax, jax_max_abs_diff_noise_states=d_jax_zero)
        log(f"    jax sharded ({f.devices} devices, chunk {f.chunk}): {base_steps} steps, "
            f"median {t_jax / scale:.3f} s -> {t_jax:.2f} s for {n_steps}; ratios to ours "
            f"around each {', '.join(f'{r:.1f}' for r in b_jax['ratios'])}; final states vs "
            f"ours: max rel diff {d_jax:.2e} (compile {t_compile:.1f} s)  [load {load1()}]")

        # Baseline C: the naive JAX RK4 (vmap of a jitted per-run RK4, one device)
        g = baselines.make_jax_rk4(base_steps, DT, sampled=sampled)
        t0 = time.perf_counter()
        g(Yn, Pn)
        t_compile_n = time.perf_counter() - t0
        b_nv = bracketed(lambda: g(Yn, Pn), scale, cores=1)
        rows["jax_naive"] = row("jax naive vmap+jit RK4 (one device)", b_nv, scale, 1,
                                base_steps)
        t_nv = float(np.median(b_nv["times"])) * scale
        y_nv = baselines.make_jax_rk4(n_steps, DT, sampled=sampled)(Yn[cols], Pn[cols])
        d_nv, d_nv_zero = rel_diff_runs(np.asarray(y_nv), y_ours)
        res["jax_naive"] = {"compile_plus_first_run_s": t_compile_n, "timed_steps": base_steps,
                            "s": t_nv, "times_s": b_nv["times"], "cpu_times_s": b_nv["cpu"],
                            "runs_per_s": N / t_nv,
                            "speedup": float(np.median(b_nv["ratios"])),
                            "speedup_per_repeat": b_nv["ratios"],
                            "speedup_raw": t_nv / t_raw, "max_rel_diff": d_nv,
                            "max_abs_diff_noise_states": d_nv_zero}
        log(f"    jax naive: {base_steps} steps, median {t_nv / scale:.3f} s -> {t_nv:.2f} s "
            f"for {n_steps}; ratios to ours around each "
            f"{', '.join(f'{r:.1f}' for r in b_nv['ratios'])}; final states vs ours: max rel "
            f"diff {d_nv:.2e}  [load {load1()}]")
    else:
        res.update(jax_s=None, jax_times_s=None, jax_runs_per_s=None, jax_speedup=None,
                   jax_speedup_per_repeat=None, jax_speedup_raw=None, jax_max_rel_diff=None)
        log("    jax: not importable, skipped (pip install jax)")
    t_b = float(np.median(ours_times))
    res.update(ours_s=t_b, ours_times_s=ours_times, ours_cpu_times_s=ours_cpu,
               ours_runs_per_s=N / t_b)
    rows = {"ours": {"name": f"ours simulate_batch ({ours_cores} threads)",
                     "cores_used": ours_cores, "timed_steps": n_steps, "scale": 1.0,
                     "wall_s": spread(ours_times), "cpu_s": spread(ours_cpu),
                     "runs_per_s_wall": N / t_b,
                     "runs_per_s_cpu": N / float(np.median(ours_cpu)),
                     "cpu_over_wall": spread(np.asarray(ours_cpu) / np.asarray(ours_times))},
            "pack_cases": {"name": "of which pack_cases", "wall_s": spread(times_pack)},
            "simulate_arrays": {"name": "ours simulate_arrays (packed arrays)",
                                "cores_used": ours_cores, "wall_s": spread(times_raw),
                                "runs_per_s_wall": N / t_raw},
            **rows}
    res["rows"] = rows
    log(f"    ours: simulate_batch median of {len(ours_times)} ({t_b:.3f} s): "
        f"{N / t_b:.0f} runs/s (CPU {N / float(np.median(ours_cpu)):.0f} runs/s)")
    res["checked_runs"] = int(len(cols))
    res["load_end"] = load1()
    return res


def bench_vector_evidence(cfg, log):
    """Per run and step, one thread, sampled control (the headline's): the single-run
    kernel (block width 1) against the batch kernel (blocks of BLOCK runs). A ratio well
    above 1 means the block kernel's SIMD path (packed instructions, see
    cold_start.count_simd) is the one that runs."""
    import numba

    la0 = load1()
    n_steps = int(round(BATCH_DURATION / DT))
    solver = Solver(method="rk4", dt=DT, sampled=True)
    packed = pack_cases(cfg, batch_cases(16 * BLOCK))
    P, Y, S = packed.p, packed.y0, packed.spec
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        simulate_arrays(P, Y, S, solver)
        t_blk, _, _ = median_time(lambda: simulate_arrays(P, Y, S, solver), 3)

        def one():
            for c in range(8):
                rk4_block_call(np.ascontiguousarray(Y[:, c:c + 1]),
                               np.ascontiguousarray(P[:, c:c + 1]),
                               np.ascontiguousarray(S[:, c:c + 1]), n_steps, sampled=True)

        one()
        t_one, _, _ = median_time(one, 3)
    finally:
        numba.set_num_threads(threads)
    ns_blk = 1e9 * t_blk / (P.shape[1] * n_steps)
    ns_one = 1e9 * t_one / (8 * n_steps)
    log(f"    one thread, per run and step: block of {BLOCK} {ns_blk:.1f} ns, single-run "
        f"kernel {ns_one:.1f} ns -> {ns_one / ns_blk:.2f}x  [load {load1()}]")
    return {"ns_per_run_step_block": ns_blk, "ns_per_run_step_single": ns_one,
            "block_gain": ns_one / ns_blk, "runs_block": int(P.shape[1]), "runs_single": 8,
            "load_start": la0, "load_end": load1()}


def check_transcriptions(cfg):
    """The baselines' right-hand sides against the compiled one on random states of a run
    with load and unbalance (fig11_unbalance): max relative difference per state row."""
    from ambrotor.model.rotor import closed_loop_rhs, control_voltages, plant_rhs

    p, y0, _ = pack_run(cfg, BUILTIN_SCENARIOS["fig11_unbalance"], duration=0.1)
    rng = np.random.default_rng(1)
    M = 64
    P = np.repeat(p[:, None], M, axis=1)
    h = cfg.bearing.gap
    Yr = np.zeros((N_STATES, M))
    Yr[[1, 4]] = rng.uniform(-0.3 * h, 0.3 * h, (2, M))
    Yr[[7, 10]] = rng.uniform(-0.3 * h / 0.15, 0.3 * h / 0.15, (2, M)) * 0.1
    Yr[[0, 3, 6, 9]] = rng.normal(0, 1e-6, (4, M))
    Yr[[2, 5, 8, 11]] = rng.normal(0, 1e-2, (4, M))
    Yr[12:] = rng.uniform(-0.05, 0.05, (4, M))
    t = 0.0123
    ours = np.empty_like(Yr)
    closed_loop_rhs(t, np.ascontiguousarray(Yr), P, np.empty((4, M)), ours)
    sc = np.abs(ours).max(axis=1, keepdims=True)
    sc[sc == 0] = 1.0
    d_np = float((np.abs(baselines.rhs_numpy(t, Yr, P) - ours) / sc).max())
    single = np.stack([baselines.rhs_single(t, Yr[:, k], list(P[:, k])) for k in range(M)], 1)
    d_single = float((np.abs(single - ours) / sc).max())
    # the held-voltage plant
    U = np.empty((4, M))
    control_voltages(np.ascontiguousarray(Yr), P, U)
    held = np.empty_like(Yr)
    plant_rhs(t, np.ascontiguousarray(Yr), U, P, held)
    sch = np.abs(held).max(axis=1, keepdims=True)
    sch[sch == 0] = 1.0
    u_single = np.array([baselines.control_single(Yr[:, k], list(P[:, k])) for k in range(M)]).T
    held_single = np.stack([baselines.plant_rhs_held(t, Yr[:, k], list(P[:, k]),
                                                     tuple(U[:, k])) for k in range(M)], 1)
    return {"rhs_numpy": d_np, "rhs_single": d_single,
            "control_single": float((np.abs(u_single - U) / np.abs(U).max()).max()),
            "plant_rhs_held": float((np.abs(held_single - held) / sch).max()),
            "states": M, "scenario": "fig11_unbalance (load and unbalance on), t = 0.0123 s"}


# --------------------------------------------------------------------------------------
# 3. start-up and compile time (subprocesses, one at a time)
# --------------------------------------------------------------------------------------
def _time_command(cmd, env, repeats=5):
    """Wall times of ``repeats`` runs of ``cmd`` (after one untimed run), or a note why not."""
    first = subprocess.run(cmd, capture_output=True, text=True, env=env)  # warms the caches
    if first.returncode != 0:
        tail = (first.stderr or first.stdout).strip().splitlines()[-1:] or [""]
        return None, f"exit status {first.returncode}: {tail[0][:200]}", first.stdout
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, env=env)
        times.append(time.perf_counter() - t0)
        if r.returncode != 0:
            return None, f"exit status {r.returncode} on a repeat", first.stdout
    return times, None, first.stdout


def bench_startup(log):
    """``ambrotor simulate --json`` with a warm numba cache: in-process, then through
    ``ambrotor daemon`` (started for this, in a folder of its own, and stopped after)."""
    la0 = load1()
    exe = shutil.which("ambrotor")
    out = {"command": "ambrotor simulate --json", "path": exe, "load_start": la0}
    if exe is None:
        out.update(startup_s=None, note="`ambrotor` is not on PATH")
        return out
    cmd = [exe, "simulate", "--json"]
    with tempfile.TemporaryDirectory() as folder:
        env = dict(os.environ, AMBROTOR_RUNTIME_DIR=folder)
        times, note, stdout = _time_command(cmd, dict(env, AMBROTOR_DAEMON="off"))
        if times is None:
            out.update(startup_s=None, note=note)
            return out
        out.update(startup_s=float(np.median(times)), times_s=times)
        log(f"    ambrotor simulate --json, in-process: {out['startup_s']:.2f} s (median of 5)")
        started = subprocess.run([exe, "daemon", "start"], capture_output=True, text=True,
                                 env=env)
        try:
            if started.returncode != 0:
                out["daemon_note"] = started.stderr.strip()[:200]
            else:
                d_times, d_note, d_stdout = _time_command(cmd, env)
                if d_times is None:
                    out["daemon_note"] = d_note
                else:
                    out.update(startup_daemon_s=float(np.median(d_times)),
                               times_daemon_s=d_times,
                               daemon_same_json=json.loads(d_stdout) == json.loads(stdout))
                    log(f"    the same through `ambrotor daemon`: "
                        f"{out['startup_daemon_s']:.3f} s (median of 5), same JSON: "
                        f"{out['daemon_same_json']}")
        finally:
            subprocess.run([exe, "daemon", "stop"], capture_output=True, env=env)
    out["load_end"] = load1()
    return out


def _cold_start(call, fresh, simd=False):
    """Run bench/cold_start.py in a fresh interpreter; fresh: empty NUMBA_CACHE_DIR."""
    args = [sys.executable, str(HERE / "cold_start.py"), call] + (["--simd"] if simd else [])
    with tempfile.TemporaryDirectory(prefix="ambrotor-numba-cache-") as tmp:
        env = dict(os.environ)
        if fresh:
            env["NUMBA_CACHE_DIR"] = tmp
        t0 = time.perf_counter()
        r = subprocess.run(args, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if r.returncode != 0:
        return {"wall_s": wall, "rc": r.returncode,
                "error": (r.stderr.strip().splitlines() or [""])[-1][:300]}
    res = json.loads(r.stdout.strip().splitlines()[-1])
    res.update(wall_s=wall, rc=0)
    return res


def bench_compile(log):
    """First calls in fresh interpreters with an empty numba cache (everything compiled),
    ``simulate`` and ``simulate_batch`` in separate processes, then the same with the warm
    cache; the batch process also counts the batch kernel's SIMD instructions."""
    out = {"load_start": load1()}
    for call in ("simulate", "batch"):
        cold = _cold_start(call, fresh=True, simd=(call == "batch"))
        log(f"    fresh cache, first {call}: " + (
            f"{cold['first_call_s']:.1f} s (process {cold['wall_s']:.1f} s)"
            if cold["rc"] == 0 else f"failed: {cold.get('error')}") + f"  [load {load1()}]")
        _cold_start(call, fresh=False)  # make sure the package cache holds this path
        warm = _cold_start(call, fresh=False)
        out[call] = {"cold": cold, "warm": warm}
    out["load_end"] = load1()
    return out


# --------------------------------------------------------------------------------------
def _row_stat(b, row, stat):
    """The median of ``stat`` of the batch row ``row`` (None if the row is missing)."""
    r = b["rows"].get(row)
    return None if r is None else r[stat]["median"]


def check_target(key, value):
    op, thr = TARGETS[key]
    if value is None:
        return "n/a"
    ok = value < thr if op == "<" else value >= thr
    return ("MET" if ok else "MISSED") + f" (target {op} {thr:g})"


def _clean(obj):
    """JSON-safe copy: NaN -> None, +-inf -> "inf"/"-inf", numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    return obj


def write_json_atomic(path: Path, data):
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(_clean(data), fh, indent=2, allow_nan=False)
            fh.write("\n")
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="batch N = 2000, fewer repeats, no fresh-cache compile or SIMD "
                         "count (under two minutes once compiled)")
    ap.add_argument("--wait-idle", type=float, default=0.0, metavar="SECONDS",
                    help="wait up to SECONDS for the 1-min load average to fall below 0.5 "
                         "before measuring (default 0: start at once)")
    ap.add_argument("--output", default=str(HERE / "results.json"),
                    help="where to write the JSON results (default bench/results.json)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()

    def log(msg=""):
        print(msg, flush=True)

    machine = machine_info()
    import numba

    machine["numba"] = numba.__version__
    machine["numba_threads"] = numba.config.NUMBA_NUM_THREADS
    machine["numba_svml"] = bool(numba.config.USING_SVML)
    source = source_info()
    load_start = loadavg()
    waited = 0.0
    while args.wait_idle > 0 and load_start and load_start[0] > 0.5 and waited < args.wait_idle:
        if waited == 0.0:
            log(f"waiting up to {args.wait_idle:.0f} s for the machine to go idle "
                f"(load average {load_start})")
        time.sleep(10.0)
        waited += 10.0
        load_start = loadavg()
    log(f"ambrotor benchmark ({'quick' if args.quick else 'full'} mode) on "
        f"{machine['cpu_model']}, {machine['cores']} cores, load average {load_start}"
        + (f" after waiting {waited:.0f} s" if waited else ""))
    log("  " + hostinfo.cpu_line(machine["cpu"]))
    log(f"  ambrotor from {source['ambrotor_path']}: sources of commit "
        f"{(source.get('sources_match_commit') or 'none of the last 30 (modified)')[:10]}"
        f" (repository HEAD {source.get('repo_head', '?')[:10]}); kernel: {KERNEL}")
    if load_start and load_start[0] > 0.5:
        log("  warning: the machine is not idle (1-min load average > 0.5); timings of "
            "this run may be pessimistic")

    cfg = ambrotor.load_preset("l75")
    log("[1/6] transcription check of the baselines")
    transcription = check_transcriptions(cfg)
    log("    max rel diff vs the compiled RHS: " + ", ".join(
        f"{k} {v:.1e}" for k, v in transcription.items() if isinstance(v, float)))
    log("[2/6] single run, sampled control (ZOH at 10 kHz): 1 s, dt = 1e-4, fig9_step")
    ss = bench_single_sampled(cfg, args.quick, log)
    log("[3/6] single run, continuous control: 1 s, dt = 1e-4, fig9_step")
    sc = bench_single_continuous(cfg, args.quick, log)
    log("[4/6] batch: 0.3 s per run, dt = 1e-4, RK4, sampled control at 10 kHz (headline), "
        "then continuous control")
    batch = bench_batch(cfg, args.quick, log, sampled=True)
    batch_cont = bench_batch(cfg, args.quick, log, sampled=False)
    vec = bench_vector_evidence(cfg, log)
    log("[5/6] accuracy of the indices and RK4 convergence")
    acc = accuracy.run_accuracy(cfg, log=lambda m: None)
    log("[6/6] start-up (CLI) and first-call compile time (subprocesses)")
    startup = bench_startup(log)
    if args.quick:
        compile_ = None
        log("    fresh-cache compile and SIMD count: skipped in quick mode")
    else:
        compile_ = bench_compile(log)
    load_end = loadavg()

    # FLOP rate of the batch kernel (raw simulate_arrays, without the packing)
    peak = machine["peak_gflops"]
    run_steps_per_s = batch["raw_runs_per_s"] * batch["steps"]
    achieved = run_steps_per_s * FLOPS_PER_STEP_SAMPLED / 1e9
    achieved_rk4 = run_steps_per_s * (FLOPS_PER_STEP_SAMPLED + RK4_COMBINE_FLOPS_PER_STEP) / 1e9
    achieved_cont = batch_cont["raw_runs_per_s"] * batch_cont["steps"] * FLOPS_PER_STEP / 1e9
    simd = None
    if compile_ is not None:
        simd = compile_["batch"]["cold"].get("simd")

    # ---------------------------------------------------------------- tables
    W = (46, 11, 14, 11, 9, 8)
    rows = [
        ("ours RK4 sampled (simulate, sampled=True)", f"{ss['ours_s'] * 1e3:.2f} ms",
         f"{ss['ours_ms_per_simulated_s']:.2f}", f"{ss['ours_error']:.1e}",
         f"{ss['speedup_vs_scipy']:.0f}", f"{ss['load_end']}"),
        ("ours DOPRI5 sampled (rtol 1e-8)", f"{ss['dopri5_default_s'] * 1e3:.2f} ms",
         f"{ss['dopri5_default_s'] * 1e3 / SINGLE_DURATION:.2f}",
         f"{ss['dopri5_default_error']:.1e}", f"{ss['dopri5_default_speedup_vs_scipy']:.0f}",
         ""),
        ("ours DOPRI5 sampled ref (rtol 1e-10)", f"{ss['reference_s'] * 1e3:.2f} ms",
         f"{ss['reference_s'] * 1e3 / SINGLE_DURATION:.2f}", "(ref)", "", ""),
        (f"scipy RK45 ZOH, {ss['samples']} calls (rtol {ss['scipy_rtol']:.0e})",
         f"{ss['scipy_s'] * 1e3:.0f} ms", f"{ss['scipy_s'] * 1e3 / SINGLE_DURATION:.0f}",
         f"{ss['scipy_error']:.1e}", "", ""),
        ("scipy RK45 ZOH, same, first_step = dt", f"{ss['scipy_first_step_dt_s'] * 1e3:.0f} ms",
         f"{ss['scipy_first_step_dt_s'] * 1e3 / SINGLE_DURATION:.0f}",
         f"{ss['scipy_first_step_dt_error']:.1e}", "", ""),
    ]
    log("")
    log("(a) single run, SAMPLED control (zero-order hold, 10 kHz), fig9_step, 1 s simulated")
    print_table(log, ("method", "time", "ms/sim-s", "error", "speedup", "load"), rows, W)
    log(f"  speedup = scipy baseline ({ss['scipy_baseline_variant']}, the faster variant at "
        f"matched accuracy) / ours; error = max over samples and moving states of |x - x_ref|"
        f" / max|x_ref|")
    log("  reference check: RK4 with 16 substeps vs reference "
        f"{ss['reference_check_rk4_16_substeps_error']:.1e}"
        f"; scipy nfev {ss['scipy_nfev']} (default first step), "
        f"{ss['scipy_first_step_dt_nfev']} (first_step = dt); ours {ss['ours_rhs_evaluations']}")

    spd = sc["speedups"]
    rows = [
        ("ours RK4 continuous", f"{sc['rk4_s'] * 1e3:.2f} ms",
         f"{sc['rk4_s'] * 1e3 / SINGLE_DURATION:.2f}", f"{sc['rk4_error']:.1e}",
         f"{spd['rk4']:.1f}", ""),
        ("ours DOPRI5 (default rtol 1e-8, atol 1e-12)", f"{sc['dopri5_default_s'] * 1e3:.2f} ms",
         f"{sc['dopri5_default_s'] * 1e3 / SINGLE_DURATION:.2f}",
         f"{sc['dopri5_default_error']:.1e}", f"{spd['dopri5_default']:.1f}", ""),
        (f"ours DOPRI5 (rtol {sc['dopri5_matched_rtol']:.0e}: RK4's error)",
         f"{sc['dopri5_matched_s'] * 1e3:.2f} ms",
         f"{sc['dopri5_matched_s'] * 1e3 / SINGLE_DURATION:.2f}",
         f"{sc['dopri5_matched_error']:.1e}", f"{spd['dopri5_matched_to_rk4']:.1f}", ""),
        ("ours DOPRI5 ref (rtol 1e-10, atol 1e-14)", f"{sc['reference_s'] * 1e3:.2f} ms",
         f"{sc['reference_s'] * 1e3 / SINGLE_DURATION:.2f}", "(ref)", "", ""),
        (f"scipy RK45 at RK4's error (rtol {sc['scipy']['rk4']['rtol']:.0e})",
         f"{sc['scipy']['rk4']['s'] * 1e3:.1f} ms",
         f"{sc['scipy']['rk4']['s'] * 1e3 / SINGLE_DURATION:.1f}",
         f"{sc['scipy']['rk4']['error']:.1e}", "", ""),
        (f"scipy RK45 at DOPRI5's (rtol {sc['scipy']['dopri5_default']['rtol']:.0e})",
         f"{sc['scipy']['dopri5_default']['s'] * 1e3:.1f} ms",
         f"{sc['scipy']['dopri5_default']['s'] * 1e3 / SINGLE_DURATION:.1f}",
         f"{sc['scipy']['dopri5_default']['error']:.1e}", "", ""),
        ("scipy RK45, max_step = dt (*)", f"{sc['scipy_max_step_dt_s'] * 1e3:.0f} ms",
         f"{sc['scipy_max_step_dt_s'] * 1e3 / SINGLE_DURATION:.0f}", "", "", f"{sc['load_end']}"),
    ]
    log("")
    log("(b) single run, CONTINUOUS control, fig9_step, 1 s simulated")
    print_table(log, ("method", "time", "ms/sim-s", "error", "speedup", "load"), rows, W)
    log(f"  speedup = scipy at the same or smaller error / ours; best: {sc['best']} "
        f"({sc['best_speedup_vs_scipy']:.1f}x, {sc['best_ms_per_simulated_s']:.2f} ms/sim-s)")
    log(f"  (*) not accuracy-matched, for scale only: {sc['scipy_max_step_dt_nfev']} scipy "
        f"right-hand sides vs our RK4's {sc['rk4_rhs_evaluations']}")

    def batch_rows(b):
        rw = b["rows"]
        tb = b["ours_s"]
        o = rw["ours"]
        out = [
            (f"ours simulate_batch N={b['N']} (incl. packing)",
             f"{tb:.3f} s", f"{o['runs_per_s_wall']:.0f}", f"{o['runs_per_s_cpu']:.0f}",
             f"{o['cores_used']}", "1", "1", "1", f"{b['load_start']}"),
            ("  of which pack_cases", f"{b['pack_s']:.3f} s", "", "", "",
             f"{b['pack_s'] / tb:.3f}", "", "", ""),
            ("ours simulate_arrays (packed arrays)", f"{b['raw_s']:.3f} s",
             f"{b['raw_runs_per_s']:.0f}", "", f"{o['cores_used']}", f"{b['raw_s'] / tb:.2f}",
             "", "", ""),
        ]
        for key in ("numpy", "jax", "jax_naive"):
            r = rw.get(key)
            if r is None:
                out.append((f"{key}: not importable", "n/a", "n/a", "n/a", "", "n/a", "n/a",
                            "n/a", ""))
                continue
            label = r["name"] + (f", {r['timed_steps']} steps x{r['scale']:.3g}"
                                 if r["timed_steps"] != b["steps"] else "")
            out.append((label, f"{r['wall_s']['median']:.2f} s", f"{r['runs_per_s_wall']:.0f}",
                        f"{r['runs_per_s_cpu']:.0f}", f"{r['cores_used']}",
                        f"{r['speedup']['median']:.1f}", f"{r['speedup_cpu']['median']:.1f}",
                        f"{r['speedup_per_core']['median']:.1f}", ""))
        out[-1] = out[-1][:-1] + (f"{b['load_end']}",)
        return out

    blank = ("",) * 8
    rows = ([("SAMPLED control (10 kHz, zero-order hold; headline):",) + blank]
            + batch_rows(batch)
            + [("CONTINUOUS control (voltage at every stage):",) + blank]
            + batch_rows(batch_cont))
    log("")
    log("(c) batch: N runs of 0.3 s (3000 RK4 steps), the sampled controller at 10 kHz (the "
        "headline; the baselines hold the voltage too), then continuous control")
    log("  " + hostinfo.cpu_line(machine["cpu"]))
    print_table(log, ("method", "wall", "runs/s", "runs/CPU-s", "cores", "ratio", "ratio CPU",
                      "per core", "load"), rows, (58, 9, 9, 11, 6, 7, 10, 9, 7))
    log(f"  ratio: for the baselines, the median over their {BASELINE_REPEATS} repeats of each "
        "repeat's wall time over the mean of our two simulate_batch calls around it (the "
        "speedup of ours; not the ratio of the median times shown); for our rows, time over "
        "our median. ratio CPU: the same with CPU times (time.process_time, all threads). "
        "per core: their wall x their cores / (our wall x our cores), cores = the cores each "
        "is given (numpy 1, jax sharded its devices, jax naive 1, ours numba's threads)")
    log(f"  one thread, per run and step (sampled): block kernel "
        f"{vec['ns_per_run_step_block']:.1f} ns, single-run kernel "
        f"{vec['ns_per_run_step_single']:.1f} ns ({vec['block_gain']:.2f}x)")
    for label, b in (("sampled", batch), ("continuous", batch_cont)):
        if b.get("numpy_full_length_s") is not None:
            log(f"  numpy, one full-length repeat ({label}): {b['numpy_full_length_s']:.2f} s, "
                f"{b['numpy_full_length_over_scaled']:.3f} x the scaled median, ratio to ours "
                f"around it {b['numpy_speedup_full_length']:.1f}")
        nv = b.get("jax_naive") or {}
        log(f"  final states of {b['checked_runs']} runs vs ours ({label}): numpy "
            f"{b['numpy_max_rel_diff']:.1e}, jax {fmt(b.get('jax_max_rel_diff'))}, jax naive "
            f"{fmt(nv.get('max_rel_diff'))}")

    log("")
    log(f"start-up: ambrotor simulate --json {fmt(startup.get('startup_s'), ' s')}"
        + (f" ({startup.get('note')})" if startup.get("startup_s") is None else "")
        + f", through the daemon {fmt(startup.get('startup_daemon_s'), ' s')}"
        + f"  [load {startup.get('load_end', startup.get('load_start'))}]")
    if compile_ is not None:
        for call in ("simulate", "batch"):
            c, w = compile_[call]["cold"], compile_[call]["warm"]
            if c.get("rc") == 0:
                log(f"first {call} call, empty numba cache: {c['first_call_s']:.1f} s "
                    f"(process {c['wall_s']:.1f} s); warm cache: {w.get('first_call_s', 0):.2f} s "
                    f"(process {w.get('wall_s', 0):.2f} s)")
            else:
                log(f"first {call} call, empty numba cache: failed ({c.get('error')})")
    log("")
    log(f"FLOPs: {FLOPS_PER_RHS} per RHS+controller evaluation and run ({FLOPS_TABLE}; "
        f"the full controller {FLOPS_CONTROL}); per RK4 step {FLOPS_PER_STEP_SAMPLED} with the "
        f"sampled controller (4 plant evaluations, 1 controller of {FLOPS_CONTROL_SAMPLED}, "
        f"12 for the phase rotations), "
        f"{FLOPS_PER_STEP} with the continuous one")
    log(f"  batch kernel, sampled: {achieved:.2f} GFLOP/s ({achieved_rk4:.2f} with the RK4 "
        f"combinations; continuous {achieved_cont:.2f}); peak {peak:.1f} GFLOP/s "
        f"({machine['isa_assumed']}, "
        f"{machine['clock_ghz_assumed']:.2f} GHz, {machine['cores']} cores) -> "
        f"{100 * achieved / peak:.2f} % ({100 * achieved / machine['peak_gflops_avx2']:.2f} % "
        f"of the AVX2 peak {machine['peak_gflops_avx2']:.1f})")
    if simd is not None:
        if "error" in simd:
            log(f"  SIMD: inspection failed: {simd['error']}")
        else:
            log("  SIMD (_rk4_step, the RK4 physics, static count): "
                f"{simd['vdivpd_wide']} vdivpd and "
                f"{simd['fma_pd_wide']} packed FMAs on ymm/zmm (zmm used: {simd['zmm_used']}); "
                f"{simd['packed_wide_arith']} packed ymm/zmm arithmetic, "
                f"{simd['scalar_sd_arith']} scalar (incl. {simd['vdivsd']} vdivsd)")
    log("")
    accuracy.print_accuracy(acc, log)

    single_ms = ss["ours_ms_per_simulated_s"]
    results = {
        "single_ms_per_simulated_s": single_ms,
        "single_speedup_vs_scipy": ss["speedup_vs_scipy"],
        "single_continuous_ms_per_simulated_s": sc["best_ms_per_simulated_s"],
        "single_continuous_speedup_vs_scipy": sc["best_speedup_vs_scipy"],
        "batch_runs_per_s": batch["ours_runs_per_s"],
        "batch_speedup_vs_numpy": batch["numpy_speedup"],
        "batch_speedup_vs_jax": batch.get("jax_speedup"),
        "batch_continuous_runs_per_s": batch_cont["ours_runs_per_s"],
        "batch_continuous_speedup_vs_numpy": batch_cont["numpy_speedup"],
        "batch_continuous_speedup_vs_jax": batch_cont.get("jax_speedup"),
        "batch_speedup_vs_jax_naive": _row_stat(batch, "jax_naive", "speedup"),
        "batch_continuous_speedup_vs_jax_naive": _row_stat(batch_cont, "jax_naive", "speedup"),
        "batch_speedup_per_core": {k: _row_stat(batch, k, "speedup_per_core")
                                   for k in ("numpy", "jax", "jax_naive")},
        "batch_speedup_cpu_time": {k: _row_stat(batch, k, "speedup_cpu")
                                   for k in ("numpy", "jax", "jax_naive")},
        "batch_runs_per_cpu_s": batch["rows"]["ours"]["runs_per_s_cpu"],
        "startup_s": startup.get("startup_s"),
        "startup_daemon_s": startup.get("startup_daemon_s"),
        "compile_s": (compile_["simulate"]["cold"].get("first_call_s")
                      if compile_ is not None else None),
        "compile_batch_s": (compile_["batch"]["cold"].get("first_call_s")
                            if compile_ is not None else None),
        "kernel": KERNEL,
        "flops_per_rhs": FLOPS_PER_RHS,
        "flops_per_step": FLOPS_PER_STEP_SAMPLED,
        "flops_sampled_controller": FLOPS_CONTROL_SAMPLED,
        "flops_per_step_continuous": FLOPS_PER_STEP,
        "achieved_gflops": achieved,
        "peak_gflops": peak,
        "fraction_of_peak": achieved / peak,
        "simd_packed_instructions": (simd.get("simd_packed_instructions")
                                     if simd is not None else None),
        "accuracy": acc,
        "machine": machine,
        "source": source,
        "quick": bool(args.quick),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "loadavg_start": load_start,
        "loadavg_end": load_end,
        "targets": {k: check_target(k, v) for k, v in (
            ("single_ms_per_simulated_s", single_ms),
            ("single_speedup_vs_scipy", ss["speedup_vs_scipy"]),
            ("batch_runs_per_s", batch["ours_runs_per_s"]),
            ("batch_speedup_vs_numpy", batch["numpy_speedup"]),
            ("batch_speedup_vs_jax", batch.get("jax_speedup")))},
        "details": {
            "single_sampled": ss,
            "single_continuous": sc,
            "batch": batch,
            "batch_continuous": batch_cont,
            "achieved_gflops_continuous": achieved_cont,
            "vector_evidence": vec,
            "transcription_check": transcription,
            "startup": startup,
            "compile": compile_,
            "simd": simd,
            "flops_table": FLOPS_TABLE,
            "flops_tables_both_generations": FLOPS_TABLES,
            "phase_rotation_flops_per_step": PHASE_FLOPS_PER_STEP,
            "rk4_combine_flops_per_step_not_counted": RK4_COMBINE_FLOPS_PER_STEP,
            "achieved_gflops_incl_rk4": achieved_rk4,
            "achieved_gflops_with_packing": (batch["ours_runs_per_s"] * batch["steps"]
                                             * FLOPS_PER_STEP_SAMPLED / 1e9),
            "fraction_of_avx2_peak": achieved / machine["peak_gflops_avx2"],
            "waited_for_idle_s": waited,
            "bench_wall_s": time.perf_counter() - t_start,
        },
    }
    if args.quick:
        results["details"]["compile_note"] = (
            "quick mode: fresh-cache compile and SIMD count skipped")
    log("")
    log("targets:")
    for k, v in results["targets"].items():
        log(f"  {k}: {v}")
    out = Path(args.output)
    write_json_atomic(out, results)
    log(f"\nwrote {out} ({time.perf_counter() - t_start:.0f} s, load average {load_end})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
