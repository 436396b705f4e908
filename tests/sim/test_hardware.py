"""The bearing as built (issue 5): amplifier limits, sampled control with delay, noise and
quantisation, load capacity, the modal and LQR designs, couple unbalance, the asymmetric
rotor and the unbalance run-up. Each property is one that a wrong implementation fails."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import capacity_closed_form, closed_form_constants, one_dof_polynomial

from ambrotor import (
    Scenario,
    capacity_vs_bias,
    confirm_load,
    grade_eccentricity,
    max_static_load,
    pack_run,
    rotor_closed_loop_poles,
    runup,
    simulate,
    simulate_batch,
)
from ambrotor.control.design import (
    alternative_designs,
    design_controller,
    dominant_poles,
)
from ambrotor.model.layout import P_I_MAX, S_I1, S_PH, S_TH, S_XC, S_YC
from ambrotor.model.rotor import plant_rhs

I_ROWS = slice(S_I1, S_I1 + 4)


def _scale(x):
    return max(float(np.abs(x).max()), 1e-300)


# --- amplifier --------------------------------------------------------------------------

def test_amplifier_with_limits_set_high_equals_the_unlimited_model(l75):
    free = simulate(l75, "fig9_impulse", duration=0.1)
    high = simulate(l75.replace(amplifier={"voltage_limit": 1e9, "current_limit": 1e9}),
                    "fig9_impulse", duration=0.1)
    np.testing.assert_allclose(high.states, free.states, rtol=0,
                               atol=1e-12 * _scale(free.states))
    np.testing.assert_allclose(high.voltages, free.voltages, rtol=0,
                               atol=1e-12 * _scale(free.voltages))


def test_voltage_limit_clips_the_control_voltage(l75):
    """The 0.02 m/s impulse asks for ~64 V; a 20 V amplifier gives at most 20 - R*I0."""
    free = simulate(l75, "fig9_impulse", duration=0.1)
    # the impulse puts v = 0.02 m/s on both y axes at t = 0, everything else at rest: the
    # first voltages are K3 v there and 0 on the x axes, and the largest of the run
    K3 = l75.control.gains[2]
    np.testing.assert_allclose(free.voltages[0], [0.0, 0.0, K3 * 0.02, K3 * 0.02], rtol=1e-12,
                               atol=1e-12)
    assert np.abs(free.voltages).max() == pytest.approx(K3 * 0.02, rel=1e-12)
    cfg = l75.replace(amplifier={"voltage_limit": 20.0})
    r = simulate(cfg, "fig9_impulse", duration=0.1)
    u_max = 20.0 - l75.bearing.resistance * l75.bearing.bias_current
    assert np.abs(r.voltages).max() == pytest.approx(u_max, rel=1e-12)
    assert r.indices.stable  # the paper's bench holds this case


def test_current_limit_holds_the_control_current(l75):
    """The current stops growing at the limit; a fixed step can overshoot it by at most
    one step's growth, which sub-steps shrink."""
    i_lim = 0.25  # A, coil current; the control current may reach i_lim - I0
    cfg = l75.replace(amplifier={"voltage_limit": 20.0, "current_limit": i_lim})
    i_ctl = i_lim - l75.bearing.bias_current
    free = simulate(l75.replace(amplifier={"voltage_limit": 20.0}), "fig9_impulse",
                    duration=0.05)
    assert np.abs(free.states[:, I_ROWS]).max() > 2 * i_ctl
    over = [np.abs(simulate(cfg, "fig9_impulse", duration=0.05, substeps=m)
                   .states[:, I_ROWS]).max() / i_ctl - 1.0 for m in (1, 16)]
    assert 0.0 <= over[1] < 0.01 and over[1] < over[0] < 0.2


