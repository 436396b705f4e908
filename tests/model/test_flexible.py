"""The flexible rotor on the nonlinear bearings: its linearisation against a model assembled
here from the reduced structure, the rigid limit, plane decoupling at rest, gyroscopic
splitting, a non-collocated sensor destabilising a bending mode, automatic sub-steps, the
modes' exact integration and the order of the step, batch = single run, modes and the
configuration's errors."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from conftest import closed_form_constants

import ambrotor as amb
from ambrotor.analysis.campbell import plane_rows
from ambrotor.model.layout import (
    NB_MAX,
    P_FLEX_A,
    P_FLEX_B,
    P_FLEX_C,
    P_FLEX_CM,
    P_FLEX_G,
    P_FLEX_GPH,
    P_FLEX_GTH,
    P_FLEX_K,
    P_FLEX_SA,
    P_FLEX_SB,
    P_FLEX_U,
    P_FLEX_WT,
    P_FLEX_WX,
    P_NMODES,
    S_EX,
    S_I1,
    S_PH,
    S_TH,
    S_VPH,
    S_VTH,
    S_VXC,
    S_VYC,
    S_WPH,
    S_WTH,
    S_WXC,
    S_WYC,
    S_XC,
    S_YC,
)
from ambrotor.model.linear import closed_loop_matrix
from ambrotor.solvers.metrics import N_ACC
from ambrotor.solvers.rk4 import rk4_block

# A hollow steel shaft (14 elements of 50 mm, 40/34 mm) with two disks near its ends,
# bearings at 0.2 m and 0.5 m: about the l75 rotor's mass and inertias, first free-free
# bending mode near 420 Hz. The rest (magnets, Table 2 gains) is the l75 preset.
ELEMENTS = [[0.05, 0.04, 0.034]] * 14
DISKS = [{"position": 0.1, "mass": 0.5, "polar_inertia": 1.5e-3, "diametral_inertia": 8e-4},
         {"position": 0.6, "mass": 0.5, "polar_inertia": 1.5e-3, "diametral_inertia": 8e-4}]


def flexible_data(l75, **shaft):
    data = l75.model_dump()
    for key in ("mass", "radial_inertia", "axial_inertia", "bearing_span", "bearing_a",
                "bearing_b", "sensor_a", "sensor_b"):
        data["rotor"].pop(key, None)
    data["rotor"]["bearing_positions"] = [0.2, 0.5]
    data["shaft"] = {"density": 7850.0, "youngs_modulus": 2.05e11, "shear_modulus": 7.9e10,
                     "elements": copy.deepcopy(ELEMENTS), "modes": 2, "damping_ratio": 0.002,
                     **shaft}
    data["disk"] = copy.deepcopy(DISKS)
    return data


@pytest.fixture(scope="module")
def flex(l75):
    return amb.parse_config(flexible_data(l75), source="flex")


def _params(config, rpm=None):
    p, _, _ = amb.pack_run(config, amb.Scenario("initial", amplitude=0.0))
    if rpm is not None:
        p = p.copy()
        p[3] = rpm * math.pi / 30.0  # P_OMEGA
    return p


# --- the linearised model, assembled independently --------------------------------------

def assembled_linear_model(config, rpm):
    """The closed loop linearised at the centre, written out from the reduced structure
    (M, C, G, K of structure.reduce), the displacement rows at the bearings and sensors,
    eq. 14's bearing (f = kx x - ki i, L0 i' = u - R i + L0 (I0/h) x') and the per-axis
    controller, in the compiled model's active-state order."""
    model = amb.modal_model(config)
    nb = model.n_modes
    c = closed_form_constants(config.bearing)
    kx, ki, L0 = c["kx"], c["ki"], c["L0"]
    R, I0, h = config.bearing.resistance, config.bearing.bias_current, config.bearing.gap
    K1, K2, K3, K4 = config.control.gains
    w = rpm * math.pi / 30.0
    nq = model.n_coords
    pos = [S_XC, S_YC, S_TH, S_PH] + [16 + i for i in range(2 * nb)]
    vel = [S_VXC, S_VYC, S_VTH, S_VPH] + [16 + 2 * nb + i for i in range(2 * nb)]
    integ = {"xc": S_WXC, "yc": S_WYC, "th": S_WTH, "ph": S_WPH}
    n = 16 + 4 * nb
    A = np.zeros((n, n))
    za, zb = config.rotor.bearing_positions
    sa, sb = config.rotor.sensor_positions
    ba = model.displacement_rows(za)
    bb = model.displacement_rows(zb)
    ra = model.displacement_rows(sa)
    rb = model.displacement_rows(sb)
    # axes xA, xB, yA, yB: bearing rows, sensor rows
    bear = [ba[0], bb[0], ba[1], bb[1]]
    sens = [ra[0], rb[0], ra[1], rb[1]]
    lsa, lsb = sa - model.z_cm, model.z_cm - sb
    Minv = np.linalg.inv(model.M)
    for k in range(nq):
        A[pos[k], vel[k]] = 1.0
    # mechanics: M q'' = -K q - (C + w G) q' + sum_b bear_b^T (kx x_b - ki i_b)
    D = -Minv @ model.K
    V = -Minv @ (model.C + w * model.G)
    for j in range(4):
        D = D + kx * np.outer(Minv @ bear[j], bear[j])
    for r in range(nq):
        for k in range(nq):
            A[vel[r], pos[k]] += D[r, k]
            A[vel[r], vel[k]] += V[r, k]
        for j in range(4):
            A[vel[r], S_I1 + j] += -ki * (Minv @ bear[j])[r]
    # integrals of the rigid-body estimate from the two sensors of each plane
    for plane, (wc, wt) in ((0, ("xc", "th")), (1, ("yc", "ph"))):
        s_a, s_b = sens[2 * plane], sens[2 * plane + 1]
        for k in range(nq):
            A[integ[wc], pos[k]] = (lsb * s_a[k] + lsa * s_b[k]) / (lsa + lsb)
            A[integ[wt], pos[k]] = (s_a[k] - s_b[k]) / (lsa + lsb)
    # coils and controller: L0 i' = u - R i + L0 (I0/h) x_b',
    # u = K1 w_s + K2 x_s + K3 x_s' + K4 i with w_s the sensor's lever of the integrals
    lever = [(integ["xc"], integ["th"], lsa), (integ["xc"], integ["th"], -lsb),
             (integ["yc"], integ["ph"], lsa), (integ["yc"], integ["ph"], -lsb)]
    for j in range(4):
        row = S_I1 + j
        wc, wt, arm = lever[j]
        A[row, wc] += K1 / L0
        A[row, wt] += K1 * arm / L0
        for k in range(nq):
            A[row, pos[k]] += K2 * sens[j][k] / L0
            A[row, vel[k]] += K3 * sens[j][k] / L0 + (I0 / h) * bear[j][k]
        A[row, row] += (K4 - R) / L0
    return A


