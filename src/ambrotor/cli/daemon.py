"""The ``ambrotor daemon``: a resident process that starts commands in a tenth of a second.

An ``ambrotor`` command spends about a second before it computes anything: importing numba,
SciPy and pydantic and initialising numba's compiler, even when every kernel is already in
numba's on-disk cache. ``ambrotor daemon start`` starts a background process that has done
all of that once (and run ``ambrotor simulate --json``); while it runs, each ``ambrotor``
command hands its arguments, working directory, environment and its terminal (standard
input, output and error, as file descriptors) to it. The daemon forks a copy of itself for
the command, which runs there exactly as it would have run here: output goes straight to
the caller's terminal or pipes, files are written relative to the caller's directory, the
exit status comes back, Ctrl-C is passed on. Each command runs in a fresh copy, so no
command sees another's state.

A daemon serves only the installation it was started from: its socket's name holds a
fingerprint of the Python interpreter, of ambrotor's source files (path, size, modification
time) and of the ``NUMBA_*`` environment variables (read once, when numba is imported).
After ambrotor is changed or upgraded, the commands run in-process again until a daemon is
started for the new sources. ``AMBROTOR_DAEMON=off`` runs a command in-process regardless.
A daemon stops after ``--idle-minutes`` without a command (default 30), on ``ambrotor
daemon stop``, or on SIGTERM.

This module uses the standard library only: the client side runs before anything else of
the package is imported. POSIX only (Unix sockets, ``fork``, passing descriptors).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

__all__ = ["forward", "start", "stop", "status", "serve", "DaemonError", "runtime_dir",
           "supported", "DEFAULT_IDLE_MINUTES"]

DEFAULT_IDLE_MINUTES = 30.0
"""A daemon exits after this long without a command, min."""

START_TIMEOUT_S = 300.0
"""How long ``start`` waits for a new daemon to answer: its warm-up compiles the kernels
when numba's cache is empty (tens of seconds), s."""

ENV_SWITCH = "AMBROTOR_DAEMON"
"""``off`` (or ``0``, ``no``): run commands in-process even when a daemon is running."""

ENV_RUNTIME_DIR = "AMBROTOR_RUNTIME_DIR"
"""Folder of the daemons' sockets and records (default ``$XDG_RUNTIME_DIR/ambrotor``, else
``<temp>/ambrotor-<uid>``)."""

_HEADER = struct.Struct("!Q")
_PACKAGE = Path(__file__).resolve().parent.parent
_SOURCE_SUFFIXES = {".py", ".toml", ".j2", ".css"}


class DaemonError(RuntimeError):
    """A daemon cannot be started, reached or stopped (one-line message)."""


def supported() -> bool:
    """Whether this platform has what a daemon needs (Unix sockets, fork, descriptor passing)."""
    return (hasattr(socket, "AF_UNIX") and hasattr(os, "fork")
            and hasattr(socket, "send_fds"))


# --- where a daemon lives -------------------------------------------------------------------

def runtime_dir(create: bool = False) -> Path:
    """The folder of the daemons' sockets, private to this user.

    Parameters
    ----------
    create : bool
        Create it (mode 0700) if missing.

    Raises
    ------
    DaemonError
        If it exists but belongs to another user or others can read or write it (a socket
        there could be someone else's).
    """
    if os.environ.get(ENV_RUNTIME_DIR):
        path = Path(os.environ[ENV_RUNTIME_DIR])
    elif os.environ.get("XDG_RUNTIME_DIR"):
        path = Path(os.environ["XDG_RUNTIME_DIR"]) / "ambrotor"
    else:
        path = Path(tempfile.gettempdir()) / f"ambrotor-{os.getuid()}"
    if create:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
    if path.exists():
        info = path.stat()
        if info.st_uid != os.getuid() or info.st_mode & 0o077:
            raise DaemonError(f"the daemon folder {path} must belong to you with mode 0700 "
                              f"(it has uid {info.st_uid}, mode {info.st_mode & 0o777:o})")
    return path


