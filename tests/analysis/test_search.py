"""The stability-limit search: its bracket holds when re-simulated run by run."""

from __future__ import annotations

from pathlib import Path

import pytest

from ambrotor import Scenario, ScenarioError, load_config, pack_run, simulate, stability_limit
from ambrotor.analysis.search import BRACKET_INSET
from ambrotor.cases.packing import tilt_lever

DURATION = 0.1  # s: short runs, the same for the search and the checks
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
FLEXIBLE = {"l75_flexible": EXAMPLES / "l75_flexible" / "l75_flexible.toml",
            "ufu_rig": EXAMPLES / "ufu_rig" / "ufu_rig.toml"}


@pytest.fixture(scope="module")
def step_limit(l75):
    rounds = []
    lim = stability_limit(l75, "fig9_step", rel_tol=0.02, points=8, duration=DURATION,
                          progress=lambda *args: rounds.append(args))
    return lim, rounds


@pytest.fixture(scope="module")
def impulse_limit(l75):
    return stability_limit(l75, "fig9_impulse", rel_tol=0.02, points=8, duration=DURATION)


def _stable(config, kind, axis, amplitude):
    r = simulate(config, Scenario(kind, axis, amplitude), duration=DURATION)
    return r.indices.stable


@pytest.mark.parametrize("which", ["step", "impulse"])
def test_bracket_holds_in_single_runs(l75, step_limit, impulse_limit, which):
    lim = step_limit[0] if which == "step" else impulse_limit
    assert lim.amplitude is not None and lim.first_unstable is not None
    assert 0 < lim.amplitude < lim.first_unstable <= lim.upper
    assert lim.first_unstable - lim.amplitude <= 0.02 * lim.amplitude * (1 + 1e-12)
    assert _stable(l75, lim.kind, lim.axis, lim.amplitude)
    assert not _stable(l75, lim.kind, lim.axis, lim.first_unstable)


def test_step_limit_is_inside_the_gap(l75, step_limit):
    lim = step_limit[0]
    assert (lim.kind, lim.axis, lim.unit) == ("step", "xc", "m")
    # default upper end (docstring: the clearance for displacements): just inside the
    # 0.575 mm clearance, where a step to the clearance itself would touch down at once
    h = l75.bearing.clearance
    assert h * (1 - 1e-5) < lim.upper < h
    # and well above the paper's 0.1 mm, which this model handles comfortably
    assert lim.amplitude > 1e-4
    assert _stable(l75, "step", "xc", 0.5 * lim.amplitude)


def test_impulse_limit_units_and_default_range(l75, impulse_limit):
    lim = impulse_limit
    assert (lim.kind, lim.axis, lim.unit) == ("impulse", "yc", "m/s")
    # default upper end: the speed that crosses the clearance in 1 ms
    assert lim.upper == pytest.approx(l75.bearing.clearance / 1e-3, rel=1e-12)


def test_progress_reports_a_shrinking_bracket(step_limit):
    lim, rounds = step_limit
    assert rounds, "no progress reported"
    assert [r[0] for r in rounds] == list(range(1, len(rounds) + 1))
    widths = [hi - lo for _, lo, hi in rounds]
    assert all(w > 0 for w in widths)
    assert all(b < a for a, b in zip(widths, widths[1:]))
    assert rounds[-1][1:] == (lim.amplitude, lim.first_unstable)
    assert lim.cases == 8 * (len(rounds) + 1)


def test_everything_stable_in_the_range(l75):
    lim = stability_limit(l75, Scenario("step", "xc"), upper=2e-5, points=4, duration=DURATION)
    assert lim.amplitude == pytest.approx(2e-5, rel=1e-12)
    assert lim.first_unstable is None
    assert lim.cases == 4


