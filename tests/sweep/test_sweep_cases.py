"""Sweeps give the single runs of their cases: per-case gains (the example gains.toml,
reduced), the command line's --random, --tol, --samples, --method and --dt, and the
stability map against the linearised closed loop."""

from __future__ import annotations

import contextlib
import copy
import io
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import one_dof_poles

from ambrotor import (
    Scenario,
    Solver,
    make_plan,
    pack_run,
    parse_sweep,
    read_sweep_file,
    read_table,
    run_sweep,
    simulate,
    simulate_batch,
)
from ambrotor.model.layout import INDEX_NAMES
from ambrotor.model.linear import closed_loop_matrix
from ambrotor.sweep.analysis import stability_map_data

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "sweeps"
HARDWARE = ("bearing.gap", "bearing.bias_current", "bearing.turns")
K1, K4 = 1.22e7, -81.9  # the gains gains.toml leaves at Table 2's values
K2_T2, K3_T2 = 2.59e5, 3.21e3  # Table 2's K2, K3 (held in the K1/K4 sweeps)


def run_cli(argv):
    from ambrotor.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main([str(a) for a in argv])
        except SystemExit as exc:
            status = exc.code
    return status, out.getvalue(), err.getvalue()


def _row_config(l75, table, i, keys):
    """The configuration of sweep case ``i``: the preset with the case's values."""
    gains = [K1, l75.control.gains[1], l75.control.gains[2], K4]
    bearing = {}
    for key in keys:
        section, name = key.split(".")
        value = float(table[key][i])
        if section == "control":
            gains[int(name[1]) - 1] = value
        else:
            bearing[name] = value
    return l75.replace(control={"gains": gains}, bearing=bearing)


def _indices_row(ind) -> np.ndarray:
    d = ind.to_dict()
    return np.array([np.nan if d[k] is None else float(d[k])
                     for k in INDEX_NAMES if k != "touchdown_axis"])


def _table_row(table, i) -> np.ndarray:
    return np.array([float(table[k][i]) for k in INDEX_NAMES if k != "touchdown_axis"])


@pytest.fixture(scope="module")
def gains_sweep(tmp_path_factory):
    """examples/sweeps/gains.toml on a 6 x 4 grid with 3 tolerance draws (72 cases)."""
    data = read_sweep_file(EXAMPLES / "gains.toml")
    data = copy.deepcopy(data)
    data["grid"]["control.K2"]["num"] = 6
    data["grid"]["control.K3"]["num"] = 4
    data["tolerances"]["n"] = 3
    data["sweep"]["chunk"] = 25
    plan = make_plan(parse_sweep(data, source=EXAMPLES))
    out = tmp_path_factory.mktemp("gains") / "out"
    summary = run_sweep(plan, out, figures=False)
    return {"plan": plan, "table": read_table(out / "table.parquet"), "summary": summary,
            "data": data}


def test_gains_sweep_cases_equal_single_runs(l75, gains_sweep):
    table = gains_sweep["table"]
    n = len(table["case"])
    assert n == 72 and gains_sweep["summary"]["cases"] == 72
    stable = table["stable"].astype(bool)
    assert 0 < stable.sum() < n  # the reduced grid still crosses the stability boundary
    keys = ("control.K2", "control.K3") + HARDWARE
    for i in range(n):
        config = _row_config(l75, table, i, keys)
        single = simulate(config, Scenario("step", "xc", 3e-4), duration=0.3)
        assert bool(stable[i]) == single.indices.stable, i
        np.testing.assert_allclose(_table_row(table, i), _indices_row(single.indices),
                                   rtol=1e-9, atol=1e-18, err_msg=f"case {i}")


def test_gains_stability_map_is_the_tables_and_the_linear_loops(l75, gains_sweep):
    plan, table = gains_sweep["plan"], gains_sweep["table"]
    m = stability_map_data(plan, table)
    assert (m["x_key"], m["y_key"]) == ("control.K2", "control.K3")
    K2, K3 = np.asarray(table["control.K2"]), np.asarray(table["control.K3"])
    stable = table["stable"].astype(bool)
    for ix, k2 in enumerate(m["x"]):
        for iy, k3 in enumerate(m["y"]):
            cell = np.isclose(K2, k2, rtol=1e-12) & np.isclose(K3, k3, rtol=1e-12)
            assert cell.sum() == 3
            assert m["stable_fraction"][ix, iy] == pytest.approx(stable[cell].mean(), abs=0)
            # the nominal machine's linearised loop: a pair of poles with a growth rate above
            # 1/s cannot settle; poles left of -20 1/s hold the 0.3 mm step in every draw
            cfg = l75.replace(control={"gains": [K1, float(k2), float(k3), K4]})
            p, _, _ = pack_run(cfg, Scenario("initial", amplitude=0.0))
            growth = np.linalg.eigvals(closed_loop_matrix(p)).real.max()
            if growth > 1.0:
                assert m["stable_fraction"][ix, iy] == 0.0, (k2, k3, growth)
            if growth < -20.0:
                assert m["stable_fraction"][ix, iy] == 1.0, (k2, k3, growth)


