"""The README's benchmark table and docs/performance.md give the figures of the committed
bench/results.json (the repository keeps the current figures only)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _int(x: float) -> str:
    """6182.1 -> '6 182' (the docs' thousands separator)."""
    return f"{round(x):,}".replace(",", " ")


def _ratios(wall: float, cpu: float, per_core: float) -> str:
    return f"{wall:.1f}× / {cpu:.1f}× / {per_core:.1f}×"


def _figures() -> list[str]:
    r = json.loads((ROOT / "bench" / "results.json").read_text(encoding="utf-8"))
    d = r["details"]
    cpu, core = r["batch_speedup_cpu_time"], r["batch_speedup_per_core"]
    return [
        r["date"][:10],
        f"{r['single_ms_per_simulated_s']:.2f} ms",
        f"{_int(d['single_sampled']['scipy_baseline_s'] * 1e3)} ms",
        f"{r['single_speedup_vs_scipy']:.0f}×",
        f"{_int(r['batch_runs_per_s'])} runs/s ({_int(r['batch_runs_per_cpu_s'])} per CPU-second)",
        f"{_int(d['batch']['jax_runs_per_s'])} runs/s",
        _ratios(r["batch_speedup_vs_jax"], cpu["jax"], core["jax"]),
        f"{_int(d['batch']['jax_naive']['runs_per_s'])} runs/s",
        _ratios(r["batch_speedup_vs_jax_naive"], cpu["jax_naive"], core["jax_naive"]),
        f"{_int(d['batch']['numpy_runs_per_s'])} runs/s",
        _ratios(r["batch_speedup_vs_numpy"], cpu["numpy"], core["numpy"]),
        f"{r['startup_s']:.2f} s / {r['startup_daemon_s']:.2f} s",
        f"{r['compile_s']:.1f} s / {r['compile_batch_s']:.1f} s",
    ]


def _section(path: Path, heading: str) -> str:
    text = path.read_text(encoding="utf-8")
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start:end if end >= 0 else None]


@pytest.mark.parametrize("page, heading", [
    ("README.md", "## Performance"),
    ("docs/performance.md", "### Simulator against scipy, NumPy and JAX"),
])
def test_benchmark_table_gives_the_committed_results(page, heading):
    section = _section(ROOT / page, heading)
    missing = [f for f in _figures() if f not in section]
    assert not missing, f"{page}: figures of bench/results.json not found: {missing}"
