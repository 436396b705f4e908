"""Time the batch kernel of two revisions side by side, in one process.

Usage::

    python bench/compare_kernels.py c17f08d HEAD             # continuous control
    python bench/compare_kernels.py c17f08d HEAD --sampled   # the sampled controller
    python bench/compare_kernels.py HEAD WORKTREE            # WORKTREE: the files on disk
    python bench/compare_kernels.py HEAD WORKTREE --single --pairs 1000  # single runs
    python bench/compare_kernels.py HEAD WORKTREE --sampled --runs 96 --pairs 6 \
        --config examples/l75_flexible/l75_flexible.toml          # another machine

This machine's timings drift by up to 2x between processes and over minutes, more than a
kernel change usually gains, so two separate benchmark runs cannot tell the versions
apart. Here ``src/ambrotor`` of each revision is extracted into a temporary folder under
another package name (the package imports itself only relatively), both are imported
into one interpreter, each with its own numba cache (each copy is checked to be the one
whose functions run), and short timed calls of
``simulate_arrays`` on the same cases alternate between them (order swapped every pair).
Printed: ns per run and step of each (min and median), the median of the per-pair time
ratios B/A, and the largest relative difference of their indices. One numba thread by
default (``--threads``), so that the two cores do not share the work unevenly.
``--single``: the benchmark's single run instead (``simulate`` of the preset's
``fig9_step``, 1 s, sampled controller, recorded), packing included; compared are the
recorded states (the benchmark's scaled error: largest difference relative to each
state's largest magnitude, states holding only round-off left out). ``--config FILE``: a
configuration file instead of the l75 preset (each revision loads it; its automatic
sub-steps, if any, are each revision's own).
"""

from __future__ import annotations

import argparse
import importlib
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "bench"))


def extract(rev: str, name: str, into: Path) -> None:
    """Put ``src/ambrotor`` of ``rev`` (or of the working tree: ``WORKTREE``) at
    ``into/name``, without its compiled caches."""
    dest = into / name
    if rev == "WORKTREE":
        shutil.copytree(REPO / "src" / "ambrotor", dest,
                        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
        return
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "src/ambrotor"],
                             check=True, capture_output=True).stdout
    tmp = into / f"_{name}"
    tmp.mkdir()
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
    shutil.move(str(tmp / "src" / "ambrotor"), dest)
    shutil.rmtree(tmp)
    # Older revisions imported their lazy public names absolutely (from "ambrotor.", i.e.
    # the installed package, not this copy): made relative here.
    init = dest / "__init__.py"
    init.write_text(init.read_text().replace('import_module(f"ambrotor.{module}")',
                                             'import_module(f".{module}", __name__)'))


def _api(pkg: str, amb):
    """``simulate``, ``simulate_arrays``, ``Solver`` and ``pack_cases`` of a revision: from
    its top-level API, or (revisions before the layered package) its flat modules."""
    from types import SimpleNamespace

    names = ("simulate", "simulate_arrays", "Solver", "pack_cases")
    if all(hasattr(amb, n) for n in names):
        return SimpleNamespace(**{n: getattr(amb, n) for n in names})
    sim = importlib.import_module(pkg + ".simulate")
    cases = importlib.import_module(pkg + ".cases")
    return SimpleNamespace(simulate=sim.simulate, simulate_arrays=sim.simulate_arrays,
                           Solver=sim.Solver, pack_cases=cases.pack_cases)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev_a")
    ap.add_argument("rev_b")
    ap.add_argument("--sampled", action="store_true", help="sampled controller at 1/dt")
    ap.add_argument("--runs", type=int, default=512, help="runs per call (default 512)")
    ap.add_argument("--pairs", type=int, default=15, help="timed pairs (default 15)")
    ap.add_argument("--threads", type=int, default=1, help="numba threads (default 1)")
    ap.add_argument("--single", action="store_true",
                    help="time the benchmark's single run (simulate, 1 s) instead")
    ap.add_argument("--config", help="a configuration file (default: the l75 preset)")
    args = ap.parse_args(argv)

    import numba

    work = Path(tempfile.mkdtemp(prefix="ambrotor-ab-"))
    try:
        calls = []
        for label, rev in (("a", args.rev_a), ("b", args.rev_b)):
            extract(rev, f"ambrotor_{label}", work)
        sys.path.insert(0, str(work))
        numba.set_num_threads(args.threads)
        n_steps = 3000
        for label in ("a", "b"):
            pkg = f"ambrotor_{label}"
            amb = importlib.import_module(pkg)
            sim = _api(pkg, amb)
            if not sim.simulate.__module__.startswith(pkg):
                raise SystemExit(f"{pkg}: simulate comes from {sim.simulate.__module__}")
            machine = amb.load_config(args.config) if args.config else amb.load_preset("l75")
            if args.single:
                def call(sim=sim, cfg=machine):
                    return sim.simulate(cfg, "fig9_step", duration=1.0, sampled=True).states
            else:
                packed = sim.pack_cases(machine, {
                    "scenario": "step", "amplitude": np.geomspace(1e-6, 2e-4, args.runs),
                    "duration": n_steps * 1e-4})
                solver = sim.Solver(method="rk4", dt=1e-4, sampled=args.sampled)

                def call(sim=sim, packed=packed, solver=solver):
                    return sim.simulate_arrays(packed.p, packed.y0, packed.spec, solver)

            t0 = time.perf_counter()
            out = call()  # compiles (empty cache) or loads
            print(f"{label}: {getattr(args, 'rev_' + label)} ready in "
                  f"{time.perf_counter() - t0:.1f} s", flush=True)
            calls.append((label, call, out))
        ia, ib = calls[0][2], calls[1][2]
        if args.single:  # states: the benchmark's scaled error (states holding only
            #              round-off left out, see accuracy.active_state_mask)
            from accuracy import scaled_error

            rel = np.array(scaled_error(ib, ia, np.abs(ia).max(axis=0)))
        else:
            rel = np.abs(ia - ib) / np.maximum(np.abs(ia), 1e-300)
        times = {"a": [], "b": []}
        for k in range(args.pairs):
            for label, call, _ in (calls if k % 2 == 0 else calls[::-1]):
                t0 = time.perf_counter()
                call()
                times[label].append(time.perf_counter() - t0)
        per_step = 1e9 / (args.runs * n_steps)
        for label in ("a", "b"):
            if args.single:
                t = np.array(times[label]) * 1e3
                print(f"{label}: min {t.min():.3f} ms, median {np.median(t):.3f} ms per run")
            else:
                t = np.array(times[label]) * per_step
                print(f"{label}: min {t.min():.1f} ns, median {np.median(t):.1f} ns per run "
                      "and step")
        ratio = np.array(times["b"]) / np.array(times["a"])
        compared = "states" if args.single else "indices"
        print(f"b/a per pair: median {np.median(ratio):.3f} (min {ratio.min():.3f}, "
              f"max {ratio.max():.3f}); {compared}: max relative difference "
              f"{np.nanmax(np.where(np.isnan(ia) & np.isnan(ib), 0.0, rel)):.1e}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
