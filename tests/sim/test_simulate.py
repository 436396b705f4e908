"""Properties of the nonlinear simulation: equilibrium, symmetry, torque sign, agreement
with the linear model, integrator accuracy, unbalance whirl, touchdown, batches, result
export and scenario errors."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from conftest import closed_form_constants, one_dof_nonlinear, one_dof_polynomial
from numba import njit
from scipy.io import loadmat
from scipy.linalg import expm

from ambrotor import (
    BUILTIN_SCENARIOS,
    Indices,
    Scenario,
    ScenarioError,
    Solver,
    pack_run,
    simulate,
    simulate_arrays,
)
from ambrotor.analysis.search import batch_indices
from ambrotor.model.layout import (
    N_STATES,
    N_STATES_EXT,
    P_COIL_EXACT,
    P_DERIV_RATE,
    P_ECC,
    P_KMAT,
    P_OMEGA,
    P_REF_XC,
    S_I1,
    S_I3,
    S_J1,
    S_PH,
    S_TH,
    S_VPH,
    S_VTH,
    S_VXC,
    S_VYC,
    S_WXC,
    S_WYC,
    S_XC,
    S_YC,
    STATE_NAMES,
    STATE_UNITS,
    extend_states,
)
from ambrotor.model.linear import augmented_bearing_plant, rotor_linear_analytic
from ambrotor.model.magnet import magnet_constants
from ambrotor.model.rotor import (
    control_voltages_flat_call,
    control_voltages_per_axis_call,
    gain_structure,
    per_axis_gains,
)
from ambrotor.sim.results import atomic_write
from ambrotor.solvers.metrics import INDEX_NAMES
from ambrotor.solvers.rk4 import BLOCK
from ambrotor.solvers.rk4 import rk4_work as _rk4_work
from ambrotor.solvers.stages import empty_aligned as _empty_aligned

X_PLANE = [0, 1, 2, 6, 7, 8, 12, 13]
Y_PLANE = [3, 4, 5, 9, 10, 11, 14, 15]


@pytest.fixture(scope="module")
def at_rest(l75):
    """The l75 machine not spinning."""
    return l75.replace(rotor={"speed_rpm": 0.0})


@pytest.fixture(scope="module")
def x_step_at_rest(at_rest):
    return simulate(at_rest, Scenario("step", "xc", 1e-5), duration=0.1)


# --- equilibrium and symmetry ---------------------------------------------------------------

def test_zero_disturbance_stays_at_zero_to_rounding(l75):
    """Nothing grows out of rounding noise. (Not exactly zero: the fast-math contraction
    into FMAs makes the force difference of two identical magnets ~1e-17 N, not 0.)"""
    config = l75.replace(rotor={"eccentricity": 0.0}, load={"operating": [0.0, 0.0]})
    r = simulate(config, Scenario("initial", amplitude=0.0), duration=0.1)
    assert np.abs(r.states[:, [S_XC, S_YC]]).max() < 1e-15       # m
    assert np.abs(r.states[:, [S_TH, S_PH]]).max() < 1e-15       # rad
    assert np.abs(r.states[:, S_I1:]).max() < 1e-12              # A
    assert r.indices.stable


def test_x_step_at_rest_leaves_other_coordinates_still(x_step_at_rest):
    r = x_step_at_rest
    amp = 1e-5
    assert np.abs(r["xc"]).max() > 0.5 * amp
    # y plane: rounding level at most; tilt: symmetric bearings, exactly balanced
    assert np.abs(r.states[:, [S_YC, S_VYC, S_WYC]]).max() < 1e-12 * amp
    assert np.abs(r.states[:, [S_TH, S_PH, S_VTH, S_VPH]]).max() < 1e-12 * amp
    np.testing.assert_allclose(r["i1"], r["i2"], rtol=1e-12, atol=1e-15)
    assert np.abs(r.states[:, [S_I3, S_I3 + 1]]).max() < 1e-12 * np.abs(r["i1"]).max()


def test_y_step_mirrors_the_x_step(at_rest, x_step_at_rest):
    rx = x_step_at_rest
    ry = simulate(at_rest, Scenario("step", "yc", 1e-5), duration=0.1)
    amp = 1e-5
    np.testing.assert_allclose(ry.states[:, Y_PLANE], rx.states[:, X_PLANE],
                               rtol=1e-12, atol=1e-12 * amp)
    assert np.abs(ry.states[:, [S_XC, S_TH]]).max() < 1e-12 * amp
    assert ry.indices.overshoot == pytest.approx(rx.indices.overshoot, rel=1e-10)


def test_x_step_at_speed_excites_no_tilt(l75):
    """Symmetric bearings share a translation equally: no tilt moment, no gyroscopic
    coupling into the y plane, even at 20 000 rpm."""
    r = simulate(l75, Scenario("step", "xc", 1e-5), duration=0.05)
    assert np.abs(r.states[:, [S_TH, S_PH, S_YC]]).max() < 1e-12 * 1e-5


# --- torque sign ----------------------------------------------------------------------------

def test_printed_torque_sign_makes_a_small_tilt_step_unstable(l75):
    amp = 1e-6  # rad: 0.15 um at the bearings
    good = simulate(l75, Scenario("step", "theta", amp), duration=0.3)
    bad = simulate(l75.replace(model={"variant": "paper_torque_sign"}),
                   Scenario("step", "theta", amp), duration=0.3)
    assert good.indices.stable and good.indices.touchdown_time is None
    assert abs(good["theta"][-1] - amp) < 0.02 * amp   # settled on the set-point
    assert not bad.indices.stable
    grew = np.abs(bad.displacements).max() > 100 * amp * 0.15
    assert bad.indices.touchdown_time is not None or grew


# --- small steps follow the linear model ----------------------------------------------------

def _linear_response(p, y0, ref_row, amp, n, dt):
    """Sampled response of the linear closed loop y' = (A + BK) y + b r, exactly (expm)."""
    A, B, K = rotor_linear_analytic(p)
    M = np.zeros((N_STATES + 1, N_STATES + 1))
    M[:N_STATES, :N_STATES] = A + B @ K
    if ref_row is not None:
        M[ref_row, N_STATES] = -amp   # w' = x - r
    E = expm(M * dt)
    z = np.concatenate([y0, [1.0]])
    out = np.empty((n, N_STATES))
    for k in range(n):
        out[k] = z[:N_STATES]
        z = E @ z
    return out