def test_current_rate_at_the_limit_is_held_only_outward(l75):
    """At |i| >= i_max the rate of a control current is 0 where it would grow |i| and
    unchanged where it shrinks |i|, for both signs of the current (the plant, directly)."""
    cfg = l75.replace(amplifier={"voltage_limit": 1e9, "current_limit": 0.25})
    free_cfg = l75.replace(amplifier={"voltage_limit": 1e9})
    p, y0, _ = pack_run(cfg, Scenario("step", "xc", 1e-5))
    p_free, _, _ = pack_run(free_cfg, Scenario("step", "xc", 1e-5))
    i_max = p[P_I_MAX]
    assert i_max == pytest.approx(0.25 - l75.bearing.bias_current, rel=1e-15)
    # eight runs: the current at i_max, 1.5 i_max, -i_max, -1.5 i_max, each driven up
    # (u > 0) and down (u < 0)
    i = np.array([i_max, 1.5 * i_max, -i_max, -1.5 * i_max] * 2)
    u_sign = np.repeat([1.0, -1.0], 4)
    m = i.size
    y = np.tile(y0[:, None], (1, m))
    y[S_I1] = i
    u = np.zeros((4, m))
    u[0] = u_sign * 50.0  # V, far beyond the resistive drop R*i
    dy, dy_free = np.empty_like(y), np.empty_like(y)
    plant_rhs(0.0, y, u, np.tile(p[:, None], (1, m)), dy)
    plant_rhs(0.0, y, u, np.tile(p_free[:, None], (1, m)), dy_free)
    rate, free = dy[S_I1], dy_free[S_I1]
    assert np.all(free * u_sign > 0)  # the drive sets the sign of the free rate
    outward = np.sign(i) == u_sign
    assert np.all(rate[outward] == 0.0)
    np.testing.assert_array_equal(rate[~outward], free[~outward])


def test_unipolar_coils_change_nothing_while_no_current_reverses(l75):
    cfg = l75.replace(amplifier={"voltage_limit": 1e9, "current_limit": 1e9,
                                 "unipolar": True})
    small = Scenario("step", "xc", 1e-5)
    a, b = simulate(l75, small, duration=0.1), simulate(cfg, small, duration=0.1)
    assert np.abs(a.states[:, I_ROWS]).max() < l75.bearing.bias_current
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-12 * _scale(a.states))
    # the 0.02 m/s impulse drives a control current beyond the bias: a coil would reverse
    big_a, big_b = simulate(l75, "fig9_impulse", duration=0.05), \
        simulate(cfg, "fig9_impulse", duration=0.05)
    assert np.abs(big_a.states[:, I_ROWS]).max() > l75.bearing.bias_current
    assert np.abs(big_b.states - big_a.states).max() > 1e-3 * _scale(big_a.states[:, S_XC])


# --- sampled control ----------------------------------------------------------------------

def test_computation_delay_applies_each_voltage_one_period_later(l75):
    now = simulate(l75.replace(sampling={}), "fig9_step", duration=0.01)
    late = simulate(l75.replace(sampling={"delay": True}), "fig9_step", duration=0.01)
    assert np.all(late.voltages[0] == 0.0)            # nothing computed yet
    np.testing.assert_allclose(late.voltages[1], now.voltages[0], rtol=1e-12, atol=1e-15)
    assert np.abs(late.states - now.states).max() > 0


def test_sensor_noise_is_seeded_and_reproducible(l75):
    def run(seed, std=1e-7):
        cfg = l75.replace(sampling={"noise_std": std, "seed": seed})
        return simulate(cfg, Scenario("step", "xc", 1e-5), duration=0.05)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.states, b.states)
    assert np.abs(a.states - c.states).max() > 0
    quiet = run(1, std=0.0)
    assert np.abs(a.states[:, S_XC] - quiet.states[:, S_XC]).max() > 1e-10


def test_noise_of_a_run_does_not_depend_on_its_batch(l75):
    """Counter-based noise: a run's noise is keyed by its run number, not its position."""
    cfg = l75.replace(sampling={"noise_std": 1e-7, "seed": 3})
    cases = {"scenario": "step", "axis": "xc", "amplitude": 1e-5, "duration": 0.05,
             "run": np.array([7.0, 0.0, 7.0, 5.0])}
    res = simulate_batch(cfg, cases)
    pk = np.asarray(res.indices["peak_current"], dtype=float)
    assert pk[0] == pk[2] and pk[0] != pk[1] and pk[3] != pk[0]
    single = simulate(cfg, Scenario("step", "xc", 1e-5), duration=0.05)  # run 0
    assert single.indices.peak_current == pytest.approx(pk[1], rel=1e-12)


def test_fine_adc_equals_the_ideal_sensor_and_coarse_adc_does_not(l75):
    ideal = simulate(l75.replace(sampling={}), "fig9_step", duration=0.1)
    fine = simulate(l75.replace(sampling={"adc_bits": 32}), "fig9_step", duration=0.1)
    coarse = simulate(l75.replace(sampling={"adc_bits": 8}), "fig9_step", duration=0.1)
    scale = _scale(ideal.states[:, S_XC])
    assert np.abs(fine.states[:, S_XC] - ideal.states[:, S_XC]).max() < 1e-6 * scale
    assert np.abs(coarse.states[:, S_XC] - ideal.states[:, S_XC]).max() > 1e-3 * scale


