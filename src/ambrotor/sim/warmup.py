"""Compiling kernels before their first use, in a second process.

numba compiles a kernel at its first call, on the calling core, and keeps it in its disk
cache. ``ambrotor report`` with an empty cache spends much of its first run compiling, one
kernel after another, while the other core idles. :func:`start_background_warmup`
compiles, in a second process, what the report needs after its first single runs: the
batch kernel of the configuration's solver settings (the stability maps and the tolerance
study), then the kernels of the 24-row state layout (exact coil model, PID derivative
filter): the linearisation, then the single run. The report then loads them from the
cache. The linearisation of the configuration's own layout is left to the report: it
takes one column at a time and reuses the physics its first single run compiled, which
costs it about a second. Where the kernels are cached already, the second process only
loads them (a second or two on the other core). For a configuration that itself uses the
24-row layout (exact coils or the PID), this repeats what the report compiles first: no
harm, less gain.
"""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from pathlib import Path

from ..config.machine import dump_config, parse_config, tomllib
from ..sim.batch import simulate_batch
from ..sim.poles import rotor_closed_loop_poles
from ..sim.simulate import simulate

__all__ = ["warm_late_kernels", "start_background_warmup", "finish_warmup", "available_cpus",
           "wait_until_warm", "STAGES"]

STAGES = ("batch", "24-row")
"""The warm-up's stages, in order (see :func:`warm_late_kernels`, :func:`wait_until_warm`)."""

WARMUP_STEPS = 10
"""Length of the warm-up simulation, in steps of ``simulation.dt``: any length compiles the
same kernel, a short one keeps the run itself negligible."""


def warm_late_kernels(config, done=None) -> None:
    """Compile (or load from numba's cache) the kernels ``ambrotor report`` needs after its
    first single runs, in the order it needs them (:data:`STAGES`): ``"batch"``, the batch
    kernel of ``config``'s solver settings (one short run); ``"24-row"``, for the exact
    coil model, one linearisation and one short simulation with ``config``'s solver
    settings (the linearisation first: the single run reuses the physics it compiles,
    block width 1).

    Parameters
    ----------
    config : MachineConfig
        The configuration whose solver settings (method, sampling) the kernels are for.
    done : callable, optional
        Called with each stage's name once its kernels are ready.
    """
    dt = config.simulation.dt
    simulate_batch(config, {"scenario": "step", "amplitude": 1e-6, "duration": WARMUP_STEPS * dt})
    if done is not None:
        done("batch")
    exact = config.replace(model={"coils": "exact"})
    rotor_closed_loop_poles(exact)
    simulate(exact, "fig9_step", duration=WARMUP_STEPS * exact.simulation.dt)
    if done is not None:
        done("24-row")


def available_cpus() -> int:
    """CPUs this process may run on (its affinity where the system tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def start_background_warmup(config) -> subprocess.Popen | None:
    """Start ``python -m ambrotor.sim.warmup`` on ``config`` (:func:`warm_late_kernels` in a
    second process, sharing numba's cache through the environment it inherits).

    Parameters
    ----------
    config : MachineConfig

    Returns
    -------
    subprocess.Popen or None
        The process (it reports on its standard output the stages it has made ready,
        read by :func:`wait_until_warm`), to pass to :func:`finish_warmup`; None with a
        single CPU, where a second process would only compete with the first, or when it
        cannot be started (the warm-up is an optimisation: the report goes on without it).
    """
    if available_cpus() < 2:
        return None
    # the child imports this very package (not whatever its own sys.path would find): the
    # same source files, hence the same numba cache entries
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parent.parent)]
        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    try:
        proc = subprocess.Popen([sys.executable, "-m", "ambrotor.sim.warmup"],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, env=env)
    except OSError:
        return None
    try:
        proc.stdin.write(dump_config(config).encode("utf-8"))
        proc.stdin.close()
    except OSError:  # the process died at start: nothing to hand over, nothing to wait for
        pass
    _ACTIVE["proc"] = proc
    _ACTIVE["ready"] = set()
    return proc


_ACTIVE: dict = {"proc": None, "ready": set()}
"""The warm-up process started last in this process, and the stages it has reported."""


def wait_until_warm(stage: str, timeout: float = 300.0, while_waiting=None) -> bool:
    """Wait until the running warm-up process (:func:`start_background_warmup`) has made
    the kernels of ``stage`` (one of :data:`STAGES`) ready, or has ended.

    ``ambrotor report`` calls this before the sections that use them: compiling a kernel
    that the second process is compiling at that moment would do the same work twice, on
    cores that are then both busy. Returns at once where no warm-up runs.

    Parameters
    ----------
    stage : str
    timeout : float
        Seconds to wait at most (then the caller goes on, compiling what it needs).
    while_waiting : callable, optional
        Work for the wait: called, with no argument, while the stage is not ready, each
        call a short piece of work that returns whether more is left (the report renders
        one figure a call).

    Returns
    -------
    bool
        Whether the stage was reported ready (False: no warm-up, it ended first, or the
        timeout passed).
    """
    if stage not in STAGES:
        raise ValueError(f"unknown warm-up stage {stage!r}: one of {STAGES}")
    proc = _ACTIVE["proc"]
    ready = _ACTIVE["ready"]
    if proc is None or proc.stdout is None:
        return False
    deadline = time.monotonic() + timeout
    working = while_waiting is not None
    while stage not in ready:
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        # (with work left, only look whether the process has said more, then work)
        if not select.select([proc.stdout], [], [], 0.0 if working else left)[0]:
            if not working:
                return False
            working = bool(while_waiting())
            continue
        line = proc.stdout.readline()
        if not line:  # ended (or stopped) before that stage
            _ACTIVE["proc"] = None
            return False
        ready.add(line.decode("ascii", "replace").strip())
    return True


def finish_warmup(proc: subprocess.Popen | None, timeout: float = 5.0) -> int | None:
    """Wait up to ``timeout`` seconds for a warm-up process, then stop it.

    Stopping it early loses nothing already cached (numba replaces cache files whole).

    Returns
    -------
    int or None
        Its exit status; None if it had to be stopped or none was started.
    """
    if proc is None:
        return None
    if _ACTIVE["proc"] is proc:
        _ACTIVE["proc"] = None
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        return None
    finally:
        if proc.stdout is not None:
            proc.stdout.close()


def main() -> int:
    """Entry point of the second process: a configuration (TOML) on standard input."""
    warm_late_kernels(parse_config(tomllib.loads(sys.stdin.read()), source="warm-up"),
                      done=lambda stage: print(stage, flush=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