def fingerprint() -> str:
    """What a daemon must share with a command to run it: interpreter, sources, numba settings.

    Returns 16 hex digits: a hash of ``sys.executable``, the Python version, every source file
    of the package (relative path, size, modification time in ns) and the ``NUMBA_*``
    environment variables.
    """
    h = hashlib.sha256()
    h.update(f"{sys.executable}\0{sys.version}\0{_PACKAGE}\0".encode())
    for root, dirs, files in os.walk(_PACKAGE):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if os.path.splitext(name)[1] in _SOURCE_SUFFIXES:
                path = os.path.join(root, name)
                info = os.stat(path)
                h.update(f"{os.path.relpath(path, _PACKAGE)}\0{info.st_size}\0"
                         f"{info.st_mtime_ns}\0".encode())
    for key in sorted(k for k in os.environ if k.startswith("NUMBA_")):
        h.update(f"{key}={os.environ[key]}\0".encode())
    return h.hexdigest()[:16]


def _paths(key: str, folder: Path) -> tuple[Path, Path, Path]:
    """Socket, record (JSON) and log of the daemon with this fingerprint."""
    return (folder / f"daemon-{key}.sock", folder / f"daemon-{key}.json",
            folder / f"daemon-{key}.log")


# --- the client side: hand a command to a running daemon ------------------------------------

def _send_request(conn: socket.socket, argv: list[str]) -> None:
    streams = (sys.stdin, sys.stdout, sys.stderr)
    umask = os.umask(0o077)
    os.umask(umask)
    payload = json.dumps({
        "argv": argv, "cwd": os.getcwd(), "env": dict(os.environ), "umask": umask,
        "encodings": [[getattr(s, "encoding", None), getattr(s, "errors", None)]
                      for s in streams],
    }).encode()
    socket.send_fds(conn, [_HEADER.pack(len(payload))], [0, 1, 2])
    conn.sendall(payload)


def forward(argv: list[str]) -> int | None:
    """Run ``ambrotor ARGV`` in the running daemon of this installation, if there is one.

    The daemon's copy gets this process's arguments, working directory, environment, umask
    and standard streams.

    Returns
    -------
    int or None
        The command's exit status; None if it was not handed over (no daemon for this
        installation and environment, ``AMBROTOR_DAEMON=off``, a ``daemon`` command, or a
        platform without the means): the caller then runs it in-process.
    """
    if (not argv or argv[0] == "daemon" or not supported()
            or os.environ.get(ENV_SWITCH, "").lower() in {"off", "0", "no", "false"}):
        return None
    try:
        sock_path = _paths(fingerprint(), runtime_dir())[0]
    except (OSError, DaemonError):
        return None
    if not sock_path.exists():
        return None
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        conn.connect(str(sock_path))
        _send_request(conn, argv)
    except OSError:  # a daemon that died without removing its socket: run here
        conn.close()
        return None
    return _await_status(conn)


def _await_status(conn: socket.socket) -> int:
    """Read the child's pid and exit status, passing Ctrl-C, SIGTERM and SIGHUP on to it."""
    child = None
    passed = []

    def pass_on(signum, frame):
        passed.append(signum)
        if child is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child, signum)

    handled = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {s: signal.signal(s, pass_on) for s in handled}
    reader = conn.makefile("rb")
    try:
        for line in reader:
            kind, _, value = line.decode().strip().partition(" ")
            if kind == "pid":
                child = int(value)
                for signum in passed:  # a signal that came before the pid
                    os.kill(child, signum)
            elif kind == "status":
                return int(value)
            elif kind == "signal":  # the command died of it: so does the caller
                for s in handled:
                    signal.signal(s, signal.SIG_DFL)
                os.kill(os.getpid(), int(value))
                return 128 + int(value)
    finally:
        reader.close()
        conn.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print("ambrotor: error: the daemon's process for this command ended without an exit "
          "status", file=sys.stderr)
    return 1


# --- the daemon -----------------------------------------------------------------------------