# --- load capacity ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def capacity(l75):
    return max_static_load(l75)


def test_largest_static_load_is_a_stability_boundary(l75, capacity):
    assert capacity.reason == "unstable"
    assert capacity.first_unheld > capacity.max_static_load
    assert capacity.first_unheld - capacity.max_static_load < 2e-3 * capacity.max_static_load
    # the nonlinear model confirms both sides of the boundary found on the linearised loop
    assert confirm_load(l75, 0.97 * capacity.max_static_load, duration=1.0).stable
    # (beyond it a real pole leaves the origin slowly: 10 % more load still looks stable
    # for a second, 30 % more touches down)
    assert not confirm_load(l75, 1.3 * capacity.max_static_load, duration=1.0).stable


def test_the_papers_10_newton_load_is_held_at_the_papers_bias(l75, capacity):
    # the gyroscopic closed form at 20 000 rpm (conftest.capacity_closed_form): 12.14 N,
    # above the 10 N of Fig. 11
    limit = capacity_closed_form(l75)
    assert capacity.max_static_load <= limit * (1 + 1e-9) <= capacity.first_unheld * (1 + 2e-9)
    assert limit > 10.0
    # at the centred equilibrium the pair force is ki i: the load's current is F/(2 ki)
    ki = closed_form_constants(l75.bearing)["ki"]
    assert capacity.control_current == pytest.approx(capacity.max_static_load / (2 * ki),
                                                     rel=1e-9)
    # on the boundary: the first load not held has its largest pole just right of 0 (the
    # loop's poles lie at -38 1/s and beyond without load)
    assert 0 <= capacity.max_real_pole < 1e-3


def test_capacity_grows_with_the_bias_current(l75, capacity):
    loads = [c.max_static_load for c in capacity_vs_bias(l75, [0.08, 0.1, 0.12])]
    assert loads[0] < loads[1] < loads[2]
    assert loads[1] == pytest.approx(capacity.max_static_load, rel=1e-9)


def test_capacity_cli_json(cli, l75, capacity):
    status, out, err = cli(["capacity", "--json"])
    assert status == 0, err
    data = json.loads(out)
    # the API's search, and the gyroscopic closed form within its 0.1 % bracket
    assert data["max_static_load"] == capacity.max_static_load
    assert data["first_unheld"] == capacity.first_unheld and data["reason"] == "unstable"
    limit = capacity_closed_form(l75)
    assert data["max_static_load"] <= limit * (1 + 1e-9) <= data["first_unheld"] * (1 + 2e-9)


# --- controller designs -----------------------------------------------------------------

@pytest.fixture(scope="module")
def designs(l75):
    return alternative_designs(l75)


@pytest.mark.parametrize("name", ["ackermann", "modal", "lqr"])
def test_each_design_is_stable_at_rest_and_at_speed(designs, name):
    poles = rotor_closed_loop_poles(designs[name])
    for where in ("rest", "running"):
        assert poles[where].real.max() < 0, (name, where)


def test_modal_design_places_the_dominant_pair_on_both_modes(designs):
    """At rest the modal controller gives the translation and the conical mode each the
    requested dominant pair (10 %, 0.1 s), in both planes: four times the pair."""
    _, _, pair = dominant_poles(0.10, 0.1)
    rest = rotor_closed_loop_poles(designs["modal"])["rest"]
    target = pair[np.argmax(pair.imag)]
    hits = np.sum(np.abs(rest - target) < 1e-6 * abs(target))
    assert hits == 4, rest


def test_lqr_gain_matrix_couples_the_axes(designs):
    K = design_controller(designs["lqr"]).matrix
    assert K.shape == (4, 16)
    off = K.copy()
    for j in range(4):  # the per-axis pattern of the paper's controller
        off[j, [j, 4 + j, 8 + j, 12 + j]] = 0.0
    assert np.abs(off).max() > 1e-6 * np.abs(K).max()