def test_cli_grid_over_gains_equals_the_batch(tmp_path, l75):
    out = tmp_path / "g"
    status, stdout, stderr = run_cli([
        "sweep", "--grid", "control.K2=1e5,3e5", "--grid", "control.K3=1e3,5e3",
        "--set", "scenario=impulse", "--set", "axis=yc", "--set", "amplitude=0.02",
        "--duration", "0.2", "--no-figures", "--json", "--out", out])
    assert status == 0, stderr
    table = read_table(out / "table.parquet")
    assert json.loads(stdout)["cases"] == 4
    for i in range(4):
        cfg = _row_config(l75, table, i, ("control.K2", "control.K3"))
        single = simulate(cfg, Scenario("impulse", "yc", 0.02), duration=0.2).indices
        np.testing.assert_allclose(_table_row(table, i), _indices_row(single), rtol=1e-9,
                                   atol=1e-18, err_msg=f"case {i}")
    # the (1e5, 1e3) corner loses the rotor, the (3e5, 5e3) corner holds it
    by_gain = {(float(a), float(b)): bool(s) for a, b, s in
               zip(table["control.K2"], table["control.K3"], table["stable"])}
    assert by_gain[(1e5, 1e3)] is False and by_gain[(3e5, 5e3)] is True


def _translation_growth(l75, gains) -> float:
    """Largest real part (1/s) of the loop a yc impulse excites on the symmetric rotor: the
    cylindrical 1-DOF loop of mass m/2 per bearing, from the closed form (the conical loop
    stays at rest, its tilt exactly zero)."""
    return one_dof_poles(l75.bearing, l75.rotor.mass / 2, gains).real.max()


def _assert_cases_are_single_runs(l75, table, duration):
    """Every row of a K1/K4 sweep equals the single run of the preset with those gains
    (the 0.02 m/s yc impulse), indices to rounding; returns {(K1, K4): stable}."""
    out = {}
    for i in range(len(table["case"])):
        cfg = _row_config(l75, table, i, ("control.K1", "control.K4"))
        single = simulate(cfg, Scenario("impulse", "yc", 0.02), duration=duration).indices
        assert bool(table["stable"][i]) == single.stable, i
        np.testing.assert_allclose(_table_row(table, i), _indices_row(single), rtol=1e-9,
                                   atol=1e-18, err_msg=f"case {i}")
        # the disturbance reached the case: the 0.02 m/s kick moves yc by micrometres at least
        assert single.peak_displacement > 1e-6, i
        out[(float(table["control.K1"][i]), float(table["control.K4"][i]))] = single.stable
    return out


def test_sweep_file_over_K1_and_K4_equals_single_runs(tmp_path, l75):
    """Per-case K1 (integral) and K4 (current) gains from a sweep file: each case is the
    single run with those gains; the negated K1 (a pole near +34 1/s) and K4 = +81.9 (the
    current loop R - K4 < 0, a pole near +1160 1/s) lose the rotor."""
    path = tmp_path / "k1k4.toml"
    path.write_text("""
[sweep]
name = "k1k4"
duration = 0.2

[grid]
"control.K1" = [1.22e7, -1.22e7]
"control.K4" = [-150.0, 81.9]

[fixed]
scenario = "impulse"
axis = "yc"
amplitude = 0.02
""", encoding="utf-8")
    out = tmp_path / "out"
    status, stdout, stderr = run_cli(["sweep", path, "--no-figures", "--json", "--out", out])
    assert status == 0, stderr
    assert json.loads(stdout)["cases"] == 4
    table = read_table(out / "table.parquet")
    # C order over the grid keys as written: K4 varies fastest
    np.testing.assert_array_equal(table["control.K1"], [1.22e7, 1.22e7, -1.22e7, -1.22e7])
    np.testing.assert_array_equal(table["control.K4"], [-150.0, 81.9, -150.0, 81.9])
    stable = _assert_cases_are_single_runs(l75, table, 0.2)
    for (k1, k4), ok in stable.items():
        growth = _translation_growth(l75, [k1, K2_T2, K3_T2, k4])
        assert ok == bool(growth < 0), (k1, k4, growth)
    assert stable == {(1.22e7, -150.0): True, (1.22e7, 81.9): False,
                      (-1.22e7, -150.0): False, (-1.22e7, 81.9): False}
    # K4 = +81.9 runs away through the current loop within milliseconds: touchdown
    fast = np.asarray(table["control.K4"]) == 81.9
    assert (np.asarray(table["touchdown_time"])[fast] < 0.05).all()