@pytest.mark.parametrize("rpm", [0.0, 20000.0])
def test_linearisation_equals_the_assembled_model(flex, rpm):
    A = closed_loop_matrix(_params(flex, rpm))
    B = assembled_linear_model(flex, rpm)
    assert A.shape == B.shape == (24, 24)
    scale = np.maximum(np.abs(B), 1e-6 * np.abs(B).max())
    assert np.max(np.abs(A - B) / scale) < 1e-5
    ea, eb = np.linalg.eigvals(A), np.linalg.eigvals(B)
    for z in eb:
        assert np.min(np.abs(ea - z)) < 1e-6 * max(abs(z), 1.0)


def test_a_very_stiff_shaft_is_the_rigid_rotor(l75):
    """E and G x 1e4: the bending modes move 100 x up and out of the way, and the other
    closed-loop poles are the rigid rotor's with the same mass, inertias and span."""
    stiff = amb.parse_config(flexible_data(l75, youngs_modulus=2.05e15,
                                           shear_modulus=7.9e14))
    r = stiff.rotor
    rigid = l75.replace(rotor={"mass": r.mass, "radial_inertia": r.radial_inertia,
                               "axial_inertia": r.axial_inertia,
                               "bearing_span": r.bearing_span})
    for rpm in (0.0, 20000.0):
        ef = np.linalg.eigvals(closed_loop_matrix(_params(stiff, rpm)))
        er = np.linalg.eigvals(closed_loop_matrix(_params(rigid, rpm)))
        for z in er:
            assert np.min(np.abs(ef - z)) < 1e-4 * max(abs(z), 1.0), (rpm, z)
    assert amb.modal_model(stiff).freq_hz[0] > 40e3


