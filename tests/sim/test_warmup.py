"""The background warm-up of ``ambrotor report`` (ambrotor.sim.warmup): the second process
compiles or loads the kernels the report needs last, exits cleanly, fails alone on a bad
configuration, and is stopped when it outlasts the report."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ambrotor import dump_config
from ambrotor.sim import warmup

# Run in a fresh interpreter: in the test session other tests have compiled these kernels
# already, so only a new process shows what warm_late_kernels itself makes ready.
FRESH_PROCESS_CHECK = """
import sys
from ambrotor.solvers import parallel, rk4 as integrate
from ambrotor.sim import warmup
from ambrotor import Scenario, Solver, parse_config
from ambrotor.sim.pack import pack_run
from ambrotor.config.machine import tomllib
from ambrotor.model import rotor
from ambrotor.solvers.stages import BLOCK
config = parse_config(tomllib.loads(sys.stdin.read()))
sampled = Solver.from_config(config).sampled  # the kernels of the config's control
p = pack_run(config, Scenario("step", "xc", 1e-5))[0][:, None]
gains = rotor.gain_structure(p, 1)
ext_rk4 = integrate.RK4_COLUMNS[True, sampled, gains]
base_rk4 = integrate.RK4_COLUMNS[False, sampled, gains]
batch = parallel.RK4_BLOCKS[False, sampled, rotor.gain_structure(p, BLOCK)]
assert not ext_rk4.signatures and not batch.signatures and not rotor._plant_2d_ext.signatures
stages = []
warmup.warm_late_kernels(config, done=stages.append)
print(bool(ext_rk4.signatures), bool(rotor._plant_2d_ext.signatures), bool(batch.signatures),
      bool(rotor._plant_2d_base.signatures), bool(base_rk4.signatures), ",".join(stages))
"""


def test_warm_late_kernels_readies_the_batch_and_the_24_row_kernels_in_stages(l75):
    done = subprocess.run([sys.executable, "-c", FRESH_PROCESS_CHECK], capture_output=True,
                          input=dump_config(l75).encode(), timeout=600)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    ext_rk4, lin24, batch, lin16, base_rk4, stages = done.stdout.decode().split()
    assert (ext_rk4, lin24, batch) == ("True", "True", "True")
    assert stages == ",".join(warmup.STAGES)
    # left to the report itself: its first single run, and the 16-row linearisation that
    # reuses that run's compiled physics
    assert (lin16, base_rk4) == ("False", "False")


@pytest.mark.skipif(warmup.available_cpus() < 2, reason="no second process with one CPU")
def test_the_report_waits_for_each_stage_the_second_process_reports(l75):
    proc = warmup.start_background_warmup(l75)
    try:
        assert warmup.wait_until_warm("batch", timeout=600)
        assert warmup.wait_until_warm("24-row", timeout=600)
        assert warmup.wait_until_warm("batch", timeout=0.0), "a stage once ready stays ready"
    finally:
        assert warmup.finish_warmup(proc, timeout=600) == 0
    assert not warmup.wait_until_warm("batch", timeout=0.0), "no warm-up runs: no waiting"


def test_waiting_without_a_warm_up_returns_at_once():
    assert warmup.wait_until_warm("24-row") is False
    with pytest.raises(ValueError, match="unknown warm-up stage"):
        warmup.wait_until_warm("everything")


@pytest.mark.skipif(warmup.available_cpus() < 2, reason="no second process with one CPU")
def test_the_background_process_exits_cleanly_on_a_configuration(l75):
    proc = warmup.start_background_warmup(l75)
    # generous: with an empty cache the second process compiles (about 30 s here)
    assert warmup.finish_warmup(proc, timeout=600) == 0


def test_a_bad_configuration_fails_the_second_process_only():
    proc = subprocess.Popen([sys.executable, "-m", "ambrotor.sim.warmup"], stdin=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, err = proc.communicate(b"rotor = 'not a table'", timeout=120)
    assert proc.returncode != 0
    assert b"ConfigError: rotor = 'not a table'" in err


def test_finish_warmup_stops_a_process_that_outlasts_the_timeout():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    assert warmup.finish_warmup(proc, timeout=0.2) is None
    assert proc.poll() is not None, "stopped, not left running"


def test_with_one_cpu_no_second_process_is_started(l75, monkeypatch):
    monkeypatch.setattr(warmup, "available_cpus", lambda: 1)
    assert warmup.start_background_warmup(l75) is None
    assert warmup.finish_warmup(None) is None


def test_a_second_process_that_cannot_start_leaves_the_report_without_it(l75, monkeypatch):
    monkeypatch.setattr(warmup, "available_cpus", lambda: 2)
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    assert warmup.start_background_warmup(l75) is None


def test_the_wait_does_the_work_it_is_given_until_none_is_left(monkeypatch):
    # a stand-in for the second process: reports the stage after half a second
    proc = subprocess.Popen([sys.executable, "-c",
                             "import time; time.sleep(0.5); print('24-row', flush=True)"],
                            stdout=subprocess.PIPE)
    monkeypatch.setitem(warmup._ACTIVE, "proc", proc)
    monkeypatch.setitem(warmup._ACTIVE, "ready", set())
    calls = []

    def work():
        calls.append(1)
        return len(calls) < 3  # three pieces of work, then none left

    try:
        assert warmup.wait_until_warm("24-row", timeout=60, while_waiting=work)
    finally:
        proc.wait(30)
    assert len(calls) == 3, "worked while the stage was not ready, and stopped when done"
    # a stage already ready: no waiting, no work
    assert warmup.wait_until_warm("24-row", while_waiting=work) and len(calls) == 3
