"""Where the batch kernel spends its time: a sampling profile by compiled function.

Usage::

    python bench/profile_kernel.py            # sampled controller, 480 runs, one thread
    python bench/profile_kernel.py --continuous --runs 960

This VM exposes no hardware counters, but ``perf record -e cpu-clock`` samples the
instruction pointer on a timer. numba's compiled code has no symbols for perf, so the
script runs the batch in a child process with an empty numba cache (code loaded from the
cache cannot be inspected), which writes the start address of every compiled function it
used; each sample is then given to the function that starts last before it. Per
function it prints the share of the samples, and how many of them fall on 512-bit
(zmm) instructions versus scalar ones (``v...sd``): a vectorised loop that falls back
to its scalar copy at run time (the compiler's overlap check between arrays failing)
shows up as scalar samples. Needs ``perf`` and ``objdump``.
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

CODE_BYTES = 60000  # bytes of machine code dumped per function (enough for the step kernel)


def child(runs: int, sampled: bool, repeats: int, out: Path) -> None:
    """Run the batch, then write the compiled functions' addresses and code into ``out``."""
    import numba
    import numpy as np

    import ambrotor
    from ambrotor import integrate, metrics
    from ambrotor.cases import pack_cases
    from ambrotor.models import rotor
    from ambrotor.simulate import Solver, simulate_arrays

    numba.set_num_threads(1)
    packed = pack_cases(ambrotor.load_preset("l75"), {
        "scenario": "step", "amplitude": np.geomspace(1e-6, 2e-4, runs), "duration": 0.3})
    solver = Solver(method="rk4", dt=1e-4, sampled=sampled)
    simulate_arrays(packed.p, packed.y0, packed.spec, solver)  # compiles
    t0 = time.perf_counter()
    for _ in range(repeats):
        simulate_arrays(packed.p, packed.y0, packed.spec, solver)
    per_step = (time.perf_counter() - t0) / repeats / runs / 3000 * 1e9
    print(f"{per_step:.1f} ns per run and step (one thread, under perf)", flush=True)
    dispatchers = [integrate._rk4_step, integrate._update, integrate._rk4_block_kernel,
                   integrate._rk4_fixed_block, integrate._measure, metrics.finalize,
                   rotor.control_voltages_flat_call]
    with open(out / "functions.txt", "w") as f:
        for disp in dispatchers:
            for cres in disp.overloads.values():
                lib = cres.library
                for line in lib.get_llvm_str().splitlines():
                    m = re.match(r'define [^@]*@"?([^"( ]+)"?\(', line)
                    if not m or short_name(m.group(1)).startswith(("cpython", "cfunc")):
                        continue  # the wrappers called from Python
                    addr = lib.get_pointer_to_function(m.group(1))
                    if addr:
                        f.write(f"{addr:x} {m.group(1)}\n")
                        (out / f"{addr:x}.bin").write_bytes(ctypes.string_at(addr, CODE_BYTES))


def short_name(mangled: str) -> str:
    """``ambrotor.integrate._rk4_step`` from numba's mangled name (its length-prefixed
    components up to the first non-name part)."""
    rest = mangled[3:] if mangled.startswith("_ZN") else mangled
    names = []
    while rest[:1].isdigit():
        digits = re.match(r"\d+", rest).group()
        size = int(digits)
        names.append(rest[len(digits):len(digits) + size])
        rest = rest[len(digits) + size:]
    return ".".join(names) or mangled[:40]


def instruction_kinds(path: Path, base: int) -> dict:
    """Address -> 'zmm' / 'scalar' / 'other' for the dumped code at ``path``."""
    dis = subprocess.run(["objdump", "-D", "-b", "binary", "-m", "i386:x86-64",
                          f"--adjust-vma={base:#x}", str(path)],
                         capture_output=True, text=True, check=True).stdout
    kinds = {}
    for line in dis.splitlines():
        m = re.match(r"\s+([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(.*)", line)
        if m:
            ins = m.group(2)
            kinds[int(m.group(1), 16)] = ("zmm" if "zmm" in ins else
                                          "scalar" if re.match(r"v\w+sd\b", ins) else "other")
    return kinds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=480, help="runs per call (default 480)")
    ap.add_argument("--repeats", type=int, default=10, help="profiled calls (default 10)")
    ap.add_argument("--continuous", action="store_true", help="continuous control")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args.runs, not args.continuous, args.repeats, Path(args.child))
        return 0
    with tempfile.TemporaryDirectory(prefix="ambrotor-prof-") as tmp:
        tmp = Path(tmp)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "cache")}
        cmd = [sys.executable, __file__, "--child", str(tmp), "--runs", str(args.runs),
               "--repeats", str(args.repeats)] + (["--continuous"] if args.continuous else [])
        subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-o",
                        str(tmp / "perf.data"), "--"] + cmd, env=env, check=True)
        script = subprocess.run(["perf", "script", "-i", str(tmp / "perf.data"), "-F", "ip,sym"],
                                capture_output=True, text=True, check=True).stdout
        funcs = sorted((int(a, 16), name) for a, name in
                       (line.split() for line in open(tmp / "functions.txt")))
        starts = [a for a, _ in funcs]
        kinds = {}
        for a, _ in funcs:
            kinds.update(instruction_kinds(tmp / f"{a:x}.bin", a))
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
            if i < 0 or ip - starts[i] >= CODE_BYTES:
                per_function["(other compiled code)"] += 1
                continue
            name = short_name(funcs[i][1])
            per_function[name] += 1
            per_kind[name][kinds.get(ip, "other")] += 1
    print(f"{total} samples in compiled code")
    print(f"{'share':>6}  {'zmm':>6} {'scalar':>6}  function")
    for name, count in per_function.most_common():
        k = per_kind[name]
        print(f"{100 * count / total:5.1f}%  {k['zmm']:6d} {k['scalar']:6d}  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