def test_planes_decouple_at_rest_and_couple_at_speed(flex):
    for rpm, coupled in ((0.0, False), (20000.0, True)):
        A = closed_loop_matrix(_params(flex, rpm))
        ix, iy = plane_rows(A.shape[0], 2)
        cross = np.abs(A[np.ix_(ix, iy)]).max()
        if coupled:  # the gyroscopic terms, e.g. Ja Omega / Jr on the tilt rates (1/s)
            assert cross > 0.5 * flex.rotor.axial_inertia * 20000 * math.pi / 30 / (
                flex.rotor.radial_inertia)
        else:
            assert cross < 1e-9 * np.abs(A).max()


def test_gyroscopic_splitting_of_the_first_bending_mode(flex):
    """At rest the first bending mode is a forward/backward pair of one frequency; at
    speed the forward whirl stiffens (higher frequency), the backward one softens."""
    def bending_1(rpm):
        res = amb.modes(flex, speed_rpm=rpm)
        first = min(m["frequency_hz"] for m in res.modes if m["kind"] == "bending")
        pair = [m for m in res.modes if m["kind"] == "bending"
                and abs(m["frequency_hz"] - first) < 0.3 * first]
        return {m["whirl"]: m["frequency_hz"] for m in pair}

    rest, fast = bending_1(0.0), bending_1(30000.0)
    assert rest["forward"] == pytest.approx(rest["backward"], rel=1e-9)
    assert fast["forward"] > rest["forward"] > fast["backward"]


def test_a_sensor_beyond_the_node_destabilises_the_first_bending_mode(l75):
    """Known answer: the first free-free bending mode of this shaft has its nodes near
    0.14 m and 0.56 m. Collocated with the bearings (0.2, 0.5 m, inside the nodes) the
    sensors see the bending with the sign the actuators push it, and the rate feedback
    damps it; moved beyond the nodes (0.08, 0.62 m) they see it with the opposite sign,
    the feedback pumps energy into it and the mode turns unstable."""
    shapes = amb.modal_model(amb.parse_config(flexible_data(l75)))
    za, zb = 0.2, 0.5
    rows = {z: shapes.displacement_rows(z)[0][4] for z in (0.08, za, zb, 0.62)}
    assert rows[za] * rows[0.08] < 0 and rows[zb] * rows[0.62] < 0  # beyond the nodes
    results = {}
    for name, sensors in (("collocated", [za, zb]), ("beyond", [0.08, 0.62])):
        data = flexible_data(l75)
        data["rotor"]["sensor_positions"] = sensors
        data["rotor"]["speed_rpm"] = 0.0
        res = amb.modes(amb.parse_config(data))
        bend = [m for m in res.modes if m["kind"] == "bending"]
        results[name] = min(m["damping_ratio"] for m in bend)
    assert results["collocated"] > 0.002  # more than the structure's own 0.2 %
    assert results["beyond"] < 0
    # and the nonlinear model agrees: the bending grows until touchdown
    data = flexible_data(l75)
    data["rotor"].update(sensor_positions=[0.08, 0.62], speed_rpm=0.0)
    run = amb.simulate(amb.parse_config(data), "fig9_impulse", duration=1.0)
    assert not run.indices.stable
    data["rotor"]["sensor_positions"] = [za, zb]
    assert amb.simulate(amb.parse_config(data), "fig9_impulse", duration=1.0).indices.stable


def test_fast_bending_modes_get_substeps(l75):
    """E x 100: the second bending mode near 11 kHz (omega dt = 7 at dt = 0.1 ms) needs
    sub-steps (h omega <= 1.5); they are chosen, stated, and the run equals one asking
    for them."""
    cfg = amb.parse_config(flexible_data(l75, youngs_modulus=2.05e13, shear_modulus=7.9e12))
    omega = amb.modal_model(cfg).omega.max()
    need = math.ceil(omega * 1e-4 / 1.5)
    assert need >= 3
    auto = amb.simulate(cfg, "fig9_impulse", duration=0.05)
    assert auto.info["substeps"] == need == auto.info["substeps_for_bending_modes"]
    asked = amb.simulate(cfg, "fig9_impulse", duration=0.05, substeps=need)
    np.testing.assert_array_equal(auto.states, asked.states)
    assert np.isfinite(auto.states).all() and auto.indices.stable


# --- integrating the bending modes (solvers.rk4: integrating-factor RK4) ----------------