def test_cli_grid_over_K1_and_K4_equals_single_runs(tmp_path, l75):
    """``--grid control.K1=... --grid control.K4=...``: every case is the single run; the
    (4e7, -250) corner's translation loop has a pole at +5.5 1/s (closed form) and loses
    the rotor, the three others hold it."""
    out = tmp_path / "g"
    status, stdout, stderr = run_cli([
        "sweep", "--grid", "control.K1=5e6,4e7", "--grid", "control.K4=-40,-250",
        "--set", "scenario=impulse", "--set", "axis=yc", "--set", "amplitude=0.02",
        "--duration", "0.25", "--no-figures", "--json", "--out", out])
    assert status == 0, stderr
    assert json.loads(stdout)["cases"] == 4
    table = read_table(out / "table.parquet")
    stable = _assert_cases_are_single_runs(l75, table, 0.25)
    assert set(stable) == {(5e6, -40.0), (5e6, -250.0), (4e7, -40.0), (4e7, -250.0)}
    growth = {k: _translation_growth(l75, [k[0], K2_T2, K3_T2, k[1]]) for k in stable}
    assert growth[(4e7, -250.0)] > 5.0
    assert max(g for k, g in growth.items() if k != (4e7, -250.0)) < -30.0
    assert stable == {k: bool(g < 0) for k, g in growth.items()}


def test_cli_random_tol_samples_method_and_dt(tmp_path, l75):
    """--random uniform:LOW:HIGH, --tol X% and DIST:abs:X, --samples N, --method, --dt:
    each case's drawn values lie in their ranges, and its indices are the batch API's for
    those values with that integrator and step."""
    out = tmp_path / "r"
    status, _, stderr = run_cli([
        "sweep", "--random", "rotor.speed_rpm=uniform:1000:30000",
        "--tol", "bearing.gap=2%", "--tol", "bearing.bias_current=normal:abs:0.002",
        "--samples", "5", "--set", "scenario=step", "--set", "amplitude=5e-5",
        "--duration", "0.05", "--method", "dopri5", "--dt", "2e-4", "--seed", "4",
        "--no-figures", "--out", out])
    assert status == 0, stderr
    t = read_table(out / "table.parquet")
    assert len(t["case"]) == 5
    speed, gap, bias = (np.asarray(t[k], dtype=float) for k in
                        ("rotor.speed_rpm", "bearing.gap", "bearing.bias_current"))
    assert ((speed >= 1000) & (speed <= 30000)).all() and np.unique(speed).size == 5
    assert (np.abs(gap / l75.bearing.gap - 1) <= 0.02).all() and np.unique(gap).size == 5
    assert np.unique(bias).size == 5 and not np.allclose(bias, l75.bearing.bias_current)
    cases = {"scenario": "step", "amplitude": 5e-5, "duration": 0.05,
             "rotor.speed_rpm": speed, "bearing.gap": gap, "bearing.bias_current": bias}
    ref = simulate_batch(l75, cases, solver=Solver(method="dopri5", dt=2e-4))
    rk4 = simulate_batch(l75, cases, solver=Solver(method="rk4", dt=1e-4))
    for k in ("peak_displacement", "peak_current", "overshoot"):
        np.testing.assert_array_equal(np.asarray(t[k], dtype=float), ref.indices[k], err_msg=k)
    # the options reached the integrator: RK4 at the default step differs in the last digits
    assert not np.array_equal(ref.indices["peak_current"], rk4.indices["peak_current"])
    # the same seed draws the same cases again
    status, _, stderr = run_cli([
        "sweep", "--random", "rotor.speed_rpm=uniform:1000:30000", "--samples", "5",
        "--set", "amplitude=5e-5", "--duration", "0.01", "--seed", "4", "--no-figures",
        "--out", tmp_path / "again"])
    assert status == 0, stderr
    np.testing.assert_array_equal(read_table(tmp_path / "again" / "table.parquet")
                                  ["rotor.speed_rpm"], t["rotor.speed_rpm"])


