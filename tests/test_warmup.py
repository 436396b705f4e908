"""The background warm-up of ``ambrotor report`` (ambrotor.warmup): it compiles the
24-row kernels, hands them over through numba's cache, and never holds the report up."""

from __future__ import annotations

import subprocess
import sys

from ambrotor import integrate, warmup
from ambrotor.models import rotor


def test_warm_late_kernels_compiles_the_24_row_kernel_and_both_linearisations(l75):
    warmup.warm_late_kernels(l75)
    assert integrate._rk4_columns_ext.signatures, "the 24-row RK4 kernel is ready in-process"
    assert rotor._plant_2d_base.signatures and rotor._plant_2d_ext.signatures, "linearisations"


def test_the_background_process_exits_cleanly_on_a_configuration(l75):
    proc = warmup.start_background_warmup(l75)
    # generous: with an empty cache the second process compiles (about 30 s here)
    assert warmup.finish_warmup(proc, timeout=600) == 0


def test_a_bad_configuration_fails_the_second_process_only():
    proc = subprocess.Popen([sys.executable, "-m", "ambrotor.warmup"], stdin=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, err = proc.communicate(b"rotor = 'not a table'", timeout=120)
    assert proc.returncode != 0
    assert b"rotor" in err


def test_finish_warmup_stops_a_process_that_outlasts_the_timeout():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    assert warmup.finish_warmup(proc, timeout=0.2) is None
    assert proc.poll() is not None, "stopped, not left running"


def test_with_one_cpu_no_second_process_is_started(l75, monkeypatch):
    monkeypatch.setattr(warmup, "available_cpus", lambda: 1)
    assert warmup.start_background_warmup(l75) is None
    assert warmup.finish_warmup(None) is None