def _rk4_run(p, y0, spec, n_samples, dt, substeps, sampled=True):
    """rk4_block of one run (no automatic sub-steps): its recorded states, one row a sample."""
    y = np.array(y0, dtype=float).reshape(-1, 1)
    P = np.ascontiguousarray(p, dtype=float).reshape(-1, 1)
    S = np.ascontiguousarray(spec, dtype=float).reshape(-1, 1)
    acc = np.empty((N_ACC, 1))
    rec_y = np.empty((n_samples + 1, y.shape[0]))
    rec_u = np.empty((n_samples + 1, 4))
    rk4_block(y, P, S, n_samples, dt, substeps, sampled, amb.Solver().control_options(), acc,
              rec_y, rec_u)
    return rec_y


@pytest.mark.parametrize("zeta", [0.0, 0.002, 0.3])
def test_a_decoupled_bending_mode_is_integrated_exactly(flex, zeta):
    """A bending mode with no coupling (zero mode shapes at the bearings, sensors, centre of
    mass and disks, no gyroscopic terms) is the free oscillator eta'' + 2 zeta w eta' +
    w^2 eta = 0. The step solves it exactly, also at h w = 3, where classical RK4 grows
    by |R(3i)| = 1.72 per step: eta(t) = exp(-zeta w t) (cos wd t + zeta w/wd sin wd t)."""
    p, y0, spec = amb.pack_run(flex, amb.Scenario("initial", amplitude=0.0), duration=1.0)
    p = p.copy()
    for first in (P_FLEX_A, P_FLEX_B, P_FLEX_SA, P_FLEX_SB, P_FLEX_CM, P_FLEX_U, P_FLEX_WX,
                  P_FLEX_WT, P_FLEX_GTH, P_FLEX_GPH):
        p[first] = 0.0  # mode 1 only
    p[P_FLEX_G:P_FLEX_G + NB_MAX] = 0.0  # row 1 and column 1 of the modes' gyroscopic matrix
    p[P_FLEX_G:P_FLEX_G + NB_MAX * NB_MAX:NB_MAX] = 0.0
    w = math.sqrt(p[P_FLEX_K])
    p[P_FLEX_C] = 2.0 * zeta * w
    y0 = np.array(y0, dtype=float)
    y0[S_EX] = 1e-6
    dt = 3.0 / w
    n = 40
    eta = _rk4_run(p, y0, spec, n, dt, 1)[:, S_EX]
    t = np.arange(n + 1) * dt
    wd = w * math.sqrt(1.0 - zeta ** 2)
    exact = 1e-6 * np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))
    np.testing.assert_allclose(eta, exact, rtol=0, atol=1e-6 * 1e-12)


def test_the_bending_modes_converge_at_fourth_order(flex):
    """The coupled modes of a sampled servo step: halving the step divides the error
    (against 64 sub-steps) by about 2^4 = 16, and never by less than 8."""
    p, y0, spec = amb.pack_run(flex, amb.Scenario("step", amplitude=1e-4), duration=0.02)
    dt = 1e-4
    n = 200
    runs = {m: _rk4_run(p, y0, spec, n, dt, m) for m in (2, 4, 8, 64)}
    rows = slice(S_EX, None)
    err = {m: np.abs(runs[m][:, rows] - runs[64][:, rows]).max() for m in (2, 4, 8)}
    assert err[2] / err[4] > 8.0 and err[4] / err[8] > 8.0, err


def test_flexible_batch_equals_single_runs(flex):
    cases = {"scenario": ["fig9_step", "fig9_impulse", "fig10_impulse", "fig11_unbalance"],
             "duration": 0.1}
    batch = amb.simulate_batch(flex, cases)
    for k, name in enumerate(cases["scenario"]):
        single = amb.simulate(flex, name, duration=0.1).indices.to_dict()
        for key in ("peak_displacement", "peak_current", "peak_power"):
            assert batch.indices[key][k] == pytest.approx(single[key], rel=1e-9), (name, key)


def test_loaded_flexible_rotor_starts_bent_at_its_equilibrium(flex):
    """The operating load bends the shaft: the run starts at the static equilibrium, so a
    zero disturbance stays there (no transient)."""
    run = amb.simulate(flex, amb.Scenario("initial", amplitude=0.0, load=(10.0, 0.0)),
                       duration=0.05)
    eta = run.states[:, S_EX]
    assert abs(eta[0]) > 0  # bent by the load
    drift = np.abs(run.states - run.states[0]).max(axis=0)
    assert np.all(drift <= 1e-9 * np.abs(run.states[0]) + 1e-15), drift.max()
    assert run.states[0, S_I1] > 0


