"""The live design page in a real browser (chromium driven by playwright).

Each test opens a fresh session of ``ambrotor app --config machine.toml`` (the l75 preset)
and checks what the page shows against the CLI run in a subprocess on the same
configuration.
"""

from __future__ import annotations

import ast
import base64
import json
import statistics
import time

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib
from pathlib import Path

import pytest
from conftest import assert_review_rows

import ambrotor as amb
from ambrotor.app import state

from .conftest import cli_indices, run_cli

pytestmark = pytest.mark.browser

TIMEOUT = 60_000  # ms, for an answer of the page


def shown_values(page) -> dict:
    """The indices table's exact values (each row's data-value: the Python repr)."""
    rows = page.locator(".amb-indices tr[data-key]")
    return {rows.nth(k).get_attribute("data-key"):
            ast.literal_eval(rows.nth(k).get_attribute("data-value"))
            for k in range(rows.count())}


def shown_indices(page) -> dict:
    """The time response's indices shown (those of ``ambrotor simulate --json`` that mean
    something for the scenario's kind)."""
    values = shown_values(page)
    values.pop("max_pole_real")
    return values


def cli_shown(config_path, kind, *args) -> dict:
    """``ambrotor simulate --json``'s indices that the page shows for a scenario ``kind``
    (``ambrotor.Indices.names_for``: e.g. no "orbit" of a step, which is rounding)."""
    keep = amb.Indices.names_for(kind)
    return {k: v for k, v in cli_indices(config_path, *args).items() if k in keep}


def wait_kind(page, kind):
    """Wait until the indices shown are those of a ``kind`` scenario."""
    page.locator(f".amb-indices table[data-kind={kind}]").wait_for(timeout=TIMEOUT)


def _number(text):
    return None if text == "None" else float(text)


def shown_review(page) -> list:
    """The verdict table's rows: key, value, limit (each row's data-value and data-limit:
    the Python repr) and passed."""
    rows = page.locator(".amb-verdicts tr[data-key]")
    return [{"key": r.get_attribute("data-key"),
             "value": _number(r.get_attribute("data-value")),
             "limit": _number(r.get_attribute("data-limit")),
             "passed": r.get_attribute("data-passed") == "true"}
            for r in (rows.nth(k) for k in range(rows.count()))]


def assert_review_matches(shown, expected):
    """The page's verdicts are ``expected`` (``results.json``'s ``review``, or
    ``ambrotor.review(config).to_list()``): :func:`conftest.assert_review_rows`."""
    assert_review_rows(shown, expected)


def index_changed(page, key, old):
    """Wait until the shown index ``key`` differs from ``old`` (its data-value)."""
    page.locator(f".amb-indices tr[data-key={key}]:not([data-value=\"{old!r}\"])").wait_for(
        timeout=TIMEOUT)


def wait_slow(page):
    page.locator(".amb-computing").wait_for(state="detached", timeout=TIMEOUT * 2)


def type_into(page, css, text):
    box = page.locator(f"{css} input")
    box.fill(str(text))
    box.press("Enter")


def write_config(folder: Path, name: str, config) -> Path:
    path = folder / name
    path.write_text(amb.dump_config(config), encoding="utf-8")
    return path


def test_page_shows_the_configured_machine(page, machine, screenshots):
    config = amb.load_config(machine)
    page.screenshot(path=str(screenshots / "opened.png"), full_page=True)
    assert "l75" in page.locator(".amb-title h2").inner_text()
    assert page.locator(".amb-k2 input").input_value() == "259000"
    assert page.locator(".amb-k4 input").input_value() == "-81.9"
    assert float(page.locator(".amb-gap input").input_value()) == config.bearing.gap
    assert "20000" in page.locator(".amb-speed .bk-slider-title").inner_text()
    assert "0.10" in page.locator(".amb-bias .bk-slider-title").inner_text()
    # the indices are those of `ambrotor simulate --json` (a 0.1 mm step in xc) that mean
    # something for a step: no "orbit amplitude" (rounding level for a step)
    assert shown_indices(page) == cli_shown(machine, "step")
    assert page.locator(".amb-indices tr[data-key=orbit_amplitude]").count() == 0
    # the slow analyses arrived: capacity, and the design review of `ambrotor report`
    cap = page.locator(".amb-capacity tr[data-key=max_static_load]").get_attribute("data-value")
    assert float(cap) == pytest.approx(amb.max_static_load(config).max_static_load)
    shown = shown_review(page)
    assert_review_matches(shown, amb.review(config).to_list())
    assert len(shown) == 9
    assert {r["key"] for r in shown if not r["passed"]} == {"sudden_load", "peak_voltage"}
    assert "FAIL: 2 of the 9 criteria" in page.locator(".amb-verdicts .amb-overall").inner_text()