def _recv_exactly(conn: socket.socket, n: int) -> bytes:
    chunks, left = [], n
    while left:
        chunk = conn.recv(min(left, 1 << 16))
        if not chunk:
            raise ConnectionError("request cut short")
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _receive_request(conn: socket.socket) -> tuple[dict, list[int]]:
    header, fds, _, _ = socket.recv_fds(conn, _HEADER.size, 3)
    if len(header) != _HEADER.size or len(fds) != 3:
        for fd in fds:
            os.close(fd)
        raise ConnectionError("malformed request")
    return json.loads(_recv_exactly(conn, _HEADER.unpack(header)[0])), fds


def _adopt_streams(fds: list[int], encodings: list) -> None:
    """Make the caller's descriptors this process's standard streams."""
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
        os.close(fd)
    streams = []
    for fd, (encoding, errors) in enumerate(encodings):
        mode = "r" if fd == 0 else "w"
        line = fd == 2 or (fd == 1 and os.isatty(1))
        streams.append(open(fd, mode, buffering=1 if line and mode == "w" else -1,
                            encoding=encoding or "utf-8", errors=errors or "strict",
                            closefd=False))
    sys.stdin, sys.stdout, sys.stderr = streams
    sys.__stdin__, sys.__stdout__, sys.__stderr__ = streams


def _run_child(conn: socket.socket, request: dict, fds: list[int], run) -> None:
    """In the forked copy: become the caller's process, run the command, report, exit."""
    for s in (signal.SIGCHLD, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    _adopt_streams(fds, request["encodings"])
    os.chdir(request["cwd"])
    os.umask(request["umask"])
    os.environ.clear()
    os.environ.update(request["env"])
    sys.argv = ["ambrotor", *request["argv"]]
    conn.sendall(f"pid {os.getpid()}\n".encode())
    message = "status 1"
    try:
        status = run(request["argv"])
        message = f"status {0 if status is None else int(status)}"
    except SystemExit as exc:
        code = exc.code
        if code is None or isinstance(code, int):
            message = f"status {code or 0}"
        else:
            print(code, file=sys.stderr)
    except KeyboardInterrupt:
        traceback.print_exc()
        message = f"signal {int(signal.SIGINT)}"
    except BaseException:  # what Python would print for an uncaught exception
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        with contextlib.suppress(OSError):
            conn.sendall(f"{message}\n".encode())
        os._exit(0)


def _warm_up(run) -> None:
    """Import and load what commands use, by running ``simulate --json`` once, silently."""
    with open(os.devnull, "w") as null, contextlib.redirect_stdout(null), \
            contextlib.redirect_stderr(null):
        run(["simulate", "--json"])
        run(["design", "--json"])


def serve(key: str, idle_minutes: float = DEFAULT_IDLE_MINUTES) -> None:
    """Run the daemon of fingerprint ``key`` until idle, stopped or sent SIGTERM.

    Parameters
    ----------
    key : str
        The installation's :func:`fingerprint` (the socket's name).
    idle_minutes : float
        Exit after this long without a command, min.
    """
    from .app import main as run  # the whole command line, imported once here

    folder = runtime_dir(create=True)
    sock_path, record_path, _ = _paths(key, folder)
    _warm_up(run)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    with contextlib.suppress(FileNotFoundError):
        sock_path.unlink()
    listener.bind(str(sock_path))
    listener.listen(16)
    listener.settimeout(10.0)
    record = {"pid": os.getpid(), "key": key, "package": str(_PACKAGE),
              "python": sys.executable, "started": time.time(),
              "idle_minutes": idle_minutes, "commands": 0}

    def write_record():
        tmp = record_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(record), encoding="utf-8")
        tmp.replace(record_path)

    def finish(signum=None, frame=None):
        for path in (sock_path, record_path):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        os._exit(0)

    signal.signal(signal.SIGTERM, finish)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # children are reaped by the system
    write_record()
    last = time.monotonic()
    while time.monotonic() - last < idle_minutes * 60.0:
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            continue
        last = time.monotonic()
        try:
            conn.settimeout(10.0)
            request, fds = _receive_request(conn)
            conn.settimeout(None)
        except (OSError, ValueError):
            conn.close()
            continue
        if os.fork() == 0:
            listener.close()
            _run_child(conn, request, fds, run)
        for fd in fds:
            os.close(fd)
        conn.close()
        record["commands"] += 1
        write_record()
    finish()