def test_small_xc_step_agrees_with_the_linear_model(l75):
    amp = 1e-6
    r = simulate(l75, Scenario("step", "xc", amp), duration=0.2)
    p, y0, _ = pack_run(l75, Scenario("step", "xc", amp), duration=0.2)
    lin = _linear_response(p, y0, S_WXC, amp, len(r.t), 1e-4)
    assert np.abs(lin[:, S_XC]).max() > amp  # the response is there (and overshoots)
    np.testing.assert_allclose(r["xc"], lin[:, S_XC], rtol=0, atol=1e-4 * amp)
    np.testing.assert_allclose(r["i1"], lin[:, S_I1], rtol=0,
                               atol=1e-4 * np.abs(lin[:, S_I1]).max())


def test_small_tilt_step_at_speed_agrees_with_the_linear_model(l75):
    """The gyroscopic coupling: a theta step at 20 000 rpm also moves phi."""
    amp = 1e-6
    r = simulate(l75, Scenario("step", "theta", amp), duration=0.2)
    p, y0, _ = pack_run(l75, Scenario("step", "theta", amp), duration=0.2)
    lin = _linear_response(p, y0, 6, amp, len(r.t), 1e-4)
    assert np.abs(lin[:, S_PH]).max() > 0.01 * amp
    np.testing.assert_allclose(r["theta"], lin[:, S_TH], rtol=0, atol=1e-4 * amp)
    np.testing.assert_allclose(r["phi"], lin[:, S_PH], rtol=0, atol=1e-4 * amp)


def test_small_impulse_agrees_with_the_linear_model(l75):
    amp = 1e-4  # m/s
    r = simulate(l75, Scenario("impulse", "yc", amp), duration=0.1)
    p, y0, _ = pack_run(l75, Scenario("impulse", "yc", amp), duration=0.1)
    lin = _linear_response(p, y0, None, 0.0, len(r.t), 1e-4)
    peak = np.abs(lin[:, S_YC]).max()
    np.testing.assert_allclose(r["yc"], lin[:, S_YC], rtol=0, atol=1e-3 * peak)


def test_step_is_a_set_point_step(l75):
    """docs/corrections.md, set-point step: the step enters the integral state only;
    'initial' displaces the rotor."""
    amp = 1e-4
    p, y0, spec = pack_run(l75, Scenario("step", "xc", amp))
    assert np.all(y0 == 0.0)
    assert p[P_REF_XC] == amp
    p2, y2, _ = pack_run(l75, Scenario("initial", "xc", amp))
    assert p2[P_REF_XC] == 0.0 and y2[S_XC] == amp and np.count_nonzero(y2) == 1
    p3, y3, _ = pack_run(l75, Scenario("impulse", "phi", 0.03))
    assert y3[S_VPH] == 0.03 and np.count_nonzero(y3) == 1
    r = simulate(l75, Scenario("step", "xc", amp), duration=0.3)
    assert r["xc"][0] == 0.0
    assert r["xc"][-1] == pytest.approx(amp, rel=1e-3)     # integral action: no offset
    # the 0.1 mm step is small against the gap: its indices are those of the linear
    # cylindrical loop (1-DOF, mass m/2, eq. 14 with Table 2's gains), sampled every dt
    c = magnet_constants(l75.bearing)
    A, B = augmented_bearing_plant(c, l75.rotor.mass / 2, l75.bearing.resistance)
    Acl = A + B @ np.array([l75.control.gains])
    dt = r.t[1] - r.t[0]
    F = expm(np.block([[Acl, np.array([[-1.0], [0], [0], [0]])], [np.zeros((1, 5))]]) * dt)
    z = np.zeros(5)
    z[4] = amp  # the reference, held
    x = np.empty(len(r.t))
    for k in range(len(r.t)):
        x[k] = z[1]
        z = F @ z
    overshoot = x.max() / amp - 1.0
    outside = np.flatnonzero(np.abs(x - amp) > 0.02 * amp)
    settling = r.t[outside[-1] + 1]
    assert r.indices.overshoot == pytest.approx(overshoot, rel=5e-3)
    assert r.indices.settling_time == pytest.approx(settling, abs=2.5 * dt)


def test_one_dof_bearing_models_agree_with_eq14_for_a_small_step(l75):
    """Eq. 11 (two coils) and eq. 12 (one) both follow the linear loop of eq. 14 with the
    integral state for a 1 um set-point step."""
    from ambrotor import design_controller, simulate_bearing

    amp = 1e-6
    t_e, y_e = simulate_bearing(l75, exact=True, step=amp, duration=0.3)
    t_s, y_s = simulate_bearing(l75, exact=False, step=amp, duration=0.3)
    np.testing.assert_allclose(t_e, t_s, rtol=0, atol=1e-15)
    d = design_controller(l75)
    A, B = d.plant
    M = np.zeros((5, 5))
    M[:4, :4] = A + B @ d.gains.reshape(1, -1)
    M[0, 4] = -amp
    lin = np.array([(expm(M * t) @ np.array([0, 0, 0, 0, 1.0]))[1] for t in t_s])
    assert lin.max() > 1.1 * amp
    np.testing.assert_allclose(y_s[:, 1], lin, rtol=0, atol=1e-4 * amp)
    np.testing.assert_allclose(y_e[:, 1], lin, rtol=0, atol=1e-4 * amp)


