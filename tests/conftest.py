"""Shared fixtures: the paper's preset, a non-default machine, packed parameters, reports.

Everything expensive (reports, long runs) is built once per session or module and shared.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import subprocess
import sys
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ambrotor import Scenario, dump_config, load_preset, pack_run

# A daemon the developer started must not serve the tests' ``ambrotor`` subprocesses: they
# look for daemons in an empty folder of their own (``daemon_env`` starts one there).
os.environ["AMBROTOR_RUNTIME_DIR"] = tempfile.mkdtemp(prefix="ambrotor-test-daemons-")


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


def capacity_closed_form(config) -> float:
    """Largest x load (N) on the centre of mass of the symmetric rotor (collocated sensors,
    per-axis gains, centred equilibrium) at which its loops linearised there are stable, at
    the configured speed; an independent path to ``max_static_load``.

    The load puts i = F/(2 ki) on both x axes (the pair force at x = 0 is ki i); y carries
    none. The cylindrical loops decouple (mass m/2: x loaded, y not). The conical loops,
    mass mt = Jr/(2 a^2) per bearing, couple through the gyroscopic moment, g = Ja Omega /
    (2 a^2): mt xA'' = f_A - g yA', mt yA'' = g_A + g xA', so with P_x, P_y the loops'
    polynomials (:func:`one_dof_polynomial` at their currents) and D = L0 s + R - K4 the
    pair's characteristic polynomial is P_x P_y + g^2 s^4 D^2. The limit is the first root
    of the largest growth rate, scanned in 0.5 N steps and bisected.
    """
    from scipy.optimize import brentq

    b, r, K = config.bearing, config.rotor, config.control.gains
    c = closed_form_constants(b)
    ki, L0, R = c["ki"], c["L0"], b.resistance
    a = r.bearing_span / 2
    mt = r.radial_inertia / (2 * a * a)
    g = r.axial_inertia * r.speed_rpm * math.pi / 30.0 / (2 * a * a)
    D = np.array([L0, R - K[3]])

    def growth(load):
        i = load / (2 * ki)
        cyl = np.roots(one_dof_polynomial(b, r.mass / 2, K, current=i)).real.max()
        conical = np.polyadd(np.polymul(one_dof_polynomial(b, mt, K, current=i),
                                        one_dof_polynomial(b, mt, K)),
                             g * g * np.polymul([1.0, 0, 0, 0, 0], np.polymul(D, D)))
        return max(cyl, np.roots(conical).real.max())

    assert growth(0.0) < 0, "unstable without load"
    load = 0.0
    while growth(load + 0.5) < 0:
        load += 0.5
        assert load < 1e4, "no limit below 10 kN"
    return brentq(growth, load, load + 0.5, xtol=1e-12)


def one_dof_nonlinear(bearing, mass, gains, *, t_end, v0=0.0, step=0.0, exact=False,
                      t_eval=None, stop_at=None, dense_output=False):
    """The nonlinear 1-DOF bearing of docs/model.md integrated by scipy (LSODA, rtol 1e-12):
    a mass ``mass`` (kg) between the two coils, eq. 12 (``exact`` False, states [w, x, v, i])
    or eq. 11 (states [w, x, v, i1, i2], u1 = u, u2 = -u, the controller reading
    (i1 - i2)/2). w' = x - r with the set-point ``step`` r (m), the initial speed ``v0``
    (m/s), u = K1 w + K2 x + K3 v + K4 i. ``stop_at`` (m): end when x reaches it;
    ``t_eval`` and ``dense_output`` as for ``solve_ivp``.

    Written here from the equations, apart from the package's model code, so that tests
    check the rotor against it. Returns scipy's solution object (``t``, ``y``, ``t_events``).
    """
    from scipy.integrate import solve_ivp

    c = closed_form_constants(bearing)
    K0, h, I0, R = c["K0"], bearing.gap, bearing.bias_current, bearing.resistance
    K1, K2, K3, K4 = gains

    def rhs(t, y):
        w, x, v = y[:3]
        if exact:
            i1, i2 = y[3], y[4]
            u = K1 * w + K2 * x + K3 * v + K4 * 0.5 * (i1 - i2)
        else:
            i1 = y[3]
            i2 = -i1
            u = K1 * w + K2 * x + K3 * v + K4 * i1
        force = 0.5 * K0 * ((I0 + i2) ** 2 / (h - x) ** 2 - (I0 + i1) ** 2 / (h + x) ** 2)
        d = [x - step, v, force / mass, (h + x) / K0 * (u - R * i1) + v * (I0 + i1) / (h + x)]
        if exact:
            d.append((h - x) / K0 * (-u - R * i2) - v * (I0 + i2) / (h - x))
        return d

    events = None
    if stop_at is not None:
        def events(t, y):
            return y[1] - stop_at
        events.terminal = True
    y0 = [0.0, 0.0, v0, 0.0] + ([0.0] if exact else [])
    return solve_ivp(rhs, (0.0, t_end), y0, method="LSODA", rtol=1e-12, atol=1e-16,
                     t_eval=t_eval, events=events, dense_output=dense_output)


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


def assert_review_rows(rows, expected):
    """Review rows (dicts with ``key``, ``value``, ``limit``, ``passed``) are ``expected``
    (``ambrotor.review(...).to_list()`` or ``results.json``'s ``review``): the same criteria
    in the same order, values and limits to 1e-9, the same verdicts."""
    assert [r["key"] for r in rows] == [e["key"] for e in expected]
    for r, e in zip(rows, expected):
        for field in ("value", "limit"):
            if e[field] is None:
                assert r[field] is None, (e["key"], field)
            else:
                assert r[field] == pytest.approx(e[field], rel=1e-9), (e["key"], field)
        assert r["passed"] == e["passed"], e["key"]


DAEMON_COMMAND = [sys.executable, "-m", "ambrotor.cli"]
"""The ``ambrotor`` command as a subprocess (the installed script does the same)."""


@pytest.fixture(scope="session")
def daemon_env(tmp_path_factory):
    """Environment whose ``ambrotor`` commands run in a daemon started for the session."""
    folder = tmp_path_factory.mktemp("daemons")
    folder.chmod(0o700)
    env = {**os.environ, "AMBROTOR_RUNTIME_DIR": str(folder)}
    proc = subprocess.run([*DAEMON_COMMAND, "daemon", "start", "--idle-minutes", "30"],
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    yield env
    subprocess.run([*DAEMON_COMMAND, "daemon", "stop"], env=env, capture_output=True,
                   timeout=60)


def daemon_status(env) -> dict:
    """``ambrotor daemon status --json`` under ``env``."""
    proc = subprocess.run([*DAEMON_COMMAND, "daemon", "status", "--json"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def daemon_commands(env) -> int:
    """How many commands the daemon of ``env`` has run (-1: none serves this installation)."""
    current = [w for w in daemon_status(env)["daemons"] if w["current"]]
    return current[0]["commands"] if current else -1