# The --tol forms of docs/cli.md and their documented meaning: (option, key, distribution,
# half-width (uniform) or standard deviation (normal) in SI units from the preset's nominal)
TOL_FORMS = (
    ("2%", "bearing.gap", "uniform", 0.02 * 5.75e-4),           # X%: uniform, relative
    ("uniform:rel:0.05", "rotor.mass", "uniform", 0.05 * 3.0),
    ("uniform:abs:4", "bearing.turns", "uniform", 4.0),          # 4 turns, not 4 x 182
    ("normal:rel:0.03", "bearing.resistance", "normal", 0.03 * 5.0),
    ("normal:abs:0.002", "bearing.bias_current", "normal", 0.002),  # 2 mA, not 0.2 % of 0.1 A
)


def test_cli_tol_forms_draw_the_documented_distributions(tmp_path, l75):
    """Each --tol form draws around the preset's nominal value with the documented law and
    width: 4000 draws, compared with the uniform or standard normal law by the
    Kolmogorov-Smirnov distance (0.1 % critical value 1.95/sqrt(n)), the normal ones' sample
    standard deviation within 3 standard errors (sqrt(1/(2n))) of 1 after scaling, the
    uniform ones filling (-1, 1). A width read the other way (rel for abs, or the reverse)
    scales the deviations by 10 to 700 and fails every check. Every column comes from its own
    stream: the deviations of two keys are uncorrelated (|r| < 4/sqrt(n)), and a key's
    draws depend on the seed and the key only, not on the other keys of the sweep."""
    from scipy import stats

    n = 4000
    argv = ["sweep", "--samples", n, "--set", "scenario=step", "--set", "amplitude=1e-5",
            "--duration", "1e-3", "--seed", "11", "--no-figures", "--no-progress"]
    for form, key, _, _ in TOL_FORMS:
        argv += ["--tol", f"{key}={form}"]
    status, _, stderr = run_cli(argv + ["--out", tmp_path / "all"])
    assert status == 0, stderr
    table = read_table(tmp_path / "all" / "table.parquet")
    assert len(table["case"]) == n
    nominal = {"bearing.gap": l75.bearing.gap, "rotor.mass": l75.rotor.mass,
               "bearing.turns": l75.bearing.turns, "bearing.resistance": l75.bearing.resistance,
               "bearing.bias_current": l75.bearing.bias_current}
    critical = 1.95 / np.sqrt(n)
    deviations = {}
    for form, key, dist, width in TOL_FORMS:
        e = (np.asarray(table[key], dtype=float) - nominal[key]) / width
        deviations[key] = e
        if dist == "uniform":
            assert np.abs(e).max() <= 1.0 + 1e-12, form
            assert e.min() < -0.99 and e.max() > 0.99, form
            law = stats.uniform(loc=-1.0, scale=2.0).cdf
        else:
            assert abs(e.std(ddof=1) - 1.0) < 3.0 / np.sqrt(2 * n), form
            law = stats.norm.cdf
        assert stats.kstest(e, law).statistic < critical, form
        assert abs(e.mean()) < 4.0 * e.std() / np.sqrt(n), form
    keys = list(deviations)
    r = np.corrcoef(np.array([deviations[k] for k in keys]))
    assert np.abs(r[np.triu_indices(len(keys), 1)]).max() < 4.0 / np.sqrt(n)
    # the same seed with the bias-current tolerance alone: the same column
    status, _, stderr = run_cli(["sweep", "--samples", n, "--tol",
                                 "bearing.bias_current=normal:abs:0.002", "--set",
                                 "amplitude=1e-5", "--duration", "1e-3", "--seed", "11",
                                 "--no-figures", "--no-progress", "--out", tmp_path / "one"])
    assert status == 0, stderr
    np.testing.assert_array_equal(read_table(tmp_path / "one" / "table.parquet")
                                  ["bearing.bias_current"], table["bearing.bias_current"])


@pytest.mark.parametrize("argv, message", [
    (["--tol", "bearing.gap=3"], "expected uniform|normal:rel|abs:X, or X%"),
    (["--random", "rotor.speed_rpm=gauss:1:2"], "expected uniform:LOW:HIGH"),
    (["--grid", "amplitude=1e-5", "--samples", "3"], "--samples: no [random] or [tolerances]"),
])
def test_cli_sweep_option_errors(tmp_path, argv, message):
    status, _, stderr = run_cli(["sweep", *argv, "--out", tmp_path / "x"])
    assert status == 2 and message in stderr and stderr.count("\n") == 1, stderr
