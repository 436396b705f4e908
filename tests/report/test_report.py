"""The design-review report through ``ambrotor report --out DIR``: files, results.json
(claims and errata), and atomicity when something fails."""

from __future__ import annotations

import html
import json
import math
import os
import re

import numpy as np
import pytest
from matplotlib.figure import Figure

from ambrotor import ScenarioError
from ambrotor.model.magnet import magnet_constants
from ambrotor.report import writer as report

FIGURES = ("pz_open_loop", "pz_closed_loop", "rotor_poles", "fig9_step", "fig9_impulse",
           "fig10_step", "fig10_impulse", "fig11_unbalance", "torque_sign_theta",
           "torque_sign_phi", "bearing_models", "fig11_sudden_load")
ERRATA = ("2.1", "2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9", "2.10")


@pytest.fixture(scope="module", params=["l75", "big"])
def built(request, l75_report, big_report, l75, big_config):
    rep = l75_report if request.param == "l75" else big_report
    config = l75 if request.param == "l75" else big_config
    results = json.loads((rep["dir"] / "results.json").read_text(encoding="utf-8"))
    return {**rep, "config": config, "results": results, "which": request.param}


def _claim(results, start):
    found = [c for c in results["claims"] if c["claim"].startswith(start)]
    assert len(found) == 1, start
    return found[0]


# --- files ----------------------------------------------------------------------------------

def test_report_command_succeeds(built):
    assert built["status"] == 0, built["stderr"]
    assert built["stdout"].strip() == f"report written to {built['dir'] / 'report.html'}"
    assert "error" not in built["stderr"] and "Traceback" not in built["stderr"]


