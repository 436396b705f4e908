"""The response figure: a coordinate that stays at rounding level against the run's motion is
named, with its level, instead of plotted as noise."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

from ambrotor import Scenario, simulate
from ambrotor.model.layout import S_PH, S_TH, S_XC, S_YC
from ambrotor.sim.plots import (
    NEGLIGIBLE_FRACTION,
    ROUNDING_LEVEL,
    at_rounding_level,
    plot_response,
    rounding_threshold,
)

matplotlib.use("Agg", force=False)


@pytest.fixture(scope="module")
def runs(l75):
    return {n: simulate(l75, n) for n in ("fig9_step", "fig10_step", "fig10_impulse")}


def _panels(fig):
    """(translation axes, tilt axes, orbit axes) of :func:`plot_response`."""
    return fig.axes[0], fig.axes[1], fig.axes[3]


def _notes(ax) -> str:
    return " ".join([t.get_text() for t in ax.texts] + [ax.get_title(loc="left")])


def test_the_threshold_is_relative_to_the_largest_bearing_displacement(runs):
    r = runs["fig10_step"]
    largest = np.max(np.abs(r.displacements))
    assert rounding_threshold(r) == pytest.approx(NEGLIGIBLE_FRACTION * largest, rel=1e-12)
    # the tilt step's centre moves by a second-order coupling: above the absolute floor
    # (which would have plotted it), far below the motion it comes with
    xc = np.max(np.abs(r.states[:, S_XC]))
    assert ROUNDING_LEVEL < xc < NEGLIGIBLE_FRACTION * largest
    assert at_rounding_level(r, "xc") and at_rounding_level(r, "yc")
    assert not at_rounding_level(r, "theta") and not at_rounding_level(r, "phi")


def test_a_tilt_step_names_its_translations_instead_of_plotting_them(runs, l75):
    r = runs["fig10_step"]
    tr, tilt, orbit = _panels(plot_response(r))
    assert tr.get_lines() == [] and orbit.get_lines() == []
    level_um = 1e6 * NEGLIGIBLE_FRACTION * np.max(np.abs(r.displacements))
    for ax in (tr, orbit):
        text = _notes(ax).replace("\n", " ")
        assert "xc and yc stay at rounding level" in text
        assert f"< {level_um:.2g} µm" in text
        assert "of the largest bearing displacement" in text
    # theta and phi are plotted, in µrad
    lines = tilt.get_lines()
    assert [ln.get_label() for ln in lines] == ["theta", "phi"]
    np.testing.assert_allclose(lines[0].get_ydata(), 1e6 * r.states[:, S_TH], rtol=1e-12)
    np.testing.assert_allclose(lines[1].get_ydata(), 1e6 * r.states[:, S_PH], rtol=1e-12)


def test_a_small_but_real_coupling_stays_plotted(runs):
    """The tilt impulse's yc (tens of nm beside a 15 µm motion) is plotted; its xc is not."""
    r = runs["fig10_impulse"]
    largest = np.max(np.abs(r.displacements))
    yc = np.max(np.abs(r.states[:, S_YC]))
    assert yc > NEGLIGIBLE_FRACTION * largest  # (the premise of this test)
    tr, _, _ = _panels(plot_response(r))
    assert [ln.get_label() for ln in tr.get_lines()] == ["yc"]
    assert "xc stays at rounding level" in tr.get_title(loc="left")


def test_a_translation_step_names_its_tilts(runs, l75):
    r = runs["fig9_step"]
    _, tilt, orbit = _panels(plot_response(r))
    assert tilt.get_lines() == []
    # the level of a tilt: the threshold at the farther bearing, in µrad
    level_urad = 1e6 * rounding_threshold(r) / (0.5 * l75.rotor.bearing_span)
    text = _notes(tilt).replace("\n", " ")
    assert "theta and phi stay at rounding level" in text and f"< {level_urad:.2g} µrad" in text
    assert len(orbit.get_lines()) == 3  # the trajectory, its start and its end


def test_a_run_without_motion_uses_the_absolute_floor(l75):
    r = simulate(l75, Scenario("initial", "xc", 0.0), duration=0.02)
    # (round-off of the model's zero: 1e-21 m; the relative level would be smaller still)
    assert np.max(np.abs(r.displacements)) * NEGLIGIBLE_FRACTION < ROUNDING_LEVEL
    assert rounding_threshold(r) == ROUNDING_LEVEL
    tr, _, _ = _panels(plot_response(r))
    assert tr.get_lines() == []
    assert "the absolute floor" in _notes(tr)
