"""Sweeps and Monte Carlo: sweep files, reproducible cases, chunk files, resume after a kill,
the Dask engine on a real local cluster (scheduler and workers as processes on 127.0.0.1),
figures and the report section."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import daemon_commands

from ambrotor import Scenario, Solver, load_preset, stability_limit
from ambrotor.sweep import (
    TEST_DELAY_ENV,
    compute_table,
    load_sweep,
    make_plan,
    parse_sweep,
    read_sweep_file,
    read_table,
    report_data,
    run_sweep,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "sweeps"

# The small sweep of the engine and kill tests: 6 amplitudes x 10 draws (speed, gap and
# bias-current tolerances) = 60 cases in 12 chunks of 5, runs of 0.05 s.
SMALL = """
[sweep]
name = "small"
duration = 0.05
chunk = 5
seed = 3

[grid]
amplitude = {start = 1e-5, stop = 5e-4, num = 6}

[fixed]
scenario = "step"
axis = "xc"

[random]
n = 10
"rotor.speed_rpm" = {dist = "uniform", low = 0, high = 30000}

[tolerances]
n = 10
"bearing.gap" = {dist = "uniform", rel = 0.05}
"bearing.bias_current" = {dist = "normal", rel = 0.02, truncate = 3}
"""
SMALL_CHUNKS = 12
SMALL_CASES = 60


def run_cli(argv):
    """``ambrotor.cli.main(argv)`` in-process: (status, stdout, stderr)."""
    from ambrotor.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main([str(a) for a in argv])
        except SystemExit as exc:
            status = exc.code
    return status, out.getvalue(), err.getvalue()


def cli_command(*args):
    return [sys.executable, "-m", "ambrotor.cli", "sweep", *map(str, args)]


def wait_for(cond, timeout, what):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def chunk_files(out: Path) -> list:
    return sorted((out / "chunks").glob("[0-9]*.parquet"))


def assert_same_table(a, b):
    ta, tb = read_table(a), read_table(b)
    assert list(ta) == list(tb)
    differ = []
    for key in ta:
        try:
            np.testing.assert_array_equal(ta[key], tb[key], err_msg=key)
        except AssertionError:
            differ.append(key)
    if differ:
        cases = np.flatnonzero(ta[differ[0]] != tb[differ[0]])
        detail = {k: (ta[k][cases[:3]], tb[k][cases[:3]]) for k in differ}
        raise AssertionError(f"tables differ in {differ} at cases {cases}: {detail}")


def stop(proc, timeout=15):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout)


@pytest.fixture(scope="module")
def small_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sweepfile") / "small.toml"
    path.write_text(SMALL, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory, small_file):
    """The small sweep run uninterrupted on the local engine."""
    out = tmp_path_factory.mktemp("reference") / "out"
    summary = run_sweep(make_plan(load_sweep(small_file)), out)
    return {"out": out, "table": out / "table.parquet", "summary": summary}


# ------------------------------------------------------------------------------------------
# sweep files
# ------------------------------------------------------------------------------------------

def test_examples_parse():
    counts = {"step_speed": 100_000, "tolerances": 10_000, "gains": 26 * 19 * 50}
    for name, n in counts.items():
        spec = load_sweep(EXAMPLES / f"{name}.toml")
        assert spec.n_cases == n, name
        assert spec.options.name == name


BAD = [
    ("[sweeps]\nname = 'x'\n", "sweeps: unknown section; did you mean [sweep]?"),
    ("[grid]\n'rotor.speedrpm' = [1, 2]\n",
     'grid."rotor.speedrpm": unknown case key; did you mean rotor.speed_rpm?'),
    ("[grid]\namplitude = {start = 1e-5, stop = 1e-4, num = 0}\n", 'grid.amplitude.num = 0'),
    ("[grid]\namplitude = {start = 0, stop = 1e-4, num = 5, spacing = 'log'}\n",
     "grid.amplitude: a log spacing needs start > 0"),
    ("[grid]\namplitude = {start = 1e-5, stop = 1e-4, number = 5}\n",
     "grid.amplitude.num: missing key"),
    ("[grid]\naxis = ['xc', 'zz']\n", "grid.axis[1] = 'zz': unknown"),
    ("[grid]\namplitude = []\n", "grid.amplitude: empty list"),
    ("[grid]\namplitude = 'big'\n", "grid.amplitude = 'big': must be a list"),
    ("[fixed]\naxis = 3\n", "fixed.axis = 3: must be a string"),
    ("[fixed]\namplitude = 'x'\n", "fixed.amplitude = 'x': must be a number"),
    ("[sweep]\nchunk = 0\n", "sweep.chunk = 0"),
    ("[sweep]\nchunk = 1.5\n", "sweep.chunk = 1.5"),
    ("[sweep]\ncolour = 1\n", "sweep.colour: unknown key"),
    ("[sweep]\nworst_by = 'speed'\n", "sweep.worst_by = 'speed': unknown"),
    ("[sweep]\nmap = ['amplitude', 'rotor.speed_rpm']\n[grid]\namplitude = [1e-5, 2e-5]\n",
     "sweep.map: 'rotor.speed_rpm' is not a numeric [grid] key"),
    ("[random]\nn = 5\n'rotor.speed_rpm' = {dist = 'uniform', low = 1}\n",
     'random."rotor.speed_rpm": high: missing key'),
    ("[random]\nn = 5\n'rotor.speed_rpm' = {dist = 'uniform', low = 2, high = 1}\n",
     "need low < high"),
    ("[random]\n'rotor.speed_rpm' = {dist = 'uniform', low = 0, high = 1}\n",
     "random.n: missing key"),
    ("[random]\nn = 5\naxis = {dist = 'uniform', low = 0, high = 1}\n",
     "random.axis: axis takes strings"),
    ("[tolerances]\nn = 5\n'bearing.gap' = {rel = 0.05, abs = 1e-6}\n",
     'tolerances."bearing.gap": give exactly one of rel'),
    ("[tolerances]\nn = 5\n'bearing.gap' = {dist = 'gauss', rel = 0.05}\n",
     'tolerances."bearing.gap".dist'),
    ("[tolerances]\nn = 5\namplitude = {rel = 0.05}\n",
     "tolerances.amplitude: a tolerance on amplitude needs its nominal value"),
    ("[random]\nn = 5\n'rotor.speed_rpm' = {dist = 'uniform', low = 0, high = 1}\n"
     "[tolerances]\nn = 6\n'bearing.gap' = {rel = 0.05}\n",
     "tolerances.n = 6: must equal random.n = 5"),
    ("[grid]\namplitude = [1e-5]\n[fixed]\namplitude = 2e-5\n",
     "fixed.amplitude: already given in [grid]"),
    ("[grid]\n'bearing.gap' = [-1e-4, 5e-4]\n",
     "bearing.gap = -0.0001 (case 0): must be greater than 0"),
    ("[grid]\namplitude = [1e-5, 1e-4, 6e-4]\n[fixed]\nscenario = 'step'\n",
     "amplitude = 0.0006 (case 2)"),
    ("[grid\n", "not valid TOML"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[m[:40] for _, m in BAD])
def test_bad_sweep_files_give_one_line_naming_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    status, stdout, stderr = run_cli(["sweep", path, "--out", tmp_path / "out"])
    assert status == 2, stderr
    assert stderr.count("\n") == 1 and stderr.startswith("ambrotor: error: "), stderr
    assert message in stderr, stderr
    assert not (tmp_path / "out" / "table.parquet").exists()


def test_bad_command_line_values(tmp_path):
    for args, message in ((["--grid", "amplitude=1e-5:2e-5"], "--grid amplitude=1e-5:2e-5"),
                          (["--grid", "amplitude"], "expected KEY=VALUE"),
                          (["--tol", "bearing.gap=5"], "expected uniform|normal"),
                          (["--samples", "4", "--grid", "amplitude=1e-5,2e-5"], "--samples"),
                          ([], "nothing to sweep")):
        status, _, stderr = run_cli(["sweep", *args, "--out", tmp_path / "o"])
        assert status == 2 and message in stderr and stderr.count("\n") == 1, stderr


# ------------------------------------------------------------------------------------------
# cases: deterministic, independent of the chunking
# ------------------------------------------------------------------------------------------

def test_cases_depend_only_on_their_index(small_file):
    plan = make_plan(load_sweep(small_file))
    whole = plan.cases(0, SMALL_CASES)
    for lo, hi in ((0, 7), (7, 31), (31, 60), (59, 60)):
        part = plan.cases(lo, hi)
        for key in ("amplitude", "rotor.speed_rpm", "bearing.gap", "bearing.bias_current"):
            np.testing.assert_array_equal(part[key], whole[key][lo:hi])
    # grid point i // n, draw i % n: the same 10 draws under every amplitude
    amp = whole["amplitude"].reshape(6, 10)
    assert np.all(amp == amp[:, :1])
    speed = whole["rotor.speed_rpm"].reshape(6, 10)
    assert np.all(speed == speed[:1])
    assert len(np.unique(speed[0])) == 10 and speed.min() >= 0 and speed.max() < 30000
    gap = whole["bearing.gap"] / 5.75e-4 - 1
    assert np.all(np.abs(gap) <= 0.05) and np.std(gap[:10]) > 0.005
    bias = whole["bearing.bias_current"] / 0.1 - 1
    assert np.all(np.abs(bias) <= 0.06)


def test_table_is_the_same_whatever_the_chunking(small_file):
    base = load_sweep(small_file).data
    tables = []
    for chunk in (7, 60):
        data = json.loads(json.dumps(base))
        data["sweep"]["chunk"] = chunk
        tables.append(compute_table(make_plan(parse_sweep(data))))
    for key in tables[0]:
        np.testing.assert_array_equal(tables[0][key], tables[1][key], err_msg=key)


def test_seed_and_distributions():
    spec = {"sweep": {"seed": 1}, "fixed": {"amplitude": 1e-4},
            "random": {"n": 4000, "load_x": {"dist": "normal", "mean": 0, "std": 2, "low": -1,
                                             "high": 5},
                       "axis": {"dist": "choice", "values": ["xc", "yc"]}},
            "tolerances": {"n": 4000, "bearing.turns": {"dist": "normal", "abs": 3},
                           "amplitude": {"rel": 0.1}}}
    a = make_plan(parse_sweep(spec)).cases(0, 4000)
    assert a["load_x"].min() >= -1 and a["load_x"].max() <= 5
    assert set(a["axis"]) == {"xc", "yc"}
    assert abs(np.mean(a["axis"] == "xc") - 0.5) < 0.05
    assert abs(np.std(a["bearing.turns"] - 182) - 3) < 0.3
    assert np.all(np.abs(a["amplitude"] / 1e-4 - 1) <= 0.1)
    spec["sweep"]["seed"] = 2
    b = make_plan(parse_sweep(spec)).cases(0, 4000)
    assert not np.array_equal(a["load_x"], b["load_x"])


# ------------------------------------------------------------------------------------------
# the local engine, the folder, the command line
# ------------------------------------------------------------------------------------------

def test_local_sweep_folder_and_summary(reference):
    out, s = reference["out"], reference["summary"]
    assert len(chunk_files(out)) == SMALL_CHUNKS
    for name in ("manifest.json", "table.parquet", "summary.json", "worst.csv",
                 "histograms.png", "histograms.svg"):
        assert (out / name).exists(), name
    # one grid key only (the speed is drawn at random): no map over two grid values
    assert not (out / "stability_map.png").exists()
    table = read_table(reference["table"])
    assert np.array_equal(table["case"], np.arange(SMALL_CASES))
    for key in ("amplitude", "rotor.speed_rpm", "bearing.gap", "stable", "overshoot",
                "peak_current", "touchdown_axis", "scenario", "bearing.turns"):
        assert key in table
    assert s["cases"] == SMALL_CASES and s["chunks_run"] == SMALL_CHUNKS
    # steps above ~0.4 mm touch down: the two largest amplitudes are unstable
    assert s["unstable"] == int((~table["stable"]).sum())
    assert not table["stable"][table["amplitude"] > 4.5e-4].any()
    assert table["stable"][table["amplitude"] < 3e-4].all()
    assert s["worst"][0]["stable"] is False
    assert json.loads((out / "summary.json").read_text())["cases"] == SMALL_CASES


def test_cli_json_summary_and_refusal_to_overwrite(tmp_path, small_file, reference):
    out = tmp_path / "o"
    status, stdout, stderr = run_cli(["sweep", small_file, "--out", out, "--json",
                                      "--no-figures"])
    assert status == 0, stderr
    s = json.loads(stdout)
    for key in ("cases", "unstable", "wall_time_s", "output"):
        assert key in s
    assert s["cases"] == SMALL_CASES and Path(s["output"]) == out / "table.parquet"
    assert_same_table(s["output"], reference["table"])
    status, _, stderr = run_cli(["sweep", small_file, "--out", out])
    assert status == 2 and "--resume" in stderr
    # a finished sweep resumed: nothing re-run, same table
    status, stdout, _ = run_cli(["sweep", small_file, "--out", out, "--resume", "--json"])
    assert status == 0 and json.loads(stdout)["chunks_run"] == 0
    # a different sweep in the same folder is refused, naming what changed
    status, _, stderr = run_cli(["sweep", small_file, "--out", out, "--resume", "--seed", "4"])
    assert status == 2 and "sweep.seed" in stderr, stderr
    status, stdout, _ = run_cli(["sweep", small_file, "--out", out, "--overwrite", "--seed",
                                 "4", "--json", "--no-figures"])
    assert status == 0 and json.loads(stdout)["chunks_run"] == SMALL_CHUNKS


def test_cli_grid_from_the_command_line(tmp_path):
    status, stdout, stderr = run_cli([
        "sweep", "--grid", "amplitude=1e-5:4e-4:4", "--grid", "rotor.speed_rpm=0,20000",
        "--set", "axis=yc", "--duration", "0.05", "--name", "cl", "--out", tmp_path / "cl"])
    assert status == 0, stderr
    assert "sweep cl: 8 cases, 0 unstable" in stdout
    table = read_table(tmp_path / "cl" / "table.parquet")
    assert set(table["axis"]) == {"yc"} and len(table["case"]) == 8
    # two grid keys: the stability map over them
    for name in ("stability_map.png", "stability_map.svg", "histograms.png"):
        assert (tmp_path / "cl" / name).exists(), name


def test_cli_control_option_selects_the_sampled_controller(tmp_path):
    """--control sampled gives the batch API's sampled-controller indices, which differ
    from the continuous ones (the held voltage is a delay of up to one period)."""
    from ambrotor import Solver, simulate_batch

    amplitudes = [1e-4, 4e-4]
    status, _, stderr = run_cli([
        "sweep", "--grid", "amplitude=1e-4,4e-4", "--duration", "0.05", "--control",
        "sampled", "--no-figures", "--name", "ctl", "--out", tmp_path / "ctl"])
    assert status == 0, stderr
    table = read_table(tmp_path / "ctl" / "table.parquet")
    cfg = load_preset("l75")
    cases = {"scenario": "step", "amplitude": amplitudes, "duration": 0.05}
    sampled = simulate_batch(cfg, cases, solver=Solver.from_config(cfg, sampled=True))
    continuous = simulate_batch(cfg, cases, solver=Solver.from_config(cfg, sampled=False))
    np.testing.assert_array_equal(np.asarray(table["peak_current"]),
                                  sampled.indices["peak_current"])
    assert not np.allclose(sampled.indices["peak_current"], continuous.indices["peak_current"],
                           rtol=1e-6, atol=0.0)
    status, _, stderr = run_cli(["sweep", "--grid", "amplitude=1e-4", "--control", "zoh",
                                 "--out", tmp_path / "bad"])
    assert status == 2 and "--control" in stderr


# ------------------------------------------------------------------------------------------
# nothing lost: Ctrl-C, a killed client
# ------------------------------------------------------------------------------------------

def _slow_env(delay="0.3", base=None):
    return {**(os.environ if base is None else base), TEST_DELAY_ENV: delay,
            "PYTHONWARNINGS": "ignore"}


@pytest.mark.parametrize("where", ["in-process", "daemon"])
def test_ctrl_c_then_resume(tmp_path, small_file, reference, where, request):
    """Ctrl-C stops the sweep with its chunks kept, run here or handed to the ``ambrotor
    daemon`` (the command the terminal signals passes the signal on)."""
    out = tmp_path / "o"
    base = request.getfixturevalue("daemon_env") if where == "daemon" else None
    before = daemon_commands(base) if base else None
    proc = subprocess.Popen(cli_command(small_file, "--out", out, "--no-progress"),
                            env=_slow_env(base=base), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: len(chunk_files(out)) >= 1 or proc.poll() is not None, 120,
                 "the first chunk file")
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=30)
    finally:
        stop(proc)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume" in stderr
    assert 1 <= len(chunk_files(out)) < SMALL_CHUNKS
    if base:
        assert daemon_commands(base) == before + 1
    status, stdout, stderr = run_cli(["sweep", small_file, "--out", out, "--resume", "--json",
                                      "--no-figures"])
    assert status == 0, stderr
    assert_same_table(out / "table.parquet", reference["table"])


def _kill_after_two_chunks(command, out: Path, env) -> None:
    """Run a sweep client and SIGKILL it once two chunk files are in ``out``."""
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: len(chunk_files(out)) >= 2 or proc.poll() is not None, 120,
                 "two chunk files")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        stop(proc)


def test_killed_client_resumes_with_only_the_missing_chunks(tmp_path, small_file, reference):
    out = tmp_path / "o"
    _kill_after_two_chunks(cli_command(small_file, "--out", out, "--no-progress"), out,
                           _slow_env())
    kept = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in chunk_files(out)}
    assert 2 <= len(kept) < SMALL_CHUNKS and not (out / "table.parquet").exists()
    status, stdout, stderr = run_cli(["sweep", small_file, "--out", out, "--resume", "--json",
                                      "--no-figures"])
    assert status == 0, stderr
    s = json.loads(stdout)
    assert s["chunks_reused"] == len(kept) and s["chunks_run"] == SMALL_CHUNKS - len(kept)
    for p in chunk_files(out):  # the finished chunks were not written again
        if p.name in kept:
            assert (p.stat().st_ino, p.stat().st_mtime_ns) == kept[p.name]
    assert not list((out / "chunks").glob(".*"))
    assert_same_table(out / "table.parquet", reference["table"])


# ------------------------------------------------------------------------------------------
# the Dask engine on a real local cluster
# ------------------------------------------------------------------------------------------

def _spawn(args, log: Path, env):
    fh = open(log, "wb")
    try:
        return subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)
    finally:
        fh.close()


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler and one worker (one thread) as separate processes on 127.0.0.1; every
    chunk on it sleeps 0.25 s first, so that kills land mid-sweep."""
    distributed = pytest.importorskip("distributed")
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    env = {**_slow_env("0.25"), "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = []

    def worker(name):
        p = _spawn([sys.executable, "-m", "dask", "worker", "--scheduler-file", str(sched_file),
                    "--nworkers", "1", "--nthreads", "1", "--no-nanny", "--no-dashboard",
                    "--host", "127.0.0.1", "--name", name, "--death-timeout", "60"],
                   folder / f"{name}.log", env)
        procs.append(p)
        return p

    procs.append(_spawn([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                         "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                        folder / "scheduler.log", env))
    client = None
    try:
        wait_for(sched_file.exists, 60, "the scheduler file")
        worker("steady")
        client = distributed.Client(scheduler_file=str(sched_file), timeout=30)
        client.wait_for_workers(1, timeout=90)
        yield {"file": sched_file, "client": client, "worker": worker, "dir": folder}
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=10)
        for p in reversed(procs):
            stop(p)


def _worker_address(client, name):
    for addr, info in client.scheduler_info()["workers"].items():
        if info.get("name") == name:
            return addr
    return None


def test_dask_engine_gives_the_local_table(tmp_path, small_file, reference, dask_cluster):
    from ambrotor import DaskEngine

    out = tmp_path / "o"
    s = run_sweep(make_plan(load_sweep(small_file)), out,
                  engine=DaskEngine(str(dask_cluster["file"])), figures=False)
    assert s["engine"] == "dask" and s["chunks_run"] == SMALL_CHUNKS
    assert_same_table(out / "table.parquet", reference["table"])
    status, _, stderr = run_cli(["sweep", small_file, "--out", tmp_path / "x",
                                 "--scheduler", "tcp://127.0.0.1:9", "--no-figures"])
    assert status == 2 and "cannot connect" in stderr and stderr.count("\n") == 1, stderr


def test_dask_killed_worker_and_killed_client(tmp_path, small_file, reference, dask_cluster):
    client = dask_cluster["client"]
    # 1. a worker killed mid-chunk: the scheduler re-runs its chunk on the other worker
    victim = dask_cluster["worker"]("victim")
    client.wait_for_workers(2, timeout=90)
    addr = _worker_address(client, "victim")
    out = tmp_path / "w"
    proc = subprocess.Popen(cli_command(small_file, "--out", out, "--json", "--no-figures",
                                        "--scheduler", dask_cluster["file"]),
                            env=_slow_env("0"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert addr is not None, "the victim worker did not register"
    busy = {}
    try:
        def victim_busy():
            if proc.poll() is not None:
                return True
            busy["keys"] = list(client.processing([addr]).get(addr, ()))
            return len(chunk_files(out)) >= 1 and bool(busy["keys"])

        wait_for(victim_busy, 120, "a chunk on the victim worker")
        assert proc.poll() is None, "the sweep finished before the victim got a chunk"
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(30)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        stop(proc)
    assert victim.returncode == -signal.SIGKILL
    assert proc.returncode == 0, stderr
    assert json.loads(stdout)["chunks_run"] == SMALL_CHUNKS
    assert_same_table(out / "table.parquet", reference["table"])
    # the proof that it died mid-chunk: a chunk it was processing when it was killed went
    # to "processing" twice in the scheduler's log (lost with the worker, then re-run)
    stories = client.run_on_scheduler(
        lambda dask_scheduler, keys: {k: [t[2] for t in dask_scheduler.story(k)
                                          if t[0] == k] for k in keys},
        keys=busy["keys"])
    rerun = [k for k, finishes in stories.items() if finishes.count("processing") >= 2]
    assert rerun, f"no chunk of the victim was re-run: {stories}"

    # 2. the client killed mid-sweep, then resumed on the cluster
    out = tmp_path / "c"
    _kill_after_two_chunks(cli_command(small_file, "--out", out, "--no-progress",
                                       "--scheduler", dask_cluster["file"]), out, _slow_env("0"))
    kept = len(chunk_files(out))
    assert 2 <= kept < SMALL_CHUNKS
    status, stdout, stderr = run_cli(["sweep", small_file, "--out", out, "--resume", "--json",
                                      "--no-figures", "--scheduler", dask_cluster["file"]])
    assert status == 0, stderr
    assert json.loads(stdout)["chunks_reused"] == kept
    assert_same_table(out / "table.parquet", reference["table"])


def test_dask_gains_sweep_gives_the_local_table(tmp_path, dask_cluster):
    """Per-case gains through Dask: the reduced gains.toml sweep gives the local table."""
    from ambrotor import DaskEngine

    data = read_sweep_file(EXAMPLES / "gains.toml")
    data["grid"]["control.K2"]["num"] = 3
    data["grid"]["control.K3"]["num"] = 2
    data["tolerances"]["n"] = 2
    data["sweep"].update(chunk=4, duration=0.1)
    plan = make_plan(parse_sweep(data, source=EXAMPLES))
    run_sweep(plan, tmp_path / "local", figures=False)
    s = run_sweep(plan, tmp_path / "dask", engine=DaskEngine(str(dask_cluster["file"])),
                  figures=False)
    assert s["engine"] == "dask" and s["cases"] == 12
    assert_same_table(tmp_path / "dask" / "table.parquet", tmp_path / "local" / "table.parquet")
    table = read_table(tmp_path / "dask" / "table.parquet")
    assert 0 < table["stable"].sum() < 12  # stable and unstable cases both went through Dask


# ------------------------------------------------------------------------------------------
# figures, the report section, scale
# ------------------------------------------------------------------------------------------

def _assert_grid_limit(found, grid, limit):
    """``found`` is the largest grid amplitude at or below the bisected limit, and the next
    grid amplitude lies at or beyond the first unstable one."""
    below = grid[grid <= limit.amplitude * (1 + 1e-12)]
    assert found == pytest.approx(below.max(), rel=1e-12)
    above = grid[grid > below.max() * (1 + 1e-12)]
    assert above.min() >= limit.first_unstable * (1 - 1e-12)


def test_report_data():
    from ambrotor.report.render import figure_png, render_section

    sec = report_data(load_preset("l75"))
    assert set(sec) == {"results", "figures"}
    page = render_section("sweep", load_preset("l75"), sec["results"],
                          {k: figure_png(f) for k, f in sec["figures"].items()})
    for stem in sec["figures"]:
        assert f'data-figure="{stem}"><img src="data:image/png;base64,' in page
    assert page.lstrip().startswith('<section id="sweep">\n<h2>')
    r = sec["results"]
    json.dumps(r, allow_nan=False)
    assert r["tolerances"]["cases"] == 10_000
    assert r["map_xc"]["cases"] == 97 * 61 and r["map_theta"]["cases"] == 97 * 61
    # the xc step of the symmetric rotor excites no tilt, so its limit does not depend on
    # the speed: the same at every speed of the map, and the largest grid amplitude below
    # the limit the bisection finds (continuous control, as the map)
    config = load_preset("l75")
    limits = r["map_xc"]["largest_stable_amplitude"]
    assert len(limits) == len(r["map_xc"]["speed_rpm"]) and len(set(limits)) == 1
    _assert_grid_limit(limits[0], np.linspace(0.02, 0.98, 97) * config.bearing.clearance,
                       stability_limit(config, Scenario("step", "xc"), duration=0.3,
                                       rel_tol=1e-3))
    tol = r["tolerances"]
    assert tol["indices"]["overshoot"]["count"] == tol["cases"] - tol["unstable"]


@pytest.mark.slow
def test_scale_100k_stability_map(tmp_path):
    """The 100 000-case map of examples/sweeps/step_speed.toml on the local engine. Not a
    timed assertion (the README states the measured figure); it checks the table."""
    out = tmp_path / "map"
    s = run_sweep(make_plan(load_sweep(EXAMPLES / "step_speed.toml")), out)
    print(f"\n100k stability map: {s['wall_time_s']:.1f} s, {s['cases_per_s']:.0f} cases/s")
    assert s["cases"] == 100_000 and (out / "stability_map.png").exists()
    table = read_table(out / "table.parquet")
    limit = table["amplitude"][table["stable"]].max()
    _assert_grid_limit(limit, np.linspace(1e-5, 5.5e-4, 100),
                       stability_limit(load_preset("l75"), Scenario("step", "xc"),
                                       duration=0.3, rel_tol=1e-3,
                                       solver=Solver(sampled=True)))


# --- flexible rotors ---------------------------------------------------------------------------

MACHINES = Path(__file__).resolve().parents[2] / "examples"


def test_a_flexible_rotor_sweeps_as_its_single_runs():
    """The worker rebuilds the machine from the plan's task: a flexible rotor's computed
    mass and inertias must not be given back to the configuration."""
    from ambrotor import load_config, simulate

    cfg = load_config(MACHINES / "l75_flexible" / "l75_flexible.toml")
    spec = parse_sweep({"sweep": {"duration": 0.05},
                        "grid": {"amplitude": {"start": 2e-5, "stop": 1e-4, "num": 2}},
                        "fixed": {"scenario": "step", "axis": "xc"}})
    table = compute_table(make_plan(spec, cfg))
    assert len(table["case"]) == 2
    for k, amp in enumerate(table["amplitude"]):
        r = simulate(cfg, Scenario("step", "xc", float(amp)), duration=0.05)
        assert bool(table["stable"][k]) == r.indices.stable
        assert table["peak_displacement"][k] == pytest.approx(r.indices.peak_displacement,
                                                              rel=1e-9)


def test_the_reports_tilt_map_stays_inside_the_clearance_of_a_flexible_rotor():
    """The stability map of a tilt step ends 2 % inside the clearance at the farther
    bearing (the UFU rig's is 11 % further from the centre of mass than half the span)."""
    from ambrotor import load_config
    from ambrotor.cases.packing import tilt_lever
    from ambrotor.sweep.report import report_specs

    cfg = load_config(MACHINES / "ufu_rig" / "ufu_rig.toml")
    stop = report_specs(cfg)["map_theta"]["grid"]["amplitude"]["stop"]
    assert stop * tilt_lever(cfg) == pytest.approx(0.98 * cfg.bearing.clearance, rel=1e-12)
    assert stop * 0.5 * cfg.rotor.bearing_span < 0.9 * cfg.bearing.clearance