def assert_indices_match(shown, expected):
    """The shown indices are the CLI's (floats to 1e-9: the slider's value is the sum of its
    steps in JavaScript, the configuration file's its decimal)."""
    assert shown.keys() == expected.keys()
    for key, value in expected.items():
        if isinstance(value, float):
            assert shown[key] == pytest.approx(value, rel=1e-9), key
        else:
            assert shown[key] == value, key


WATCH_JS = """(key) => {
    // in the page: from each key press to the animation frame showing a new value of the
    // index `key` (playwright's own round trips and actionability checks left out)
    const deep = (sel, root) => {
        const el = root.querySelector(sel);
        if (el) return el;
        for (const n of root.querySelectorAll('*'))
            if (n.shadowRoot) { const r = deep(sel, n.shadowRoot); if (r) return r; }
        return null;
    };
    const sel = `tr[data-key=${key}]`;  // unique on the page
    window.__latencies = [];
    document.addEventListener('keydown', () => {
        const t0 = performance.now();
        const old = deep(sel, document).getAttribute('data-value');
        const poll = () => {
            const row = deep(sel, document);
            if (row && row.getAttribute('data-value') !== old)
                window.__latencies.push(performance.now() - t0);
            else if (performance.now() - t0 < 30000) requestAnimationFrame(poll);
        };
        requestAnimationFrame(poll);
    }, true);
}"""


def press_and_wait(page, css, key, index, presses):
    """Press ``key`` on a slider's handle ``presses`` times, each time waiting for the shown
    ``index`` to change. Returns the seconds from each key press to the frame showing the
    new value, measured in the page, and as seen from here (with playwright's overhead)."""
    page.evaluate(WATCH_JS, index)
    handle = page.locator(f"{css} .noUi-handle")
    outside = []
    for _ in range(presses):
        old = shown_values(page)[index]
        t0 = time.perf_counter()
        handle.press(key)
        index_changed(page, index, old)
        outside.append(time.perf_counter() - t0)
    inside = [ms / 1e3 for ms in page.evaluate("() => window.__latencies")]
    return inside, outside


def test_sliders_update_the_indices_as_the_cli(page, machine, screenshots):
    latencies, seen = press_and_wait(page, ".amb-bias", "ArrowRight", "overshoot", 4)  # 0.12 A
    assert "0.12" in page.locator(".amb-bias .bk-slider-title").inner_text()
    config = amb.load_config(machine).replace(bearing={"bias_current": 0.12})
    assert_indices_match(shown_indices(page), cli_shown(write_config(
        machine.parent, "bias.toml", config), "step"))
    # the speed matters to the unbalance response: 20 000 -> 20 500 rpm
    page.locator(".amb-kind select").select_option("unbalance")
    wait_kind(page, "unbalance")
    more, seen_more = press_and_wait(page, ".amb-speed", "ArrowRight", "orbit_amplitude", 5)
    latencies, seen = latencies + more, seen + seen_more
    assert "20500" in page.locator(".amb-speed .bk-slider-title").inner_text()
    config = config.replace(rotor={"speed_rpm": 20500})
    assert_indices_match(shown_indices(page), cli_shown(write_config(
        machine.parent, "speed.toml", config), "unbalance", "--scenario", "unbalance"))
    wait_slow(page)
    page.screenshot(path=str(screenshots / "sliders.png"), full_page=True)
    # The latency is measured and printed here (run with -s), not asserted: speed belongs to
    # benchmarks, and a shared CI machine's timing would make a timed test fail by chance.
    if latencies:
        median = statistics.median(latencies)
        print(f"\nkey press on a slider -> frame showing the new index, in the page: median "
              f"{median * 1e3:.0f} ms, max {max(latencies) * 1e3:.0f} ms over "
              f"{len(latencies)} changes (from playwright: median "
              f"{statistics.median(seen) * 1e3:.0f} ms); server side, last change: "
              f"{page.locator('.amb-latency').inner_text()} ms")


