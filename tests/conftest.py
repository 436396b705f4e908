"""Shared fixtures: the paper's preset, a non-default machine, packed parameters, reports.

Everything expensive (reports, long runs) is built once per session or module and shared.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ambrotor import Scenario, dump_config, load_preset, pack_run

# The non-default machine of the test suite: a larger rotor whose gains are placed by
# Ackermann's formula (Mp = 10 %, ts = 0.1 s) instead of Table 2's.
BIG_ROTOR = {"mass": 6.0, "bearing_span": 0.4, "radial_inertia": 0.3, "axial_inertia": 6e-3}
BIG_CONTROL = {"gains": None, "overshoot": 0.1, "settling_time": 0.1}


@pytest.fixture(scope="session")
def l75():
    """The paper's machine (Tables 1-3, Table 2's gains)."""
    return load_preset("l75")


@pytest.fixture(scope="session")
def big_config(l75):
    """A larger rotor (6 kg, 0.4 m span) with gains designed for Mp = 0.1, ts = 0.1 s."""
    return l75.replace(name="big_rotor", rotor=BIG_ROTOR, control=BIG_CONTROL)


@pytest.fixture(scope="session")
def big_config_file(tmp_path_factory, big_config) -> Path:
    """The larger rotor written as a TOML file, as a user would give it to the CLI."""
    path = tmp_path_factory.mktemp("configs") / "big_rotor.toml"
    path.write_text(dump_config(big_config), encoding="utf-8")
    return path


@pytest.fixture
def preset_data() -> dict:
    """The l75 preset as the nested dict of its TOML file (a fresh copy per test)."""
    text = (resources.files("ambrotor") / "presets" / "l75.toml").read_text(encoding="utf-8")
    return copy.deepcopy(tomllib.loads(text))


@pytest.fixture(scope="session")
def l75_params(l75) -> np.ndarray:
    """Parameter vector of the l75 preset at its speed, no load, no unbalance."""
    p, _, _ = pack_run(l75, Scenario("initial", amplitude=0.0))
    p.setflags(write=False)
    return p


# --- closed forms of the 1-DOF bearing loop (eqs. 2-5, 13-15, 19), written out here so that
# tests check the package's numbers against them, not against numbers pasted from a run ----

def closed_form_constants(bearing) -> dict:
    """K0 = 2 mu0 Kf Sf N^2 / cos(beta), L0 = K0/h, kx = 2 K0 I0^2/h^3, ki = 2 K0 I0/h^2."""
    mu0 = 4e-7 * math.pi
    K0 = (2 * mu0 * bearing.flux_loss_factor * bearing.flux_area * bearing.turns ** 2
          / math.cos(bearing.coil_angle))
    h, I0 = bearing.gap, bearing.bias_current
    return {"K0": K0, "L0": K0 / h, "kx": 2 * K0 * I0 ** 2 / h ** 3, "ki": 2 * K0 * I0 / h ** 2}


def one_dof_polynomial(bearing, mass, gains=None, current=0.0, gyro=0.0) -> np.ndarray:
    """Characteristic polynomial (coefficients, highest power first) of the 1-DOF bearing of
    effective mass ``mass`` (kg), linearised at x = 0 with the control current ``current``
    (A) carrying a static load; ``gyro`` (kg/s, may be complex) adds a term gyro * x' to
    the inertia force (a tilt loop's gyroscopic coupling in complex coordinates).

    With c1 = I0 + i and c2 = I0 - i on the two coils of eq. 12: the stiffness is
    kx' = kx (1 + i^2/I0^2), the current gain ki, and coil 1's back-EMF (K0 c1/h^2) x'
    = ce x' with ce = (ki/2)(1 + i/I0). So (m s^2 + gyro s - kx') x = -ki i and
    L0 i' = u - R i + ce x'; open loop (gains None): (m s^2 + gyro s - kx')(L0 s + R)
    + ki ce s = 0; with u = K1 w + K2 x + K3 v + K4 i, w' = x:
    (m s^2 + gyro s - kx')(L0 s + R - K4) s + ki (K1 + K2 s + (K3 + ce) s^2) = 0.
    A negative ``mass`` reverses the restoring moment (the printed torque sign).
    """
    c = closed_form_constants(bearing)
    kx, ki, L0, R = c["kx"], c["ki"], c["L0"], bearing.resistance
    I0 = bearing.bias_current
    kx = kx * (1.0 + (current / I0) ** 2)
    ce = 0.5 * ki * (1.0 + current / I0)
    inertia = np.array([mass, gyro, -kx])
    if gains is None:
        return np.polyadd(np.polymul(inertia, [L0, R]), [ki * ce, 0.0])
    K1, K2, K3, K4 = gains
    return np.polyadd(np.polymul(inertia, [L0, R - K4, 0.0]),
                      ki * np.array([K3 + ce, K2, K1]))


def one_dof_poles(bearing, mass, gains=None, current=0.0, gyro=0.0) -> np.ndarray:
    """Roots of :func:`one_dof_polynomial`, 1/s."""
    return np.roots(one_dof_polynomial(bearing, mass, gains, current, gyro))


def one_dof_sensitivity(bearing, mass, gains, s, gyro=0.0) -> np.ndarray:
    """ISO 14839-3 sensitivity of the 1-DOF loop at the complex frequencies ``s`` (1/s):
    the transfer from a signal d added to the displacement the controller reads to what
    it reads, x + d. With M = m s^2 + gyro s - kx and D = L0 s + R - K4 (zero load):
    S = s (M D + ki^2 s / 2) / P(s)."""
    c = closed_form_constants(bearing)
    kx, ki, L0, R = c["kx"], c["ki"], c["L0"], bearing.resistance
    s = np.asarray(s, dtype=complex)
    M = mass * s**2 + gyro * s - kx
    D = L0 * s + R - gains[3]
    return s * (M * D + 0.5 * ki * ki * s) / np.polyval(one_dof_polynomial(
        bearing, mass, gains, gyro=gyro), s)


def rotor_axis_sensitivity(config, s, speed_rpm=None) -> np.ndarray:
    """Sensitivity of bearing axis xA of a symmetric rotor with collocated sensors, from
    its modes: half the cylindrical loop (mass m/2) plus half the conical one (mass
    Jr/(2 a^2)), whose forward and backward whirl (gyro -/+ j Ja Omega/(2 a^2)) each carry
    half of a planar excitation."""
    r = config.rotor
    a = r.bearing_span / 2
    omega = (r.speed_rpm if speed_rpm is None else speed_rpm) * math.pi / 30.0
    g = r.axial_inertia * omega / (2 * a * a)
    mt = r.radial_inertia / (2 * a * a)
    b, K = config.bearing, config.control.gains
    conical = 0.5 * (one_dof_sensitivity(b, mt, K, s, -1j * g)
                     + one_dof_sensitivity(b, mt, K, s, 1j * g))
    return 0.5 * (one_dof_sensitivity(b, r.mass / 2, K, s) + conical)


def run_cli(argv) -> tuple[int, str, str]:
    """Run ``ambrotor.cli.main(argv)`` in-process; return (status, stdout, stderr)."""
    from ambrotor.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse errors
            status = exc.code
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="session")
def l75_report(tmp_path_factory):
    """``ambrotor report --out DIR`` on the built-in preset, built once."""
    out = tmp_path_factory.mktemp("report_l75") / "report"
    status, stdout, stderr = run_cli(["report", "--out", str(out)])
    return {"dir": out, "status": status, "stdout": stdout, "stderr": stderr}


@pytest.fixture(scope="session")
def big_report(tmp_path_factory, big_config_file):
    """``ambrotor report --config big_rotor.toml --out DIR``, built once."""
    out = tmp_path_factory.mktemp("report_big") / "report"
    status, stdout, stderr = run_cli(["report", "--config", str(big_config_file),
                                      "--out", str(out)])
    return {"dir": out, "status": status, "stdout": stdout, "stderr": stderr}


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
L75_FLEXIBLE_FILE = EXAMPLES / "l75_flexible" / "l75_flexible.toml"


@pytest.fixture(scope="session")
def flexible_report(tmp_path_factory):
    """``ambrotor report --config examples/l75_flexible/l75_flexible.toml``, built once
    (about a minute, or several on a busy machine)."""
    out = tmp_path_factory.mktemp("report_flexible") / "report"
    status, stdout, stderr = run_cli(["report", "--config", str(L75_FLEXIBLE_FILE),
                                      "--out", str(out)])
    return {"dir": out, "status": status, "stdout": stdout, "stderr": stderr,
            "config": L75_FLEXIBLE_FILE}


@pytest.fixture
def cli():
    """:func:`run_cli`: call the command line in-process, capture its output."""
    return run_cli


# Tests that use these fixtures build a whole report or start a Dask cluster: marked slow
# here (``pytest -m "not slow"`` skips them), so that the test files need no marks of their own.
SLOW_FIXTURES = {"l75_report", "big_report", "flexible_report", "dask_cluster"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