@pytest.mark.parametrize("name", ["lqr", "modal"])
def test_designs_on_a_flexible_rotor_use_its_rigid_body_motion_and_levers(l75, designs, name):
    """The L75-like flexible example (its rigid-body values the preset's to 0.5 %, its
    levers signed the other way: bearing A is the shaft's left one): the LQR is designed on
    the 16 rigid-body states and the modal design on the levers, so the gains over the
    controller's signals are the rigid preset's to 0.5 %, and the closed loop with the
    bending modes is stable."""
    from pathlib import Path

    from ambrotor import load_config

    flex = load_config(Path(__file__).resolve().parents[2] / "examples" / "l75_flexible"
                       / "l75_flexible.toml")
    flex_design = alternative_designs(flex)[name]
    K = design_controller(flex_design).matrix
    K_rigid = design_controller(designs[name]).matrix
    assert K.shape == K_rigid.shape == (4, 16)
    assert np.abs(K - K_rigid).max() < 5e-3 * np.abs(K_rigid).max()
    poles = rotor_closed_loop_poles(flex_design)
    for where in ("rest", "running"):
        assert len(poles[where]) == 16 + 4 * flex.shaft.modes
        assert poles[where].real.max() < 0, where


# --- rotor geometry and unbalance ---------------------------------------------------------

def test_couple_unbalance_of_a_symmetric_rotor_rocks_it_without_moving_its_centre(l75):
    cfg = l75.replace(rotor={"eccentricity": 0.0, "couple_unbalance": 1e-6})
    r = simulate(cfg, Scenario("unbalance", load=(0.0, 0.0)), duration=0.3)
    steady = r.t >= 0.6 * r.t[-1]
    tilt = np.abs(r.states[steady][:, [S_TH, S_PH]]).max()
    assert tilt > 1e-7
    # the centre stays put but for a second-order coupling: the simplified coil model
    # (eq. 12) is not odd in x (its back-EMF and inductance are coil 1's)
    lever = 0.5 * l75.rotor.bearing_span
    assert np.abs(r.states[steady][:, [S_XC, S_YC]]).max() < 1e-4 * tilt * lever


def test_asymmetric_bearings_couple_translation_and_tilt(l75):
    span = l75.rotor.bearing_span
    step = Scenario("step", "xc", 1e-5)
    sym = simulate(l75.replace(rotor={"speed_rpm": 0.0}), step, duration=0.1)
    asym = simulate(l75.replace(rotor={"speed_rpm": 0.0, "bearing_a": 0.4 * span,
                                       "bearing_b": 0.6 * span}), step, duration=0.1)
    assert np.abs(sym.states[:, S_TH]).max() < 1e-12 * 1e-5 / span
    assert np.abs(asym.states[:, S_TH]).max() > 1e-3 * 1e-5 / span


# --- run-up -------------------------------------------------------------------------------

def test_balance_grade_gives_e_equals_G_over_omega():
    e = grade_eccentricity(6.3, 24000.0)
    assert e == pytest.approx(6.3e-3 / (24000.0 * math.pi / 30.0), rel=1e-15)
    assert np.allclose(grade_eccentricity(2.5, np.array([1000.0, 2000.0])) * [1, 2],
                       2.5e-3 / (1000.0 * math.pi / 30.0))


def test_nonlinear_runup_agrees_with_the_linearised_orbit(l75):
    speeds = np.array([3000.0, 10000.0, 24000.0])
    res = runup(l75, speeds, eccentricity=2e-7, duration=0.4)
    assert res.stable.all()
    np.testing.assert_allclose(res.orbit_amplitude, res.linear_orbit_amplitude, rtol=0.03)
    # well above the rigid-body modes the rotor spins about its centre of mass: orbit -> e
    assert res.orbit_amplitude[-1] == pytest.approx(2e-7, rel=0.15)
    # without the operating load the run-up is the cylindrical 1-DOF loop's closed form,
    # |X| = (m/2) e w^2 |D s / P(s)| at s = j w
    free = l75.replace(load={"operating": [0.0, 0.0]})
    unloaded = runup(free, speeds, eccentricity=2e-7, duration=0.4)
    c = closed_form_constants(l75.bearing)
    s = 1j * speeds * math.pi / 30.0
    D = c["L0"] * s + l75.bearing.resistance - l75.control.gains[3]
    P = np.polyval(one_dof_polynomial(l75.bearing, l75.rotor.mass / 2, l75.control.gains), s)
    want = l75.rotor.mass / 2 * 2e-7 * np.abs(s) ** 2 * np.abs(D * s / P)
    np.testing.assert_allclose(unloaded.orbit_amplitude, want, rtol=1e-2)
    np.testing.assert_allclose(unloaded.linear_orbit_amplitude, want, rtol=1e-6)
