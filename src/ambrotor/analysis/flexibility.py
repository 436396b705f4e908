"""The flexible rotor's section of the design review: how far its bending modes are from
the running speed, whether the controller keeps them stable (continuous and sampled), and
whether the rigid-rotor assumption would have been adequate (the same machine's rigid
equivalent beside it)."""

from __future__ import annotations

import math

import numpy as np

from ..cases.scenarios import Scenario
from ..config import parse_config
from ..model.layout import P_OMEGA
from ..model.linear import closed_loop_matrix, sampled_closed_loop
from ..sim.pack import pack_run
from .modes import modes

__all__ = ["rigid_equivalent", "report_data", "RIGID_ADEQUATE_TOLERANCE"]

RIGID_ADEQUATE_TOLERANCE = 0.05
"""The rigid-rotor assumption counts as adequate when the flexible closed loop is stable
under the same control and its least-damped pole's real part is within this fraction of
the rigid equivalent's."""

_BENCH_SAMPLE_RATE_HZ = 10e3  # the L75 acquisition, when no [sampling] section is given


def rigid_equivalent(config):
    """The rigid rotor with the flexible one's mass, inertias, span and lever arms."""
    a, b, sa, sb = (abs(v) for v in config.levers)
    r = config.rotor
    data = config.model_dump()
    for key in ("shaft", "disk"):
        data.pop(key, None)
    data["rotor"].update(mass=r.mass, radial_inertia=r.radial_inertia,
                         axial_inertia=r.axial_inertia, bearing_span=a + b, bearing_a=a,
                         bearing_b=b, sensor_a=sa, sensor_b=sb, bearing_positions=None,
                         sensor_positions=None)
    return parse_config(data, source=f"{config.name} (rigid equivalent)")


def _params_at(config, rpm):
    p, _, _ = pack_run(config, Scenario("initial", amplitude=0.0))
    p = p.copy()
    p[P_OMEGA] = rpm * math.pi / 30.0
    return p


def _max_real(p) -> float:
    return float(np.max(np.linalg.eigvals(closed_loop_matrix(p)).real))


def report_data(config) -> dict | None:
    """Results and figures of the flexible-rotor section; None for a rigid rotor."""
    if config.shaft is None:
        return None
    speed = float(config.rotor.speed_rpm)
    res = modes(config, speed_rpm=speed)
    bending = [m for m in res.modes if m["kind"] == "bending" and m["whirl"] != "none"]
    flex_re = float(np.max(res.poles.real))  # (the closed loop modes() linearised)
    rigid_re = _max_real(_params_at(rigid_equivalent(config), speed))
    p = _params_at(config, speed)
    rate = (config.sampling.rate_hz if config.sampling is not None
            else _BENCH_SAMPLE_RATE_HZ)
    delay = config.sampling is not None and config.sampling.delay
    sampled = sampled_closed_loop(p, 1.0 / rate, delay)
    worst = sampled[np.argmax(sampled.real)]
    running_hz = speed / 60.0
    first = res.free_free_hz[0] if res.free_free_hz else None
    adequate = bool(flex_re < 0 and abs(flex_re - rigid_re)
                    <= RIGID_ADEQUATE_TOLERANCE * abs(rigid_re))
    results = {
        "free_free_hz": res.free_free_hz,
        "running_speed_hz": running_hz,
        "first_bending_over_running_speed": (first / running_hz
                                             if first and running_hz > 0 else None),
        "bending_modes": bending,
        "max_real_part": flex_re,
        "rigid_equivalent_max_real_part": rigid_re,
        "rigid_assumption_adequate": adequate,
        "sample_rate_hz": rate,
        "sampled_max_real_part": float(worst.real),
        "sampled_worst_frequency_hz": float(abs(worst.imag) / (2 * math.pi)),
        "sampled_stable": bool(worst.real < 0),
        "bearing_positions_m": list(config.rotor.bearing_positions),
        "sensor_positions_m": list(config.rotor.sensor_positions),
    }
    return {"results": results, "figures": {"mode_shapes": res.plot()}, "result": res}
