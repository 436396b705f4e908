"""The command line, in-process (``ambrotor.cli.main``) and once as the installed script."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import one_dof_nonlinear, one_dof_poles
from scipy.io import loadmat

from ambrotor import Scenario, dump_config, simulate
from ambrotor.model.magnet import magnet_constants

INDEX_KEYS = {"stable", "touchdown_time", "touchdown_axis", "overshoot", "settling_time",
              "peak_displacement", "peak_current", "peak_power", "orbit_amplitude"}


def _assert_one_error_line(status, stderr, *parts):
    assert status == 2
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("ambrotor: error: ")
    assert "Traceback" not in stderr
    for part in parts:
        assert part in lines[0], (part, lines[0])


def _pairs_to_complex(pairs):
    for pair in pairs:
        assert isinstance(pair, list) and len(pair) == 2
        assert all(isinstance(x, float) for x in pair)
    return np.array([complex(re_, im) for re_, im in pairs])


def _write_config(tmp_path, config, name="machine.toml"):
    path = tmp_path / name
    path.write_text(dump_config(config), encoding="utf-8")
    return path


# --- design ---------------------------------------------------------------------------------

def test_design_text(cli, l75):
    status, out, err = cli(["design"])
    assert status == 0 and err == ""
    c = magnet_constants(l75.bearing)
    assert "configuration: l75" in out
    k0 = float(re.search(r"K0 = (\S+) H m", out).group(1))
    ki = float(re.search(r"ki = (\S+) N/A", out).group(1))
    assert k0 == pytest.approx(c.K0, rel=1e-5)
    assert ki == pytest.approx(c.ki, rel=1e-5)
    assert "K1 = 1.22e+07 V/(m s)" in out and "K4 = -81.9 V/A" in out
    assert "open-loop poles" in out and "closed-loop poles" in out


def test_design_json(cli, l75):
    status, out, err = cli(["design", "--json"])
    assert status == 0 and err == ""
    data = json.loads(out)
    assert {"K0", "L0", "kx", "ki", "open_loop_poles", "gains", "closed_loop_poles"} <= set(data)
    c = magnet_constants(l75.bearing)
    for key in ("K0", "L0", "kx", "ki"):
        assert data[key] == pytest.approx(getattr(c, key), rel=1e-12)
    assert data["gains"] == [1.22e7, 2.59e5, 3.21e3, -81.9]
    ol = _pairs_to_complex(data["open_loop_poles"])
    cl = _pairs_to_complex(data["closed_loop_poles"])
    # eq. 14's open loop and the closed 1-DOF loop, from their characteristic polynomials
    for got, gains in ((ol, None), (cl, l75.control.gains)):
        want = np.sort_complex(one_dof_poles(l75.bearing, l75.rotor.mass, gains))
        np.testing.assert_allclose(np.sort_complex(got), want, rtol=1e-9)
    assert np.sum(ol.real > 0) == 1 and np.all(cl.real < 0)
    assert data["source"] == "gains" and "requested_poles" not in data


def test_design_json_with_a_custom_config(cli, big_config_file):
    status, out, err = cli(["design", "--config", str(big_config_file), "--json"])
    assert status == 0 and err == ""
    data = json.loads(out)
    assert data["source"] == "ackermann"
    assert data["design_mass"] == 6.0
    requested = np.sort_complex(_pairs_to_complex(data["requested_poles"]))
    placed = np.sort_complex(_pairs_to_complex(data["closed_loop_poles"]))
    np.testing.assert_allclose(placed, requested, rtol=1e-8)
    np.testing.assert_allclose(np.sort(requested.real), [-400, -200, -40, -40], rtol=1e-10)


@pytest.mark.parametrize("gains", [[0.0, 0.0, 0.0, 0.0], [-1.22e7, -2.59e5, -3.21e3, 81.9]],
                         ids=["zero gains", "negated Table 2"])
def test_warning_lists_the_unstable_poles(cli, tmp_path, l75, gains):
    # the design loop is the 1-DOF bearing of the design mass (the rotor's mass here); its
    # unstable pole from the closed form: zero gains leave the open loop's (about 28 1/s),
    # the negated gains give one near 1720 1/s
    mass = l75.rotor.mass
    poles = one_dof_poles(l75.bearing, mass, None if not any(gains) else gains)
    pole = float(poles.real.max())
    assert pole > 0
    path = _write_config(tmp_path, l75.replace(control={"gains": gains}))
    status, out, err = cli(["design", "--config", str(path), "--json"])
    assert status == 0
    json.loads(out)  # the warning does not spoil the JSON on stdout
    lines = err.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("ambrotor: warning:") and "unstable poles" in lines[0]
    listed = [float(x) for x in re.findall(r"(-?\d+\.?\d*(?:e[+-]?\d+)?)[+-]", lines[0])]
    assert any(abs(v - pole) < 1e-3 * pole for v in listed), (lines[0], pole)


def test_no_warning_for_stabilising_gains(cli):
    status, out, err = cli(["design"])
    assert status == 0 and "warning" not in err


def test_simulate_warns_for_gains_that_do_not_stabilise(cli, tmp_path, l75):
    path = _write_config(tmp_path, l75.replace(control={"gains": [0.0, 0.0, 0.0, 0.0]}))
    status, out, err = cli(["simulate", "--config", str(path), "--scenario", "fig9_impulse",
                            "--duration", "0.05", "--json"])
    assert status == 0
    assert "unstable poles" in err
    assert json.loads(out)["stable"] is False


# --- simulate -------------------------------------------------------------------------------

def test_simulate_json(cli, l75):
    status, out, err = cli(["simulate", "--scenario", "step", "--amplitude", "5e-5",
                            "--duration", "0.2", "--json"])
    assert status == 0 and err == ""
    data = json.loads(out)
    assert set(data) == INDEX_KEYS
    want = simulate(l75, Scenario("step", "xc", 5e-5), duration=0.2).indices
    assert data["stable"] is True
    assert data["touchdown_time"] is None and data["touchdown_axis"] is None
    for key in ("overshoot", "settling_time", "peak_displacement", "peak_current",
                "peak_power", "orbit_amplitude"):
        assert data[key] == pytest.approx(getattr(want, key), rel=1e-12), key


def test_simulate_text(cli, l75):
    status, out, err = cli(["simulate", "--scenario", "fig9_impulse", "--duration", "0.05"])
    assert status == 0 and err == ""
    assert "scenario: fig9_impulse" in out and "consistent model" in out
    assert re.search(r"stable\s+yes", out)
    printed = float(re.search(r"peak current\s+(\S+) A", out).group(1))
    want = simulate(l75, "fig9_impulse", duration=0.05).indices.peak_current
    assert printed == pytest.approx(want, rel=5e-3)  # as printed, to 3-4 digits


def test_simulate_touchdown_json(cli, l75):
    status, out, err = cli(["simulate", "--scenario", "impulse", "--amplitude", "1.0",
                            "--duration", "0.02", "--json"])
    assert status == 0
    data = json.loads(out)
    assert data["stable"] is False
    # an xc impulse keeps theta = 0, so xA and xB reach the clearance together and the
    # first axis in the order xA, xB, yA, yB is reported
    assert data["touchdown_axis"] == "xA"
    want = simulate(l75, Scenario("impulse", "xc", 1.0), duration=0.02).indices
    assert data["touchdown_time"] == pytest.approx(want.touchdown_time, rel=1e-12)
    # and that is the first 0.1 ms sample after the nonlinear 1-DOF bearing (mass m/2)
    # crosses the gap
    h = l75.bearing.clearance
    crossing = one_dof_nonlinear(l75.bearing, l75.rotor.mass / 2, l75.control.gains,
                                 t_end=2e-3, v0=1.0, stop_at=h * (1 - 1e-6)).t_events[0][0]
    assert data["touchdown_time"] == pytest.approx(1e-4 * np.ceil(crossing / 1e-4), abs=1e-12)


def test_simulate_variant_option(cli):
    status, out, _ = cli(["simulate", "--scenario", "step", "--axis", "theta", "--amplitude",
                          "1e-6", "--duration", "0.2", "--variant", "paper_torque_sign",
                          "--json"])
    assert status == 0
    assert json.loads(out)["stable"] is False


def test_simulate_writes_csv_and_mat(cli, tmp_path):
    csv_path, mat_path = tmp_path / "run.csv", tmp_path / "run.mat"
    status, out, err = cli(["simulate", "--scenario", "fig10_step", "--duration", "0.01",
                            "--csv", str(csv_path), "--mat", str(mat_path), "--json"])
    assert status == 0
    with open(csv_path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["t [s]", "int_xc [m s]", "xc [m]"]
    assert len(rows) == 1 + 101
    data = loadmat(mat_path)
    assert data["theta"].size == 101
    np.testing.assert_allclose(np.ravel(data["theta"]), np.array(rows[1:], float)[:, 8],
                               rtol=1e-9)
    assert np.ravel(data["t"])[-1] == pytest.approx(0.01, abs=1e-15)


def test_simulate_with_a_custom_config(cli, big_config_file, big_config):
    status, out, err = cli(["simulate", "--config", str(big_config_file), "--scenario",
                            "fig9_step", "--duration", "0.3", "--json"])
    assert status == 0 and err == ""
    data = json.loads(out)
    want = simulate(big_config, "fig9_step", duration=0.3).indices
    assert data["overshoot"] == pytest.approx(want.overshoot, rel=1e-12)
    assert data["stable"] is True


# --- errors ---------------------------------------------------------------------------------

def test_bad_config_key(cli, tmp_path):
    text = dump_config(__import__("ambrotor").load_preset()).replace("mass = 3.0",
                                                                     "mass = 3.0\nmas = 3.0")
    path = tmp_path / "typo.toml"
    path.write_text(text, encoding="utf-8")
    status, out, err = cli(["design", "--config", str(path)])
    _assert_one_error_line(status, err, "rotor.mas", "unknown")
    assert out == ""


def test_bad_config_value(cli, tmp_path, l75):
    text = dump_config(l75).replace("gap = 0.000575", "gap = -0.000575")
    path = tmp_path / "negative.toml"
    path.write_text(text, encoding="utf-8")
    status, _, err = cli(["simulate", "--config", str(path)])
    _assert_one_error_line(status, err, "bearing.gap", "-0.000575")


def test_missing_config_file(cli, tmp_path):
    path = tmp_path / "absent.toml"
    status, _, err = cli(["design", "--config", str(path)])
    _assert_one_error_line(status, err, str(path))


def test_invalid_toml_file(cli, tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[rotor\n", encoding="utf-8")
    status, _, err = cli(["report", "--config", str(path), "--out", str(tmp_path / "r")])
    _assert_one_error_line(status, err, str(path), "TOML")
    assert not (tmp_path / "r").exists()


def test_config_file_not_utf8(cli, tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes("# Rotor für L75\n[rotor]\n".encode("latin-1"))
    try:
        status, _, err = cli(["design", "--config", str(path)])
    except UnicodeDecodeError:
        pytest.fail("UnicodeDecodeError escaped cli.main")
    _assert_one_error_line(status, err, str(path))


def test_amplitude_beyond_the_gap(cli):
    status, out, err = cli(["simulate", "--scenario", "step", "--amplitude", "6e-4"])
    _assert_one_error_line(status, err, "amplitude", "clearance")
    assert out == ""


def test_tilt_amplitude_beyond_the_gap(cli):
    status, _, err = cli(["simulate", "--scenario", "fig10_step", "--amplitude", "0.004"])
    _assert_one_error_line(status, err, "theta", "clearance")


@pytest.mark.parametrize("argv, part", [
    (["simulate", "--duration", "0"], "duration"),
    (["simulate", "--duration", "-1"], "duration"),
    (["simulate", "--dt", "0"], "dt"),
    (["simulate", "--dt", "0.5"], "dt"),
    (["simulate", "--amplitude", "nan"], "amplitude"),
])
def test_bad_simulation_values(cli, argv, part):
    status, _, err = cli(argv)
    _assert_one_error_line(status, err, part)


# --- campbell ---------------------------------------------------------------------------------

@pytest.mark.parametrize("review, speed, argv, max_speed", [
    (None, 20000.0, [], 24000.0),       # the preset's review.max_speed_rpm
    ({"max_speed_rpm": None}, 5000.0, [], 5000.0),         # default: the configured speed
    ({"max_speed_rpm": 30000.0}, 20000.0, [], 30000.0),
    (None, 20000.0, ["--max-speed", "12000"], 12000.0),    # the option wins
])
def test_campbell_range_follows_the_configuration(cli, tmp_path, l75, review, speed, argv,
                                                  max_speed):
    cfg = l75.replace(rotor={"speed_rpm": speed}, **({} if review is None else
                                                     {"review": review}))
    path = _write_config(tmp_path, cfg)
    status, out, err = cli(["campbell", "--config", str(path), "--points", "3", "--json",
                            *argv])
    assert status == 0, err
    data = json.loads(out)
    assert data["max_speed_rpm"] == max_speed
    assert data["speed_rpm"][0] == 0.0
    assert data["speed_rpm"][-1] == pytest.approx(1.2 * max_speed, rel=1e-12)


@pytest.mark.parametrize("value", ["0", "-5", "nan"])
def test_campbell_bad_max_speed(cli, value):
    status, _, err = cli(["campbell", "--max-speed", value])
    _assert_one_error_line(status, err, "--max-speed")


@pytest.mark.parametrize("argv, part", [
    (["design", "--colour", "red"], "unrecognized arguments"),
    (["simulate", "--scenario", "ramp"], "invalid choice"),
    (["simulate", "--axis", "z"], "invalid choice"),
    (["simulate", "--amplitude", "big"], "invalid float value"),
    (["fly"], "invalid choice"),
    ([], "required"),
])
def test_bad_arguments(cli, argv, part):
    status, out, err = cli(argv)
    _assert_one_error_line(status, err, part)
    assert out == ""


def test_unwritable_csv_path(cli, tmp_path):
    target = tmp_path / "missing" / "run.csv"
    status, _, err = cli(["simulate", "--duration", "0.01", "--csv", str(target)])
    _assert_one_error_line(status, err)
    assert not target.parent.exists()


# --- the installed console script -----------------------------------------------------------

def test_installed_console_script(l75):
    exe = shutil.which("ambrotor")
    assert exe is not None, "the ambrotor console script is not installed"
    proc = subprocess.run([exe, "design", "--json"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["K0"] == pytest.approx(magnet_constants(l75.bearing).K0, rel=1e-12)
    assert data["gains"] == [1.22e7, 2.59e5, 3.21e3, -81.9]


def test_installed_console_script_error():
    exe = shutil.which("ambrotor")
    assert exe is not None
    proc = subprocess.run([exe, "design", "--config", "/nonexistent/x.toml"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