def test_impulse_and_step_keep_the_rigid_body_meaning(flex):
    """A step moves the rigid-body set-point, an impulse gives the rigid-body velocity:
    the bending modes start at rest."""
    for scen in ("fig9_step", "fig9_impulse", "fig10_impulse"):
        _, y0, _ = amb.pack_run(flex, amb.BUILTIN_SCENARIOS[scen])
        assert np.all(y0[S_EX:] == 0.0)
    _, y0, _ = amb.pack_run(flex, amb.BUILTIN_SCENARIOS["fig9_impulse"])
    assert y0[S_VYC] == 0.02


def test_cli_modes_json(cli, tmp_path, flex):
    path = tmp_path / "flex.toml"
    path.write_text(amb.dump_config(flex), encoding="utf-8")
    status, out, err = cli(["modes", "--config", str(path), "--speed", "0", "--json"])
    assert status == 0, err
    import json

    data = json.loads(out)
    assert data["free_free_hz"] == pytest.approx(list(amb.modal_model(flex).freq_hz),
                                                 rel=1e-12)
    assert data["speed_rpm"] == 0.0
    poles = np.array([complex(*z) for z in data["poles"]])
    ref = np.linalg.eigvals(closed_loop_matrix(_params(flex, 0.0)))
    assert len(poles) == len(ref) == 24
    for z in ref:
        assert np.min(np.abs(poles - z)) < 1e-9 * max(abs(z), 1.0)
    kinds = {m["kind"] for m in data["modes"]}
    assert "bending" in kinds and kinds <= {"bending", "cylindrical", "conical"}
    status, out, _ = cli(["modes", "--json"])
    assert status == 0 and json.loads(out)["free_free_hz"] == []


def test_dumped_flexible_config_loads_again(flex, tmp_path):
    path = tmp_path / "f.toml"
    path.write_text(amb.dump_config(flex), encoding="utf-8")
    again = amb.load_config(path)
    assert again.rotor.mass == pytest.approx(flex.rotor.mass, rel=1e-15)
    assert again.replace(rotor={"speed_rpm": 0.0}).rotor.speed_rpm == 0.0
    assert int(_params(again)[P_NMODES]) == 2


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["rotor"].update(mass=3.0), "rotor.mass: computed from [shaft]"),
    (lambda d: d["rotor"].update(bearing_positions=[0.2, 0.9]),
     "rotor.bearing_positions = [0.2, 0.9]: each must lie on the shaft"),
    (lambda d: d["rotor"].update(bearing_positions=[0.4, 0.6]),
     "the centre of mass (0.35 m) must lie between the bearings"),
    (lambda d: d["shaft"]["elements"].__setitem__(3, [-0.05, 0.04, 0.0]),
     "shaft.elements[3] length = -0.05: must be > 0 m"),
    (lambda d: d["shaft"]["elements"].__setitem__(2, [0.05, 0.04, 0.04]),
     "shaft.elements[2] inner diameter = 0.04"),
    (lambda d: (d["shaft"].update(elements=[[0.35, 0.04, 0.0], [0.35, 0.04, 0.0]], modes=5),
                d.update(disk=[])), "shaft.modes"),
    (lambda d: d["disk"][0].update(position=0.123), "disk[0]"),
    (lambda d: d["disk"][1].update(mass=-1.0), "disk[1].mass = -1.0"),
    (lambda d: d["shaft"].update(ross_file="x.toml"), "shaft.density: not with shaft.ross_file"),
    (lambda d: d["shaft"].update(modes=7), "shaft.modes = 7"),
])
def test_flexible_config_errors_name_the_key(l75, edit, message):
    data = flexible_data(l75)
    edit(data)
    with pytest.raises(amb.ConfigError) as err:
        cfg = amb.parse_config(data)
        amb.pack_run(cfg, amb.BUILTIN_SCENARIOS["fig9_step"])  # (reduction on first use)
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_rigid_rotor_refuses_shaft_only_keys(l75):
    data = l75.model_dump()
    data["rotor"]["bearing_positions"] = [0.1, 0.4]
    with pytest.raises(amb.ConfigError, match="rotor.bearing_positions: only with a"):
        amb.parse_config(data)


def test_flexible_case_table_refuses_rigid_body_columns(flex):
    with pytest.raises(amb.ConfigError, match="rotor.mass: a flexible rotor computes it"):
        amb.simulate_batch(flex, {"rotor.mass": [3.0, 3.1]})


