"""The resident daemon (``ambrotor daemon``): a command run there is the command run here.

Every check compares the same command with ``AMBROTOR_DAEMON=off`` (in-process) and through
the daemon, and reads the daemon's command count to know that it did run there.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest
from conftest import DAEMON_COMMAND, daemon_commands, daemon_status

from ambrotor.cli import daemon

pytestmark = pytest.mark.skipif(not daemon.supported(), reason="daemons need POSIX")


def _run(args, env, cwd=None, off=False, timeout=300):
    env = {**env, "AMBROTOR_DAEMON": "off"} if off else env
    proc = subprocess.run([*DAEMON_COMMAND, *args], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def _both(args, env, cwd=None):
    """(in-process, through the daemon) results of one command; checks the daemon ran it."""
    before = daemon_commands(env)
    assert before >= 0, "no daemon serves this installation"
    here = _run(args, env, cwd, off=True)
    assert daemon_commands(env) == before
    there = _run(args, env, cwd)
    assert daemon_commands(env) == before + 1, "the command did not run in the daemon"
    return here, there


def test_simulate_json_is_the_same(daemon_env):
    here, there = _both(["simulate", "--json", "--duration", "0.05"], daemon_env)
    assert here[0] == there[0] == 0, (here[2], there[2])
    assert json.loads(there[1]) == json.loads(here[1])
    assert there[2] == here[2]


def test_files_land_in_the_callers_directory(daemon_env, tmp_path):
    """Relative paths are the caller's, and so is the umask (the sweep's output folder)."""
    umask = os.umask(0o027)
    try:
        for name, off in (("here", True), ("there", False)):
            folder = tmp_path / name
            folder.mkdir()
            status, _, err = _run(["simulate", "--duration", "0.02", "--csv", "run.csv"],
                                  daemon_env, cwd=folder, off=off)
            assert status == 0, err
            status, _, err = _run(["sweep", "--grid", "amplitude=1e-4", "--out", "o",
                                   "--json", "--no-figures"], daemon_env, cwd=folder, off=off)
            assert status == 0, err
    finally:
        os.umask(umask)
    here, there = tmp_path / "here", tmp_path / "there"
    assert (there / "run.csv").read_text() == (here / "run.csv").read_text()
    assert (there / "o").stat().st_mode & 0o777 == (here / "o").stat().st_mode & 0o777 == 0o750


@pytest.mark.parametrize("args", [
    ["simulate", "--config", "missing.toml"],       # library error, relative to the caller
    ["simulate", "--axis", "q"],                     # argparse error (SystemExit)
    ["campbell", "--points", "0"],
])
def test_errors_are_the_same(daemon_env, tmp_path, args):
    here, there = _both(args, daemon_env, cwd=tmp_path)
    assert there == here
    assert here[0] == 2 and here[2].count("\n") == 1 and "Traceback" not in here[2]


def test_environment_of_the_caller_is_used(daemon_env):
    """argparse wraps the help at ``COLUMNS``: the caller's value reaches the daemon's copy."""
    narrow, wide = ({**daemon_env, "COLUMNS": c} for c in ("50", "150"))
    here, there = _both(["simulate", "--help"], narrow)
    assert here == there and here[0] == 0
    wide_help = _run(["simulate", "--help"], wide)[1]
    assert len(there[1].splitlines()) > len(wide_help.splitlines()) + 5


def test_other_numba_settings_run_in_process(daemon_env):
    env = {**daemon_env, "NUMBA_BOUNDSCHECK": "0"}  # read when numba is imported
    assert daemon_commands(env) == -1
    before = daemon_commands(daemon_env)
    status, out, err = _run(["design", "--json"], env)
    assert status == 0, err and json.loads(out)["gains"]
    assert daemon_commands(daemon_env) == before


@pytest.fixture
def own_folder(tmp_path):
    folder = tmp_path / "w"
    folder.mkdir(mode=0o700)
    env = {**os.environ, "AMBROTOR_RUNTIME_DIR": str(folder)}
    yield folder, env
    _run(["daemon", "stop", "--all"], env)


def test_start_status_stop(own_folder):
    folder, env = own_folder
    assert _run(["daemon", "status"], env)[1] == "no daemon running\n"
    status, out, err = _run(["daemon", "start", "--idle-minutes", "5"], env)
    assert status == 0 and "daemon started" in out, err
    (record,) = daemon_status(env)["daemons"]
    assert record["current"] and record["idle_minutes"] == 5.0 and record["commands"] == 0
    status, out, _ = _run(["daemon", "start"], env)
    assert status == 0 and f"already running: pid {record['pid']}" in out
    assert (folder / f"daemon-{record['key']}.sock").exists()
    status, out, _ = _run(["daemon", "stop"], env)
    assert (status, out) == (0, f"stopped: pid {record['pid']}\n")
    assert daemon_status(env)["daemons"] == []
    assert sorted(p.suffix for p in folder.iterdir()) == [".log"]
    status, out, _ = _run(["daemon", "stop"], env)
    assert (status, out) == (0, "stopped: none\n")


def test_start_replaces_a_daemon_of_older_sources_or_settings(own_folder):
    """A daemon whose fingerprint no longer matches can serve nothing: ``start`` replaces
    it, ``stop`` stops it."""
    folder, env = own_folder
    assert _run(["daemon", "start"], env)[0] == 0
    (old,) = daemon_status(env)["daemons"]
    other = {**env, "NUMBA_BOUNDSCHECK": "0"}  # another fingerprint, as after an edit
    assert [d["current"] for d in daemon_status(other)["daemons"]] == [False]
    assert "serves other sources or settings" in _run(["daemon", "status"], other)[1]
    status, out, err = _run(["daemon", "start"], other)
    assert status == 0 and "daemon started" in out, err
    (new,) = daemon_status(other)["daemons"]
    assert new["current"] and new["pid"] != old["pid"] and new["key"] != old["key"]
    assert _run(["daemon", "stop"], env)[1] == f"stopped: pid {new['pid']}\n"


def test_killed_daemon_falls_back_and_restarts(own_folder):
    folder, env = own_folder
    assert _run(["daemon", "start"], env)[0] == 0
    (record,) = daemon_status(env)["daemons"]
    os.kill(record["pid"], signal.SIGKILL)
    deadline = time.monotonic() + 10
    while daemon_status(env)["daemons"] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert (folder / f"daemon-{record['key']}.sock").exists()  # left behind
    status, out, err = _run(["design", "--json"], env)             # runs in-process
    assert status == 0, err
    status, out, err = _run(["daemon", "start"], env)
    assert status == 0 and "daemon started" in out, err
    (again,) = daemon_status(env)["daemons"]
    assert again["pid"] != record["pid"]
    assert _run(["design", "--json"], env)[0] == 0
    assert daemon_status(env)["daemons"][0]["commands"] == 1


def test_idle_daemon_stops(own_folder):
    folder, env = own_folder
    assert _run(["daemon", "start", "--idle-minutes", "0.002"], env)[0] == 0
    deadline = time.monotonic() + 60  # it looks at its idle time every 10 s
    while daemon_status(env)["daemons"] and time.monotonic() < deadline:
        time.sleep(0.2)
    assert daemon_status(env)["daemons"] == []
    assert not list(folder.glob("*.sock"))


@pytest.mark.parametrize("args, part", [
    (["daemon", "start", "--idle-minutes", "0"], "--idle-minutes must be > 0"),
    (["daemon", "launch"], "invalid choice: 'launch'"),
])
def test_bad_arguments(own_folder, args, part):
    status, _, err = _run(args, own_folder[1])
    assert status == 2 and err.count("\n") == 1 and part in err, err


def test_folder_others_can_read_is_refused(own_folder):
    folder, env = own_folder
    folder.chmod(0o755)
    for action in ("start", "status", "stop"):
        status, _, err = _run(["daemon", action], env)
        assert status == 2 and err.count("\n") == 1 and "mode 0700" in err, err
    assert _run(["design", "--json"], env)[0] == 0  # commands run in-process
    folder.chmod(0o700)


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry))
    return found


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds the command's process in /proc")
def test_command_killed_in_the_daemon_is_one_error_line(daemon_env, tmp_path):
    """The caller of a command whose process in the daemon dies without a status (here
    SIGKILL) exits with status 1 and one line, not a hang or a traceback."""
    (daemon,) = [d for d in daemon_status(daemon_env)["daemons"] if d["current"]]
    assert _children(daemon["pid"]) == []
    env = {**daemon_env, "AMBROTOR_SWEEP_TEST_DELAY": "0.5"}  # a sweep of several seconds
    proc = subprocess.Popen([*DAEMON_COMMAND, "sweep", "--grid", "amplitude=1e-5:1e-4:40",
                             "--out", "o", "--no-progress"], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not _children(daemon["pid"]) and time.monotonic() < deadline:
            time.sleep(0.02)
        (child,) = _children(daemon["pid"])
        time.sleep(0.5)
        os.kill(child, signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert err.splitlines() == ["ambrotor: error: the daemon's process for this command "
                                "ended without an exit status"]