def test_report_writes_html_json_and_every_figure(built):
    out = built["dir"]
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "results.json"} <= names
    png = {n[:-4] for n in names if n.endswith(".png")}
    svg = {n[:-4] for n in names if n.endswith(".svg")}
    assert png == svg, "every figure in both formats"
    assert set(FIGURES) <= png
    assert names == {"report.html", "results.json"} | {f"{s}.png" for s in png} | {
        f"{s}.svg" for s in svg}, "nothing but the page, the numbers and the figures"
    html_text = (out / "report.html").read_text(encoding="utf-8")
    inlined = set(re.findall(r'data-figure="([^"/]+)"><img src="data:image/png;base64,',
                             html_text))
    assert inlined == png, "the page shows (inlined) every figure written, and only those"
    assert not re.search(r'<img[^>]*src="(?!data:)', html_text), "no image file referenced"
    for stem in png:
        png = (out / f"{stem}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n", stem
        assert len(png) > 5000, stem
        svg = (out / f"{stem}.svg").read_text(encoding="utf-8")
        assert "<svg" in svg and svg.rstrip().endswith("</svg>"), stem
    # nothing left behind beside the folder (the temporary build folder is gone)
    assert [p.name for p in out.parent.iterdir()] == [out.name]


def test_html_shows_the_figures_and_the_verdicts(built):
    text = (built["dir"] / "report.html").read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert f"ambrotor report: {built['config'].name}" in text
    for stem in FIGURES:
        assert f'data-figure="{stem}"><img src="data:image/png;base64,' in text, stem
        assert f'href="{stem}.svg"' in text, stem
    assert 'class="agrees"' in text or 'class="differs"' in text
    page = html.unescape(text)  # what the reader sees (escaping differs between tools)
    for claim in built["results"]["claims"]:
        assert claim["claim"] in page


# --- results.json ---------------------------------------------------------------------------

def test_results_record_the_configuration_and_constants(built):
    r, config = built["results"], built["config"]
    assert r["config"] == json.loads(json.dumps(config.model_dump()))
    c = magnet_constants(config.bearing)
    for key in ("K0", "L0", "kx", "ki"):
        assert r["constants"][key] == pytest.approx(getattr(c, key), rel=1e-12)


def test_every_claim_has_a_verdict_and_a_reason(built):
    claims = built["results"]["claims"]
    assert len(claims) >= 8
    for c in claims:
        assert set(c) >= {"claim", "paper", "ours", "verdict", "reason"}
        assert c["verdict"] in ("agrees", "differs"), c
        for key in ("claim", "paper", "ours", "reason"):
            assert isinstance(c[key], str) and c[key].strip(), (key, c)
    assert len({c["claim"] for c in claims}) == len(claims)


def test_errata_cover_design_md_section_2(built):
    errata = built["results"]["errata"]
    assert [e["item"].split()[0] for e in errata] == list(ERRATA)
    text = (built["dir"] / "report.html").read_text(encoding="utf-8")
    for e in errata:
        assert isinstance(e["effect"], str) and e["effect"].strip(), e
        # explained in the report's own words
        assert isinstance(e["correction"], str) and len(e["correction"]) > 60, e
        assert e["correction"] in html.unescape(text)


def test_verdicts_follow_the_numbers(built):
    """Each verdict is consistent with the indices reported beside it."""
    r = built["results"]
    runs = r["runs"]
    peak = max(runs[n]["peak_current"] for n in ("fig9_step", "fig9_impulse", "fig10_step",
                                                  "fig10_impulse"))
    assert _claim(r, "peak current of the Fig. 9-10")["verdict"] == (
        "agrees" if peak <= 0.3 else "differs")
    consistent_stable = runs["fig10_step"]["stable"] and runs["fig10_impulse"]["stable"]
    assert _claim(r, "tilt motion unstable")["verdict"] == (
        "differs" if consistent_stable else "agrees")
    assert _claim(r, "stable under the")["verdict"] == (
        "agrees" if runs["fig11_unbalance"]["stable"] else "differs")


def test_torque_sign_erratum_is_shown(built):
    r = built["results"]
    assert max(re_ for re_, _ in r["rotor_poles"]["consistent"]) < 0
    assert max(re_ for re_, _ in r["rotor_poles"]["paper_torque_sign"]) > 0
    assert len(r["rotor_poles"]["rest"]) == 16
    assert r["runs"]["fig10_step"]["stable"] is True
    assert r["runs_printed_torque_sign"]["fig10_step"]["stable"] is False
    assert r["runs_printed_torque_sign"]["fig10_impulse"]["stable"] is False
    assert _claim(r, "tilt motion unstable")["verdict"] == "differs"


def test_gain_sign_erratum_is_shown(built):
    d = built["results"]["design"]
    assert max(re_ for re_, _ in d["closed_loop_poles"]) < 0
    assert max(re_ for re_, _ in d["poles_with_negated_gains"]) > 0


def test_stability_limits_are_brackets(built):
    for name, lim in built["results"]["stability_limits"].items():
        assert lim["amplitude"] is not None, name
        if lim["first_unstable"] is not None:
            assert lim["amplitude"] < lim["first_unstable"], name
        assert lim["cases"] > 0


def test_loaded_equilibrium_of_the_operating_load(built):
    r, config = built["results"], built["config"]
    ki = magnet_constants(config.bearing).ki
    eq = r["loaded_equilibrium"]
    assert eq["control_current_A"] == pytest.approx(math.hypot(*config.load.operating)
                                                    / (2 * ki), rel=1e-6)
    assert eq["max_real_pole"] < 0


def test_l75_report_uses_table2_gains(l75_report):
    r = json.loads((l75_report["dir"] / "results.json").read_text(encoding="utf-8"))
    assert r["design"]["source"] == "gains"
    assert r["design"]["gains"] == [1.22e7, 2.59e5, 3.21e3, -81.9]
    assert r["design"]["requested_poles"] is None
    assert r["config"]["name"] == "l75"


def test_big_report_uses_designed_gains(big_report):
    r = json.loads((big_report["dir"] / "results.json").read_text(encoding="utf-8"))
    d = r["design"]
    assert d["source"] == "ackermann" and d["design_mass"] == 6.0
    placed = np.sort_complex([complex(*x) for x in d["closed_loop_poles"]])
    asked = np.sort_complex([complex(*x) for x in d["requested_poles"]])
    np.testing.assert_allclose(placed, asked, rtol=1e-8)
    assert r["config"]["rotor"]["mass"] == 6.0 and r["config"]["name"] == "big_rotor"
    # the Ackermann loop puts its dominant pair on the design: that claim agrees
    assert _claim(r, "Table 2's gains place the design poles")["verdict"] == "agrees"


# --- failures leave nothing half-written ----------------------------------------------------

def _stub_data():
    figs = {}
    for stem in ("a", "b", "c"):
        fig = Figure()
        fig.add_subplot().plot([0, 1], [1, 0])
        figs[stem] = fig
    return report.ReportData(results={"claims": [], "errata": []}, figures=figs)


def _leftovers(parent, out):
    return sorted(p.name for p in parent.iterdir() if p.name != out.name)


def test_error_while_computing_leaves_no_files(tmp_path, monkeypatch, l75):
    def broken(config, progress=None, renderer=None):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(report, "compute_report", broken)
    out = tmp_path / "report"
    with pytest.raises(RuntimeError, match="solver exploded"):
        report.write_report(l75, out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_error_while_computing_through_the_cli(tmp_path, monkeypatch, cli):
    def broken(config, progress=None, renderer=None):
        raise ScenarioError("no equilibrium under the load")

    monkeypatch.setattr(report, "compute_report", broken)
    out = tmp_path / "report"
    status, stdout, stderr = cli(["report", "--out", str(out)])
    assert status == 2
    errors = [line for line in stderr.splitlines() if line.startswith("ambrotor: error:")]
    assert errors == ["ambrotor: error: no equilibrium under the load"]
    assert "Traceback" not in stderr and stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("where", ["html", "figure"])
def test_error_while_writing_leaves_the_folder_as_it_was(tmp_path, monkeypatch, l75, where):
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.html").write_text("the previous report", encoding="utf-8")
    monkeypatch.setattr(report, "compute_report",
                        lambda config, progress=None, renderer=None: _stub_data())
    if where == "html":
        def broken(config, data):
            raise RuntimeError("template error")
        monkeypatch.setattr(report, "render_html", broken)
    else:
        data = _stub_data()

        def broken_savefig(*args, **kwargs):
            raise RuntimeError("renderer error")
        data.figures["b"].savefig = broken_savefig
        monkeypatch.setattr(report, "compute_report",
                            lambda config, progress=None, renderer=None: data)
    with pytest.raises(RuntimeError):
        report.write_report(l75, out)
    assert [p.name for p in out.iterdir()] == ["report.html"]
    assert (out / "report.html").read_text(encoding="utf-8") == "the previous report"
    assert _leftovers(tmp_path, out) == []


def test_stub_report_is_written_completely(tmp_path, monkeypatch, l75):
    """The control case of the tests above: without a failure the stub is written."""
    monkeypatch.setattr(report, "compute_report",
                        lambda config, progress=None, renderer=None: _stub_data())
    monkeypatch.setattr(report, "render_html", lambda config, data: "<html></html>")
    out = tmp_path / "nested" / "report"
    path = report.write_report(l75, out)
    assert path == out / "report.html"
    assert {p.name for p in out.iterdir()} == {"report.html", "results.json", "a.png",
                                               "a.svg", "b.png", "b.svg", "c.png", "c.svg"}
    assert _leftovers(out.parent, out) == []


def test_error_while_moving_into_place_leaves_the_folder_as_it_was(tmp_path, monkeypatch, l75):
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.html").write_text("the previous report", encoding="utf-8")
    monkeypatch.setattr(report, "compute_report",
                        lambda config, progress=None, renderer=None: _stub_data())
    monkeypatch.setattr(report, "render_html", lambda config, data: "<html>new</html>")
    real_replace = os.replace
    calls = []

    def flaky_replace(src, dst):
        calls.append(dst)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky_replace)
    with pytest.raises(OSError):
        report.write_report(l75, out)
    monkeypatch.undo()
    assert [p.name for p in out.iterdir()] == ["report.html"]
    assert (out / "report.html").read_text(encoding="utf-8") == "the previous report"


def test_report_compares_the_coil_models_and_includes_the_pid(built):
    """The exact (eq. 11) and simplified (eq. 12) electromagnet models on the paper's five
    cases, and the PID beside the other designs, with numbers behind the text."""
    r = built["results"]
    coils = r["coil_models"]
    assert set(coils) == {"simplified", "exact"}
    for model in coils.values():
        assert len(model["cases"]) == 5
        assert model["largest_real_pole_rest"] < 0
    # linearised, the exact model only adds the decoupled common-mode poles: the slowest
    # pole is the same
    assert coils["exact"]["largest_real_pole_rest"] == pytest.approx(
        coils["simplified"]["largest_real_pole_rest"], rel=1e-4)
    # eq. 12 gives the pair coil 1's back-EMF: at a loaded equilibrium (large control
    # current) the two models hold different loads
    assert coils["exact"]["max_static_load"] > 1.05 * coils["simplified"]["max_static_load"]
    assert "pid" in r["controllers"]
    text = (built["dir"] / "report.html").read_text(encoding="utf-8")
    assert "Electromagnet model: exact (eq. 11) vs simplified (eq. 12)" in text
    assert 'data-figure="coil_models"><img src="data:image/png;base64,' in text