def test_destabilising_gain_shows_the_instability(page, machine, screenshots):
    page.locator(".amb-kind select").select_option("impulse")
    wait_kind(page, "impulse")
    assert page.locator(".amb-sens-unstable").count() == 0
    old = shown_indices(page)["peak_current"]
    type_into(page, ".amb-amplitude", "0.02")
    index_changed(page, "peak_current", old)
    assert shown_indices(page)["stable"] is True
    type_into(page, ".amb-k2", "-259000")
    page.locator(".amb-indices tr[data-key=stable][data-value=False]").wait_for(timeout=TIMEOUT)
    shown = shown_indices(page)
    assert shown["stable"] is False
    cell = page.locator(".amb-indices tr[data-key=stable] td").nth(1)
    assert cell.inner_text() == "no"
    config = amb.load_config(machine)
    gains = list(config.control.gains)
    gains[1] = -2.59e5
    path = write_config(machine.parent, "k2.toml", config.replace(control={"gains": gains}))
    assert_indices_match(shown, cli_shown(path, "impulse", "--scenario", "impulse",
                                          "--amplitude", "0.02"))
    wait_slow(page)
    review = shown_review(page)
    assert_review_matches(review, amb.review(amb.load_config(path)).to_list())
    assert {r["key"]: r["passed"] for r in review}["stability"] is False
    assert "FAIL" in page.locator(".amb-verdicts table").inner_text()
    # no |S| curves for the unstable loop: a message instead
    note = page.locator(".amb-sens-unstable")
    assert note.is_visible()
    assert "Closed loop unstable at 20000 rpm" in note.inner_text()
    assert page.locator(".amb-sens-plot").is_hidden()
    page.screenshot(path=str(screenshots / "unstable.png"), full_page=True)


def test_a_change_that_flips_a_verdict_flips_it_in_the_page(page, machine, screenshots):
    assert {r["key"]: r["passed"] for r in shown_review(page)}["peak_voltage"] is False
    page.locator(".amb-amp input").click()  # the bench's 20 V amplifier limits the voltage
    page.locator(".amb-verdicts tr[data-key=peak_voltage][data-passed=true]").wait_for(
        timeout=TIMEOUT * 2)
    wait_slow(page)
    config = amb.load_config(machine)
    config = state.build(config, state.values_from_config(config).with_(amplifier=True))
    assert config.amplifier.voltage_limit == 20.0
    assert_review_matches(shown_review(page), amb.review(config).to_list())
    assert "FAIL: 1 of the 9 criteria" in page.locator(".amb-verdicts .amb-overall").inner_text()
    page.screenshot(path=str(screenshots / "amplifier.png"), full_page=True)


@pytest.mark.parametrize("bad, toml_value", [("-1e-3", "-1e-3"), ("nan", "nan")])
def test_bad_value_shows_the_cli_message(page, machine, screenshots, bad, toml_value):
    before = shown_indices(page)
    type_into(page, ".amb-gap", bad)
    message = page.locator(".amb-error")
    message.wait_for(timeout=TIMEOUT)
    text = machine.read_text(encoding="utf-8").replace("gap = 0.000575", f"gap = {toml_value}")
    bad_file = machine.parent / "bad.toml"
    bad_file.write_text(text, encoding="utf-8")
    proc = run_cli("design", "--config", bad_file, check=False)
    assert proc.returncode == 2
    assert message.inner_text().strip() == proc.stderr.strip()
    assert shown_indices(page) == before  # nothing else changed
    page.screenshot(path=str(screenshots / f"bad_{toml_value}.png"))
    type_into(page, ".amb-gap", "0.000575")
    message.wait_for(state="detached", timeout=TIMEOUT)


