"""The live design page: ``ambrotor app`` (issue 18).

A local web app that opens on a configuration and answers, on every change of a control,
the questions an edit of the TOML file and a rerun answer otherwise: the nonlinear time
response and its indices and the closed-loop poles at once (milliseconds), then the
Campbell diagram, the sensitivity with its ISO zones, the load capacity and the design
review of ``ambrotor report`` (``ambrotor.review``).

Framework: **Panel** (HoloViz) on the Bokeh server. It gives widgets, a server with one
session per browser tab, and Bokeh (and matplotlib) panes in pure Python, with no
JavaScript build step; its wheels from PyPI carry the client code, so the page works
offline on a laptop; it is actively maintained. The plots are Bokeh figures whose data
sources are replaced on each update, so only the new arrays travel over the websocket.

Modules (each importing only the top-level ``ambrotor`` API):

- :mod:`.state`: the configuration built from the widget values, validated by
  ``ambrotor.parse_config`` (a bad value gives the CLI's one-line error);
- :mod:`.compute`: the analyses of one configuration, pure functions returning data;
- :mod:`.controls`: the widgets, their ranges and units, read back as the values of
  :mod:`.state`;
- :mod:`.figures`: the Bokeh figures and the data each update sends them;
- :mod:`.tables`: the HTML tables (indices, load capacity, design review) and their
  style sheet;
- :mod:`.page`: the Panel layout and its callbacks (the page is built on
  :mod:`.controls` and :mod:`.figures`);
- :mod:`.worker`: the process that computes the slow analyses.

This subpackage is imported only by the ``app`` command (``import ambrotor`` stays light);
it needs the ``app`` extra: ``pip install ambrotor[app]``.
"""

from __future__ import annotations

__all__ = ["serve", "make_page"]


def make_page(config, config_path=None):
    """A new page (one per browser session) on ``config``; returns its Panel layout."""
    from .page import DesignPage

    page = DesignPage(config, config_path)
    doc = page.doc
    if doc is not None and hasattr(doc, "on_session_destroyed"):  # the session's thread
        doc.on_session_destroyed(lambda context: page.pool.shutdown(wait=False))
    return page.layout


def serve(config, port: int = 5006, show: bool = True, *, config_path=None,
          address: str = "127.0.0.1"):
    """Serve the design page on ``http://address:port/`` until interrupted.

    Parameters
    ----------
    config : MachineConfig
        The configuration the page opens on.
    port : int
        TCP port (default 5006, Bokeh's).
    show : bool
        Open the page in the default browser.
    config_path : path, optional
        The configuration's file: the default folder of "save" and "write report".
    address : str
        Interface to listen on (default: this machine only).
    """
    try:
        import panel as pn
    except ImportError:  # pragma: no cover - depends on the environment
        import ambrotor as amb

        raise amb.AmbrotorError("the app needs Panel: pip install 'ambrotor[app]'") from None
    pn.extension(notifications=False)
    origins = [f"{address}:{port}", f"localhost:{port}", f"127.0.0.1:{port}"]
    print(f"ambrotor app: serving {config.name} on http://{address}:{port}/ (Ctrl-C stops)",
          flush=True)
    pn.serve({"/": lambda: make_page(config, config_path)}, port=port, address=address,
             show=show, title=f"ambrotor — {config.name}", websocket_origin=origins,
             threaded=False, print_url=False)
