"""The plan of a sweep: case index -> inputs.

Case ``i`` is grid point ``i // n`` (C order over the grid keys as written) and sample
``i % n``. Every random column is drawn once, whole, from a generator seeded by the sweep's
seed and the key, so a case's inputs depend on nothing but its index: chunk ``k`` covers the
fixed range ``[k*chunk, (k+1)*chunk)`` and gives the same rows on every engine, whatever the
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
import sys
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .. import __version__
from ..cases.packing import config_value
from ..config.errors import AmbrotorError
from ..config.machine import editable_dump
from ..control import design_controller
from ..sim.pack import pack_cases
from ..sim.simulate import Solver
from .schema import (
    FORMAT,
    STRING_KEYS,
    RandomDraw,
    SweepError,
    SweepSpec,
    Tolerance,
    resolve_config,
)

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass


@functools.lru_cache(maxsize=64)
def _uniforms(seed: int, tag: str, n: int) -> np.ndarray:
    """n uniform draws in the open interval (0, 1) of the stream (seed, tag)."""
    ss = np.random.SeedSequence([seed, zlib.crc32(tag.encode("utf-8"))])
    u = (np.random.default_rng(ss).integers(0, 2 ** 53, size=n, dtype=np.int64) + 0.5) * 2.0 ** -53
    u.setflags(write=False)
    return u


def _normal(u, low_z=None, high_z=None):
    """Standard normal quantiles of u, truncated to [low_z, high_z] by the inverse CDF."""
    from scipy.special import ndtr, ndtri

    lo = 0.0 if low_z is None else ndtr(low_z)
    hi = 1.0 if high_z is None else ndtr(high_z)
    return ndtri(lo + (hi - lo) * u)


def _draw_column(seed, key, draw: RandomDraw, n):
    u = _uniforms(seed, f"random:{key}", n)
    if draw.dist == "uniform":
        return draw.low + (draw.high - draw.low) * u
    if draw.dist == "normal":
        zl = None if draw.low is None else (draw.low - draw.mean) / draw.std
        zh = None if draw.high is None else (draw.high - draw.mean) / draw.std
        return draw.mean + draw.std * _normal(u, zl, zh)
    vals = np.array(draw.values, dtype=object if key in STRING_KEYS else float)
    return vals[np.minimum((u * len(vals)).astype(np.int64), len(vals) - 1)]


def _tolerance_column(seed, key, tol: Tolerance, n):
    """The standardised deviations: uniform in (-1, 1) or normal (truncated)."""
    u = _uniforms(seed, f"tolerance:{key}", n)
    if tol.dist == "uniform":
        return 2.0 * u - 1.0
    t = tol.truncate
    return _normal(u, None if t is None else -t, t)


_CASE_RE = re.compile(r"\(case (\d+)\)|^case (\d+):")


def global_case_numbers(message: str, offset: int) -> str:
    """Rewrite the chunk-relative case numbers of a pack_cases error to sweep case numbers."""
    def repl(m):
        if m.group(1) is not None:
            return f"(case {int(m.group(1)) + offset})"
        return f"case {int(m.group(2)) + offset}:"

    out = _CASE_RE.sub(repl, message)
    if out == message and "case" not in message:
        out = f"{message} (case {offset})" if offset else message
    return out


@dataclass
class SweepPlan:
    """A sweep on a machine: case index -> case table, chunks, identity.

    Attributes
    ----------
    spec : SweepSpec
    config : MachineConfig
    gains : ndarray
        Controller gains of the base configuration (held unless ``control.K*`` are swept).
    solver : Solver
    """

    spec: SweepSpec
    config: Any
    gains: np.ndarray
    solver: Any
    _fingerprint: str | None = field(default=None, repr=False)

    @property
    def n_cases(self) -> int:
        return self.spec.n_cases

    @property
    def chunk(self) -> int:
        return self.spec.options.chunk

    @property
    def n_chunks(self) -> int:
        return max(1, -(-self.n_cases // self.chunk))

    def chunk_bounds(self, k: int) -> tuple[int, int]:
        lo = k * self.chunk
        return lo, min(lo + self.chunk, self.n_cases)

    def identity(self) -> dict:
        """Everything the table depends on (JSON-ready); two equal identities give equal
        tables."""

        d = self.spec.data
        sweep = {k: v for k, v in d["sweep"].items()
                 if k in ("chunk", "duration", "seed")}
        return {"format": FORMAT, "version": __version__, "sweep": sweep, "grid": d["grid"],
                "fixed": d["fixed"], "random": d["random"], "tolerances": d["tolerances"],
                "solver": asdict(self.solver), "config": self.config.model_dump(mode="json"),
                "gains": [float(g) for g in self.gains]}

    @property
    def fingerprint(self) -> str:
        if self._fingerprint is None:
            text = json.dumps(self.identity(), sort_keys=True, allow_nan=False)
            self._fingerprint = hashlib.sha256(text.encode()).hexdigest()
        return self._fingerprint

    def task(self) -> dict:
        """The JSON-ready description a worker rebuilds this plan from (:func:`run_chunk`)."""
        # (the editable dump: a flexible rotor's computed mass and inertias must not be
        # given back to parse_config)
        return {"spec": self.spec.data, "config": editable_dump(self.config, mode="json"),
                "gains": [float(g) for g in self.gains], "fingerprint": self.fingerprint}

    def cases(self, lo: int, hi: int) -> dict:
        """The case table of cases ``lo .. hi-1``."""
        spec = self.spec
        idx = np.arange(lo, hi, dtype=np.int64)
        g, s = np.divmod(idx, spec.n_samples)
        table: dict = dict(spec.fixed)
        if spec.grid:
            sub = np.unravel_index(g, spec.shape)
            for (key, values), ix in zip(spec.grid.items(), sub):
                table[key] = values[ix]
        seed, n = spec.options.seed, spec.n_samples
        for key, draw in spec.random.items():
            table[key] = _draw_column(seed, key, draw, n)[s]
        for key, tol in spec.tolerances.items():
            if key in table:
                base = np.broadcast_to(np.asarray(table[key], dtype=float), idx.shape)
            else:
                base = np.full(idx.shape, config_value(self.config, key, self.gains))
            e = _tolerance_column(seed, key, tol, n)[s]
            table[key] = base * (1.0 + tol.rel * e) if tol.rel is not None else base + tol.abs * e
        if spec.options.duration is not None:
            table["duration"] = spec.options.duration
        return table

    def validate(self, block: int = 200_000) -> None:
        """Pack every case (without simulating it): a bad value fails now, naming its key
        and case, not hours into the sweep."""

        for lo in range(0, self.n_cases, block):
            hi = min(lo + block, self.n_cases)
            try:
                pack_cases(self.config, self.cases(lo, hi), gains=self.gains)
            except AmbrotorError as err:
                raise SweepError(global_case_numbers(str(err), lo)) from None


def make_plan(spec: SweepSpec, config=None) -> SweepPlan:
    """Bind a sweep to a machine (default: the one ``sweep.config`` names)."""

    config = resolve_config(spec) if config is None else config
    o = spec.options
    overrides = dict(method=o.method, dt=o.dt, substeps=o.substeps,
                     sampled=None if o.control is None else o.control == "sampled")
    try:
        solver = Solver.from_config(config, **overrides)
    except AmbrotorError as err:
        raise SweepError(f"sweep: {err}") from None
    gains = np.asarray(design_controller(config).gains, dtype=float)
    return SweepPlan(spec=spec, config=config, gains=gains, solver=solver)
