"""The exact per-coil electromagnet model (eq. 11, 20 states) and the PID controller with a
derivative filter (4 filter states): the extension rows of the state layout.

Each test checks a property a wrong implementation fails: the linearised exact model is
the simplified one plus four decoupled common-mode current poles at -R/L0; the two models
agree at small amplitude; a derivative filter far above the loop's bandwidth gives the
ideal-rate controller back; every path (single run, batch, DOPRI5, linear analyses) agrees
on the extended model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import closed_form_constants, one_dof_nonlinear, rotor_axis_sensitivity

from ambrotor import (
    ConfigError,
    Scenario,
    campbell,
    nonlinear_sensitivity,
    pack_run,
    rotor_closed_loop_poles,
    simulate,
    simulate_batch,
)
from ambrotor.analysis.sensitivity import _response, axis_sensitivity_system
from ambrotor.control.design import (
    design_controller,
    filtered_closed_loop_poles,
)
from ambrotor.model.layout import (
    N_STATES,
    N_STATES_EXT,
    P_DERIV_RATE,
    S_I1,
    S_J1,
    S_XC,
    S_Z1,
    active_states,
)
from ambrotor.model.linear import closed_loop_matrix, rotor_jacobians, static_equilibria
from ambrotor.model.magnet import magnet_constants


@pytest.fixture(scope="module")
def exact(l75):
    return l75.replace(model={"coils": "exact"})


@pytest.fixture(scope="module")
def pid(l75):
    return l75.replace(control={"method": "pid"})


def _params(config, **scenario):
    p, _, _ = pack_run(config, Scenario("initial", amplitude=0.0, **scenario))
    return p


def _match_sorted(a, b):
    """Pair the eigenvalues of ``b`` with those of ``a`` (nearest first); returns b reordered."""
    b = list(b)
    out = []
    for x in a:
        k = int(np.argmin([abs(x - y) for y in b]))
        out.append(b.pop(k))
    return np.array(out)


# --- exact coil model -------------------------------------------------------------------

def test_exact_model_adds_four_coil_states_and_names_them(exact):
    r = simulate(exact, "fig9_step", duration=0.02)
    assert r.states.shape[1] == N_STATES_EXT
    assert r.state_names[S_J1] == "j1" and r.state_names[S_Z1] == "z_xA"
    assert list(active_states(_params(exact))) == list(range(N_STATES)) + [16, 17, 18, 19]
    assert "j1" in r.signals


def test_exact_model_linearises_to_the_simplified_one_plus_common_mode_poles(l75, exact):
    """Linearised about the centre, the differential current (i - j)/2 of each pair obeys
    the simplified model's equation and the common mode (i + j)/2 decays alone at -R/L0."""
    simplified = np.linalg.eigvals(closed_loop_matrix(_params(l75)))
    full = np.linalg.eigvals(closed_loop_matrix(_params(exact)))
    assert full.size == 20
    L0 = magnet_constants(l75.bearing).L0
    common = -l75.bearing.resistance / L0
    expected = np.concatenate([simplified, np.full(4, common)])
    got = _match_sorted(expected, full)
    scale = np.abs(expected) + 1.0
    assert np.max(np.abs(got - expected) / scale) < 1e-5


def test_exact_and_simplified_coils_agree_at_small_amplitude_only(l75, exact):
    small = Scenario("step", "xc", 1e-7)
    s = simulate(l75, small, duration=0.2)
    e = simulate(exact, small, duration=0.2)
    np.testing.assert_allclose(e["xc"], s["xc"], rtol=0, atol=1e-4 * 1e-7)
    # coil 2 follows -i to first order (the differential drive)
    i, j = e.states[:, S_I1], e.states[:, S_J1]
    assert np.max(np.abs(i + j)) < 1e-3 * np.max(np.abs(i))
    # at the paper's 0.1 mm the approximation of eq. 12 shows: the largest difference of the
    # two models' xc, as a fraction of the step, is that of the nonlinear 1-DOF bearings of
    # mass m/2 (conftest.one_dof_nonlinear, from the equations; 3.65e-4 here, each model's
    # RK4 error 1.2e-9 of the step)
    big = Scenario("step", "xc", 1e-4)
    s = simulate(l75, big, duration=0.2)
    e = simulate(exact, big, duration=0.2)
    diff = np.max(np.abs(e["xc"] - s["xc"])) / 1e-4
    one_dof = [one_dof_nonlinear(l75.bearing, l75.rotor.mass / 2, l75.control.gains,
                                 t_end=0.2, step=1e-4, exact=ex, t_eval=s.t).y[1]
               for ex in (False, True)]
    expected = np.max(np.abs(one_dof[1] - one_dof[0])) / 1e-4
    assert diff == pytest.approx(expected, rel=1e-4)
    assert expected > 1e-4  # far above the integration error


