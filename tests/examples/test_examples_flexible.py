"""The flexible-rotor examples: the L75-like rotor matches the l75 preset's rigid-body values
and keeps its first bending mode above the running speed; the UFU rig's configuration reads
its ROSS file's bearing nodes and its designed controller gives a stable closed loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ambrotor as amb
from ambrotor.model.flexible import modal_model
from ambrotor.model.linear import closed_loop_matrix
from ambrotor.structure import read_ross

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
L75_FLEX = EXAMPLES / "l75_flexible" / "l75_flexible.toml"
UFU = EXAMPLES / "ufu_rig" / "ufu_rig.toml"
UFU_ROSS = EXAMPLES / "ufu_rig" / "ufu-amb-rig.ross.toml"


@pytest.fixture(scope="module")
def l75_flexible():
    return amb.load_config(L75_FLEX)


@pytest.fixture(scope="module")
def ufu():
    return amb.load_config(UFU)


def _max_real_part(config, rpm: float) -> float:
    p, _, _ = amb.pack_run(config.replace(rotor={"speed_rpm": rpm}),
                           amb.Scenario("initial", amplitude=0.0))
    A = closed_loop_matrix(p)
    assert A.shape[0] == 16 + 4 * config.shaft.modes  # the bending rows are in the loop
    return float(np.linalg.eigvals(A).real.max())


@pytest.mark.parametrize("key", ["mass", "radial_inertia", "axial_inertia", "bearing_span"])
def test_l75_flexible_matches_the_preset(l75_flexible, l75, key):
    ours, theirs = getattr(l75_flexible.rotor, key), getattr(l75.rotor, key)
    assert ours == pytest.approx(theirs, rel=0.01)


def test_l75_flexible_bearings_symmetric_about_the_centre_of_mass(l75_flexible, l75):
    a, b, sa, sb = l75_flexible.levers
    half = 0.5 * l75.rotor.bearing_span
    for lever in (a, b, sa, sb):  # signed: bearing A is the shaft's left one here
        assert abs(lever) == pytest.approx(half, rel=0.01)
    assert a == pytest.approx(b, rel=1e-3)


def test_l75_flexible_keeps_the_preset_machine(l75_flexible, l75):
    assert l75_flexible.bearing == l75.bearing
    assert l75_flexible.control == l75.control
    assert l75_flexible.load == l75.load
    assert l75_flexible.review == l75.review  # the same speed range reviewed (24 000 rpm)
    assert l75_flexible.rotor.speed_rpm == l75.rotor.speed_rpm
    assert (l75_flexible.shaft.modes, l75_flexible.shaft.damping_ratio) == (4, 0.002)


def _beam_free_free_hz(config, shear: bool, rotary: bool, sub: int = 4) -> np.ndarray:
    """Free-free bending frequencies (Hz) of the example's shaft and disks from a finite
    element model written here: cubic Hermite beam elements (each of the file's elements
    cut in ``sub``), the consistent translational mass rho A L/420 [...], with ``rotary`` the
    shaft's rotary inertia rho I/(30 L) [...] on the slope, with ``shear`` the Timoshenko
    stiffness EI/((1 + Phi) L^3) [...] of Przemieniecki (Phi = 12 EI/(kappa G A L^2),
    Cowper's kappa of a tube); each disk a point mass and diametral inertia at its node."""
    from scipy.linalg import eigh

    sh = config.shaft
    rho, E, G = sh.density, sh.youngs_modulus, sh.shear_modulus
    nu = E / (2 * G) - 1
    elements = [(L / sub, od, id_) for L, od, id_ in sh.elements for _ in range(sub)]
    n = len(elements) + 1
    K, M = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, 2 * n))
    z = np.concatenate([[0.0], np.cumsum([e[0] for e in elements])])
    for k, (L, od, id_) in enumerate(elements):
        A, Ia = np.pi / 4 * (od**2 - id_**2), np.pi / 64 * (od**4 - id_**4)
        r2 = (id_ / od) ** 2
        kappa = 6 * (1 + nu) * (1 + r2) ** 2 / ((7 + 6 * nu) * (1 + r2) ** 2 + (20 + 12 * nu) * r2)
        F = 12 * E * Ia / (kappa * G * A * L**2) if shear else 0.0
        Ke = E * Ia / ((1 + F) * L**3) * np.array([
            [12, 6 * L, -12, 6 * L], [6 * L, (4 + F) * L**2, -6 * L, (2 - F) * L**2],
            [-12, -6 * L, 12, -6 * L], [6 * L, (2 - F) * L**2, -6 * L, (4 + F) * L**2]])
        Me = rho * A * L / 420 * np.array([
            [156, 22 * L, 54, -13 * L], [22 * L, 4 * L**2, 13 * L, -3 * L**2],
            [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L**2, -22 * L, 4 * L**2]])
        if rotary:
            Me = Me + rho * Ia / (30 * L) * np.array([
                [36, 3 * L, -36, 3 * L], [3 * L, 4 * L**2, -3 * L, -L**2],
                [-36, -3 * L, 36, -3 * L], [3 * L, -L**2, -3 * L, 4 * L**2]])
        dofs = np.arange(2 * k, 2 * k + 4)
        K[np.ix_(dofs, dofs)] += Ke
        M[np.ix_(dofs, dofs)] += Me
    for disk in config.disk:
        j = int(np.argmin(np.abs(z - disk.position)))
        assert abs(z[j] - disk.position) < 1e-9  # the file puts a node at each disk
        M[2 * j, 2 * j] += disk.mass
        M[2 * j + 1, 2 * j + 1] += disk.diametral_inertia
    w2 = eigh(K, M, eigvals_only=True)
    assert np.abs(w2[:2]).max() < 1e-6 * w2[2]  # the two rigid-body modes of a free beam
    return np.sqrt(w2[2:]) / (2 * np.pi)