# --- start, stop, status --------------------------------------------------------------------

def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _records(folder: Path) -> list[dict]:
    records = []
    for path in sorted(folder.glob("daemon-*.json")) if folder.exists() else []:
        with contextlib.suppress(OSError, ValueError):
            record = json.loads(path.read_text(encoding="utf-8"))
            if _alive(int(record["pid"])):
                records.append(record)
    return records


def status() -> dict:
    """The daemons of this user: ``{"folder", "fingerprint", "daemons": [...]}``.

    Each daemon's record: ``pid``, ``key`` (its fingerprint), ``package``, ``python``,
    ``started`` (Unix time, s), ``idle_minutes``, ``commands`` (how many it has run) and
    ``current`` (whether it serves this installation and environment).
    """
    if not supported():
        raise DaemonError("daemons need a POSIX system (Unix sockets and fork)")
    folder, key = runtime_dir(), fingerprint()
    daemons = [dict(r, current=r.get("key") == key) for r in _records(folder)]
    return {"folder": str(folder), "fingerprint": key, "daemons": daemons}


def start(idle_minutes: float = DEFAULT_IDLE_MINUTES,
          timeout_s: float = START_TIMEOUT_S) -> dict:
    """Start the daemon of this installation (or find it running); returns its record.

    Daemons of this installation started before its sources or settings changed, which
    can serve no command any more, are stopped first.

    Raises
    ------
    DaemonError
        On a platform without daemons, a bad ``idle_minutes``, or a daemon that did not
        answer within ``timeout_s`` (the message holds the end of its log).
    """
    if not supported():
        raise DaemonError("daemons need a POSIX system (Unix sockets and fork)")
    if not idle_minutes > 0:
        raise DaemonError(f"--idle-minutes must be > 0, got {idle_minutes}")
    folder, key = runtime_dir(create=True), fingerprint()
    for record in _records(folder):
        if record.get("key") == key:
            return dict(record, current=True, already_running=True)
    _terminate([r for r in _records(folder) if _same_installation(r)], folder)
    sock_path, record_path, log_path = _paths(key, folder)
    for path in (sock_path, record_path):  # left by a daemon that was killed
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "ambrotor.cli.daemon", key, repr(float(idle_minutes))],
            stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True, cwd=str(folder))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            break
        if record_path.exists() and sock_path.exists():
            record = json.loads(record_path.read_text(encoding="utf-8"))
            return dict(record, current=True, already_running=False)
        time.sleep(0.05)
    if proc.poll() is None:
        proc.terminate()
    tail = log_path.read_text(encoding="utf-8", errors="replace").strip().splitlines()[-1:]
    raise DaemonError("the daemon did not start" + (f": {tail[0]}" if tail else "")
                      + f" (log: {log_path})")


def _same_installation(record: dict) -> bool:
    """Whether a daemon was started from this package and interpreter (its sources or
    ``NUMBA_*`` settings may since have changed: then it can serve no command here)."""
    return record.get("package") == str(_PACKAGE) and record.get("python") == sys.executable


def _terminate(records: list[dict], folder: Path) -> list[int]:
    """SIGTERM these daemons and wait (up to 10 s) until they have removed their records."""
    for record in records:
        with contextlib.suppress(ProcessLookupError):
            os.kill(int(record["pid"]), signal.SIGTERM)
    paths = [_paths(record["key"], folder)[1] for record in records]
    deadline = time.monotonic() + 10.0
    while any(p.exists() for p in paths) and time.monotonic() < deadline:
        time.sleep(0.02)
    return [int(record["pid"]) for record in records]


def stop(every: bool = False) -> list[int]:
    """Stop the daemons of this installation, the current one and any started before its
    sources changed (``every``: all of this user's); returns their pids."""
    if not supported():
        raise DaemonError("daemons need a POSIX system (Unix sockets and fork)")
    folder = runtime_dir()
    return _terminate([r for r in _records(folder) if every or _same_installation(r)],
                      folder)


if __name__ == "__main__":  # the daemon process, started by start()
    serve(sys.argv[1], float(sys.argv[2]))