def test_disk_unbalance_drives_the_rotor_and_its_modes(l75):
    """An eccentric disk: its static and couple unbalance act on the rigid-body motion
    (m_d e_d and (z_d - z_cm) m_d e_d) and, through the mode shape at the disk, on the
    bending modes. The nonlinear orbit agrees with the linear steady state, which
    includes the modes' forcing; on a very stiff shaft the orbit is the rigid rotor's with
    the same static and couple unbalance."""
    data = flexible_data(l75)
    data["rotor"]["eccentricity"] = 0.0
    data["load"] = {"operating": [0.0, 0.0]}
    data["disk"][1]["eccentricity"] = 5e-6
    cfg = amb.parse_config(data)
    res = amb.runup(cfg, [12000.0, 24000.0], eccentricity=0.0, duration=0.4)
    assert res.stable.all()
    np.testing.assert_allclose(res.orbit_amplitude, res.linear_orbit_amplitude, rtol=0.02)
    stiff_data = flexible_data(l75, youngs_modulus=2.05e15, shear_modulus=7.9e14)
    stiff_data["rotor"]["eccentricity"] = 0.0
    stiff_data["load"] = {"operating": [0.0, 0.0]}
    stiff_data["disk"][1]["eccentricity"] = 5e-6
    stiff = amb.parse_config(stiff_data)
    r = stiff.rotor
    md, zd = 0.5 * 5e-6, 0.6
    rigid = l75.replace(rotor={"mass": r.mass, "radial_inertia": r.radial_inertia,
                               "axial_inertia": r.axial_inertia, "bearing_span": r.bearing_span,
                               "eccentricity": md / r.mass,
                               # (the x_c orbit of this symmetric rotor does not depend on
                               # the couple; given for completeness)
                               "couple_unbalance": abs((zd - stiff.structure().z_cm) * md)},
                      load={"operating": [0.0, 0.0]})
    flex_orbit = amb.simulate(stiff, "fig11_unbalance", duration=0.3).indices.orbit_amplitude
    rigid_orbit = amb.simulate(rigid, "fig11_unbalance", duration=0.3).indices.orbit_amplitude
    assert flex_orbit == pytest.approx(rigid_orbit, rel=1e-3)


def test_a_block_without_the_extension_rows_in_use_skips_them_to_the_same_derivative(flex):
    """A flexible block whose runs use neither the exact coil model nor a derivative
    filter skips the extension rows in its lanes (their rates are 0): its derivative
    equals the full lane's, which it gets in a block with a run that uses them."""
    from ambrotor.model.layout import S_EX, S_J1
    from ambrotor.model.rotor import plant_rhs_phase

    plain, y_plain, _ = (a.reshape(-1, 1) if a.ndim == 1 else a for a in
                         amb.pack_run(flex, amb.Scenario("initial", "xc", 1e-5)))
    exact = flex.replace(model={"coils": "exact"})
    p_exact, y_exact, _ = (a.reshape(-1, 1) if a.ndim == 1 else a for a in
                           amb.pack_run(exact, amb.Scenario("initial", "xc", 1e-5)))
    assert y_plain.shape == y_exact.shape  # both have the flexible rows
    rng = np.random.default_rng(7)
    y = y_plain + 1e-6 * rng.standard_normal(y_plain.shape) * (np.abs(y_plain) > 0)
    y[S_EX:, 0] = 1e-7 * rng.standard_normal(y.shape[0] - S_EX)  # bent, moving
    phase = np.array([[math.cos(0.3)], [math.sin(0.3)], [1.0], [0.0]])
    u = np.array([[0.5], [-0.2], [0.1], [0.3]])
    alone = np.full((y.shape[0], 1), np.nan)  # every row must be written
    plant_rhs_phase(phase, np.ascontiguousarray(y), u, np.ascontiguousarray(plain), alone)
    both_y = np.ascontiguousarray(np.hstack([y, y_exact]))
    both_p = np.ascontiguousarray(np.hstack([plain, p_exact]))
    both = np.full((y.shape[0], 2), np.nan)
    plant_rhs_phase(np.tile(phase, (1, 2)), both_y, np.tile(u, (1, 2)), both_p, both)
    np.testing.assert_allclose(alone[:, 0], both[:, 0], rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(both[:, 0])))
    assert np.all(alone[S_J1:S_EX, 0] == 0.0)
    assert np.any(both[S_J1:S_J1 + 4, 1] != 0.0)  # the exact coils' run: its coil-2 rates
    assert np.any(alone[S_EX:, 0] != 0.0)
