"""Behaviours the README documents, checked by value: ``design --compare``, ``capacity
--bias`` and the reasons a load is not held, ``simulate --load`` and ``--start rest``,
the amplifier's anti-windup, ``runup(grade=...)`` and ``BatchResult.to_pandas``.

Where a closed form exists the expected value comes from it (see conftest's
``one_dof_poles`` and ``closed_form_constants``), never from a number pasted from a run.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import (
    capacity_closed_form,
    closed_form_constants,
    one_dof_poles,
    one_dof_polynomial,
)
from scipy.optimize import brentq

from ambrotor import (
    Scenario,
    capacity_vs_bias,
    dump_config,
    grade_eccentricity,
    max_static_load,
    runup,
    simulate,
    simulate_batch,
)
from ambrotor.analysis.runup import linear_orbit
from ambrotor.model.layout import S_I1, S_WXC, S_XC


def _write(tmp_path, config, name="machine.toml"):
    path = tmp_path / name
    path.write_text(dump_config(config), encoding="utf-8")
    return str(path)


def _complex(pairs) -> np.ndarray:
    return np.array([complex(re, im) for re, im in pairs])


# --- design --compare ----------------------------------------------------------------------

def test_design_compare_gives_the_configured_rotor_poles_and_gain_matrix(cli, l75):
    status, out, err = cli(["design", "--compare", "--json"])
    assert status == 0, err
    data = json.loads(out)
    assert set(data["rotor_poles"]) >= {"configured", "ackermann", "modal", "lqr", "pid"}
    # the configured design (Table 2's gains on every axis): the rotor's closed loop at rest
    # and at its speed, from the closed-form loops (not the package's linearisation)
    gains = l75.control.gains
    for where, rpm in (("rest", 0.0), ("running", l75.rotor.speed_rpm)):
        _matched(_complex(data["rotor_poles"]["configured"][where]),
                 _axis_feedback_rotor_poles(l75, gains, gains, rpm))
    # Table 2's per-axis feedback u_j = K1 w_j + K2 x_j + K3 v_j + K4 i_j over the signals
    # ordered (w of the four axes, x of the four, v, i)
    K = np.array(data["gain_matrix"])
    expected = np.zeros((4, 16))
    for j in range(4):
        for kind, gain in enumerate(l75.control.gains):
            expected[j, 4 * kind + j] = gain
    np.testing.assert_array_equal(K, expected)


# Independent computations of the compared designs (closed forms, scipy's pole placement and
# Riccati solver, a state-space model of the rigid rotor written out here): none goes
# through the package's design, packing or linearisation.

def _matched(got, want, rtol=1e-7):
    """``got`` equals ``want`` as multisets: each pole of ``want`` paired with the nearest
    unpaired pole of ``got``, within rtol of its modulus (+1)."""
    got, want = list(np.asarray(got)), np.asarray(want)
    assert len(got) == want.size, (len(got), want.size)
    for z in want:
        k = int(np.argmin([abs(g - z) for g in got]))
        assert abs(got[k] - z) <= rtol * (abs(z) + 1.0), (z, got[k])
        got.pop(k)


def _requested_poles(overshoot=0.10, settling_time=0.1):
    """docs/model.md: zeta = -ln Mp / sqrt(pi^2 + ln^2 Mp), omega_n = 4/(zeta ts); the
    extra poles 5 and 10 times the dominant real part."""
    lm = np.log(overshoot)
    zeta = -lm / np.sqrt(np.pi**2 + lm**2)
    wn = 4.0 / (zeta * settling_time)
    sigma, wd = zeta * wn, wn * np.sqrt(1 - zeta**2)
    return np.array([-sigma + 1j * wd, -sigma - 1j * wd, -5 * sigma, -10 * sigma])


def _one_dof_plant(bearing, mass):
    """States [w, x, v, i] of the centred 1-DOF bearing (eqs. 13-15): w' = x,
    m v' = kx x - ki i, L0 i' = u - R i + (ki/2) v."""
    c = closed_form_constants(bearing)
    kx, ki, L0, R = c["kx"], c["ki"], c["L0"], bearing.resistance
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, kx / mass, 0, -ki / mass],
                  [0, 0, ki / (2 * L0), -R / L0]])
    return A, np.array([[0.0], [0.0], [0.0], [1.0 / L0]])


def _placed_gains(bearing, mass, poles):
    """Gains u = +K [w, x, v, i] placing ``poles`` on the 1-DOF plant (scipy place_poles,
    which returns K for u = -K x)."""
    from scipy.signal import place_poles

    A, B = _one_dof_plant(bearing, mass)
    K = -place_poles(A, B, poles).gain_matrix.ravel()
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A + B @ K[None, :])),
                               np.sort_complex(poles), rtol=1e-9)
    return K


def _filtered_polynomial(bearing, mass, gains, rate, gyro=0.0):
    """The 1-DOF loop with the PID's rate read through s r/(s + r):
    M D s (s + r) + ki [K1 (s + r) + K2 s (s + r) + K3 r s^2 + (ki/2) s^2 (s + r)],
    M = m s^2 + gyro s - kx, D = L0 s + R - K4."""
    c = closed_form_constants(bearing)
    kx, ki, L0, R = c["kx"], c["ki"], c["L0"], bearing.resistance
    K1, K2, K3, K4 = gains
    P = np.polymul(np.polymul([mass, gyro, -kx], [L0, R - K4]), [1.0, rate, 0.0])
    ctrl = np.polyadd(np.polyadd(K1 * np.array([1.0, rate]), K2 * np.array([1.0, rate, 0.0])),
                      np.polyadd([K3 * rate, 0.0, 0.0], 0.5 * ki * np.array([1.0, rate, 0, 0])))
    return np.polyadd(P, ki * ctrl)


def _axis_feedback_rotor_poles(config, translation, conical, speed_rpm, rate=None):
    """Poles of the symmetric rotor (collocated sensors) under the same per-axis feedback on
    every bearing axis: two cylindrical loops (mass m/2, gains ``translation``) and the
    conical pair, mass Jr/(2 a^2) with gains ``conical``, coupled at speed into forward and
    backward whirl by the gyroscopic term -/+ j Ja Omega/(2 a^2) (conftest's model)."""
    r, b = config.rotor, config.bearing
    a = r.bearing_span / 2
    mt = r.radial_inertia / (2 * a * a)
    g = r.axial_inertia * speed_rpm * np.pi / 30.0 / (2 * a * a)

    def roots(mass, gains, gyro=0.0):
        if rate is None:
            return np.roots(one_dof_polynomial(b, mass, gains, gyro=gyro))
        return np.roots(_filtered_polynomial(b, mass, gains, rate, gyro))

    cyl = roots(r.mass / 2, translation)
    return np.concatenate([cyl, cyl, roots(mt, conical, 1j * g), roots(mt, conical, -1j * g)])


def _rotor_state_space(config, speed_rpm):
    """The linearised rigid rotor (docs/model.md, eqs. 20-24) written out here: per plane
    states [w_c, w_t, q_c, q_t, v_c, v_t, i_A, i_B] (centre and slope), the planes x then
    y; inputs the four coil voltages. Bearing forces kx x_j - ki i_j at x_j = q_c +/- a q_t,
    coil L0 i_j' = u_j - R i_j + (ki/2) x_j'; tilts J_r theta'' = a f_A - b f_B -
    Ja Omega phi', J_r phi'' = a g_A - b g_B + Ja Omega theta'."""
    r, b = config.rotor, config.bearing
    c = closed_form_constants(b)
    kx, ki, L0, R = c["kx"], c["ki"], c["L0"], b.resistance
    a = bb = r.bearing_span / 2
    m, Jr = r.mass, r.radial_inertia
    A = np.zeros((16, 16))
    B = np.zeros((16, 4))
    for plane in (0, 1):
        o = 8 * plane
        wc, wt, qc, qt, vc, vt, iA, iB = range(o, o + 8)
        A[wc, qc] = A[wt, qt] = A[qc, vc] = A[qt, vt] = 1.0
        # f_A = kx (qc + a qt) - ki iA, f_B = kx (qc - b qt) - ki iB
        A[vc, qc] = 2 * kx / m
        A[vc, qt] = kx * (a - bb) / m
        A[vc, iA] = A[vc, iB] = -ki / m
        A[vt, qc] = kx * (a - bb) / Jr
        A[vt, qt] = kx * (a * a + bb * bb) / Jr
        A[vt, iA], A[vt, iB] = -a * ki / Jr, bb * ki / Jr
        for coil, lever in ((iA, a), (iB, -bb)):
            A[coil, coil] = -R / L0
            A[coil, vc] = ki / (2 * L0)
            A[coil, vt] = lever * ki / (2 * L0)
            B[coil, 2 * plane + (coil - iA)] = 1.0 / L0
    gyro = r.axial_inertia * speed_rpm * np.pi / 30.0 / Jr
    A[5, 13] = -gyro  # theta'' ... - Ja Omega phi' / Jr
    A[13, 5] = gyro
    return A, B


def _lqr_rest_gain(config):
    """The LQR gain of docs/model.md on the rotor at rest, by scipy's Riccati solver:
    Bryson weights 1/max^2 of lqr_state_max on the integral, displacement and rate of each
    coordinate (a slope weighted by the displacement it gives at the farther bearing, i.e.
    max/lever) and on the currents, 1/lqr_voltage_max^2 on each voltage."""
    from scipy.linalg import solve_continuous_are

    c = config.control
    A, B = _rotor_state_space(config, 0.0)
    lever = config.rotor.bearing_span / 2
    w, x, v, i = c.lqr_state_max
    plane = np.array([1 / w**2, lever**2 / w**2, 1 / x**2, lever**2 / x**2, 1 / v**2,
                      lever**2 / v**2, 1 / i**2, 1 / i**2])
    Q = np.diag(np.concatenate([plane, plane]))
    Rw = np.eye(4) / c.lqr_voltage_max**2
    P = solve_continuous_are(A, B, Q, Rw)
    return np.linalg.solve(Rw, B.T @ P)  # u = -K z


def test_design_compare_alternatives_equal_independent_designs(cli, l75):
    """``design --compare``: the Ackermann, modal, PID and LQR rotor poles at rest and at the
    configured speed, each from an independent computation of that design: pole placement
    by scipy on the 1-DOF plant (the rotor mass for Ackermann and PID, the mode's equivalent
    mass per bearing for modal: m/2 and Jr/(2 a^2)); the rotor's loops from the closed-form
    polynomials (with the derivative filter s r/(s + r), r = 2 pi 1000 1/s, for the PID); the
    LQR by scipy's Riccati solver on a rigid-rotor state space written out here."""
    status, out, err = cli(["design", "--compare", "--json"])
    assert status == 0, err
    got = {name: {k: _complex(v) for k, v in d.items()}
           for name, d in json.loads(out)["rotor_poles"].items()}
    requested = _requested_poles()
    r = l75.rotor
    a = r.bearing_span / 2
    speeds = {"rest": 0.0, "running": r.speed_rpm}

    ackermann = _placed_gains(l75.bearing, r.mass, requested)
    translation = _placed_gains(l75.bearing, r.mass / 2, requested)
    conical = _placed_gains(l75.bearing, r.radial_inertia / (2 * a * a), requested)
    rate = 2 * np.pi * 1000.0
    for where, rpm in speeds.items():
        _matched(got["ackermann"][where],
                 _axis_feedback_rotor_poles(l75, ackermann, ackermann, rpm))
        _matched(got["modal"][where],
                 _axis_feedback_rotor_poles(l75, translation, conical, rpm))
        _matched(got["pid"][where],
                 _axis_feedback_rotor_poles(l75, ackermann, ackermann, rpm, rate=rate),
                 rtol=1e-6)
    # modal control at rest: each of the four mode loops has exactly the requested poles
    _matched(got["modal"]["rest"], np.tile(requested, 4))
    # the Ackermann design on the full 3 kg puts the rotor's half-mass loops elsewhere
    assert np.abs(np.sort_complex(got["ackermann"]["rest"])[:4].real
                  - np.sort_complex(requested).real).max() > 10.0
    # the PID's four filter poles lie near -r, far left of the rotor's
    assert (got["pid"]["rest"].real < -0.5 * rate).sum() == 4

    K = _lqr_rest_gain(l75)
    for where, rpm in speeds.items():
        A, B = _rotor_state_space(l75, rpm)
        _matched(got["lqr"][where], np.linalg.eigvals(A - B @ K), rtol=1e-6)


# --- capacity ---------------------------------------------------------------------------

def test_cli_capacity_and_bias_sweep_equal_the_api(cli, l75):
    status, out, err = cli(["capacity", "--bias", "0.08", "0.12", "--json"])
    assert status == 0, err
    data = json.loads(out)
    api = max_static_load(l75)
    assert data["max_static_load"] == api.max_static_load
    assert data["reason"] == api.reason == "unstable"
    assert data["unit"] == "N"
    sweep = capacity_vs_bias(l75, [0.08, 0.12])
    assert [r["bias_current"] for r in data["bias_sweep"]] == [0.08, 0.12]
    assert [r["max_static_load"] for r in data["bias_sweep"]] == [r.max_static_load
                                                                 for r in sweep]
    # more bias, more stiffness from the same controller: the capacity grows
    loads = [data["bias_sweep"][0]["max_static_load"], data["max_static_load"],
             data["bias_sweep"][1]["max_static_load"]]
    assert loads[0] < loads[1] < loads[2]


def test_capacity_at_rest_is_the_weaker_one_dof_loop(l75):
    """An independent path to the capacity search (no case packing, no numerical Jacobian,
    no equilibrium solver): at rest the x plane of the symmetric rotor splits into the
    cylindrical and the conical loop of one bearing axis (effective masses m/2 and
    Jr/(2 a^2)); a load F on the centre of mass puts i = F/(2 ki) on both x axes. The rotor
    holds F stably while both loops, linearised at that current, are stable."""
    cfg = l75.replace(rotor={"speed_rpm": 0.0})
    ki = closed_form_constants(l75.bearing)["ki"]
    r = l75.rotor
    limits = []
    for mass in (r.mass / 2, r.radial_inertia / (2 * (r.bearing_span / 2) ** 2)):
        def growth(i, mass=mass):
            return one_dof_poles(l75.bearing, mass, l75.control.gains, current=i).real.max()
        assert growth(0.0) < 0 < growth(1.0)
        limits.append(2 * ki * brentq(growth, 0.0, 1.0, xtol=1e-12))
    res = max_static_load(cfg)
    assert res.reason == "unstable"
    assert res.max_static_load <= min(limits) <= res.first_unheld
    assert res.first_unheld - res.max_static_load < 2e-3 * min(limits)
    # the conical loop (the larger effective mass here) loses stability first
    assert limits[1] < limits[0]


@pytest.mark.parametrize("rpm", [0.0, 12000.0, 30000.0])
def test_capacity_at_speed_is_the_gyroscopic_closed_form(l75, rpm):
    """At speed the conical loops of the two planes couple gyroscopically (the loaded x
    plane and the unloaded y plane differ): conftest.capacity_closed_form's coupled
    polynomial. At rest it is the weaker 1-DOF loop of the test above; the gyroscopic
    coupling lowers the limit (12.50 N at rest, about 12.1 N at 20 000 rpm)."""
    cfg = l75.replace(rotor={"speed_rpm": rpm})
    limit = capacity_closed_form(cfg)
    res = max_static_load(cfg)
    assert res.reason == "unstable"
    assert res.max_static_load <= limit * (1 + 1e-9) and limit <= res.first_unheld * (1 + 1e-9)
    assert res.first_unheld - res.max_static_load < 2e-3 * limit
    if rpm > 0:
        assert limit < capacity_closed_form(l75.replace(rotor={"speed_rpm": 0.0})) - 0.05


def test_capacity_limited_by_the_amplifier_current(cli, tmp_path, l75):
    """With integral action the loaded axis returns to x = 0, where the two coils of eq. 12
    give ki*i: the x load on the centre of mass, shared by the two bearings, is 2 ki i. A
    current limit of 0.2 A over the 0.1 A bias leaves i <= 0.1 A."""
    cfg = l75.replace(amplifier={"voltage_limit": 20.0, "current_limit": 0.2})
    ki = closed_form_constants(l75.bearing)["ki"]
    bound = 2 * ki * (0.2 - l75.bearing.bias_current)
    res = max_static_load(cfg)
    assert res.reason == "current limit"
    assert res.max_static_load <= bound <= res.first_unheld * (1 + 1e-9)
    assert res.first_unheld - res.max_static_load < 2e-3 * bound
    status, out, err = cli(["capacity", "--config", _write(tmp_path, cfg), "--json"])
    assert status == 0, err
    data = json.loads(out)
    assert data["reason"] == "current limit" and data["max_static_load"] == res.max_static_load


def test_capacity_without_an_equilibrium_beyond_the_voltage_limit(cli, tmp_path, l75):
    """Holding a current i in steady state takes the voltage R*i: a 1 V amplifier (0.5 V
    above the bias voltage) can hold i <= 0.1 A, so loads above 2 ki * 0.1 A have no
    equilibrium."""
    cfg = l75.replace(amplifier={"voltage_limit": 1.0, "current_limit": 5.0})
    ki = closed_form_constants(l75.bearing)["ki"]
    R, I0 = l75.bearing.resistance, l75.bearing.bias_current
    bound = 2 * ki * (1.0 - R * I0) / R
    res = max_static_load(cfg)
    assert res.reason == "no equilibrium"
    assert res.max_static_load <= bound <= res.first_unheld * (1 + 1e-9)
    assert res.first_unheld - res.max_static_load < 2e-3 * bound
    status, out, err = cli(["capacity", "--config", _write(tmp_path, cfg), "--json"])
    assert status == 0, err
    assert json.loads(out)["reason"] == "no equilibrium"


# --- simulate --load and --start rest ----------------------------------------------------

@pytest.mark.parametrize("start", ["equilibrium", "rest"])
def test_cli_simulate_load_and_start_equal_the_api(cli, l75, start):
    argv = ["simulate", "--scenario", "step", "--axis", "xc", "--amplitude", "2e-5", "--load",
            "6", "-2", "--start", start, "--duration", "0.2", "--json"]
    status, out, err = cli(argv)
    assert status == 0, err
    data = json.loads(out)
    api = simulate(l75, Scenario("step", "xc", 2e-5, load=(6.0, -2.0), start=start),
                   duration=0.2).indices.to_dict()
    assert data == pytest.approx(api, rel=1e-12)


def test_start_at_rest_applies_the_load_suddenly(l75):
    """From the static equilibrium the loaded rotor only follows the small step; from rest
    the load pulls it off centre first, by far more than the step."""
    step = 2e-5
    eq = simulate(l75, Scenario("step", "xc", step, load=(6.0, 0.0)), duration=0.5)
    rest = simulate(l75, Scenario("step", "xc", step, load=(6.0, 0.0), start="rest"),
                    duration=0.5)
    # at equilibrium: the load's currents from the first sample, x starts at 0
    ki = closed_form_constants(l75.bearing)["ki"]
    assert eq.states[0, S_I1] == pytest.approx(6.0 / (2 * ki), rel=1e-9)
    assert rest.states[0, S_I1] == 0.0
    assert eq.indices.peak_displacement == pytest.approx(step * (1 + eq.indices.overshoot),
                                                         rel=1e-6)
    assert rest.indices.peak_displacement > 3 * step
    # both end at the step's set-point, carrying the load: there the two coils of eq. 12,
    # K0/2 (I0 + i)^2/(h + x)^2 toward -x and K0/2 (I0 - i)^2/(h - x)^2 toward +x, hold
    # half the load each
    K0, h, I0 = closed_form_constants(l75.bearing)["K0"], l75.bearing.gap, l75.bearing.bias_current
    i_end = brentq(lambda i: 0.5 * K0 * ((I0 + i) ** 2 / (h + step) ** 2
                                         - (I0 - i) ** 2 / (h - step) ** 2) - 3.0, 0.0, 1.0)
    for r in (eq, rest):
        assert r.states[-1, S_XC] == pytest.approx(step, rel=1e-5)
        assert r.states[-1, S_I1] == pytest.approx(i_end, rel=1e-5)


# --- anti-windup ------------------------------------------------------------------------

def test_anti_windup_holds_the_integrators_while_the_voltage_saturates(l75):
    """The 0.02 m/s impulse asks for about 64 V; with a 20 V amplifier the voltage of the x
    axes saturates. With anti-windup the x-plane integral of xc is frozen on every sample
    where an x voltage is at the limit (its rate xc * 0); without it the integral keeps
    growing, and the two runs differ."""
    kick = Scenario("impulse", "xc", 0.02)
    amp = {"voltage_limit": 20.0}
    held = simulate(l75.replace(amplifier={**amp, "anti_windup": True}), kick, duration=0.1)
    free = simulate(l75.replace(amplifier={**amp, "anti_windup": False}), kick, duration=0.1)
    u_max = 20.0 - l75.bearing.resistance * l75.bearing.bias_current
    saturated = (np.abs(held.voltages[:, :2]) >= u_max * (1 - 1e-12)).any(axis=1)
    assert saturated.sum() >= 5  # several samples in saturation
    # over a sample interval inside a saturated stretch the integral does not move
    both = saturated[:-1] & saturated[1:]
    dw = np.diff(held.states[:, S_WXC])[both]
    scale = np.abs(held.states[:, S_XC]).max() * (held.t[1] - held.t[0])
    assert np.abs(dw).max() < 1e-9 * scale
    # without anti-windup the integral moves there by about xc*dt
    dw_free = np.diff(free.states[:, S_WXC])[both]
    assert np.abs(dw_free).max() > 0.1 * scale
    assert not np.allclose(held.states[:, S_WXC], free.states[:, S_WXC], rtol=1e-6, atol=0)


# --- run-up with a balance grade -------------------------------------------------------

def test_runup_grade_gives_e_equals_G_over_the_service_speed(l75):
    speeds = np.array([6000.0, 18000.0])
    res = runup(l75, speeds, grade=2.5, duration=0.2)
    e = 2.5e-3 / (l75.rotor.speed_rpm * np.pi / 30.0)  # ISO 21940-11: e = G / Omega
    np.testing.assert_allclose(res.eccentricity, e, rtol=1e-12)
    same = runup(l75, speeds, eccentricity=e, duration=0.2)
    np.testing.assert_array_equal(res.orbit_amplitude, same.orbit_amplitude)
    each = runup(l75, speeds, grade=2.5, service_speed_rpm="each", duration=0.2)
    np.testing.assert_allclose(each.eccentricity, 2.5e-3 / (speeds * np.pi / 30.0), rtol=1e-12)
    np.testing.assert_allclose(each.eccentricity, grade_eccentricity(2.5, speeds), rtol=1e-15)
    # a larger unbalance at the lower speed: a larger orbit there
    assert each.orbit_amplitude[0] > res.orbit_amplitude[0]


def test_runup_linear_orbit_against_the_one_dof_loop(l75):
    """Independent of the case packing and the numerical Jacobian: without load, the
    symmetric rotor's cylindrical whirl is the 1-DOF bearing loop of mass m/2 driven by
    half the unbalance force, m e w^2 / 2, so the orbit is |H(jw)| m e w^2 / 2 with
    H = (L0 s + R - K4) s / P(s), P the closed-loop polynomial of conftest.one_dof_poles."""
    cfg = l75.replace(load={"operating": [0.0, 0.0]})
    speeds = np.array([300.0, 600.0, 3000.0, 20000.0])
    e = 1e-6
    c = closed_form_constants(l75.bearing)
    kx, ki, L0, R = c["kx"], c["ki"], c["L0"], l75.bearing.resistance
    K1, K2, K3, K4 = l75.control.gains
    m = l75.rotor.mass / 2
    w = speeds * np.pi / 30.0
    s = 1j * w
    # m x'' = kx x - ki i + F,  (L0 s + R - K4) i = (K1/s + K2 + (K3 + ki/2) s) x
    P = (m * s**2 - kx) * (L0 * s + R - K4) * s + ki * (K1 + K2 * s + (K3 + ki / 2) * s**2)
    H = (L0 * s + R - K4) * s / P
    expected = np.abs(H) * m * e * w**2
    np.testing.assert_allclose(linear_orbit(cfg, speeds, e), expected, rtol=1e-6)


# --- BatchResult: unstable count and pandas -----------------------------------------------

def test_batch_result_to_pandas_and_unstable(l75):
    import pandas as pd  # a declared dependency: a missing pandas fails here, no skip

    res = simulate_batch(l75, {"scenario": "step", "amplitude": [1e-4, 4.5e-4],
                               "duration": 0.3})
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 2
    np.testing.assert_array_equal(df["peak_current"].to_numpy(), res.indices["peak_current"])
    np.testing.assert_array_equal(df["amplitude"].to_numpy(), [1e-4, 4.5e-4])
    # 0.45 mm is beyond the largest stable step; 0.1 mm is the paper's servo step
    assert df["stable"].tolist() == [True, False]
    assert res.unstable == 1