def test_sampled_control_converges_to_continuous_with_order_one(l75):
    """A zero-order hold of the voltage over dt is a first-order approximation."""
    scenario = Scenario("impulse", "yc", 0.01)
    ref = simulate(l75, scenario, duration=0.05)["yc"]
    errs = []
    for dt in (1e-4, 5e-5, 2.5e-5):
        r = simulate(l75, scenario, duration=0.05, dt=dt, sampled=True)
        assert r.info["sampled"] is True
        k = int(round(1e-4 / dt))
        errs.append(np.abs(r["yc"][::k] - ref).max())
    peak = np.abs(ref).max()
    assert errs[0] < 0.05 * peak
    assert 1.8 < errs[0] / errs[1] < 2.2 and 1.8 < errs[1] / errs[2] < 2.2


@njit
def _recycle_nan_blocks(count, size):
    """Allocate ``count`` NaN-filled arrays of ``size`` floats and free them: the allocator
    hands these blocks out again to the next compiled ``np.empty`` of that size."""
    keep = [np.full(size, np.nan) for _ in range(count)]
    return len(keep)


def test_results_do_not_depend_on_leftover_memory(l75):
    amp = 1e-6
    scenario = Scenario("step", "xc", amp)
    p, y0, _ = pack_run(l75, scenario, duration=0.01)
    lin = _linear_response(p, y0, S_WXC, amp, 101, 1e-4)
    for _ in range(5):
        _recycle_nan_blocks(64, 4)
        r = simulate(l75, scenario, duration=0.01)
        assert np.all(np.isfinite(r.states))
        np.testing.assert_allclose(r["xc"], lin[:, S_XC], rtol=0, atol=1e-4 * amp)


# --- integrators ----------------------------------------------------------------------------

COMPARED = ("overshoot", "settling_time", "peak_displacement", "peak_current", "peak_power")


@pytest.mark.parametrize("name", ["fig9_step", "fig9_impulse", "fig10_step"])
def test_rk4_and_dopri5_agree_on_the_indices(l75, name):
    a = simulate(l75, name, duration=0.3)
    b = simulate(l75, name, duration=0.3, method="dopri5", rtol=1e-10, atol=1e-14)
    assert a.indices.stable == b.indices.stable is True
    for key in COMPARED:
        va, vb = getattr(a.indices, key), getattr(b.indices, key)
        if vb is None:
            assert va is None, key
            continue
        assert va == pytest.approx(vb, rel=1e-2), key
    coord = BUILTIN_SCENARIOS[name].axis
    scale = np.abs(b[coord]).max()
    np.testing.assert_allclose(a[coord], b[coord], rtol=0, atol=1e-4 * scale)


def _rk4_states(config, scenario, substeps, duration):
    return simulate(config, scenario, duration=duration, substeps=substeps).states


@pytest.mark.parametrize("scenario, rows", [
    (Scenario("impulse", "yc", 0.01), (S_YC, S_VYC, S_I3)),
    # time enters through the unbalance phase: its stages must be on time too
    (Scenario("unbalance"), (S_XC, S_VXC, S_YC, S_VYC, S_I1, S_I3)),
], ids=["impulse", "unbalance"])
def test_rk4_converges_with_order_four(l75, scenario, rows):
    """Differences of successive halvings of the step shrink by 2^4."""
    runs = [_rk4_states(l75, scenario, s, 0.02) for s in (2, 4, 8)]
    for row in rows:
        d1 = np.abs(runs[0][:, row] - runs[1][:, row]).max()
        d2 = np.abs(runs[1][:, row] - runs[2][:, row]).max()
        order = math.log2(d1 / d2)
        assert 3.7 < order < 4.3, (STATE_NAMES[row], order)


def test_rk4_error_against_a_tight_dopri5(l75):
    scenario = Scenario("impulse", "yc", 0.01)
    ref = simulate(l75, scenario, duration=0.02, method="dopri5", rtol=1e-12, atol=1e-16)
    errs = [np.abs(_rk4_states(l75, scenario, s, 0.02)[:, S_YC] - ref["yc"]).max()
            for s in (1, 2, 4)]
    peak = np.abs(ref["yc"]).max()
    assert errs[0] < 1e-3 * peak
    assert 12 < errs[0] / errs[1] < 20 and 12 < errs[1] / errs[2] < 20


# --- unbalance ------------------------------------------------------------------------------

def _cylindrical_orbit(config, speed_rpm=None, eccentricity=None):
    """Steady unbalance orbit (m) of the unloaded symmetric rotor, closed form."""
    r, b = config.rotor, config.bearing
    c = closed_form_constants(b)
    w = (r.speed_rpm if speed_rpm is None else speed_rpm) * math.pi / 30.0
    e = r.eccentricity if eccentricity is None else eccentricity
    s = 1j * w
    D = c["L0"] * s + b.resistance - config.control.gains[3]
    P = np.polyval(one_dof_polynomial(b, r.mass / 2, config.control.gains), s)
    return float(r.mass / 2 * e * w * w * abs(D * s / P))


@pytest.fixture(scope="module")
def unbalance_run(l75):
    config = l75.replace(load={"operating": [0.0, 0.0]})
    assert config.rotor.eccentricity == 2e-6 and config.rotor.speed_rpm == 20000
    return simulate(config, "fig11_unbalance", duration=0.3)


