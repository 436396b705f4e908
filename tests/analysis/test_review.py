"""The design review that opens the report: each verdict's value is the number of the
analysis it comes from, the limits come from ``[review]``, and the page a person reads
(one self-contained HTML file, the verdicts first)."""

from __future__ import annotations

import base64
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from ambrotor import (
    BUILTIN_SCENARIOS,
    ConfigError,
    Scenario,
    campbell,
    max_static_load,
    pack_run,
    parse_config,
    review,
    runup,
    sensitivity,
    simulate,
    stability_limit,
)
from ambrotor.report import ReportData
from ambrotor.report.render import render_html

L75_FLEXIBLE_FILE = (Path(__file__).resolve().parents[2] / "examples" / "l75_flexible"
                     / "l75_flexible.toml")

CRITERIA = ("stability", "sensitivity", "unbalance_response", "load_capacity", "sudden_load",
            "peak_voltage", "peak_current", "stable_step", "stable_impulse")
CASES = ("fig9_step", "fig9_impulse", "fig10_step", "fig10_impulse", "fig11_unbalance")


@pytest.fixture(scope="module")
def l75_results(l75_report):
    return json.loads((l75_report["dir"] / "results.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def l75_html(l75_report):
    return (l75_report["dir"] / "report.html").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def inputs(l75):
    """Every analysis the review judges, computed here independently of the report."""
    return {
        "campbell": campbell(l75),
        "sensitivity": [sensitivity(l75), sensitivity(l75, speed_rpm=0.0)],
        "runup": runup(l75),
        "capacity": max_static_load(l75),
        "sudden": simulate(l75, BUILTIN_SCENARIOS["fig11_unbalance"].with_(start="rest")),
        "runs": {n: simulate(l75, n) for n in CASES},
        "limits": {n: stability_limit(l75, BUILTIN_SCENARIOS[n])
                   for n in ("fig9_step", "fig9_impulse")},
    }


def _by_key(entries):
    return {e["key"]: e for e in entries}


# --- results.json ---------------------------------------------------------------------------

def test_results_carry_the_review_with_the_documented_keys(l75_results):
    rv = l75_results["review"]
    assert [e["key"] for e in rv] == list(CRITERIA)
    for e in rv:
        assert {"criterion", "value", "limit", "unit", "passed"} <= set(e), e
        assert isinstance(e["criterion"], str) and e["criterion"].strip()
        assert isinstance(e["passed"], bool)
        assert e["value"] is None or isinstance(e["value"], float)
        assert isinstance(e["unit"], str)
    assert l75_results["review_passed"] == all(e["passed"] for e in rv)


def test_each_value_is_the_number_of_its_analysis(l75, l75_results, inputs):
    rv = _by_key(l75_results["review"])
    # stability: the largest real part over the Campbell range
    assert rv["stability"]["value"] == pytest.approx(
        float(inputs["campbell"].max_real_part.max()), rel=1e-9)
    assert rv["stability"]["limit"] == 0.0
    assert rv["stability"]["passed"] == (inputs["campbell"].max_real_part.max() < 0)
    # ISO 14839-3: the worst peak at speed and at standstill, zone B/C boundary
    peaks = [p for r in inputs["sensitivity"] for p in r.peak.values()]
    assert rv["sensitivity"]["value"] == pytest.approx(max(peaks), rel=1e-9)
    assert rv["sensitivity"]["limit"] == 4.0
    # ISO 14839-2: the largest run-up orbit against 0.4 C_min (zone B), in µm
    assert rv["unbalance_response"]["value"] == pytest.approx(1e6 * inputs["runup"].peak[0],
                                                              rel=1e-9)
    assert rv["unbalance_response"]["limit"] == pytest.approx(0.4e6 * l75.bearing.clearance)
    assert rv["unbalance_response"]["unit"] == "µm"
    # load capacity against the operating load
    assert rv["load_capacity"]["value"] == pytest.approx(
        inputs["capacity"].max_static_load, rel=1e-9)
    assert rv["load_capacity"]["limit"] == pytest.approx(math.hypot(*l75.load.operating))
    assert rv["load_capacity"]["passed"] == (
        inputs["capacity"].max_static_load >= math.hypot(*l75.load.operating))
    # the sudden load: touchdown (no value: the table says "touchdown") or the largest
    # bearing displacement in µm
    sud = inputs["sudden"]
    assert rv["sudden_load"]["passed"] == (sud.indices.touchdown_time is None
                                           and sud.indices.stable)
    if sud.indices.touchdown_time is not None:
        assert rv["sudden_load"]["value"] is None
        assert rv["sudden_load"]["value_text"] == "touchdown"
    else:
        assert rv["sudden_load"]["value"] == pytest.approx(
            1e6 * np.max(np.abs(sud.displacements)), rel=1e-9)
    assert rv["sudden_load"]["limit"] == pytest.approx(1e6 * l75.bearing.clearance)
    # amplifier: coil voltage R I0 + |u| and current I0 + |i| of the paper's cases
    b = l75.bearing
    v = max(b.resistance * b.bias_current + np.max(np.abs(r.voltages))
            for r in inputs["runs"].values())
    i = max(b.bias_current + r.indices.peak_current for r in inputs["runs"].values())
    assert rv["peak_voltage"]["value"] == pytest.approx(v, rel=1e-9)
    assert rv["peak_current"]["value"] == pytest.approx(i, rel=1e-9)
    assert (rv["peak_voltage"]["limit"], rv["peak_current"]["limit"]) == (20.0, 5.0)
    assert rv["peak_voltage"]["passed"] == (v <= 20.0)
    # largest stable step (µm) and impulse (mm/s) against the paper's 0.1 mm and 0.02 m/s
    step, imp = inputs["limits"]["fig9_step"], inputs["limits"]["fig9_impulse"]
    assert rv["stable_step"]["value"] == pytest.approx(1e6 * step.amplitude, rel=1e-9)
    assert rv["stable_step"]["limit"] == pytest.approx(100.0)
    assert rv["stable_impulse"]["value"] == pytest.approx(1e3 * imp.amplitude, rel=1e-9)
    assert rv["stable_impulse"]["limit"] == pytest.approx(20.0)
    assert rv["stable_step"]["passed"] == (step.amplitude >= 1e-4 * (1 - 1e-9))


def test_review_of_the_analyses_equals_the_report(l75, l75_results, inputs):
    """The same review computed from the independently computed analyses."""
    ours = review(l75, **inputs).to_list()
    theirs = l75_results["review"]
    assert [e["key"] for e in ours] == [e["key"] for e in theirs]
    for a, b in zip(ours, theirs):
        assert a["passed"] == b["passed"], a["key"]
        assert (a["value"] is None) == (b["value"] is None)
        if a["value"] is not None:
            assert a["value"] == pytest.approx(b["value"], rel=1e-9), a["key"]
        assert a["limit"] == pytest.approx(b["limit"], rel=1e-12), a["key"]


# --- configured limits ------------------------------------------------------------------------

@pytest.mark.parametrize("key, change", [
    ("stability", {"max_real_part": -1e4}),
    ("stable_impulse", {"impulse_amplitude": 0.05}),
    ("load_capacity", {"load_margin": 10.0}),
    ("stable_step", {"step_amplitude": 5e-4}),
    ("peak_current", {"current_limit": 0.1}),
])
def test_a_tighter_limit_fails_and_the_summary_says_so(l75, l75_report, l75_results, inputs,
                                                       key, change):
    tight = l75.replace(review=change)
    before = review(l75, **inputs)
    after = review(tight, **inputs)
    assert after[key].value == before[key].value
    assert not after[key].passed
    assert not after.passed and key in [c.key for c in after.failed]
    # every other verdict is unchanged
    for a, b in zip(before.criteria, after.criteria):
        if a.key != key:
            assert a.passed == b.passed, a.key
    # the page's verdict paragraph names the failed criterion
    images = {p.stem: p.read_bytes() for p in l75_report["dir"].glob("*.png")}
    page = render_html(tight, ReportData(results={**l75_results, "review": after.to_list()},
                                         images=images))
    summary = re.search(r'<p class="overall (pass|fail)">(.*?)</p>', page, re.S)
    assert summary.group(1) == "fail"
    assert "FAIL" in summary.group(2)
    assert after[key].criterion.replace("'", "&#39;") in summary.group(2)
    row = re.search(rf'<tr class="(\w+)" id="criterion-{key}">', page)
    assert row.group(1) == "fail"


def test_the_limits_default_and_come_from_the_amplifier(l75, inputs):
    amp = l75.replace(amplifier={"voltage_limit": 50.0, "current_limit": 2.0})
    rv = review(amp, **inputs)
    assert (rv["peak_voltage"].limit, rv["peak_current"].limit) == (50.0, 2.0)
    explicit = amp.replace(review={"voltage_limit": 100.0})
    assert review(explicit, **inputs)["peak_voltage"].limit == 100.0
    strict = review(l75.replace(review={"sensitivity_zone": "A", "displacement_zone": "A"}),
                    **inputs)
    assert strict["sensitivity"].limit == 3.0
    assert strict["unbalance_response"].limit == pytest.approx(0.3e6 * l75.bearing.clearance)
    looser = l75.replace(review={"displacement_zone": "C"})
    assert review(looser, **inputs)["unbalance_response"].limit == pytest.approx(
        0.5e6 * l75.bearing.clearance)


def test_a_sudden_load_that_touches_down_says_so_instead_of_a_clamped_number(l75, inputs):
    sud = inputs["sudden"]
    assert sud.indices.touchdown_time is not None  # the paper's 10 N from rest lands
    c = review(l75, **inputs)["sudden_load"]
    assert not c.passed
    assert c.value is None and c.value_text == "touchdown"
    assert c.limit == pytest.approx(1e6 * l75.bearing.clearance)
    assert (f"touchdown at {1e3 * sud.indices.touchdown_time:.3g} ms on "
            f"{sud.indices.touchdown_axis}") in c.detail
    assert c.to_dict()["value"] is None and c.to_dict()["value_text"] == "touchdown"
    # half the load is held: the value is the largest bearing displacement, in µm
    light = l75.replace(load={"operating": [5.0, 0.0]})
    held = simulate(light, BUILTIN_SCENARIOS["fig11_unbalance"].with_(start="rest"))
    assert held.indices.touchdown_time is None and held.indices.stable
    c = review(light, **{**inputs, "sudden": held})["sudden_load"]
    peak = float(np.max(np.abs(held.displacements)))
    assert c.passed and c.value_text == ""
    assert c.value == pytest.approx(1e6 * peak, rel=1e-12)
    assert 0 < c.value < c.limit
    assert f"{100 * peak / l75.bearing.clearance:.0f} % of the clearance" in c.detail


@pytest.mark.parametrize("change, max_speed, source", [
    ({}, 24000.0, "review.max_speed_rpm"),                        # the preset's key
    ({"review": {"max_speed_rpm": 30000.0}}, 30000.0, "review.max_speed_rpm"),
    ({"review": {"max_speed_rpm": None}}, 20000.0, "rotor.speed_rpm"),   # the default
    # a key below the configured speed: the review still covers the configured speed
    ({"review": {"max_speed_rpm": 10000.0}}, 20000.0, "rotor.speed_rpm"),
    ({"review": {"max_speed_rpm": None}, "rotor": {"speed_rpm": 5000.0}}, 5000.0,
     "rotor.speed_rpm"),
    ({"review": {"max_speed_rpm": None}, "rotor": {"speed_rpm": 0.0}}, 24000.0, "standstill"),
])
def test_the_speed_range_of_the_review_follows_its_key(l75, inputs, change, max_speed, source):
    cfg = l75.replace(**change)
    assert cfg.max_speed_rpm == max_speed
    top = 1.2 * max_speed
    cb = campbell(cfg, points=3)  # the default range: the configuration's
    assert cb.max_speed_rpm == max_speed
    assert cb.speed_rpm[0] == 0.0 and cb.speed_rpm[-1] == pytest.approx(top, rel=1e-12)
    c = review(cfg, **{**inputs, "campbell": cb})["stability"]
    assert c.criterion.startswith(f"stability from 0 to {top:.0f} rpm")
    assert f"1.2 x the maximum speed of {max_speed:.0f} rpm" in c.basis
    assert source in c.basis
    assert c.value == pytest.approx(float(np.max(cb.max_real_part)), rel=1e-12)
    # the unbalance run-up covers the same range
    ru = runup(cfg, points=2, duration=0.05)
    assert ru.speed_rpm[-1] == pytest.approx(top, rel=1e-12)


@pytest.mark.parametrize("values, start", [
    ({"max_speed_rpm": 0.0}, "review.max_speed_rpm = 0.0"),
    ({"sensitivity_zone": "E"}, "review.sensitivity_zone = 'E'"),
    ({"displacement_zone": 2}, "review.displacement_zone = 2"),
    ({"step_amplitude": -1e-4}, "review.step_amplitude = -0.0001"),
    ({"load_margin": "10 %"}, "review.load_margin = '10 %'"),
    ({"voltage_limit": 0.0}, "review.voltage_limit = 0.0"),
    ({"clearence": 1.0}, "review.clearence: unknown key"),
])
def test_a_bad_review_value_is_one_line_naming_the_key(preset_data, values, start):
    data = {**preset_data, "review": values}
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    msg = str(err.value)
    assert msg.startswith(start), msg
    assert "\n" not in msg


def test_a_review_section_is_read_from_toml(tmp_path, preset_data):
    from ambrotor import dump_config, load_config

    cfg = parse_config({**preset_data, "review": {"sensitivity_zone": "A",
                                                   "required_load": 25.0}})
    path = tmp_path / "m.toml"
    path.write_text(dump_config(cfg), encoding="utf-8")
    back = load_config(path)
    assert back.review.sensitivity_zone == "A" and back.review.required_load == 25.0
    assert back.review.displacement_zone == "B"


# --- the page --------------------------------------------------------------------------------

def test_the_verdict_table_comes_first(l75_html):
    first_section = re.search(r"<section[^>]*>", l75_html).group(0)
    assert first_section == '<section id="review">'
    body = l75_html[l75_html.index("<body>"):]
    assert body.index('<table class="review">') < body.index('<section id="machine">')
    h2 = re.findall(r"<h2>(.*?)</h2>", body)
    assert h2[0] == "Design review"


def test_the_model_section_describes_the_rigid_rotor(l75_html):
    model = l75_html[l75_html.index('<section id="model">'):]
    model = model[:model.index("</section>")]
    assert "The rotor is rigid, with four degrees of freedom" in model
    assert "The rotor is flexible" not in model
    assert "<figcaption>Closed-loop poles of the full rotor (16 states)</figcaption>" in l75_html


def test_every_criterion_is_in_the_table_with_a_link_to_its_evidence(l75_html, l75_results):
    for e in l75_results["review"]:
        m = re.search(rf'<tr class="(pass|fail)" id="criterion-{e["key"]}">(.*?)</tr>',
                      l75_html, re.S)
        assert m, e["key"]
        assert m.group(1) == ("pass" if e["passed"] else "fail")
        anchor = re.search(r'href="#([\w-]+)"', m.group(2)).group(1)
        assert f'<section id="{anchor}">' in l75_html, anchor


def test_the_page_is_self_contained(l75_report, l75_html):
    out = l75_report["dir"]
    srcs = re.findall(r'<img[^>]*\bsrc="([^"]*)"', l75_html)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    pngs = {p.stem for p in out.glob("*.png")}
    inlined = dict(re.findall(r'data-figure="([\w-]+)"><img src="data:image/png;base64,'
                              r'([A-Za-z0-9+/=]+)"', l75_html))
    assert set(inlined) == pngs, "every figure written is inlined, and only those"
    for stem, b64 in inlined.items():
        assert base64.b64decode(b64) == (out / f"{stem}.png").read_bytes(), stem
    assert not re.search(r'<(link|script)[^>]*(href|src)=', l75_html)
    # print to PDF: page breaks before the sections, no navigation
    print_css = l75_html[l75_html.index("@media print"):l75_html.index("</style>")]
    assert "section{break-before:page}" in print_css and "nav,.noprint{display:none}" in print_css


def test_no_reference_to_files_the_reader_does_not_have(l75_html):
    for word in ("design.md", "../shared", "shared/", "corrections.md"):
        assert word not in l75_html, word


def test_the_configuration_is_an_appendix_not_the_first_screen(l75_html, l75):
    from ambrotor import dump_config

    body = l75_html[l75_html.index("<body>"):]
    assert "<pre>" not in body[:body.index('<section id="appendix">')]
    b64 = re.search(r'download="l75.toml" href="data:application/toml;base64,([^"]+)"',
                    body).group(1)
    assert base64.b64decode(b64).decode("utf-8") == dump_config(l75)


def test_columns_do_not_mix_units(l75_html):
    assert "(m or rad)" not in l75_html
    table = re.search(r'<section id="responses">.*?<table>(.*?)</table>', l75_html, re.S).group(1)
    heads = re.findall(r"<th[^>]*>(.*?)</th>", table)
    assert "peak displacement [&micro;m]" in heads and "peak tilt [mrad]" in heads
    rows = {re.search(r'href="#fig-(\w+)"', row).group(1):
            re.findall(r"<td[^>]*>(.*?)</td>", row)
            for row in re.findall(r"<tr><td><a.*?</tr>", table, re.S)}
    col = {h: k for k, h in enumerate(heads)}
    # no orbit for a step, no overshoot for an impulse, no tilt for a translation
    assert rows["fig9_step"][col["orbit amplitude [&micro;m]"]] == "–"
    assert rows["fig9_impulse"][col["overshoot [%]"]] == "–"
    assert rows["fig9_step"][col["peak tilt [mrad]"]] == "–"
    assert rows["fig10_step"][col["peak displacement [&micro;m]"]] == "–"
    assert rows["fig11_unbalance"][col["orbit amplitude [&micro;m]"]] != "–"


# --- the sampled controller as configured ------------------------------------------------

def _sampled_rates(config):
    """Growth rates (1/s) and frequencies (Hz) of the linearised sampled loop of
    ``config``'s [sampling] section, the eigenvalues of a delay at mu = 0 left out."""
    from ambrotor.model.linear import sampled_closed_loop

    p, _, _ = pack_run(config, Scenario("initial", amplitude=0.0))
    s = config.sampling
    eig = sampled_closed_loop(p, 1.0 / s.rate_hz, s.delay)
    return eig[np.isfinite(eig.real)]


def test_a_continuous_controller_has_no_sampled_criterion(l75, inputs):
    assert l75.sampling is None
    assert "sampled_stability" not in {c.key for c in review(l75, **inputs).criteria}


@pytest.mark.parametrize("rate, delay", [(10_000.0, False), (10_000.0, True), (1500.0, False),
                                         (1500.0, True)])
def test_a_sampled_controller_is_judged_as_built(l75, inputs, rate, delay):
    """The criterion is the largest growth rate of the discrete loop (not the continuous
    Campbell diagram's); at 1.5 kHz a one-sample computation delay destabilises the
    rigid l75, which the continuous loop and the loop without delay do not show."""
    cfg = l75.replace(sampling={"rate_hz": rate, "delay": delay})
    rv = review(cfg, **inputs)
    c = rv["sampled_stability"]
    eig = _sampled_rates(cfg)
    assert c.value == pytest.approx(float(np.max(eig.real)), rel=1e-12)
    assert c.limit == cfg.review.max_real_part and c.unit == "1/s"
    assert c.passed == (c.value < c.limit)
    assert c.passed == (not (rate == 1500.0 and delay))
    assert f"sampled at {rate:.0f} Hz" in c.basis
    assert ("computation delay" in c.basis) == delay
    assert rv.passed is False or c.passed


def test_the_sampled_loops_growth_is_what_the_nonlinear_sampled_run_shows(l75):
    """Known answer: the discrete linear loop with a delay at 1.5 kHz grows at ~173 1/s;
    the nonlinear sampled simulation of a 1 nm offset grows at that rate (envelopes of two
    10 ms windows, a sampled 232 Hz oscillation: 15 %), and without the delay decays."""
    cfg = l75.replace(sampling={"rate_hz": 1500.0, "delay": True})
    eig = _sampled_rates(cfg)
    sigma = float(np.max(eig.real))
    assert sigma > 100.0
    r = simulate(cfg, Scenario("initial", "xc", 1e-9), duration=0.06)
    x, t = np.abs(r.displacements), r.t

    def envelope(a, b):
        return x[(t >= a) & (t < b)].max()

    growth = math.log(envelope(0.04, 0.05) / envelope(0.02, 0.03)) / 0.02
    assert growth == pytest.approx(sigma, rel=0.15)
    assert not r.indices.stable
    calm = simulate(cfg.replace(sampling={"rate_hz": 1500.0, "delay": False}),
                    Scenario("initial", "xc", 1e-9), duration=0.06)
    assert calm.indices.stable


def test_sampled_loop_tends_to_the_continuous_one_as_the_period_shrinks(l75):
    from ambrotor.model.linear import closed_loop_matrix, sampled_closed_loop

    p, _, _ = pack_run(l75, Scenario("initial", amplitude=0.0))
    cont = np.max(np.linalg.eigvals(closed_loop_matrix(p)).real)
    for delay in (False, True):
        fine = sampled_closed_loop(p, 1e-6, delay)
        fine = fine[np.isfinite(fine.real)]
        assert np.max(fine.real) == pytest.approx(cont, rel=1e-3)
    # a delay adds one eigenvalue per held voltage
    n = len(np.linalg.eigvals(closed_loop_matrix(p)))
    assert len(sampled_closed_loop(p, 1e-4, False)) == n
    assert len(sampled_closed_loop(p, 1e-4, True)) == n + 4


def test_the_flexible_example_fails_the_sampled_criterion_at_10_khz_and_passes_at_20():
    """The L75-like flexible rotor's second bending mode is destabilised by the zero-order
    hold at 10 kHz (tests/examples/test_examples_flexible.py): the review says so once the
    [sampling] section states the controller as built."""
    from ambrotor import load_config
    from ambrotor.analysis.review import _sampled_stability

    flex = load_config(L75_FLEXIBLE_FILE)
    slow = flex.replace(sampling={"rate_hz": 10_000.0})
    c = _sampled_stability(slow, slow.review)
    assert not c.passed and c.value > 0
    assert c.value == pytest.approx(float(np.max(_sampled_rates(slow).real)), rel=1e-12)
    fast = flex.replace(sampling={"rate_hz": 20_000.0})
    assert _sampled_stability(fast, fast.review).passed
