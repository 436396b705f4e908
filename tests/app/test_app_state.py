"""The live design page's configuration and analyses, without a browser (``ambrotor.app``'s
state and compute modules; the browser tests are in tests/browser)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import assert_review_rows

import ambrotor as amb
from ambrotor.app import compute, state
from ambrotor.app.worker import Worker


@pytest.fixture(scope="module")
def l75():
    return amb.load_preset("l75")


def test_values_round_trip_to_the_same_configuration(l75):
    values = state.values_from_config(l75)
    assert values.gains == tuple(l75.control.gains)
    assert values.speed_rpm == 20000 and values.eccentricity_um == pytest.approx(2.0)
    assert amb.dump_config(state.build(l75, values)) == amb.dump_config(l75)


@pytest.mark.parametrize("gap, message", [
    (-1.0, "bearing.gap = -1.0: input should be greater than 0"),
    ("nan", "bearing.gap = nan: input should be a finite number"),
    ("abc", "bearing.gap = 'abc': input should be a valid number"),
])
def test_a_bad_value_gives_the_cli_line(l75, tmp_path, gap, message):
    values = state.values_from_config(l75).with_(gap=gap)
    with pytest.raises(amb.ConfigError) as err:
        state.build(l75, values)
    assert state.error_line(err.value) == f"ambrotor: error: {message}"


def test_spec_amplifier_and_sampling_keys(l75):
    values = state.values_from_config(l75).with_(use_gains=False, overshoot=0.2,
                                                 settling_time=0.05, amplifier=True,
                                                 voltage_limit=30.0, sampled=True,
                                                 rate_hz=2e4)
    config = state.build(l75, values)
    assert config.control.gains is None
    assert config.control.overshoot == 0.2 and config.control.settling_time == 0.05
    assert config.amplifier.voltage_limit == 30.0
    assert config.sampling.rate_hz == 2e4
    back = state.build(l75, values.with_(amplifier=False, sampled=False, use_gains=True))
    assert back.amplifier is None and back.sampling is None


def test_response_indices_are_simulate_s(l75):
    values = state.values_from_config(l75)
    out = compute.response(l75, state.scenario(values))
    assert out["indices"] == amb.simulate(l75, "fig9_step").indices.to_dict()
    assert out["kind"] == "step" and "orbit_amplitude" not in out["shown"]
    assert out["shown"] == amb.Indices.names_for("step")
    assert max(out["displacement_um"]["xA"]) == pytest.approx(
        out["indices"]["peak_displacement"] * 1e6, rel=1e-3)
    assert out["poles"].real.max() < 0


def assert_same_review(rows, expected):
    """The page's review rows are ``expected`` (``ambrotor.review(...).to_list()``):
    :func:`conftest.assert_review_rows`, and the same criterion texts and units."""
    assert_review_rows(rows, expected)
    for r, e in zip(rows, expected):
        assert (r["criterion"], r["unit"]) == (e["criterion"], e["unit"])


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.close()


def test_the_page_s_review_is_the_report_s(l75, worker):
    # as the page asks for it: the panes first, then the review judging their results
    panes = worker.call("panes", l75)
    rows = worker.call("review", l75)
    expected = amb.review(l75).to_list()  # what `ambrotor report` computes (defaults)
    assert len(expected) == 9
    assert_same_review(rows, expected)
    # the paper's machine fails the sudden load (touchdown) and the bench's 20 V
    assert {r["key"] for r in rows if not r["passed"]} == {"sudden_load", "peak_voltage"}
    # the Campbell diagram shown is the one the review judges: 121 speeds and more
    cb = amb.campbell(l75)
    assert len(panes["campbell"]["speed_rpm"]) == len(cb.speed_rpm) >= 121
    assert panes["campbell"]["speed_rpm"][-1] == pytest.approx(1.2 * 24000)
    worst = max(float(np.max(f)) for f in panes["campbell"]["frequency_hz"].values())
    assert worst == pytest.approx(float(np.nanmax(cb.frequency_hz)), rel=1e-9)


def test_a_review_without_the_panes_first_is_the_same(l75, worker):
    config = l75.replace(rotor={"speed_rpm": 15000})
    worker.call("panes", l75)  # another configuration's panes: not reused
    assert_same_review(worker.call("review", config), amb.review(config).to_list())


def test_a_change_that_flips_a_verdict_flips_it_in_the_rows(l75):
    values = state.values_from_config(l75)
    before = {r["key"]: r for r in compute.review_rows(l75)}
    config = state.build(l75, values.with_(amplifier=True))  # the bench's 20 V amplifier
    after = {r["key"]: r for r in compute.review_rows(config)}
    assert before["peak_voltage"]["value"] == pytest.approx(64.7, rel=1e-3)
    assert not before["peak_voltage"]["passed"]
    assert after["peak_voltage"]["value"] <= 20.0 + 1e-9 and after["peak_voltage"]["passed"]
    assert_same_review(list(after.values()), amb.review(config).to_list())


def test_the_worker_refuses_an_unknown_analysis(l75, worker):
    with pytest.raises(amb.AmbrotorError, match="unknown analysis 'campbell_data'"):
        worker.call("campbell_data", l75)
    assert worker.call("review", l75)[0]["key"] == "stability"  # and goes on


def test_import_ambrotor_does_not_load_the_app():
    code = ("import sys, ambrotor, ambrotor.cli; ambrotor.cli.build_parser(); "
            "print('panel' in sys.modules, 'ambrotor.app' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]