def test_indices_for_kind_keep_what_means_something(l75, unbalance_run):
    step = simulate(l75, "fig9_step").indices
    shown = step.for_kind("step")
    assert list(shown) == ["stable", "touchdown_time", "touchdown_axis", "overshoot",
                           "settling_time", "peak_displacement", "peak_current", "peak_power"]
    assert shown["overshoot"] == step.overshoot and shown["peak_current"] == step.peak_current
    # what is left out is rounding: the settled step's "orbit" against its 0.1 mm peak
    assert step.orbit_amplitude < 1e-4 * step.peak_displacement
    impulse = simulate(l75, "fig9_impulse").indices.for_kind("impulse")
    assert "overshoot" not in impulse and "orbit_amplitude" not in impulse
    assert impulse["settling_time"] > 0
    whirl = unbalance_run.indices.for_kind("unbalance")
    assert set(whirl) == {"stable", "touchdown_time", "touchdown_axis", "peak_current",
                          "peak_power", "orbit_amplitude"}
    assert whirl["orbit_amplitude"] > 0.5e-6  # the whirl of a 2 µm eccentricity
    assert Indices.names_for("initial") == Indices.names_for("impulse")
    with pytest.raises(ScenarioError, match="scenario 'ramp': unknown; choose one of step"):
        Indices.names_for("ramp")


def test_unbalance_orbit_is_forward_whirl(unbalance_run):
    s = unbalance_run.states
    n0 = int(0.6 * len(s))
    lz = s[n0:, S_XC] * s[n0:, S_VYC] - s[n0:, S_YC] * s[n0:, S_VXC]
    assert np.mean(lz) > 0
    assert np.all(lz > 0)  # a circular orbit turns the same way all the time


def test_unbalance_orbit_is_about_the_eccentricity(unbalance_run):
    """Above the rigid-body modes the rotor spins about its centre of mass."""
    ind = unbalance_run.indices
    assert ind.stable
    # the cylindrical whirl of the unloaded symmetric rotor: the 1-DOF loop of mass m/2
    # driven by m e w^2 / 2, |X| = (m/2) e w^2 |D s / P(s)| at s = j w, D = L0 s + R - K4
    assert ind.orbit_amplitude == pytest.approx(_cylindrical_orbit(unbalance_run.config),
                                                rel=1e-2)
    assert ind.orbit_amplitude == pytest.approx(2e-6, rel=0.2)  # about e, as said above
    s = unbalance_run.states
    n0 = int(0.6 * len(s))
    radius = np.hypot(s[n0:, S_XC], s[n0:, S_YC])
    assert radius.max() - radius.min() < 0.02 * radius.mean()  # circular


def test_unbalance_orbit_agrees_with_the_linear_steady_state(l75, unbalance_run):
    config = l75.replace(load={"operating": [0.0, 0.0]})
    p, _, _ = pack_run(config, Scenario("unbalance"))
    A, B, K = rotor_linear_analytic(p)
    w, e = p[P_OMEGA], p[P_ECC]
    # forcing e w^2 (cos wt, sin wt) = Re[e w^2 (1, -j) exp(jwt)] in the accelerations
    f = np.zeros(N_STATES, dtype=complex)
    f[S_VXC], f[S_VYC] = e * w * w, -1j * e * w * w
    X = np.linalg.solve(1j * w * np.eye(N_STATES) - (A + B @ K), f)
    r = unbalance_run
    n0 = int(0.6 * len(r.t))
    t = r.t[n0:]
    amp = abs(X[S_XC])
    for row in (S_XC, S_YC):
        want = np.real(X[row] * np.exp(1j * w * t))
        np.testing.assert_allclose(r.states[n0:, row], want, rtol=0, atol=0.01 * amp)
    # the index samples the orbit 30 times per revolution: within 1 % of the amplitude
    assert r.indices.orbit_amplitude == pytest.approx(amp, rel=0.01)


# --- touchdown ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def impulse_crossing(l75):
    """The 1 m/s xc impulse on the symmetric rotor as the nonlinear 1-DOF bearing of mass m/2
    (conftest.one_dof_nonlinear, scipy): integrated until x reaches the gap less 1e-6 of it
    (the coil force diverges at the gap itself); ``t_events`` holds that time and ``sol``
    the trajectory. The crossing must lie well inside a 0.1 ms sample interval, so that
    the sample of touchdown does not hang on the integrators' error."""
    h = l75.bearing.clearance
    sol = one_dof_nonlinear(l75.bearing, l75.rotor.mass / 2, l75.control.gains, t_end=2e-3,
                            v0=1.0, stop_at=h * (1 - 1e-6), dense_output=True)
    t = sol.t_events[0][0]
    assert 0.1 < (t / 1e-4) % 1.0 < 0.9, t
    return sol


