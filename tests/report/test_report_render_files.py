"""The report's figure files (report.render.FigureFiles): each figure rendered once, in the
order made, some of them while the report waits, the rest at the end."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402

from ambrotor.report import render  # noqa: E402


def _figure(n):
    fig = Figure(figsize=(3, 2))
    fig.add_subplot().plot(range(n))
    return fig


def test_each_figure_is_rendered_once_as_png_and_svg(monkeypatch):
    rendered = []
    png = render.figure_png

    def counting_png(fig, dpi=110):
        rendered.append(fig)
        return png(fig, dpi=dpi)

    monkeypatch.setattr(render, "figure_png", counting_png)
    a, b, c = _figure(2), _figure(3), _figure(4)
    files = render.FigureFiles()
    files.add({"a": a, "b": b})
    assert files.render_next() is True  # "a" done, "b" left
    assert rendered == [a]
    files.add({"a": a})  # already rendered: not queued again
    out = files.files({"a": a, "b": b, "c": c})
    assert rendered == [a, b, c]
    assert list(out) == ["a", "b", "c"]
    for stem, fig in (("a", a), ("b", b), ("c", c)):
        p, s = out[stem]
        assert p == png(fig, dpi=110)
        assert p.startswith(b"\x89PNG") and b"<svg" in s[:2000]
    assert files.render_next() is False  # nothing left
