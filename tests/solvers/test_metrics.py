"""The compiled performance indices on synthetic signals with known answers.

The state sequences are written by hand and fed through ``metrics.init``/``update``/
``finalize`` exactly as the integrators do (one call per output sample)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ambrotor import Indices, Scenario, pack_run
from ambrotor.model.layout import (
    A_ORB_MAX,
    A_ORB_MIN,
    A_PEAK_CURRENT,
    A_PEAK_DISP,
    A_PEAK_POWER,
    A_QMAX,
    A_SETTLE,
    A_T_LAST,
    A_TOUCH_AXIS,
    A_TOUCH_T,
    A_WIN1,
    A_WIN2,
    I_ORBIT,
    I_OVERSHOOT,
    I_PEAK_CURRENT,
    I_PEAK_DISP,
    I_PEAK_POWER,
    I_SETTLE,
    I_STABLE,
    I_TOUCH_AXIS,
    I_TOUCH_T,
    N_STATES,
    P_A,
    P_B,
    P_CLEARANCE,
    S_I1,
    S_I2,
    S_I3,
    S_I4,
    S_PH,
    S_TH,
    S_XC,
    S_YC,
)
from ambrotor.solvers import metrics


def _setup(config, scenario, T):
    p, _, spec = pack_run(config, scenario, duration=T)
    return p, spec


def feed(t, states, p, spec):
    """Run the accumulators over samples ``states`` (n, 16) at times ``t`` (n,)."""
    acc = np.empty((metrics.N_ACC, 1))
    metrics.init(acc)
    P = np.ascontiguousarray(p.reshape(-1, 1))
    S = np.ascontiguousarray(spec.reshape(-1, 1))
    dt = t[1] - t[0]
    y = np.empty((N_STATES, 1))
    for k in range(len(t)):
        y[:, 0] = states[k]
        metrics.update(float(t[k]), float(t[k] + dt), y, P, S, acc)
    out = np.empty((metrics.N_INDICES, 1))
    metrics.finalize(S, acc, out)
    return dict(zip(metrics.INDEX_NAMES, out[:, 0])), acc


def _grid(T, dt):
    n = int(round(T / dt))
    return np.arange(n + 1) * dt


def test_index_names():
    assert metrics.INDEX_NAMES == (
        "stable", "touchdown_time", "touchdown_axis", "overshoot", "settling_time",
        "peak_displacement", "peak_current", "peak_power", "orbit_amplitude")


# --- overshoot and settling time of a step -------------------------------------------------

def _second_order_step(t, r, zeta, wn):
    wd = wn * math.sqrt(1 - zeta ** 2)
    return r * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t)
                                               + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t)))


@pytest.mark.parametrize("r", [1e-5, -2e-5])
def test_overshoot_of_a_second_order_step(l75, r):
    T, dt = 0.3, 1e-5
    p, spec = _setup(l75, Scenario("step", "xc", r), T)
    t = _grid(T, dt)
    zeta = 0.5
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = _second_order_step(t, r, zeta, 60.0)
    ind, _ = feed(t, Y, p, spec)
    want = math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2))  # 16.3 %
    assert ind["overshoot"] == pytest.approx(want, abs=1e-6)
    assert ind["peak_displacement"] == pytest.approx(abs(r) * (1 + want), rel=1e-6)


FIRST_ORDER = {"T": 0.2, "dt": 1e-4, "tau": 0.01, "r": 1e-5}  # s, s, s, m


def _first_order_step(config):
    """Indices of the step response r (1 - exp(-t/tau)) of FIRST_ORDER, fed sample by sample."""
    T, dt, tau, r = (FIRST_ORDER[k] for k in ("T", "dt", "tau", "r"))
    p, spec = _setup(config, Scenario("step", "xc", r), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = r * (1 - np.exp(-t / tau))
    ind, _ = feed(t, Y, p, spec)
    return ind


def test_no_overshoot_is_zero(l75):
    assert _first_order_step(l75)["overshoot"] == 0.0


def test_settling_time_of_a_first_order_step(l75):
    """|q - r| = r exp(-t/tau) enters the 2 % band at tau ln 50 and stays there."""
    dt, tau = FIRST_ORDER["dt"], FIRST_ORDER["tau"]
    ind = _first_order_step(l75)
    ts = tau * math.log(50)
    assert ts - 1e-12 <= ind["settling_time"] <= ts + dt + 1e-12


def test_settling_time_counts_a_late_excursion(l75):
    T, dt, tau, r = 0.2, 1e-4, 0.01, 1e-5
    p, spec = _setup(l75, Scenario("step", "xc", r), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = r * (1 - np.exp(-t / tau))
    late = int(round(0.15 / dt))
    Y[late, S_XC] = 1.05 * r  # one sample out of the band at t = 0.15 s
    ind, _ = feed(t, Y, p, spec)
    assert ind["settling_time"] == pytest.approx(t[late + 1], abs=1e-12)


def test_settling_time_is_nan_when_it_never_settles(l75):
    T, dt, r = 0.2, 1e-4, 1e-5
    p, spec = _setup(l75, Scenario("step", "xc", r), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = r * (1 + 0.5 * np.cos(2 * np.pi * 50 * t))  # out of the band at t = T
    ind, _ = feed(t, Y, p, spec)
    assert math.isnan(ind["settling_time"])


def test_settling_of_an_impulse_response_uses_two_percent_of_the_peak(l75):
    """Without a set-point the band is 2 % of the peak |q|: A exp(-t/tau) settles at tau ln 50."""
    T, dt, tau, A = 0.2, 1e-4, 0.01, 3e-5
    p, spec = _setup(l75, Scenario("impulse", "yc", 0.01), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_YC] = -A * np.exp(-t / tau)
    ind, _ = feed(t, Y, p, spec)
    ts = tau * math.log(50)
    assert ts - 1e-12 <= ind["settling_time"] <= ts + dt + 1e-12
    assert math.isnan(ind["overshoot"])  # no step, no overshoot
    assert ind["peak_displacement"] == pytest.approx(A, rel=1e-14)


def test_peak_displacement_is_of_the_disturbed_coordinate(l75):
    T, dt = 0.1, 1e-4
    p, spec = _setup(l75, Scenario("step", "theta", 1e-5), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_TH] = 1e-5 * (1 - np.exp(-t / 0.01))
    Y[:, S_XC] = 4e-4 * np.sin(t)  # much larger, but not the disturbed coordinate
    ind, _ = feed(t, Y, p, spec)
    assert ind["peak_displacement"] == pytest.approx(1e-5 * (1 - math.exp(-10)), rel=1e-12)


# --- currents and power ---------------------------------------------------------------------

def test_peak_current_and_power(l75):
    T, dt = 0.05, 1e-4
    p, spec = _setup(l75, Scenario("impulse", "xc", 0.01), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_I1] = 0.2 * np.sin(2 * np.pi * 40 * t)
    Y[:, S_I2] = 0.1
    Y[123, S_I3] = -0.7  # the largest, negative, on another axis
    Y[:, S_I4] = 0.3
    ind, _ = feed(t, Y, p, spec)
    R = l75.bearing.resistance
    assert ind["peak_current"] == pytest.approx(0.7, rel=1e-14)
    assert ind["peak_power"] == pytest.approx(R * 0.7 ** 2, rel=1e-14)  # R i^2 = 2.45 W


# --- orbit amplitude ------------------------------------------------------------------------

def test_orbit_amplitude_of_a_sine_over_the_last_40_percent(l75):
    T, dt, A, f = 1.0, 1e-4, 2e-6, 50.0
    p, spec = _setup(l75, Scenario("unbalance"), T)
    spec[metrics.SP_T_END] = T
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = 5e-6 + A * np.sin(2 * np.pi * f * t)   # offset does not count
    Y[:, S_YC] = A * np.cos(2 * np.pi * f * t)
    Y[int(0.5 / dt), S_XC] = 1e-4                       # before the window: ignored
    ind, _ = feed(t, Y, p, spec)
    assert ind["orbit_amplitude"] == pytest.approx(A, rel=1e-9)
    assert math.isnan(ind["settling_time"])  # no settling time for unbalance runs
    assert math.isnan(ind["overshoot"])


def test_orbit_window_starts_at_60_percent(l75):
    T, dt = 1.0, 1e-3
    p, spec = _setup(l75, Scenario("unbalance"), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[int(round(0.601 / dt)), S_XC] = 3e-6    # inside the window
    Y[int(round(0.599 / dt)), S_XC] = -9e-6   # just before it
    ind, _ = feed(t, Y, p, spec)
    assert ind["orbit_amplitude"] == pytest.approx(1.5e-6, rel=1e-12)


# --- stability flag -------------------------------------------------------------------------

def _sine_run(config, growth, amplitude, T=0.4, dt=1e-4):
    p, spec = _setup(config, Scenario("impulse", "xc", 0.01), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = amplitude * np.exp(growth * t) * np.sin(2 * np.pi * 30 * t)
    return feed(t, Y, p, spec)[0]


def test_decaying_sine_is_stable(l75):
    assert _sine_run(l75, -5.0, 1e-5)["stable"] == 1.0


def test_growing_sine_is_unstable(l75):
    ind = _sine_run(l75, +5.0, 1e-6)
    assert ind["stable"] == 0.0
    assert math.isnan(ind["touchdown_time"])  # unstable without touching down
    assert ind["touchdown_axis"] == -1


def test_steady_sine_is_stable(l75):
    # a limit cycle (e.g. an unbalance orbit) does not grow
    assert _sine_run(l75, 0.0, 2e-6)["stable"] == 1.0


def test_growth_below_a_nanometre_is_noise(l75):
    assert _sine_run(l75, +5.0, 1e-13)["stable"] == 1.0


def test_growing_tilt_is_unstable(l75):
    """Stability is judged on the bearing-axis displacements, not only on xc."""
    T, dt = 0.4, 1e-4
    p, spec = _setup(l75, Scenario("impulse", "phi", 0.01), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_PH] = 1e-6 * np.exp(5 * t) * np.sin(2 * np.pi * 30 * t)
    assert feed(t, Y, p, spec)[0]["stable"] == 0.0


def test_settled_step_is_stable_about_its_set_point(l75):
    T, dt, r = 0.4, 1e-4, 1e-4
    p, spec = _setup(l75, Scenario("step", "theta", r), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_TH] = r * (1 - np.exp(-t / 0.01))
    ind, _ = feed(t, Y, p, spec)
    assert ind["stable"] == 1.0


def test_unfinished_run_is_not_stable(l75):
    T, dt = 0.4, 1e-4
    p, spec = _setup(l75, Scenario("impulse", "xc", 0.01), T)
    t = _grid(T / 2, dt)  # only half of the samples arrive
    Y = np.zeros((len(t), N_STATES))
    ind, acc = feed(t, Y, p, spec)
    assert ind["stable"] == 0.0
    assert acc[metrics.A_ACTIVE, 0] == 1.0


def test_run_ends_at_its_duration(l75):
    T, dt = 0.01, 1e-4
    p, spec = _setup(l75, Scenario("impulse", "xc", 0.01), T)
    t = _grid(T, dt)
    _, acc = feed(t, np.zeros((len(t), N_STATES)), p, spec)
    assert acc[metrics.A_ACTIVE, 0] == 0.0
    assert acc[metrics.A_T_LAST, 0] == pytest.approx(T, abs=1e-15)


# --- touchdown ------------------------------------------------------------------------------

def test_touchdown_on_a_local_displacement(l75):
    """xc stays small; the tilt carries bearing A (at +L/2) to the clearance first."""
    T, dt = 0.1, 1e-4
    p, spec = _setup(l75, Scenario("impulse", "theta", 0.01), T)
    a, clearance = p[P_A], p[P_CLEARANCE]
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = 1e-5
    Y[:, S_TH] = t / 0.05 * (2 * clearance / a)   # xA reaches the clearance at ~0.025 s
    xa = Y[:, S_XC] + a * Y[:, S_TH]
    first = int(np.argmax(np.abs(xa) >= clearance))
    assert np.all(np.abs(Y[:, S_XC]) < clearance)
    Y[first + 1:, S_I1] = 9.0   # after the touchdown: not counted
    ind, acc = feed(t, Y, p, spec)
    assert ind["touchdown_time"] == pytest.approx(t[first], abs=1e-15)
    assert ind["touchdown_axis"] == 0  # xA
    assert ind["stable"] == 0.0
    assert ind["peak_current"] == 0.0
    assert math.isnan(ind["orbit_amplitude"])
    assert math.isnan(ind["settling_time"])
    assert acc[metrics.A_ACTIVE, 0] == 0.0
    assert acc[metrics.A_T_LAST, 0] == pytest.approx(t[first], abs=1e-15)


def test_touchdown_axis_yb(l75):
    T, dt = 0.1, 1e-4
    p, spec = _setup(l75, Scenario("impulse", "phi", 0.01), T)
    b, clearance = p[P_B], p[P_CLEARANCE]
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_YC] = -1e-5
    Y[:, S_PH] = t / 0.05 * (2 * clearance / b)   # yB = yc - b*phi goes negative
    ind, _ = feed(t, Y, p, spec)
    yb = Y[:, S_YC] - b * Y[:, S_PH]
    first = int(np.argmax(np.abs(yb) >= clearance))
    assert ind["touchdown_axis"] == 3
    assert ind["touchdown_time"] == pytest.approx(t[first], abs=1e-15)


def test_touchdown_uses_the_backup_clearance(l75):
    config = l75.replace(bearing={"backup_clearance": 2e-4})
    T, dt = 0.1, 1e-4
    p, spec = _setup(config, Scenario("impulse", "xc", 0.01), T)
    assert p[P_CLEARANCE] == 2e-4
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = t * 4e-3           # 2e-4 m at 0.05 s, far from the 5.75e-4 m gap
    ind, _ = feed(t, Y, p, spec)
    assert ind["touchdown_axis"] in (0, 1)
    assert ind["touchdown_time"] == pytest.approx(0.05, abs=dt + 1e-12)


@pytest.mark.parametrize("row", [S_XC, S_I2], ids=["position", "current"])
def test_non_finite_state_is_reported_as_diverged(l75, row):
    T, dt = 0.05, 1e-4
    p, spec = _setup(l75, Scenario("impulse", "xc", 0.01), T)
    t = _grid(T, dt)
    Y = np.zeros((len(t), N_STATES))
    Y[:, S_XC] = 1e-6
    Y[200:, row] = np.nan
    ind, acc = feed(t, Y, p, spec)
    assert ind["touchdown_axis"] == metrics.TOUCHDOWN_DIVERGED
    assert ind["touchdown_time"] == pytest.approx(t[200], abs=1e-15)
    assert ind["stable"] == 0.0
    assert acc[metrics.A_ACTIVE, 0] == 0.0


# --- the result object's view of the indices ------------------------------------------------

def test_indices_from_array_names_axes_and_drops_nan():
    values = [0.0, 0.0125, 2.0, np.nan, np.nan, 3e-4, 1.5, 11.25, np.nan]
    ind = Indices.from_array(values)
    assert ind.stable is False
    assert ind.touchdown_time == 0.0125
    assert ind.touchdown_axis == "yA"
    assert ind.overshoot is None and ind.settling_time is None and ind.orbit_amplitude is None
    assert ind.peak_current == 1.5 and ind.peak_power == 11.25
    assert set(ind.to_dict()) == set(metrics.INDEX_NAMES)
    assert Indices.from_array([1, np.nan, -1, 0.1, 0.09, 1e-4, 0.02, 2e-3, 1e-7]).touchdown_axis \
        is None
    assert Indices.from_array([0, 0.1, 4, 0, 0, 0, 0, 0, 0]).touchdown_axis == "diverged"
    assert Indices.from_array([0, 0.1, 1, 0, 0, 0, 0, 0, 0]).touchdown_axis == "xB"


def test_indices_follow_the_layout_table():
    """The result object's fields are the index table's rows, in its order, and a column
    of another length is refused."""
    assert tuple(f.name for f in dataclasses.fields(Indices)) == metrics.INDEX_NAMES
    with pytest.raises(ValueError):
        Indices.from_array(np.zeros(metrics.N_INDICES - 1))


def test_finalize_writes_each_index_to_its_named_row():
    """Accumulators with distinct values land in the rows the layout names (I_*)."""
    spec = np.zeros((metrics.N_SPEC, 1))
    spec[metrics.SP_REF] = 2e-4        # a step of 0.2 mm ...
    spec[metrics.SP_T_END] = 0.5       # ... over 0.5 s, with a settling time
    spec[metrics.SP_SETTLE] = 1.0
    acc = np.zeros((metrics.N_ACC, 1))
    acc[A_PEAK_DISP] = 2.2e-4
    acc[A_PEAK_CURRENT] = 1.5
    acc[A_PEAK_POWER] = 11.25
    acc[A_QMAX] = 2.5e-4
    acc[A_SETTLE] = 0.09
    acc[A_ORB_MAX], acc[A_ORB_MIN] = 3e-6, -1e-6
    acc[A_WIN1], acc[A_WIN2] = 1e-6, 1e-6
    acc[A_TOUCH_T], acc[A_TOUCH_AXIS] = np.nan, -1.0
    acc[A_T_LAST] = 0.5
    out = np.full((metrics.N_INDICES, 1), -7.0)
    metrics.finalize(spec, acc, out)
    got = out[:, 0]
    assert got[I_STABLE] == 1.0
    assert np.isnan(got[I_TOUCH_T]) and got[I_TOUCH_AXIS] == -1.0
    assert got[I_OVERSHOOT] == pytest.approx(0.25, rel=1e-12)
    assert got[I_SETTLE] == 0.09
    assert got[I_PEAK_DISP] == 2.2e-4
    assert got[I_PEAK_CURRENT] == 1.5 and got[I_PEAK_POWER] == 11.25
    assert got[I_ORBIT] == pytest.approx(2e-6, rel=1e-12)


def test_a_block_of_runs_gives_each_run_its_own_indices(l75):
    """Runs updated side by side (one column each, as the batch's blocks are) get the
    indices they get alone: each column reads its own disturbed coordinate (xc, yc, theta,
    phi) and keeps its own accumulators, also when a neighbour touches down or diverges."""
    T, dt = 0.05, 1e-4
    t = _grid(T, dt)
    runs = []
    for axis, coord in (("xc", S_XC), ("yc", S_YC), ("theta", S_TH), ("phi", S_PH)):
        p, spec = _setup(l75, Scenario("step", axis, 1e-5), T)
        Y = np.zeros((len(t), N_STATES))
        Y[:, coord] = 1e-5 * (1 - np.exp(-t / 0.004)) * (1 + 0.1 * coord * np.sin(900 * t))
        Y[:, S_I1 + coord % 4] = 0.1 * np.sin(300 * t + coord)
        runs.append((p, spec, Y))
    p, spec, Y = runs[0]
    Y = Y.copy()
    Y[300:, S_XC] = 2e-3  # past the clearance: touchdown at t = 0.03 s
    runs.append((p, spec, Y))
    Y = Y.copy()
    Y[200:, S_I2] = np.nan  # diverged at t = 0.02 s
    runs.append((p, spec, Y))
    alone = [feed(t, Y, p, spec)[0] for p, spec, Y in runs]
    M = len(runs)
    P = np.ascontiguousarray(np.stack([r[0] for r in runs], axis=1))
    S = np.ascontiguousarray(np.stack([r[1] for r in runs], axis=1))
    acc = np.empty((metrics.N_ACC, M))
    metrics.init(acc)
    y = np.empty((N_STATES, M))
    for k in range(len(t)):
        for c, (_, _, Yc) in enumerate(runs):
            y[:, c] = Yc[k]
        metrics.update(float(t[k]), float(t[k] + dt), y, P, S, acc)
    out = np.empty((metrics.N_INDICES, M))
    metrics.finalize(S, acc, out)
    for c in range(M):
        np.testing.assert_array_equal(out[:, c], [alone[c][name] for name in metrics.INDEX_NAMES])
    # and the known answers: touchdown at sample 300, divergence at sample 200, both runs
    # then left alone (their last sample time stays), the others ended at their duration
    touch = out[metrics.INDEX_NAMES.index("touchdown_time")]
    assert out[metrics.INDEX_NAMES.index("touchdown_axis"), 4] == 0 and touch[4] == t[300]
    assert out[metrics.INDEX_NAMES.index("touchdown_axis"), 5] == metrics.TOUCHDOWN_DIVERGED
    assert touch[5] == t[200] and np.all(np.isnan(touch[:4]))
    assert acc[metrics.A_T_LAST, 4] == t[300] and acc[metrics.A_T_LAST, 5] == t[200]
    assert np.all(acc[metrics.A_ACTIVE] == 0.0) and np.all(acc[metrics.A_T_LAST, :4] == t[-1])
    peaks = out[metrics.INDEX_NAMES.index("peak_displacement"), :4]
    assert np.all(peaks > 1e-5) and len(set(peaks)) == 4
