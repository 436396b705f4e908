"""The report of a flexible rotor (``examples/l75_flexible``): it is written, the verdicts
come first, and its flexible sections show the rotor, its free-free and closed-loop modes,
the Campbell diagram with the bending modes, and the rigid equivalent beside it.

One report is built for the module (``flexible_report`` in conftest.py: slow)."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import ambrotor as amb
from ambrotor.cases.packing import tilt_lever
from ambrotor.sim.poles import rotor_closed_loop_poles

pytestmark = pytest.mark.slow

CRITERIA = ("stability", "sensitivity", "unbalance_response", "load_capacity", "sudden_load",
            "peak_voltage", "peak_current", "stable_step", "stable_impulse")


@pytest.fixture(scope="module")
def built(flexible_report):
    out = flexible_report["dir"]
    assert flexible_report["status"] == 0, flexible_report["stderr"]
    return {"config": amb.load_config(flexible_report["config"]),
            "results": json.loads((out / "results.json").read_text(encoding="utf-8")),
            "html": (out / "report.html").read_text(encoding="utf-8"), "dir": out}


def _section(html: str, key: str) -> str:
    start = html.index(f'<section id="{key}">')
    return html[start:html.index("</section>", start)]


def test_the_report_is_written_with_the_flexible_figures(built):
    out = built["dir"]
    for stem in ("mode_shapes", "campbell", "sensitivity", "rotor_poles", "fig10_step"):
        assert (out / f"{stem}.png").stat().st_size > 1000, stem
        assert f'data-figure="{stem}"><img src="data:image/png;base64,' in built["html"], stem


def test_the_verdict_table_comes_first_with_every_criterion(built):
    html, rv = built["html"], built["results"]["review"]
    assert re.search(r"<section[^>]*>", html).group(0) == '<section id="review">'
    assert [e["key"] for e in rv] == list(CRITERIA)
    review = _section(html, "review")
    for e in rv:
        row = re.search(rf'<tr class="(pass|fail)" id="criterion-{e["key"]}">(.*?)</tr>',
                        review, re.S)
        assert row and row.group(1) == ("pass" if e["passed"] else "fail"), e["key"]
    assert built["results"]["review_passed"] == all(e["passed"] for e in rv)
    # the stability criterion covers 0 to 1.2 x the example's review.max_speed_rpm
    stab = rv[0]
    assert built["config"].review.max_speed_rpm == 24000
    assert stab["criterion"].startswith("stability from 0 to 28800 rpm")
    assert stab["value"] == pytest.approx(max(built["results"]["campbell"]["max_real_part"]),
                                          rel=1e-12)
    # the 10 N applied at rest lands on the backup bearing: said, not clamped to 575 µm
    sudden = rv[CRITERIA.index("sudden_load")]
    assert sudden["value"] is None and sudden["value_text"] == "touchdown"
    cell = re.search(r'id="criterion-sudden_load">.*?<td class="num">(.*?)</td>', review, re.S)
    assert cell.group(1) == "touchdown"
    assert "575 &lt; 575" not in review and "touchdown at" in sudden["detail"]


def test_the_model_section_describes_the_flexible_rotor(built):
    cfg = built["config"]
    model = _section(built["html"], "model")
    assert "The rotor is rigid" not in model
    assert "The rotor is flexible: a Timoshenko finite-element shaft (23 elements" in model
    assert "572.6 mm long, with 2 rigid disks" in model
    assert f"lowest\n{cfg.shaft.modes} free-free bending modes per plane" in model
    n_states = 16 + 4 * cfg.shaft.modes
    assert f"has {n_states} states" in model
    assert len(built["results"]["rotor_poles"]["consistent"]) == n_states
    assert (f"<figcaption>Closed-loop poles of the full rotor ({n_states} states)</figcaption>"
            in built["html"])


def test_free_free_and_closed_loop_modes(built):
    cfg, f = built["config"], built["results"]["flexible"]
    ff = f["free_free_hz"]
    assert len(ff) == cfg.shaft.modes and ff == sorted(ff)
    assert ff == pytest.approx(amb.modes(cfg).free_free_hz, rel=1e-9)
    # the first bending mode above the 20 000 rpm running speed (333 Hz), as designed
    assert f["running_speed_hz"] == pytest.approx(20000 / 60)
    assert f["first_bending_over_running_speed"] == pytest.approx(ff[0] / (20000 / 60))
    assert 1.5 < f["first_bending_over_running_speed"] < 2.5
    # closed loop at the running speed: each bending mode as a forward and a backward whirl,
    # near its free-free frequency (the bearings are soft beside the shaft), damped
    bm = f["bending_modes"]
    assert sorted(b["whirl"] for b in bm) == (["backward"] * cfg.shaft.modes
                                              + ["forward"] * cfg.shaft.modes)
    for b in bm:
        nearest = min(ff, key=lambda x: abs(x - b["frequency_hz"]))
        assert abs(b["frequency_hz"] - nearest) < 0.1 * nearest, b
        assert b["damping_ratio"] > 0
    section = _section(built["html"], "flexible")
    rows = re.findall(r"<tr><td>\d+</td><td>(forward|backward)</td>", section)
    assert len(rows) == len(bm)
    assert ", ".join(f"{v:.1f}" for v in ff) in section
    # the rotor outline and mode shapes figure is in this section
    assert 'data-figure="mode_shapes"' in section


def test_the_campbell_diagram_holds_the_bending_modes(built):
    cfg, c = built["config"], built["results"]["campbell"]
    assert c["max_speed_rpm"] == 24000 and c["speed_rpm"][-1] == pytest.approx(28800)
    assert c["table_speeds_rpm"] == [0.0, 20000.0, 28800.0]
    bending = [row for row in c["table"] if row["mode"].startswith("bending")]
    assert len(bending) == 2 * cfg.shaft.modes
    ff = built["results"]["flexible"]["free_free_hz"]
    for row in bending:
        f0 = row["0"]["frequency_hz"]
        assert min(abs(f0 - x) / x for x in ff) < 0.03, row["mode"]
        # the spin splits each pair: forward whirl rises with speed, backward falls
        f20 = row["20000"]["frequency_hz"]
        assert (f20 > f0) == (row["20000"]["whirl"] == "forward"), row["mode"]
    assert "bending" in _section(built["html"], "campbell")


def test_the_rigid_equivalent_is_beside_it(built, l75):
    f = built["results"]["flexible"]
    # the example's rigid-body values match the l75 preset's to 0.5 %: so does its rigid
    # equivalent's least-damped pole at the running speed
    rigid_l75 = float(np.max(rotor_closed_loop_poles(l75)["running"].real))
    assert f["rigid_equivalent_max_real_part"] == pytest.approx(rigid_l75, rel=0.01)
    flex, rigid = f["max_real_part"], f["rigid_equivalent_max_real_part"]
    assert f["rigid_assumption_adequate"] == (flex < 0 and abs(flex - rigid)
                                              <= 0.05 * abs(rigid))
    section = _section(built["html"], "flexible")
    assert ("The rigid-rotor assumption would have been adequate here"
            if f["rigid_assumption_adequate"] else
            "The rigid-rotor assumption would NOT have been adequate here") in section
    assert f"{rigid:.2f}" in section and f"{flex:.2f}" in section


def test_the_stability_limits_bracket_inside_the_clearance_and_the_sensitivity(built):
    cfg = built["config"]
    lim = built["results"]["stability_limits"]["fig10_step"]
    lever = tilt_lever(cfg)
    assert lim["upper"] * lever < cfg.bearing.clearance
    assert lim["upper"] * lever == pytest.approx(cfg.bearing.clearance, rel=1e-5)
    assert lim["amplitude"] is not None and lim["amplitude"] < lim["first_unstable"]
    # the sensitivity peaks are there, at speed and at rest, one per bearing axis; the
    # review's is the worst of them
    sens = built["results"]["sensitivity"]
    peaks = [sens[where]["axes"][ax]["peak"] for where in ("operating", "standstill")
             for ax in ("xA", "xB", "yA", "yB")]
    assert all(math.isfinite(p) and p > 1.0 for p in peaks), peaks
    rv = {e["key"]: e for e in built["results"]["review"]}
    assert rv["sensitivity"]["value"] == pytest.approx(max(peaks), rel=1e-12)
