"""model.jit.when and either: with a literal flag only the branch chosen is compiled, so the
16-row kernels of a rigid rotor compile none of the extension rows' or the bending modes'
code, a continuous run none of the sampled controller's, and a run with per-axis gains
not the full gain product."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import pytest
from numba import njit
from numba.core.errors import TypingError

from ambrotor.model.jit import either, when


@njit
def _untypeable(x):
    return undefined_name(x)  # noqa: F821 (never typed where the flag is a literal False)


@njit
def _double(x):
    return 2.0 * x


@njit
def _negate(x):
    return -x


@njit
def _when_false(x):
    return when(False, -1.0, _untypeable, x)


@njit
def _when_true(x):
    return when(True, -1.0, _double, x)


@njit
def _when_true_untypeable(x):
    return when(True, -1.0, _untypeable, x)


@njit
def _when_run_time(flag, x):
    return when(flag, -1.0, _double, x)


@njit
def _either_literal(x):
    return either(False, _untypeable, _negate, x), either(True, _double, _untypeable, x)


@njit
def _either_run_time(flag, x):
    return either(flag, _double, _negate, x)


def test_a_literal_false_never_types_the_function():
    assert _when_false(3.0) == -1.0
    assert _either_literal(3.0) == (-3.0, 6.0)


def test_a_literal_true_calls_it_and_types_it():
    assert _when_true(3.0) == 6.0
    with pytest.raises(TypingError):
        _when_true_untypeable(3.0)


def test_a_run_time_flag_is_a_plain_branch():
    assert _when_run_time(True, 3.0) == 6.0
    assert _when_run_time(False, 3.0) == -1.0
    assert _either_run_time(True, 3.0) == 6.0
    assert _either_run_time(False, 3.0) == -3.0


def test_they_are_for_compiled_code_only():
    with pytest.raises(TypeError, match="compiled code"):
        when(True, 0.0, abs, 1.0)
    with pytest.raises(TypeError, match="compiled code"):
        either(True, abs, abs, 1.0)


# A fresh interpreter with an empty numba cache: code loaded from a cache leaves the callees'
# dispatchers without signatures whether or not they were compiled into it.
RIGID_FIRST_RUN = """
import ambrotor as amb
from ambrotor.model import bending, extension
from ambrotor.model import rotor
from ambrotor.solvers import hardware, rk4, stages
cfg = amb.load_preset("l75")
assert not amb.Solver.from_config(cfg).sampled  # continuous control
amb.simulate(cfg, "fig9_step", duration=0.01)
compiled = {name: bool(f.signatures) for name, f in (
    ("modal_propagators", bending.modal_propagators), ("modal_stage", rk4._modal_stage),
    ("bending_rates", bending.bending_rates), ("coil2_states", extension.coil2_states),
    ("extension_rates", extension.extension_rates),
    ("sensor_errors", hardware.measure), ("sample_control", rk4._sample),
    ("sampled_single_run_product", stages.control_block_inline),
    ("full_gain_product", rotor._full_product),  # the preset's gains are per axis
    ("single_run_kernel", rk4.RK4_COLUMNS[False, False, "per_axis"]))}
print(" ".join(f"{k}={v}" for k, v in compiled.items()))
"""


def test_a_rigid_rotors_first_run_compiles_no_flexible_extension_sampled_or_full_gain_code():
    with tempfile.TemporaryDirectory(prefix="ambrotor-when-") as cache:
        done = subprocess.run([sys.executable, "-c", RIGID_FIRST_RUN], capture_output=True,
                              timeout=600, env={**os.environ, "NUMBA_CACHE_DIR": cache})
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    compiled = dict(item.split("=") for item in done.stdout.decode().split())
    assert compiled.pop("single_run_kernel") == "True"  # it did compile the run
    assert set(compiled.values()) == {"False"}, compiled
