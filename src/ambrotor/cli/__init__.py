"""Layer 10, the ``ambrotor`` command: a thin layer over the top-level API.

:func:`run` is the installed script: it hands the command to a running daemon
(:mod:`ambrotor.cli.daemon`) where there is one, else runs :func:`main` in this process.
"""

from __future__ import annotations

import sys

__all__ = ["main", "build_parser", "run"]


def run() -> None:
    """The ``ambrotor`` script: run ``sys.argv[1:]`` (in the daemon if one runs) and exit."""
    from .daemon import forward

    status = forward(sys.argv[1:])
    if status is None:
        from .app import main as main_
        status = main_(sys.argv[1:])
    sys.exit(status)


def __getattr__(name: str):
    if name in ("main", "build_parser"):  # the parser and commands load the library
        from . import app
        return getattr(app, name)
    raise AttributeError(f"module 'ambrotor.cli' has no attribute {name!r}")