@pytest.mark.parametrize("method", [
    "rk4",
    "dopri5",
])
def test_large_impulse_touches_down(l75, method, impulse_crossing):
    r = simulate(l75, Scenario("impulse", "xc", 1.0), duration=0.05, method=method)
    ind = r.indices
    # the first sample at or after the 1-DOF crossing time (0.28 ms: the coils' pull, which
    # grows as (h - x)^-2, brings the rotor in faster than the 0.575 ms of free flight)
    dt = r.t[1] - r.t[0]
    crossing = impulse_crossing.t_events[0][0]
    assert ind.touchdown_time == pytest.approx(dt * np.ceil(crossing / dt), abs=1e-12)
    # on the way there the rotor follows the 1-DOF bearing (RK4 at 0.1 ms: to 1 %)
    n = len(r.t) - 1
    want = impulse_crossing.sol(r.t[1:n])[1]
    np.testing.assert_allclose(r["xc"][1:n], want, rtol=1e-6 if method == "dopri5" else 1e-2)
    # the pure translation moves xA and xB alike (the tilt stays at rounding level, 1e-21
    # rad): both reach the clearance at that sample, and the first axis in the order xA,
    # xB, yA, yB is reported
    assert np.abs(r["theta"]).max() < 1e-15
    assert ind.touchdown_axis == "xA"
    assert ind.stable is False
    assert ind.settling_time is None and ind.orbit_amplitude is None
    # the run stops at the touchdown sample
    assert r.t[-1] == pytest.approx(ind.touchdown_time, abs=1e-12)
    assert np.all(np.isfinite(r.states))
    assert np.all(np.isfinite(r.displacements))
    assert np.all(np.isfinite(r.voltages))
    assert np.abs(r.displacements[-1, :2]).max() >= l75.bearing.clearance
    assert np.abs(r.displacements[:-1, :2]).max() < l75.bearing.clearance


def test_touchdown_on_a_backup_bearing(l75):
    config = l75.replace(bearing={"backup_clearance": 1e-4})
    r = simulate(config, Scenario("impulse", "yc", 0.2), duration=0.05)
    assert r.indices.touchdown_axis in ("yA", "yB")
    assert np.abs(r["yc"][-1]) >= 1e-4 and np.abs(r["yc"][:-1]).max() < 1e-4


# --- batches --------------------------------------------------------------------------------

BATCH = [Scenario("step", "xc", 1e-5), Scenario("step", "xc", 5e-5), Scenario("step", "xc", 1e-4),
         Scenario("impulse", "yc", 0.01), Scenario("step", "theta", 3e-5),
         Scenario("initial", "phi", 1e-5), Scenario("impulse", "phi", 0.03),
         Scenario("step", "yc", -2e-5), Scenario("unbalance")]
BAD = Scenario("impulse", "xc", 1.0)


def _as_row(ind):
    axes = {None: -1, "xA": 0, "xB": 1, "yA": 2, "yB": 3, "diverged": 4}
    d = ind.to_dict()
    d["touchdown_axis"] = axes[d["touchdown_axis"]]
    d["stable"] = 1.0 if d["stable"] else 0.0
    return np.array([np.nan if d[k] is None else float(d[k]) for k in INDEX_NAMES])


@pytest.fixture(scope="module")
def batch_without_bad(l75):
    return batch_indices(l75, BATCH, duration=0.1)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_batch_equals_single_runs(l75, method, batch_without_bad):
    solver = Solver(method=method)
    out = batch_without_bad if method == "rk4" else batch_indices(l75, BATCH, duration=0.1,
                                                                  solver=solver)
    assert out.shape == (len(INDEX_NAMES), len(BATCH))
    for k, scenario in enumerate(BATCH):
        single = _as_row(simulate(l75, scenario, duration=0.1, solver=solver).indices)
        np.testing.assert_allclose(out[:, k], single, rtol=1e-9, atol=1e-18,
                                   err_msg=scenario.label())
    assert np.all(out[0] == 1.0)


def test_touchdown_in_a_batch_leaves_its_neighbours_alone(l75, batch_without_bad,
                                                          impulse_crossing):
    cases = BATCH[:3] + [BAD] + BATCH[3:]
    out = batch_indices(l75, cases, duration=0.1)
    np.testing.assert_allclose(np.delete(out, 3, axis=1), batch_without_bad, rtol=1e-12,
                               atol=0)
    bad = dict(zip(INDEX_NAMES, out[:, 3]))
    assert bad["stable"] == 0.0
    # the same touchdown as the single run's: axis xA (0) at the first sample after the
    # 1-DOF crossing time
    assert bad["touchdown_axis"] == 0.0
    crossing = impulse_crossing.t_events[0][0]
    assert bad["touchdown_time"] == pytest.approx(1e-4 * np.ceil(crossing / 1e-4), abs=1e-12)


def test_simulate_arrays_with_mixed_durations(l75):
    packed = [pack_run(l75, Scenario("step", "xc", 1e-5), duration=T) for T in (0.02, 0.05)]
    p = np.stack([x[0] for x in packed], axis=1)
    y0 = np.stack([x[1] for x in packed], axis=1)
    spec = np.stack([x[2] for x in packed], axis=1)
    out = simulate_arrays(p, y0, spec, Solver())
    for k, T in enumerate((0.02, 0.05)):
        single = _as_row(simulate(l75, Scenario("step", "xc", 1e-5), duration=T).indices)
        np.testing.assert_allclose(out[:, k], single, rtol=1e-9, atol=1e-18)
    assert out[5, 1] > out[5, 0]  # the longer run sees the overshoot peak


def test_simulate_arrays_of_no_runs():
    from ambrotor.model.layout import N_PARAMS
    from ambrotor.solvers import metrics

    out = simulate_arrays(np.zeros((N_PARAMS, 0)), np.zeros((N_STATES, 0)),
                          np.zeros((metrics.N_SPEC, 0)), Solver())
    assert out.shape == (len(INDEX_NAMES), 0)


# --- results --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_run(l75):
    return simulate(l75, Scenario("step", "theta", 3e-5), duration=0.01)


def test_result_signals_have_names_and_units(short_run):
    sig = short_run.signals
    names = list(sig)
    assert names == (["t"] + list(STATE_NAMES) + ["xA", "xB", "yA", "yB"]
                     + ["u_xA", "u_xB", "u_yA", "u_yB"])
    units = {n: u for n, (_, u) in sig.items()}
    assert units["t"] == "s" and units["xc"] == "m" and units["theta"] == "rad"
    assert units["omega_phi"] == "rad/s" and units["i4"] == "A" and units["int_xc"] == "m s"
    assert units["yB"] == "m" and units["u_xA"] == "V"
    assert [units[n] for n in STATE_NAMES] == list(STATE_UNITS)
    n = len(short_run.t)
    assert n == 101
    assert all(v.shape == (n,) for v, _ in sig.values())
    np.testing.assert_allclose(short_run.t, np.arange(n) * 1e-4, rtol=0, atol=1e-15)
    assert short_run.column_names()[1] == "int_xc [m s]"


