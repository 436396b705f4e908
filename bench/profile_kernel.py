"""Where the batch kernel spends its time: a sampling profile by compiled function.

Usage::

    python bench/profile_kernel.py            # sampled controller, 480 runs, one thread
    python bench/profile_kernel.py --continuous --runs 960
    python bench/profile_kernel.py --single --repeats 400   # the single run (simulate)

This VM exposes no hardware counters, but ``perf record -e cpu-clock`` samples the
instruction pointer on a timer. numba's compiled code has no symbols for perf, so the
script runs the batch in a child process with an empty numba cache (code loaded from the
cache cannot be inspected), which writes the start address of every compiled function it
used among the batch path's kernels (``KERNELS``) and their machine code; each sample
of compiled code is then given to the listed function that starts last before it
(within the code dumped for it: up to the next listed start, the end of its memory
mapping, or CODE_BYTES). Per function it prints the share of the samples, and how many of
them fall on vector instructions (ymm or zmm registers: AVX2 or AVX-512) versus scalar
ones (``v...sd``): a vectorised
loop that falls back to its scalar copy at run time (the compiler's overlap check between
arrays failing) shows up as scalar samples. Samples in code perf cannot name and that is
none of the listed functions' count as "(other compiled code)". Needs ``perf`` and
``objdump``.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import ctypes
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CODE_BYTES = 60000  # bytes of machine code dumped per function at most (the step kernel
#                    is about 40 000)
DURATION = 0.3  # s per run
DT = 1e-4       # s, the control period and RK4 step


def mapping_end(addr: int) -> int:
    """End address of this process's memory mapping that holds ``addr`` (0: none)."""
    with open("/proc/self/maps") as f:
        for line in f:
            lo, hi = (int(x, 16) for x in line.split()[0].split("-"))
            if lo <= addr < hi:
                return hi
    return 0


def child(runs: int, sampled: bool, repeats: int, out: Path, single: bool = False,
          config_file: str | None = None) -> None:
    """Run the batch (or the single run), then write the compiled functions' addresses and
    code into ``out``."""
    import numba
    import numpy as np

    import ambrotor
    from ambrotor import Solver, pack_cases, simulate, simulate_arrays
    from ambrotor.model import bending, rotor
    from ambrotor.solvers import hardware, metrics, parallel, rk4, stages

    numba.set_num_threads(1)
    config = (ambrotor.load_config(config_file) if config_file
              else ambrotor.load_preset("l75"))
    solver = Solver(method="rk4", dt=DT, sampled=sampled)
    if single:
        # the single run of the benchmark's headline: 1 s, time series kept
        def call():
            simulate(config, "fig9_step", duration=1.0, solver=solver)
        runs, steps = 1, round(1.0 / DT)
    else:
        packed = pack_cases(config, {"scenario": "step", "amplitude": np.geomspace(
            1e-6, 2e-4, runs), "duration": DURATION})

        def call():
            simulate_arrays(packed.p, packed.y0, packed.spec, solver)
        steps = round(DURATION / DT)
    call()  # compiles
    t0 = time.perf_counter()
    for _ in range(repeats):
        call()
    per_step = (time.perf_counter() - t0) / repeats / runs / steps * 1e9
    print(f"{per_step:.1f} ns per run and sample (one thread, under perf)", flush=True)
    # the entries (single run, batch) are the kernels themselves, the sample loop spliced in
    kernels = [*rk4.RK4_COLUMNS.values(), *parallel.RK4_BLOCKS.values(), rk4._rk4_step,
               stages.stage, stages.update_metrics, hardware.measure, metrics.finalize,
               rotor.control_voltages_flat_call, rotor.control_voltages_per_axis_call,
               rotor.unbalance_phase, rk4._modal_stage, rk4._modal_update,
               bending.modal_propagators]
    found = {}
    for disp in kernels:
        for cres in disp.overloads.values():
            lib = cres.library
            for line in lib.get_llvm_str().splitlines():
                m = re.match(r'define [^@]*@"?([^"( ]+)"?\(', line)
                if not m or short_name(m.group(1)).startswith(("cpython", "cfunc")):
                    continue  # the wrappers called from Python
                addr = lib.get_pointer_to_function(m.group(1))
                if addr:
                    found[addr] = m.group(1)
    starts = sorted(found)
    with open(out / "functions.txt", "w") as f:
        for i, addr in enumerate(starts):
            end = min(addr + CODE_BYTES, mapping_end(addr) or addr + 1,
                      starts[i + 1] if i + 1 < len(starts) else addr + CODE_BYTES)
            f.write(f"{addr:x} {end - addr} {found[addr]}\n")
            (out / f"{addr:x}.bin").write_bytes(ctypes.string_at(addr, end - addr))