def test_nothing_stable_with_the_printed_torque_sign(l75):
    config = l75.replace(model={"variant": "paper_torque_sign"})
    lim = stability_limit(config, Scenario("step", "theta"), lower=1e-6, upper=1e-4, points=4,
                          duration=0.2)
    assert lim.amplitude is None
    assert lim.first_unstable == pytest.approx(1e-6, rel=1e-12)


def test_to_dict(step_limit):
    lim = step_limit[0]
    d = lim.to_dict()
    assert d["amplitude"] == lim.amplitude and d["first_unstable"] == lim.first_unstable
    assert set(d) == {"kind", "axis", "amplitude", "first_unstable", "upper", "unit", "cases"}


def _one_line(info):
    msg = str(info.value)
    assert msg and "\n" not in msg
    return msg


def test_unbalance_has_no_amplitude(l75):
    with pytest.raises(ScenarioError) as info:
        stability_limit(l75, "fig11_unbalance")
    assert "unbalance" in _one_line(info)


@pytest.mark.parametrize("rel_tol", [0.0, 1.0, -0.1, 2.0])
def test_bad_rel_tol(l75, rel_tol):
    with pytest.raises(ScenarioError) as info:
        stability_limit(l75, "fig9_step", rel_tol=rel_tol)
    assert "rel_tol" in _one_line(info)


@pytest.mark.parametrize("lower, upper", [(1e-4, 1e-5), (1e-5, 1e-5), (0.0, 1e-4),
                                          (-1e-5, 1e-4)])
def test_bad_range(l75, lower, upper):
    with pytest.raises(ScenarioError) as info:
        stability_limit(l75, "fig9_step", lower=lower, upper=upper)
    assert "range" in _one_line(info)


def test_unknown_scenario_name(l75):
    with pytest.raises(ScenarioError):
        stability_limit(l75, "fig13")


# --- flexible rotors: the bearings sit where the shaft puts them ------------------------------

@pytest.mark.parametrize("name", sorted(FLEXIBLE))
def test_the_tilt_lever_is_the_farther_bearings(name):
    cfg = load_config(FLEXIBLE[name])
    a, b, _, _ = cfg.levers
    lever = tilt_lever(cfg)
    assert lever == max(abs(a), abs(b))
    # not half the span: the farther bearing is further from the centre of mass
    assert lever > 0.5 * cfg.rotor.bearing_span * (1 + 1e-5)
    # a tilt just inside the clearance at that bearing is accepted, one that reaches it
    # (the half span's lever, the search's former bracket) is refused
    c = cfg.bearing.clearance
    pack_run(cfg, Scenario("step", "theta", c / lever * (1 - BRACKET_INSET)))
    with pytest.raises(ScenarioError, match="smaller than the clearance"):
        pack_run(cfg, Scenario("step", "theta",
                               c / (0.5 * cfg.rotor.bearing_span) * (1 - BRACKET_INSET)))


@pytest.fixture(scope="module")
def flexible_tilt_limit():
    cfg = load_config(FLEXIBLE["l75_flexible"])
    return cfg, stability_limit(cfg, "fig10_step", rel_tol=0.05, points=4, duration=DURATION)


def test_tilt_search_on_a_flexible_rotor_brackets_inside_the_clearance(flexible_tilt_limit):
    cfg, lim = flexible_tilt_limit
    lever = tilt_lever(cfg)
    assert (lim.kind, lim.axis, lim.unit) == ("step", "theta", "rad")
    assert lim.upper == pytest.approx(cfg.bearing.clearance / lever * (1 - BRACKET_INSET),
                                      rel=1e-12)
    assert lim.upper * lever < cfg.bearing.clearance
    # a limit inside the range, and it holds run by run
    assert lim.amplitude is not None and lim.first_unstable is not None
    assert 0 < lim.amplitude < lim.first_unstable <= lim.upper
    assert lim.first_unstable - lim.amplitude <= 0.05 * lim.amplitude * (1 + 1e-12)
    assert _stable(cfg, "step", "theta", lim.amplitude)
    assert not _stable(cfg, "step", "theta", lim.first_unstable)