def test_save_writes_a_configuration_the_cli_accepts(page, machine, tmp_path):
    old = shown_indices(page)["overshoot"]
    page.locator(".amb-bias .noUi-handle").press("ArrowRight")  # 0.105 A
    index_changed(page, "overshoot", old)
    target = tmp_path / "saved.toml"
    type_into(page, ".amb-save-path", target)
    page.locator(".amb-save button").click()
    page.locator(".amb-saved").wait_for(timeout=TIMEOUT)
    assert str(target) in page.locator(".amb-saved").inner_text()
    saved = amb.load_config(target)
    assert saved.bearing.bias_current == pytest.approx(0.105)
    assert run_cli("design", "--config", target).returncode == 0
    assert shown_indices(page) == cli_shown(target, "step")  # exactly: the very configuration


def test_report_opens_with_its_images_and_links(page, browser, tmp_path, screenshots):
    out = tmp_path / "report"
    type_into(page, ".amb-report-dir", out)
    page.locator(".amb-report button").click()
    page.locator(".amb-reported, .amb-files .amb-error").wait_for(timeout=900_000)
    assert page.locator(".amb-reported").count() == 1, page.locator(".amb-files").inner_text()
    html = out / "report.html"
    assert html.is_file()
    # the page's verdicts are the report's, for the configuration the page shows
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert_review_matches(shown_review(page), results["review"])
    report = browser.new_page(viewport={"width": 1280, "height": 900})
    report.goto(html.as_uri())
    report.wait_for_load_state("load")
    # the verdict table is the first section on screen: above every other section, its
    # top on the first screen
    tops = report.evaluate("""() => Array.from(document.querySelectorAll('section')).map(
        s => [s.id, s.getBoundingClientRect().top])""")
    assert len(tops) > 5 and tops[0][0] == "review", tops
    review_top = dict(tops)["review"]
    assert all(review_top < top for sid, top in tops if sid != "review"), tops
    table = report.locator("#review table.review").bounding_box()
    assert table is not None and 0 <= table["y"] < 900, table
    assert report.locator("#review table.review tr[id^=criterion-]").count() == 9
    images = report.evaluate("""() => Array.from(document.images).map(
        im => [im.getAttribute('src'), im.complete && im.naturalWidth > 0])""")
    assert images and all(ok for _, ok in images), images
    links = report.evaluate("""() => Array.from(document.querySelectorAll('a[href]')).map(
        a => a.getAttribute('href'))""")
    for href in links:
        if href.startswith("#"):
            assert report.evaluate("id => !!document.getElementById(id)", href[1:]), href
        elif href.startswith("data:application/toml;base64,"):
            # the configuration embedded as a download: it is the machine's TOML
            text = base64.b64decode(href.split(",", 1)[1]).decode("utf-8")
            assert amb.parse_config(tomllib.loads(text)).name == "l75"
        elif not href.startswith(("http:", "https:", "mailto:")):
            assert (out / href.split("#")[0]).exists(), href
    report.screenshot(path=str(screenshots / "report.png"))
    report.close()


def test_spec_mode_designs_the_gains_and_reset_restores(page, machine):
    original = shown_indices(page)
    page.locator(".amb-mode button", has_text="spec").click()
    index_changed(page, "overshoot", original["overshoot"])
    assert page.locator(".amb-k2").is_hidden()
    assert "10" in page.locator(".amb-overshoot .bk-slider-title").inner_text()
    data = tomllib.loads(machine.read_text(encoding="utf-8"))
    del data["control"]["gains"]
    data["control"].update(overshoot=0.1, settling_time=0.09)  # the page's default spec
    path = write_config(machine.parent, "spec.toml", amb.parse_config(data))
    assert_indices_match(shown_indices(page), cli_shown(path, "step"))
    before = shown_indices(page)["overshoot"]  # read before the press: the page may update at once
    page.locator(".amb-bias .noUi-handle").press("ArrowRight")
    index_changed(page, "overshoot", before)
    page.locator(".amb-reset button").click()
    page.locator(f".amb-indices tr[data-key=overshoot][data-value=\"{original['overshoot']!r}\"]"
                 ).wait_for(timeout=TIMEOUT)
    assert shown_indices(page) == original
    assert page.locator(".amb-k2 input").input_value() == "259000"
    assert "0.10" in page.locator(".amb-bias .bk-slider-title").inner_text()