def short_name(mangled: str) -> str:
    """``ambrotor.solvers.rk4._rk4_step`` from numba's mangled name (its length-prefixed
    components up to the first non-name part)."""
    rest = mangled[3:] if mangled.startswith("_ZN") else mangled
    names = []
    while rest[:1].isdigit():
        digits = re.match(r"\d+", rest).group()
        size = int(digits)
        names.append(rest[len(digits):len(digits) + size])
        rest = rest[len(digits) + size:]
    return ".".join(names) or mangled[:40]


def instruction_kinds(path: Path, base: int) -> tuple[dict, dict]:
    """Address -> 'vector' (on ymm or zmm registers: AVX2 or AVX-512) / 'scalar' /
    'other', and address -> instruction text, for the dumped code at ``path``."""
    dis = subprocess.run(["objdump", "-D", "-b", "binary", "-m", "i386:x86-64",
                          f"--adjust-vma={base:#x}", str(path)],
                         capture_output=True, text=True, check=True).stdout
    kinds, text = {}, {}
    for line in dis.splitlines():
        m = re.match(r"\s+([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(.*)", line)
        if m:
            ins = m.group(2)
            addr = int(m.group(1), 16)
            kinds[addr] = ("vector" if "zmm" in ins or "ymm" in ins else
                           "scalar" if re.match(r"v\w+sd\b", ins) else "other")
            text[addr] = ins
    return kinds, text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=480, help="runs per call (default 480)")
    ap.add_argument("--repeats", type=int, default=10, help="profiled calls (default 10)")
    ap.add_argument("--continuous", action="store_true", help="continuous control")
    ap.add_argument("--single", action="store_true",
                    help="the single run (simulate, 1 s, series kept) instead of the batch")
    ap.add_argument("--config", help="a configuration file (default: the l75 preset)")
    ap.add_argument("--hot", type=int, default=0, metavar="N",
                    help="also list the N instructions with the most samples")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args.runs, not args.continuous, args.repeats, Path(args.child), args.single,
              args.config)
        return 0
    with tempfile.TemporaryDirectory(prefix="ambrotor-prof-") as tmp:
        tmp = Path(tmp)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "cache")}
        cmd = [sys.executable, __file__, "--child", str(tmp), "--runs", str(args.runs),
               "--repeats", str(args.repeats)] + (["--continuous"] if args.continuous else []) \
            + (["--single"] if args.single else []) \
            + (["--config", str(Path(args.config).resolve())] if args.config else [])
        subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-o",
                        str(tmp / "perf.data"), "--"] + cmd, env=env, check=True)
        script = subprocess.run(["perf", "script", "-i", str(tmp / "perf.data"), "-F", "ip,sym"],
                                capture_output=True, text=True, check=True).stdout
        funcs = sorted((int(a, 16), int(size), name) for a, size, name in
                       (line.split() for line in open(tmp / "functions.txt")))
        starts = [a for a, _, _ in funcs]
        kinds, text = {}, {}
        for a, _, _ in funcs:
            k, t = instruction_kinds(tmp / f"{a:x}.bin", a)
            kinds.update(k)
            text.update(t)
        per_ip = collections.Counter()
        per_function = collections.Counter()
        per_kind = collections.defaultdict(collections.Counter)
        total = 0
        for line in script.splitlines():
            fields = line.split()
            if len(fields) < 2 or fields[1] != "[unknown]":
                continue  # not JIT code (Python, numpy, the kernel)
            ip = int(fields[0], 16)
            total += 1
            i = bisect.bisect_right(starts, ip) - 1
            if i < 0 or ip - starts[i] >= funcs[i][1]:
                per_function["(other compiled code)"] += 1
                continue
            name = short_name(funcs[i][2])
            per_function[name] += 1
            per_kind[name][kinds.get(ip, "other")] += 1
            per_ip[ip] += 1
    print(f"{total} samples in compiled code")
    print(f"{'share':>6}  {'vector':>6} {'scalar':>6}  function")
    for name, count in per_function.most_common():
        k = per_kind[name]
        print(f"{100 * count / total:5.1f}%  {k['vector']:6d} {k['scalar']:6d}  {name}")
    if args.hot:
        # (a timer sample lands on the instruction after the one that stalled, roughly)
        print(f"\nthe {args.hot} instructions with the most samples:")
        for ip, count in per_ip.most_common(args.hot):
            i = bisect.bisect_right(starts, ip) - 1
            print(f"{100 * count / total:5.2f}%  {ip - starts[i]:+7x} "
                  f"{short_name(funcs[i][2]).rsplit('.', 1)[-1]:<16} {text.get(ip, '?')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