def test_result_displacements_follow_the_kinematics(l75, short_run):
    r = short_run
    a = 0.5 * l75.rotor.bearing_span
    np.testing.assert_allclose(r["xA"], r["xc"] + a * r["theta"], rtol=1e-14, atol=1e-20)
    np.testing.assert_allclose(r["xB"], r["xc"] - a * r["theta"], rtol=1e-14, atol=1e-20)
    np.testing.assert_allclose(r["yA"], r["yc"] + a * r["phi"], rtol=1e-14, atol=1e-20)
    np.testing.assert_allclose(r["yB"], r["yc"] - a * r["phi"], rtol=1e-14, atol=1e-20)
    assert np.abs(r["xA"]).max() > 1e-7


def test_result_voltages_are_the_state_feedback(l75, short_run):
    r = short_run
    a = 0.5 * l75.rotor.bearing_span
    K1, K2, K3, K4 = l75.control.gains
    want = (K1 * (r["int_xc"] + a * r["int_theta"]) + K2 * (r["xc"] + a * r["theta"])
            + K3 * (r["vxc"] + a * r["omega_theta"]) + K4 * r["i1"])
    np.testing.assert_allclose(r["u_xA"], want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_to_csv(tmp_path, short_run):
    path = tmp_path / "run.csv"
    short_run.to_csv(path)
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == short_run.column_names()
    assert rows[0][:3] == ["t [s]", "int_xc [m s]", "xc [m]"]
    assert len(rows) == 1 + len(short_run.t)
    table = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(table, short_run.table(), rtol=1e-9, atol=1e-300)
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]


def test_to_pandas_is_the_time_series_by_name_and_unit(l75, short_run):
    """README: ``res.to_pandas()``: a DataFrame indexed by time (s), one column per signal
    named ``name [unit]``: the 16 states, the four bearing displacements and the four
    voltages, with the values of the result's arrays."""
    import pandas as pd

    r = short_run
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t [s]"
    np.testing.assert_array_equal(df.index.to_numpy(), r.t)
    expected = (["int_xc [m s]", "xc [m]", "vxc [m/s]", "int_yc [m s]", "yc [m]", "vyc [m/s]",
                 "int_theta [rad s]", "theta [rad]", "omega_theta [rad/s]", "int_phi [rad s]",
                 "phi [rad]", "omega_phi [rad/s]", "i1 [A]", "i2 [A]", "i3 [A]", "i4 [A]"]
                + [f"{ax} [m]" for ax in ("xA", "xB", "yA", "yB")]
                + [f"u_{ax} [V]" for ax in ("xA", "xB", "yA", "yB")])
    assert list(df.columns) == expected
    assert df.shape == (len(r.t), 24)
    np.testing.assert_array_equal(df.iloc[:, :16].to_numpy(), r.states)
    np.testing.assert_array_equal(df[[f"{ax} [m]" for ax in ("xA", "xB", "yA", "yB")]]
                                  .to_numpy(), r.displacements)
    np.testing.assert_array_equal(df[[f"u_{ax} [V]" for ax in ("xA", "xB", "yA", "yB")]]
                                  .to_numpy(), r.voltages)
    # the displacement column of bearing A is the kinematics x_c + a theta of its states
    a = 0.5 * l75.rotor.bearing_span
    np.testing.assert_allclose(df["xA [m]"], df["xc [m]"] + a * df["theta [rad]"],
                               rtol=1e-14, atol=1e-20)
    assert np.abs(df["theta [rad]"]).max() > 1e-6  # the 30 urad tilt step moved the rotor


def test_to_mat(tmp_path, short_run):
    path = tmp_path / "run.mat"
    short_run.to_mat(path)
    data = loadmat(path)
    for name, (values, _) in short_run.signals.items():
        np.testing.assert_allclose(np.ravel(data[name]), values, rtol=1e-15, atol=0)
    names = [str(np.ravel(x)[0]) for x in np.ravel(data["names"])]
    assert names == list(short_run.signals)
    units = [str(np.ravel(x)[0]) if np.size(x) else "" for x in np.ravel(data["units"])]
    assert units[names.index("theta")] == "rad"


