"""The design page's HTML: the tables of the indices, the load capacity and the design
review, and their style sheet."""

from __future__ import annotations

import html
import math

from . import compute

__all__ = ["CSS", "fmt", "indices_html", "capacity_html", "review_html"]

CSS = """
table.amb { border-collapse: collapse; font-size: 13px; }
table.amb td, table.amb th { padding: 2px 8px; border-bottom: 1px solid #ddd; text-align: left; }
.amb-pass { color: #1a7f37; font-weight: bold; } .amb-fail { color: #c62828; font-weight: bold; }
.amb-error { color: #b00020; font-family: monospace; white-space: pre-wrap; }
table.amb td.num { text-align: right; white-space: nowrap; }
table.amb small { color: #555; }
table.amb.amb-stale { opacity: 0.45; }
.amb-overall { margin: 2px 0 4px 0; font-size: 14px; }
.amb-sens-unstable { height: 250px; max-width: 520px; display: flex; align-items: center;
  padding: 0 24px;
  border: 1px solid #d62728; background: #fdecea; color: #8e1b10; font-size: 14px; }
"""


def fmt(value, scale=None) -> str:
    """A value of the indices table as shown.

    Parameters
    ----------
    value : float, bool, str or None
        The value, in SI units.
    scale : float, optional
        Factor to the shown unit (e.g. 1e6 for m to µm).

    Returns
    -------
    str
        "–" for None, "yes"/"no" for a bool, a string as it is, a number (times
        ``scale``) to 5 significant digits.
    """
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    v = value * scale if scale else value
    return f"{v:.5g}"


def _num(x, digits=4):
    """A review's value or limit to ``digits`` significant digits; "–" for None."""
    if x is None:
        return "–"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}g}"


_COMPARISON = {"<": "<", "<=": "≤", ">=": "≥", ">": ">"}


def indices_html(fast: dict) -> str:
    """The table of the fast answer's indices and its largest pole real part.

    Parameters
    ----------
    fast : dict
        :func:`.compute.response`'s answer (its ``indices``, ``shown``, ``poles`` and
        ``kind``).

    Returns
    -------
    str
        An HTML table, one row per index shown for the scenario's kind (``data-key`` and
        ``data-value`` attributes: the index's name and value in SI units).
    """
    ind = fast["indices"]
    p = fast["poles"]
    rows = []
    for key, label, unit, scale in compute.INDEX_ROWS:
        if key not in fast["shown"]:  # (e.g. the "orbit" of a step: rounding)
            continue
        value = ind.get(key)
        cls = ""
        if key == "stable":
            cls = "amb-pass" if value else "amb-fail"
        rows.append(f"<tr data-key='{key}' data-value='{html.escape(repr(value))}'>"
                    f"<td>{label}</td><td class='{cls}'>{fmt(value, scale)}</td>"
                    f"<td>{unit}</td></tr>")
    worst = float(p.real.max())
    rows.append(f"<tr data-key='max_pole_real' data-value='{worst!r}'><td>largest pole "
                f"real part</td><td class='{'amb-fail' if worst >= 0 else ''}'>"
                f"{worst:.5g}</td><td>1/s</td></tr>")
    return (f"<table class='amb' data-kind='{html.escape(fast['kind'])}'>"
            f"<tr><th colspan=3>indices of the {html.escape(fast['kind'])} "
            "response</th></tr>" + "".join(rows) + "</table>")


def capacity_html(cap: dict) -> str:
    """The load-capacity table.

    Parameters
    ----------
    cap : dict
        :func:`.compute.capacity_data`'s answer: ``max_static_load`` and
        ``operating_load``, N, and ``reason`` (what fails beyond the largest load).

    Returns
    -------
    str
        An HTML table.
    """
    return (
        f"<table class='amb'><tr><th colspan=2>load capacity</th></tr>"
        f"<tr data-key='max_static_load' data-value='{cap['max_static_load']!r}'>"
        f"<td>largest static x load held</td><td>{cap['max_static_load']:.4g} N</td></tr>"
        f"<tr><td>operating load</td><td>{cap['operating_load']:.4g} N</td></tr>"
        f"<tr><td>beyond it</td><td>{html.escape(str(cap['reason']))}</td></tr></table>")


def review_html(rows, stale=False) -> str:
    """The design review's table (``ambrotor.review``'s criteria, as in the report).

    Parameters
    ----------
    rows : list of dict
        :func:`.compute.review_rows`'s answer: per criterion its ``key``, ``criterion``,
        ``detail``, ``value``, ``comparison``, ``limit``, ``unit``, ``passed`` and
        ``basis``.
    stale : bool
        Grey the table and say the review is being computed (a change is in progress).

    Returns
    -------
    str
        The overall verdict, then an HTML table (``data-key``, ``data-value``,
        ``data-limit`` and ``data-passed`` attributes per criterion).
    """
    failed = [r for r in rows if not r["passed"]]
    if stale:
        head = "<i class='amb-review-pending'>design review: computing…</i>"
    elif failed:
        head = (f"<b class='amb-fail'>FAIL:</b> {len(failed)} of the {len(rows)} criteria "
                "of the design review fail: "
                + "; ".join(html.escape(r["criterion"]) for r in failed) + ".")
    else:
        head = (f"<b class='amb-pass'>PASS:</b> the machine meets all {len(rows)} "
                "criteria of the design review.")
    body = "".join(
        f"<tr data-key='{html.escape(r['key'])}' data-value='{r['value']!r}' "
        f"data-limit='{r['limit']!r}' data-passed='{str(bool(r['passed'])).lower()}'>"
        f"<td>{html.escape(r['criterion'])}<br><small>{html.escape(r['detail'])}</small>"
        f"</td><td class='num'>{_num(r['value'])}</td>"
        f"<td class='num'>{html.escape(_COMPARISON.get(r['comparison'], r['comparison']))} "
        f"{_num(r['limit'])}</td><td>{html.escape(r['unit'] or '–')}</td>"
        f"<td class='{'amb-pass' if r['passed'] else 'amb-fail'}'>"
        f"{'PASS' if r['passed'] else 'FAIL'}</td>"
        f"<td><small>{html.escape(r['basis'])}</small></td></tr>" for r in rows)
    return (f"<div class='amb-overall'>{head}</div>"
            f"<table class='amb{' amb-stale' if stale else ''}'><tr><th>criterion</th>"
            "<th>value found</th><th>limit</th><th>unit</th><th>verdict</th>"
            "<th>basis of the limit</th></tr>" + body + "</table>"
            "<small>The design review of <code>ambrotor report</code> "
            "(<code>ambrotor.review</code>) on this configuration, with the limits of its "
            "<code>[review]</code> section.</small>")
