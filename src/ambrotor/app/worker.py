"""The process that computes the page's slow analyses (``python -m ambrotor.app.worker``).

The server's own process keeps its GIL for the fast updates: a thread computing the
sensitivity beside them made each update several times slower. Requests and answers are
pickles over the pipes: ``(analysis, configuration TOML)`` in, ``(ok, result or error)``
out. The analyses are ``panes`` (:func:`.compute.panes`) and ``review``
(:func:`.compute.review_rows`); the library results of the last ``panes`` stay in the
process, so that the ``review`` of the same configuration judges those very results
instead of computing them again.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path

import ambrotor as amb

from . import compute

__all__ = ["Worker", "main"]

FUNCTIONS = ("panes", "review")
NICE = 10
"""Niceness added to the worker process (POSIX): its analyses, a second or so, yield the
cores to the fast updates of a change made meanwhile."""


class Worker:
    """A worker process, started at the first call; :meth:`call` is thread-safe (one
    request at a time)."""

    def __init__(self):
        self.proc = None
        self.lock = threading.Lock()

    def _start(self):
        env = dict(os.environ)
        src = str(Path(amb.__file__).resolve().parent.parent)
        env["PYTHONPATH"] = os.pathsep.join([src] + ([env["PYTHONPATH"]]
                                                     if env.get("PYTHONPATH") else []))
        self.proc = subprocess.Popen([sys.executable, "-m", "ambrotor.app.worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)

    def call(self, name: str, config):
        """The analysis ``name`` (one of :data:`FUNCTIONS`) of ``config`` in the worker
        process; raises what it raised there."""
        with self.lock:
            if self.proc is None or self.proc.poll() is not None:
                self._start()
            pickle.dump((name, amb.dump_config(config)), self.proc.stdin)
            self.proc.stdin.flush()
            try:
                ok, value = pickle.load(self.proc.stdout)
            except EOFError:
                self.proc = None
                raise RuntimeError("the analyses' worker process ended") from None
        if not ok:
            raise value
        return value

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=10)


def main() -> int:
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing but the answers on the pipe
    if hasattr(os, "nice"):  # the server's fast updates (and the browser) go first
        os.nice(NICE)
    last = (None, {})  # (configuration TOML, pane_results) of the last "panes"
    while True:
        try:
            name, text = pickle.load(stdin)
        except EOFError:
            return 0
        try:
            if name not in FUNCTIONS:
                raise ValueError(f"unknown analysis {name!r}")
            config = amb.parse_config(compute.toml_loads(text))
            if name == "panes":
                last = (None, {})
                results = compute.pane_results(config)
                last = (text, results)
                value = compute.panes(config, results)
            else:
                value = compute.review_rows(config, **(last[1] if last[0] == text else {}))
            answer = (True, value)
        except Exception as err:  # sent back, shown on the page
            answer = (False, amb.AmbrotorError(str(err)) if not isinstance(
                err, amb.AmbrotorError) else err)
        pickle.dump(answer, stdout)
        stdout.flush()


if __name__ == "__main__":
    sys.exit(main())