@pytest.mark.parametrize("coils", ["exact", "simplified"])
def test_rotor_translation_equals_the_independent_one_dof_bearing(l75, coils):
    """A set-point step of xc on the symmetric rotor moves both bearings alike: each is the
    1-DOF bearing of models/bearing.py (a separate implementation of eqs. 11 and 12)
    carrying half the mass. Large step (0.3 mm, half the gap), where the two coil models
    differ by far more than the tolerance."""
    from ambrotor import simulate_bearing

    step = 3e-4
    cfg = l75.replace(model={"coils": coils}, control={"design_mass": l75.rotor.mass / 2})
    t_b, y_b = simulate_bearing(cfg, exact=coils == "exact", step=step, duration=0.1,
                                rtol=1e-11, atol=1e-15)
    rotor = simulate(cfg, Scenario("step", "xc", step), duration=0.1, method="dopri5",
                     rtol=1e-11, atol=1e-15, dt=t_b[1] - t_b[0])
    n = min(len(t_b), len(rotor.t))
    np.testing.assert_allclose(rotor.t[:n], t_b[:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotor["xc"][:n], y_b[:n, 1], rtol=0, atol=1e-6 * step)
    other = simulate_bearing(cfg, exact=coils != "exact", step=step, duration=0.1,
                             rtol=1e-11, atol=1e-15)[1]
    assert np.max(np.abs(other[:n, 1] - y_b[:n, 1])) > 1e-3 * step


def test_exact_model_equilibrium_under_load_has_coil_two_at_minus_i(exact):
    p, _, _ = pack_run(exact, Scenario("initial", amplitude=0.0, load=(5.0, 0.0)))
    y = static_equilibria(p.reshape(-1, 1))[:, 0]
    assert y.shape == (N_STATES_EXT,)
    # centred, both coil models give the pair force ki i: 5 N on two bearings, 5/(2 ki)
    ki = closed_form_constants(exact.bearing)["ki"]
    np.testing.assert_allclose(y[S_I1:S_I1 + 2], 5.0 / (2 * ki), rtol=1e-9)
    np.testing.assert_allclose(y[S_J1:S_J1 + 4], -y[S_I1:S_I1 + 4], rtol=1e-9, atol=1e-12)


def test_back_emf_coupling_at_a_loaded_equilibrium(l75, exact):
    """Why the two coil models hold different static loads: eq. 12 gives the pair coil 1's
    back-EMF, v (I0 + i)/h, which grows with the control current; in eq. 11 the two coils'
    back-EMFs add up, and the differential current (i - j)/2 sees v I0/h at any load."""
    from ambrotor.model.layout import S_VXC

    I0, h = l75.bearing.bias_current, l75.bearing.gap
    rates = {}
    for name, cfg in (("simplified", l75), ("exact", exact)):
        p, _, _ = pack_run(cfg, Scenario("initial", amplitude=0.0, load=(8.0, 0.0)))
        y = static_equilibria(p.reshape(-1, 1))[:, 0]
        assert abs(y[S_XC]) < 1e-12  # centred, carrying the load with i = F/(2 ki) >> I0
        assert y[S_I1] == pytest.approx(8.0 / (2 * closed_form_constants(l75.bearing)["ki"]),
                                        rel=1e-9)
        A, _, _ = rotor_jacobians(p, y)
        rates[name] = (A[S_I1, S_VXC] if name == "simplified"
                       else 0.5 * (A[S_I1, S_VXC] - A[S_J1, S_VXC]), y[S_I1])
    coupling, i0 = rates["simplified"]
    assert coupling == pytest.approx((I0 + i0) / h, rel=1e-6)
    coupling, _ = rates["exact"]
    assert coupling == pytest.approx(I0 / h, rel=1e-6)


def test_extended_model_agrees_on_every_path(exact):
    """Single run, batch (SIMD blocks, parallel) and the tolerance-controlled DOPRI5 give
    the same indices for the extended model."""
    single = simulate(exact, "fig9_impulse", duration=0.05)
    batch = simulate_batch(exact, {"scenario": ["fig9_impulse"] * 3, "duration": 0.05})
    for k in range(3):
        assert batch.indices["peak_displacement"][k] == pytest.approx(
            single.indices.peak_displacement, rel=1e-12)
        assert batch.indices["peak_current"][k] == pytest.approx(
            single.indices.peak_current, rel=1e-12)
    dopri = simulate(exact, "fig9_impulse", duration=0.05, method="dopri5", rtol=1e-10,
                     atol=1e-14)
    assert dopri.states.shape[1] == N_STATES_EXT
    assert dopri.indices.peak_displacement == pytest.approx(single.indices.peak_displacement,
                                                            rel=1e-3)


def test_exact_model_campbell_keeps_the_common_mode_poles_real(l75, exact):
    res = campbell(exact, max_speed_rpm=24000.0, points=5)
    assert res.eigenvalues.shape[1] == 10
    L0 = magnet_constants(l75.bearing).L0
    common = -l75.bearing.resistance / L0
    # two complex-coordinate modes (xA+j yA, xB+j yB common modes) at -R/L0 at every speed
    near = np.abs(res.eigenvalues - common) < 1e-4 * abs(common)
    assert np.all(near.sum(axis=1) == 2)
    assert res.instability_speed_rpm is None


# --- PID with a derivative filter -------------------------------------------------------

def test_pid_design_poles_include_the_filter_and_tend_to_the_ideal_ones(l75):
    d = design_controller(l75.replace(control={"method": "pid", "gains": None,
                                               "overshoot": 0.1, "settling_time": 0.1}))
    assert d.method == "pid" and d.closed_loop_poles.size == 5
    assert d.derivative_filter_rate == pytest.approx(2 * math.pi * 1000.0)
    A, B = d.plant
    ideal = np.linalg.eigvals(A + B @ d.gains.reshape(1, -1))
    fast = filtered_closed_loop_poles(A, B, d.gains, 1e8)
    # one pole near -rate, the other four at the ideal ones
    assert np.min(np.abs(fast + 1e8)) < 1e-2 * 1e8
    slow_four = _match_sorted(ideal, fast)
    np.testing.assert_allclose(slow_four, ideal, rtol=1e-4)


def test_pid_rotor_has_four_filter_states_and_is_stable_at_one_khz(pid):
    poles = rotor_closed_loop_poles(pid)
    for label in ("rest", "running"):
        assert poles[label].size == 20
        assert np.max(poles[label].real) < 0


def test_pid_tends_to_ideal_rate_feedback_as_the_filter_gets_faster(l75):
    """The filter's lag is first order in 1/cut-off: ten times the cut-off, a tenth of the
    difference to the ideal rate sensor."""
    scenario = Scenario("step", "xc", 1e-5)
    opts = dict(duration=0.2, method="dopri5", rtol=1e-9, atol=1e-15)
    ideal = simulate(l75, scenario, **opts)["xc"]
    diffs = []
    for hz in (1e3, 1e4, 1e5):
        r = simulate(l75.replace(control={"method": "pid", "derivative_filter_hz": hz}),
                     scenario, **opts)["xc"]
        diffs.append(np.max(np.abs(r - ideal)))
    assert diffs[0] > 1e-3 * 1e-5  # the default 1 kHz filter changes the step measurably
    assert diffs[2] < 1e-2 * 1e-5
    for coarse, fine in zip(diffs, diffs[1:]):
        assert 0.05 < fine / coarse < 0.2


def test_a_filter_too_fast_for_the_rk4_step_is_refused(l75):
    from ambrotor import ScenarioError

    fast = l75.replace(control={"method": "pid", "derivative_filter_hz": 1e5})
    with pytest.raises(ScenarioError, match="derivative filter.*substeps"):
        simulate(fast, "fig9_step", duration=0.01)
    r = simulate(fast, "fig9_step", duration=0.01, substeps=64)
    assert r.indices.stable


def test_pid_filter_estimates_the_sensor_rate_with_its_lag(pid):
    """During a servo step the filter's rate estimate (s - z)/tau follows the sensor's true
    rate delayed by about tau (a first-order lag): much closer to the true rate tau earlier
    than to the true rate now."""
    from ambrotor.model.layout import S_VXC

    r = simulate(pid, Scenario("step", "xc", 1e-5), duration=0.05, method="dopri5",
                 rtol=1e-10, atol=1e-16, dt=1e-5)
    p = _params(pid)
    rate = p[P_DERIV_RATE]
    assert rate == pytest.approx(2 * math.pi * 1000.0)
    s = r["xA"]  # sensor A at the bearing, theta = 0 in an xc step
    true_rate = r.states[:, S_VXC]
    estimate = (s - r.states[:, S_Z1]) * rate
    scale = np.max(np.abs(true_rate))
    delayed = np.interp(r.t - 1.0 / rate, r.t, true_rate, left=0.0)
    err_now = np.max(np.abs(estimate - true_rate)) / scale
    err_delayed = np.max(np.abs(estimate - delayed)) / scale
    assert 1e-3 < err_now < 0.2  # the lag shows, but the estimate is a rate estimate
    assert err_delayed < 0.3 * err_now


def test_pid_sensitivity_matches_the_nonlinear_model(pid):
    """The injection enters the derivative filter as well as the controller: the linear
    sensitivity with that path equals a frequency sweep of the nonlinear model."""
    p = _params(pid)
    sys = axis_sensitivity_system(p, "xA")
    f = np.array([40.0, 200.0])
    lin = _response(sys, 2 * math.pi * f)
    sim = nonlinear_sensitivity(pid, "xA", f, amplitude=1e-7, settle=0.25, window=0.05)
    np.testing.assert_allclose(sim, lin, rtol=2e-3)


def test_pid_jacobian_is_the_full_extended_layout(pid):
    A, B, K = rotor_jacobians(_params(pid))
    assert A.shape == (N_STATES_EXT, N_STATES_EXT) and K.shape == (4, N_STATES_EXT)
    # the controller reads each axis's filter state (the derivative), not the rates
    K3 = pid.control.gains[2]
    rate = 2 * math.pi * 1000.0
    np.testing.assert_allclose(K[:, S_Z1:S_Z1 + 4], -K3 * rate * np.eye(4), rtol=1e-6)
    from ambrotor.model.layout import S_VXC, S_VYC

    assert np.all(K[:, [S_VXC, S_VYC]] == 0.0)


# --- configuration errors ---------------------------------------------------------------

def test_derivative_filter_is_refused_for_other_methods(l75):
    with pytest.raises(ConfigError, match="derivative_filter_hz"):
        l75.replace(control={"derivative_filter_hz": 500.0})


def test_unknown_coil_model_is_refused(l75):
    with pytest.raises(ConfigError, match="coils"):
        l75.replace(model={"coils": "approximate"})


def test_nonpositive_filter_cutoff_is_refused(l75):
    with pytest.raises(ConfigError, match="derivative_filter_hz"):
        l75.replace(control={"method": "pid", "derivative_filter_hz": 0.0})


# --- command line -----------------------------------------------------------------------

def test_cli_design_reports_the_pid_filter_and_its_20_state_poles(tmp_path, pid, capsys):
    import json

    from ambrotor import dump_config
    from ambrotor.cli import main

    path = tmp_path / "pid.toml"
    path.write_text(dump_config(pid), encoding="utf-8")
    assert main(["design", "--config", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["method"] == "pid"
    assert data["derivative_filter_hz"] == pytest.approx(1000.0)
    assert len(data["closed_loop_poles"]) == 5
    assert len(data["rotor_poles"]["configured"]["rest"]) == 20
    assert main(["design", "--config", str(path)]) == 0
    text = capsys.readouterr().out
    assert "derivative filter: 1000 Hz" in text and "20-state rotor" in text


# --- review findings: single-feature linear analyses, coil-2 currents in the indices ----

def _pid_axis_sensitivity(config, s, rate):
    """ISO 14839-3 sensitivity of bearing axis xA of the symmetric rotor under the PID, from
    its modes (as conftest.rotor_axis_sensitivity): a signal d added to the displacement
    reaches the integral, the gain and the filtered rate, u = C(s) (x + d) + K4 i with
    C = K1/s + K2 + K3 s r/(s + r); per loop S = (M D + ki^2 s/2)/(M D + ki C + ki^2 s/2),
    M = m s^2 + gyro s - kx, D = L0 s + R - K4."""
    b, r = config.bearing, config.rotor
    c = closed_form_constants(b)
    kx, ki, L0, R = c["kx"], c["ki"], c["L0"], b.resistance
    K1, K2, K3, K4 = config.control.gains
    a = r.bearing_span / 2
    g = r.axial_inertia * r.speed_rpm * math.pi / 30.0 / (2 * a * a)
    mt = r.radial_inertia / (2 * a * a)

    def loop(mass, gyro):
        MD = (mass * s**2 + gyro * s - kx) * (L0 * s + R - K4)
        C = K1 / s + K2 + K3 * rate * s / (s + rate)
        return (MD + 0.5 * ki * ki * s) / (MD + ki * C + 0.5 * ki * ki * s)

    return 0.5 * loop(r.mass / 2, 0.0) + 0.25 * (loop(mt, -1j * g) + loop(mt, 1j * g))


def _peak(fun):
    """Largest |fun(j 2 pi f)| over 20 Hz .. 1 kHz (0.1 Hz grid, then a 0.1 mHz one)."""
    f = np.linspace(20.0, 1000.0, 9801)
    f0 = f[np.argmax(np.abs(fun(2j * math.pi * f)))]
    f = np.linspace(f0 - 0.2, f0 + 0.2, 4001)
    return float(np.abs(fun(2j * math.pi * f)).max())


@pytest.mark.parametrize("which", ["exact", "pid"])
def test_sensitivity_of_a_single_feature_model_is_the_closed_form(l75, which):
    """The exact coils change the linear loop only by decoupled common-mode poles: the peak
    is the simplified model's closed form (conftest.rotor_axis_sensitivity). The PID's
    filtered rate (1000 Hz) gives the closed form of _pid_axis_sensitivity. Both in zone A
    (below 3)."""
    from ambrotor import sensitivity

    cfg = (l75.replace(model={"coils": "exact"}) if which == "exact"
           else l75.replace(control={"method": "pid"}))
    res = sensitivity(cfg)
    if which == "exact":
        expected = _peak(lambda s: rotor_axis_sensitivity(l75, s))
    else:
        rate = 2 * math.pi * 1000.0
        expected = _peak(lambda s: _pid_axis_sensitivity(cfg, s, rate))
        # the whole curve, not only its peak
        np.testing.assert_allclose(res.response["xA"], _pid_axis_sensitivity(
            cfg, 2j * math.pi * res.frequency_hz, rate), rtol=1e-8, atol=0)
    for ax in ("xA", "xB", "yA", "yB"):
        assert res.peak[ax] == pytest.approx(expected, rel=1e-6), ax
        assert res.zone[ax] == "A"


def test_both_features_make_a_24_state_linear_model(l75):
    both = l75.replace(model={"coils": "exact"}, control={"method": "pid"})
    M = closed_loop_matrix(_params(both))
    assert M.shape == (N_STATES_EXT, N_STATES_EXT)
    assert np.max(np.linalg.eigvals(M).real) < 0
    res = campbell(both, max_speed_rpm=24000.0, points=3)
    assert res.eigenvalues.shape[1] == 12 and res.instability_speed_rpm is None


def test_peak_current_counts_the_second_coil(exact):
    """With unipolar coils and a tight amplifier the two coils of a pair no longer carry
    mirror currents: the index is the largest of all eight coils' deviations."""
    from ambrotor.model.layout import S_J1

    cfg = exact.replace(amplifier={"voltage_limit": 3.0, "current_limit": 0.4,
                                   "unipolar": True})
    r = simulate(cfg, Scenario("impulse", "xc", -0.02), duration=0.1)
    i = np.abs(r.states[:, S_I1:S_I1 + 4]).max()
    j = np.abs(r.states[:, S_J1:S_J1 + 4]).max()
    assert j > 1.02 * i  # the case where coil 2 leads
    assert r.indices.peak_current == pytest.approx(max(i, j), rel=1e-12)
    assert r.indices.peak_power == pytest.approx(cfg.bearing.resistance * max(i, j) ** 2,
                                                 rel=1e-12)


def test_state_rows_must_match_the_runs_layout(exact):
    from ambrotor.solvers import metrics, rk4_block

    p, y0, spec = pack_run(exact, Scenario("step", "xc", 1e-5))
    assert y0.shape == (N_STATES_EXT,)
    with pytest.raises(ValueError, match="need 24"):
        rk4_block(y0[:N_STATES].reshape(-1, 1).copy(), p.reshape(-1, 1), spec.reshape(-1, 1),
                  10, 1e-4, 1, False, np.zeros(5), np.empty((metrics.N_ACC, 1)),
                  np.empty((0, N_STATES)), np.empty((0, 4)))