def test_atomic_write_leaves_nothing_when_it_fails(tmp_path):
    path = tmp_path / "out.csv"

    def broken(fh):
        fh.write("half a line")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(path, broken)
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_keeps_the_old_file_when_it_fails(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old content\n")

    def broken(fh):
        fh.write("new")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(path, broken)
    assert path.read_text() == "old content\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_export_failure_leaves_no_file(tmp_path, short_run, monkeypatch):
    import scipy.io

    def broken_savemat(*args, **kwargs):
        raise OSError("no space left on device")

    monkeypatch.setattr(scipy.io, "savemat", broken_savemat)
    with pytest.raises(OSError):
        short_run.to_mat(tmp_path / "run.mat")
    assert list(tmp_path.iterdir()) == []


def test_to_csv_into_a_missing_folder_fails_cleanly(tmp_path, short_run):
    with pytest.raises(OSError):
        short_run.to_csv(tmp_path / "missing" / "run.csv")
    assert list(tmp_path.iterdir()) == []


# --- scenario errors ------------------------------------------------------------------------

def _one_line(excinfo):
    msg = str(excinfo.value)
    assert msg and "\n" not in msg
    return msg


def test_unknown_scenario_kind():
    with pytest.raises(ScenarioError) as info:
        Scenario("ramp")
    msg = _one_line(info)
    assert "'ramp'" in msg and "step" in msg and "impulse" in msg


def test_unknown_builtin_scenario(l75):
    with pytest.raises(ScenarioError) as info:
        simulate(l75, "fig12_step")
    assert "'fig12_step'" in _one_line(info)


def test_unknown_axis():
    with pytest.raises(ScenarioError) as info:
        Scenario("step", axis="z")
    msg = _one_line(info)
    assert "'z'" in msg and "xc" in msg and "theta" in msg


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_amplitude(value):
    with pytest.raises(ScenarioError) as info:
        Scenario("impulse", "yc", value)
    assert "amplitude" in _one_line(info)


def test_non_finite_load():
    with pytest.raises(ScenarioError) as info:
        Scenario("step", load=(math.nan, 0.0))
    assert "load" in _one_line(info)


def test_unknown_start():
    with pytest.raises(ScenarioError) as info:
        Scenario("step", start="later")
    assert "'later'" in _one_line(info)


@pytest.mark.parametrize("kind", ["step", "initial"])
def test_xc_displacement_at_the_clearance(l75, kind):
    gap = l75.bearing.gap
    pack_run(l75, Scenario(kind, "xc", 0.99 * gap))  # just inside: fine
    with pytest.raises(ScenarioError) as info:
        pack_run(l75, Scenario(kind, "xc", gap))
    msg = _one_line(info)
    assert "amplitude" in msg and "clearance" in msg and "xc" in msg
    with pytest.raises(ScenarioError):
        pack_run(l75, Scenario(kind, "xc", -1.2 * gap))


@pytest.mark.parametrize("axis", ["theta", "phi"])
def test_tilt_step_beyond_the_clearance_through_the_lever(l75, axis):
    """A tilt moves each bearing by (L/2)*angle: the limit is clearance/(L/2) rad."""
    limit = l75.bearing.clearance / (0.5 * l75.rotor.bearing_span)   # 3.83e-3 rad
    pack_run(l75, Scenario("step", axis, 0.95 * limit))  # far beyond the gap in radians
    with pytest.raises(ScenarioError) as info:
        pack_run(l75, Scenario("step", axis, 1.05 * limit))
    msg = _one_line(info)
    assert axis in msg and "clearance" in msg


def test_step_beyond_a_backup_clearance(l75):
    config = l75.replace(bearing={"backup_clearance": 2e-4})
    pack_run(config, Scenario("step", "xc", 1.9e-4))
    with pytest.raises(ScenarioError) as info:
        pack_run(config, Scenario("step", "xc", 2.1e-4))   # inside the gap, not the backup
    assert "clearance" in _one_line(info)


@pytest.mark.parametrize("duration", [0.0, -0.1, math.nan, math.inf])
def test_bad_duration(l75, duration):
    with pytest.raises(ScenarioError) as info:
        Scenario("step", duration=duration)
    assert "duration" in _one_line(info)
    with pytest.raises(ScenarioError) as info:
        simulate(l75, Scenario("step"), duration=duration)
    assert "duration" in _one_line(info)


@pytest.mark.parametrize("dt", [0.0, -1e-4, 0.1, math.nan])
def test_bad_dt(l75, dt):
    with pytest.raises(ScenarioError) as info:
        Solver(dt=dt)
    assert "dt" in _one_line(info)
    with pytest.raises(ScenarioError):
        simulate(l75, Scenario("step"), duration=0.01, dt=dt)


@pytest.mark.parametrize("kwargs, key", [(dict(method="euler"), "method"),
                                         (dict(substeps=0), "substeps"),
                                         (dict(rtol=0.0), "rtol"), (dict(atol=-1.0), "atol")])
def test_bad_solver_settings(kwargs, key):
    with pytest.raises(ScenarioError) as info:
        Solver(**kwargs)
    assert key in _one_line(info)


@pytest.mark.parametrize("method", ["dopri5", "rk4"])
def test_a_run_does_not_depend_on_the_layout_its_neighbours_need(l75, method):
    """A run with the simplified coils gives the same indices alone (16 rows) and beside a
    run with the exact coil model, whose batch carries the 24-row layout: its unused
    extension rows stay constant and count for nothing (DOPRI5's error norm included)."""
    scenario = Scenario("step", "xc", 2e-5)
    plain = pack_run(l75, scenario, duration=0.05)
    exact = pack_run(l75.replace(model={"coils": "exact"}), scenario, duration=0.05)
    p = np.stack([plain[0], exact[0]], axis=1)
    y0 = extend_states(np.stack([plain[1], exact[1][:N_STATES]], axis=1), p)
    spec = np.stack([plain[2], exact[2]], axis=1)
    assert y0.shape[0] == N_STATES_EXT
    solver = Solver(method=method)
    alone = simulate_arrays(plain[0][:, None], plain[1][:, None], plain[2][:, None], solver)
    both = simulate_arrays(p, y0, spec, solver)
    np.testing.assert_allclose(both[:, 0], alone[:, 0], rtol=1e-12, atol=0)


def test_batch_work_arrays_start_on_cache_lines():
    """The batch kernel's arrays start on 64-byte boundaries (numba's own allocations are
    only 32-byte aligned, and a 512-bit access to a misaligned row spans two cache lines),
    and have the sizes asked for."""
    for size in (1, 7, 24, 384, 2520):
        arrays = [_empty_aligned(size) for _ in range(8)]
        assert all(a.shape == (size,) and a.ctypes.data % 64 == 0 for a in arrays)
    work = _rk4_work(BLOCK, N_STATES)
    assert all(a.ctypes.data % 64 == 0 for a in work)
    assert [a.size for a in work[:3]] == [N_STATES * BLOCK] * 3


@pytest.mark.parametrize("ext", [False, True])
def test_per_axis_controller_product_gives_the_full_products_voltages(l75_params, ext):
    """For per-axis gains the 16-product controller gives the voltages of the full
    64-product one (to rounding), with gains that differ between the axes and the runs, and
    with the extension rows (exact coils, derivative filter) too; one coupling gain
    anywhere in the block turns the short form off."""
    n = 24
    rng = np.random.default_rng(3)
    p = np.repeat(l75_params[:, None], n, axis=1)
    for j in range(4):
        for m in range(4):
            p[P_KMAT + 17 * j + 4 * m] *= 1.0 + 0.1 * j + 0.01 * np.arange(n)
    rows = N_STATES_EXT if ext else N_STATES
    if ext:
        p[P_COIL_EXACT] = 1.0
        p[P_DERIV_RATE] = 2 * np.pi * 1000.0
    y = np.ascontiguousarray(rng.normal(0.0, 1e-5, (rows, n)))
    y[S_I1:S_I1 + 4] = rng.normal(0.0, 0.05, (4, n))
    if ext:
        y[S_J1:S_J1 + 4] = rng.normal(0.0, 0.05, (4, n))
    phase = np.zeros(4 * n)
    phase[:n] = 1.0
    meas = np.zeros(4 * n)
    full, short = np.empty(4 * n), np.empty(4 * n)
    flat = np.ascontiguousarray(p).reshape(-1)
    control_voltages_flat_call(phase, y.reshape(-1), flat, meas, full, n, ext)
    control_voltages_per_axis_call(phase, y.reshape(-1), flat, meas, short, n, ext)
    assert per_axis_gains(flat, n)
    assert np.abs(full).min() > 0.0
    np.testing.assert_allclose(short, full, rtol=1e-13, atol=0)
    p[P_KMAT + 16 * 2 + 5, 7] = 1e-3  # K[2, 5]: yA's voltage reading xB, in run 7
    assert not per_axis_gains(np.ascontiguousarray(p).reshape(-1), n)


def test_the_gain_structure_of_blocks_is_the_compiled_per_axis_test(l75_params):
    """rotor.gain_structure (Python, for choosing the entry an integrator compiles) agrees
    with the kernels' per_axis_gains block by block: per_axis where every block is, full
    where none is, mixed otherwise; the last block padded with its last run."""
    n = 2 * BLOCK + 5
    p = np.repeat(l75_params[:, None], n, axis=1)
    assert gain_structure(p, 1) == gain_structure(p, BLOCK) == "per_axis"
    coupled = p.copy()
    coupled[P_KMAT + 16 * 2 + 5] = 1e-3  # K[2, 5]: yA's voltage reading xB, in every run
    assert gain_structure(coupled, 1) == gain_structure(coupled, BLOCK) == "full"
    for run in (0, BLOCK + 3, n - 1):
        q = p.copy()
        q[P_KMAT + 16 * 2 + 5, run] = 1e-3
        assert gain_structure(q, 1) == "mixed"
        assert gain_structure(q[:, run:run + 1], 1) == "full"
        padded = np.concatenate([q, np.repeat(q[:, -1:], (-n) % BLOCK, axis=1)], axis=1)
        compiled = [per_axis_gains(np.ascontiguousarray(padded[:, b:b + BLOCK]).reshape(-1),
                                   BLOCK) for b in range(0, padded.shape[1], BLOCK)]
        assert compiled.count(False) == 1
        assert gain_structure(q, BLOCK) == "mixed"
    # one block of runs that are all per-axis but for one: the block takes the full product
    q = p[:, :BLOCK].copy()
    q[P_KMAT + 16 * 2 + 5, 5] = 1e-3
    assert not per_axis_gains(np.ascontiguousarray(q).reshape(-1), BLOCK)
    assert gain_structure(q, BLOCK) == "full" and gain_structure(q, 1) == "mixed"


@pytest.mark.parametrize("method, sampled", [("rk4", True), ("rk4", False),
                                             ("dopri5", False)])
def test_an_lqr_run_beside_per_axis_runs_keeps_its_indices(l75, method, sampled):
    """The short controller product is chosen per block: an LQR run (coupled gains) in a
    block of per-axis runs gives the indices it gives alone, and so do its neighbours
    (sampled controller, and continuous control, whose stages call it too; DOPRI5, one
    run at a time, chooses per run)."""
    lqr = l75.replace(control={"method": "lqr", "gains": None, "overshoot": None,
                               "settling_time": None, "extra_poles": None})
    scenario = Scenario("step", "theta", 3e-5)
    runs = [pack_run(cfg, scenario, duration=0.05) for cfg in (l75, lqr, l75)]
    p, y0, spec = (np.stack([r[i] for r in runs], axis=1) for i in range(3))
    assert per_axis_gains(np.ascontiguousarray(p[:, :1]).reshape(-1), 1)
    assert not per_axis_gains(np.ascontiguousarray(p[:, 1:2]).reshape(-1), 1)
    solver = Solver(method=method, sampled=sampled)
    together = simulate_arrays(p, y0, spec, solver)
    for k in range(3):
        alone = simulate_arrays(p[:, k:k + 1], y0[:, k:k + 1], spec[:, k:k + 1], solver)
        np.testing.assert_allclose(together[:, k], alone[:, 0], rtol=1e-12, atol=0)
    peak_current = INDEX_NAMES.index("peak_current")
    assert not np.isclose(together[peak_current, 0], together[peak_current, 1], rtol=1e-3)
