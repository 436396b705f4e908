"""The design page's panes without a browser (its callbacks run in this process; the slow
analyses in the worker process, as on the server). Needs Panel."""

from __future__ import annotations

import re

import pytest

import ambrotor as amb

pytest.importorskip("panel", reason="Panel is not installed (pip install 'ambrotor[app]')")

from ambrotor.app import page as page_mod  # noqa: E402


@pytest.fixture(scope="module")
def l75():
    return amb.load_preset("l75")


@pytest.fixture(scope="module", autouse=True)
def _close_worker():
    yield
    page_mod._WORKER.close()


def settle(page):
    """Wait until the slow analyses of the last change are on the page (the session's one
    waiting thread runs its jobs in order)."""
    page.pool.submit(lambda: None).result(timeout=600)


def shown_keys(page) -> list:
    return re.findall(r"data-key='(\w+)'", page.indices.object)


@pytest.fixture
def page(l75):
    p = page_mod.DesignPage(l75)
    settle(p)
    yield p
    p.pool.shutdown(wait=True)


def test_indices_shown_are_those_of_the_scenario_kind(page):
    assert set(shown_keys(page)) == {*amb.Indices.names_for("step"), "max_pole_real"}
    assert "orbit_amplitude" not in page.indices.object
    page.w_kind.value = "unbalance"
    assert set(shown_keys(page)) == {*amb.Indices.names_for("unbalance"), "max_pole_real"}
    assert "overshoot" not in shown_keys(page)


def test_verdicts_are_the_review_and_follow_a_change(page, l75):
    rows = re.findall(r"<tr data-key='(\w+)' data-value='([^']*)' data-limit='([^']*)' "
                      r"data-passed='(true|false)'>", page.verdict.object)
    expected = amb.review(l75).to_list()
    assert [r[0] for r in rows] == [e["key"] for e in expected]
    assert [r[3] == "true" for r in rows] == [e["passed"] for e in expected]
    assert "FAIL:</b> 2 of the 9 criteria" in page.verdict.object
    page.w_amp.value = True  # the bench's 20 V amplifier limits the voltage: that passes
    settle(page)
    assert "data-key='peak_voltage'" in page.verdict.object
    assert re.search(r"data-key='peak_voltage'[^>]*data-passed='true'", page.verdict.object)
    assert "FAIL:</b> 1 of the 9 criteria" in page.verdict.object
    assert "amb-stale" not in page.verdict.object and "up to date" in page.busy.object


def test_an_unstable_loop_shows_a_message_instead_of_the_sensitivity(page, l75):
    assert page.sens_plot.visible and len(page.src_sens["xA"].data["s"]) > 10
    gains = list(l75.control.gains)
    page.w_gains[1].value = -gains[1]
    settle(page)
    assert not page.sens_plot.visible
    assert all(len(src.data["s"]) == 0 for src in page.src_sens.values())
    assert "Closed loop unstable at 20000 rpm: no sensitivity function" in \
        page.sens_note.object
    assert "UNSTABLE" in page.fig_campbell.title.text
    assert re.search(r"data-key='sensitivity'[^>]*data-passed='false'", page.verdict.object)
    page.w_gains[1].value = gains[1]  # stable again: the curves come back
    settle(page)
    assert page.sens_plot.visible and page.sens_note.object == ""
    assert len(page.src_sens["xA"].data["s"]) > 10