def test_l75_flexible_first_bending_mode_above_running_speed(l75_flexible):
    """The reduced model's first bending mode against the beam model above: 618.5 Hz as an
    Euler-Bernoulli beam, 612.7 Hz with the shaft's rotary inertia (-0.9 %), 599.7 Hz with
    Timoshenko's shear flexibility too (-2.1 %). The package's Timoshenko elements put the
    rotary inertia on the section's rotation, this model on the slope: that changes the
    0.9 % by a fraction of the order of the shear share, hence the 0.3 % allowed (the two
    agree to 0.08 %), ten times tighter than the Euler-Bernoulli value's 3 %."""
    freq = modal_model(l75_flexible).freq_hz
    running = l75_flexible.rotor.speed_rpm / 60.0
    assert len(freq) == 4
    assert freq[0] > 1.5 * running
    timoshenko = _beam_free_free_hz(l75_flexible, shear=True, rotary=True)[0]
    rayleigh = _beam_free_free_hz(l75_flexible, shear=False, rotary=True)[0]
    euler = _beam_free_free_hz(l75_flexible, shear=False, rotary=False)[0]
    assert freq[0] == pytest.approx(timoshenko, rel=3e-3)
    # shear and rotary inertia only lower it
    assert freq[0] < rayleigh < euler and euler - freq[0] > 0.02 * euler


def test_ufu_loads_with_the_ross_bearing_nodes(ufu):
    ross = read_ross(UFU_ROSS)
    assert ufu.shaft is not None and ufu.shaft.modes == 4
    assert ufu.rotor.bearing_positions == pytest.approx([0.153, 0.5669], abs=1e-12)
    assert ufu.rotor.sensor_positions == pytest.approx([0.153, 0.5669], abs=1e-12)
    assert ufu.rotor.bearing_positions == pytest.approx(list(ross.bearing_z), abs=1e-12)
    assert ufu.rotor.sensor_positions == pytest.approx(list(ross.sensor_z), abs=1e-12)
    magnet = ross.bearings[0].magnet
    b = ufu.bearing
    assert (b.gap, b.bias_current, b.flux_area, b.turns, b.coil_angle) == pytest.approx(
        (magnet.g0, magnet.i0, magnet.ag, magnet.nw, magnet.alpha))
    assert ufu.rotor.mass == pytest.approx(ross.shaft.mass)


@pytest.mark.parametrize("rpm", [0.0, None])
def test_ufu_closed_loop_is_stable(ufu, rpm):
    speed = ufu.rotor.speed_rpm if rpm is None else rpm
    assert _max_real_part(ufu, speed) < 0.0


@pytest.mark.parametrize("rpm", [0.0, 20000.0])
def test_l75_flexible_closed_loop_is_stable(l75_flexible, rpm):
    assert _max_real_part(l75_flexible, rpm) < 0.0


def _sampled_growth(config, period):
    """Largest growth rate (1/s) of the linearised loop under a zero-order hold of the
    voltages every ``period`` s, and that eigenvalue's frequency (Hz)."""
    from ambrotor.model.linear import sampled_closed_loop

    p, _, _ = amb.pack_run(config, amb.Scenario("initial", amplitude=0.0))
    rates = sampled_closed_loop(p, period)
    k = np.argmax(rates.real)
    return float(rates[k].real), float(abs(rates[k].imag) / (2 * np.pi))


def test_l75_flexible_second_bending_mode_needs_a_faster_sampling(l75_flexible):
    """Sampling delay destabilises a bending mode, a known answer of this model: with
    continuous control the L75-like rotor is stable, but the zero-order hold of the 10 kHz
    controller lags the second bending mode (about 1.7 kHz) by ~30 degrees, enough to undo
    the little damping the rate feedback gave it; at 20 kHz it is stable again. The
    discrete-time linear analysis says so, and the nonlinear sampled runs agree: the
    second mode's coordinate grows at 10 kHz and decays at 20 kHz."""
    from ambrotor.model.layout import S_EX

    cfg = l75_flexible.replace(rotor={"speed_rpm": 0.0})
    slow, f_slow = _sampled_growth(cfg, 1e-4)
    fast, _ = _sampled_growth(cfg, 5e-5)
    f2 = modal_model(cfg).freq_hz[1]
    assert slow > 0 > fast
    assert f_slow == pytest.approx(f2, rel=0.05)  # it is the second bending mode
    from ambrotor.sim.simulate import run_packed

    envelope = {}
    for dt in (1e-4, 5e-5):  # the centred rotor, the second mode displaced a little
        p, y0, spec = amb.pack_run(cfg, amb.Scenario("initial", amplitude=0.0),
                                   duration=0.6)
        y0[S_EX + 1] = 1e-9
        run = run_packed(p, y0, spec, amb.Solver(sampled=True, dt=dt))
        eta2 = np.abs(run.states[:, S_EX + 1])
        t = run.t
        late = eta2[t >= 0.5].max()
        early = eta2[(t >= 0.05) & (t < 0.15)].max()
        envelope[dt] = late / early
    # e^(growth * 0.45 s): about e^(+5) at 10 kHz, e^(-5) at 20 kHz
    assert envelope[1e-4] > 20.0 and envelope[5e-5] < 0.05, envelope
