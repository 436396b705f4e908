"""Many runs at once: columns of case values packed into the arrays of the compiled batch.

A *case table* is a mapping from a key to one value per case (or one value for all). Keys are

* numeric configuration values, by their dotted TOML path (:data:`CONFIG_KEYS`):
  ``rotor.speed_rpm``, ``bearing.gap``, ``control.K2``, ``load.operating_x``, ...;
* the disturbance: ``scenario`` (kind or built-in name), ``axis``, ``amplitude`` (SI),
  ``duration`` (s), ``load_x``/``load_y`` (N, overriding the scenario's load), ``start``;
  a sensor injection (a sinusoid added to one bearing axis's displacement signal, the
  excitation of ISO 14839-3): ``injection.axis`` (0..3 for xA, xB, yA, yB),
  ``injection.amplitude`` (m), ``injection.frequency_hz`` (Hz); ``run``: an identifier
  per case that keys its sensor noise (default: the case number).

The controller gains are those of the base configuration, given to :func:`pack_table`
(:func:`ambrotor.sim.pack.pack_cases` designs them once on the configuration; this layer sits
below the controller design, which packs runs itself), unless ``control.K1``..``control.K4``
are columns: a tolerance study varies the hardware under a fixed controller. Values are
validated as the configuration would be, vectorised; errors name the key and the first bad
case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config.errors import ConfigError, ScenarioError
from ..model.flexible import flexible_rows
from ..model.gains import derivative_filter_rate
from ..model.layout import (
    COORDINATES,
    N_KMAT,
    N_PARAMS,
    N_STATES,
    NB_MAX,
    P_A,
    P_ANTIWINDUP,
    P_B,
    P_CLEARANCE,
    P_COIL_EXACT,
    P_COUPLE,
    P_DERIV_RATE,
    P_ECC,
    P_FLEX_U,
    P_FX,
    P_FY,
    P_GAP,
    P_GX,
    P_GY,
    P_I0,
    P_I_FLOOR,
    P_I_MAX,
    P_INJ_AMP,
    P_INJ_AXIS,
    P_INJ_OMEGA,
    P_JA,
    P_JR,
    P_K0,
    P_K1,
    P_K2,
    P_K3,
    P_K4,
    P_KMAT,
    P_MASS,
    P_OMEGA,
    P_R,
    P_REF_PH,
    P_REF_TH,
    P_REF_XC,
    P_REF_YC,
    P_SENSOR_A,
    P_SENSOR_B,
    P_TORQUE_SIGN,
    P_U_MAX,
    S_EX,
    VARIANT_TORQUE_SIGN,
    derive_params,
    extend_states,
)
from ..model.linear import static_equilibria
from ..model.magnet import electromagnet_constant
from ..solvers import metrics
from .scenarios import BUILTIN_SCENARIOS, DEFAULT_AMPLITUDE, KINDS

__all__ = ["CONFIG_KEYS", "DISTURBANCE_KEYS", "PackedCases", "check_case_keys", "pack_table",
           "config_value", "tilt_lever"]

# key -> (lower bound, strictly greater?) ; None: any finite value
CONFIG_KEYS = {
    "rotor.mass": (0.0, True),
    "rotor.bearing_span": (0.0, True),
    "rotor.radial_inertia": (0.0, True),
    "rotor.axial_inertia": (0.0, True),
    "rotor.speed_rpm": (0.0, False),
    "rotor.eccentricity": (0.0, False),
    "rotor.gravity_x": None,
    "rotor.gravity_y": None,
    "bearing.gap": (0.0, True),
    "bearing.bias_current": (0.0, True),
    "bearing.resistance": (0.0, True),
    "bearing.turns": (0.0, True),
    "bearing.flux_area": (0.0, True),
    "bearing.coil_angle": (0.0, False),
    "bearing.flux_loss_factor": (0.0, True),
    "bearing.backup_clearance": (0.0, True),
    "control.K1": None,
    "control.K2": None,
    "control.K3": None,
    "control.K4": None,
    "load.operating_x": None,
    "load.operating_y": None,
}
DISTURBANCE_KEYS = (
    "scenario", "axis", "amplitude", "duration", "load_x", "load_y", "start", "run",
    "injection.axis", "injection.amplitude", "injection.frequency_hz",
)
_AXIS_ORDER = ("xc", "yc", "theta", "phi")
_REF_ROWS = (P_REF_XC, P_REF_YC, P_REF_TH, P_REF_PH)


def config_value(config, key: str, gains=None) -> float:
    """The value of a numeric case key in a configuration (gains: the resolved ones)."""
    section, name = key.split(".")
    if key in ("rotor.gravity_x", "rotor.gravity_y"):
        return float(config.rotor.gravity["xy".index(name[-1])])
    if key in ("load.operating_x", "load.operating_y"):
        return float(config.load.operating["xy".index(name[-1])])
    if section == "control":
        return float(gains["K1 K2 K3 K4".split().index(name)])
    if key == "bearing.backup_clearance":
        return float(config.bearing.clearance)
    return float(getattr(getattr(config, section), name))


@dataclass(frozen=True)
class PackedCases:
    """The arrays of N runs for :func:`ambrotor.sim.simulate.simulate_arrays`.

    Attributes
    ----------
    p : ndarray, shape (N_PARAMS, N)
    y0 : ndarray, shape (ns, N)
        Initial states; ns = layout.n_states(p): 16, or 24 where the exact coil model or
        a derivative filter needs the extension rows.
    spec : ndarray, shape (N_SPEC, N)
    columns : dict
        The case inputs, each an array of N values (strings for scenario/axis/start).
    """

    p: np.ndarray
    y0: np.ndarray
    spec: np.ndarray
    columns: dict

    @property
    def n(self) -> int:
        return self.p.shape[1]


def _length(cases) -> int:
    n = None
    for key, value in cases.items():
        arr = np.asarray(value)
        if arr.ndim == 0:
            continue
        if arr.ndim != 1:
            raise ConfigError(f"{key}: a case column must be a scalar or a 1-D sequence")
        if n is not None and len(arr) != n:
            raise ConfigError(f"{key}: {len(arr)} values, but other columns have {n}")
        n = len(arr)
    return 1 if n is None else n


def _where(i, n) -> str:
    """Case label of an error message (none for a single run)."""
    return f" (case {i})" if n > 1 else ""


def _numeric(key, value, n) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: values must be numbers") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise ConfigError(f"{key} = {float(arr[i])!r}{_where(i, n)}: must be a finite number")
    bound = CONFIG_KEYS.get(key)
    if bound is not None:
        low, strict = bound
        bad = arr <= low if strict else arr < low
        if bad.any():
            i = int(np.argmax(bad))
            rel = "greater than" if strict else "at least"
            raise ConfigError(f"{key} = {float(arr[i])!r}{_where(i, n)}: must be {rel} {low:g}")
    return arr


def _strings(key, value, n, allowed) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=object), (n,))
    for i, v in enumerate(arr):
        if v not in allowed:
            raise ScenarioError(
                f"{key} = {v!r}{_where(i, n)}: unknown; choose one of {', '.join(allowed)}")
    return np.array(arr, dtype=object)


def check_case_keys(cases: dict) -> None:
    """Raise ConfigError for a key of ``cases`` that is neither a configuration nor a
    disturbance key."""
    for key in cases:
        if key not in CONFIG_KEYS and key not in DISTURBANCE_KEYS:
            raise ConfigError(
                f"{key}: unknown case key; numeric keys are {', '.join(CONFIG_KEYS)}; "
                f"disturbance keys are {', '.join(DISTURBANCE_KEYS)}")


def tilt_lever(config) -> float:
    """Distance from the centre of mass to the farther bearing, m: a tilt of theta moves
    that bearing by ``tilt_lever(config) * theta``. The larger of the two lever arms of
    :attr:`MachineConfig.levers` (a flexible rotor's bearings, placed along the shaft, need
    not be symmetric about its centre of mass); :func:`pack_table` checks a step or initial
    tilt against the clearance with it."""
    a, b, _, _ = config.levers
    return max(abs(a), abs(b))


def pack_table(config, cases: dict, gains, matrix) -> PackedCases:
    """Pack a case table on a base configuration into batch arrays, for a given controller.

    Parameters
    ----------
    config : MachineConfig
        Base configuration: every value not in ``cases``.
    cases : dict
        Case table (see the module docstring). Scalars apply to every case.
    gains : ndarray, shape (4,)
        Per-axis gains (K1..K4) of the base controller (NaN where it has none).
    matrix : ndarray, shape (4, 16)
        Its gain matrix over layout.SIGNALS.

    Returns
    -------
    PackedCases

    Raises
    ------
    ConfigError, ScenarioError
        Unknown key, non-numeric or out-of-range value, eccentricity or step beyond the gap.
    """
    check_case_keys(cases)
    if config.shaft is not None:
        for key in ("rotor.mass", "rotor.bearing_span", "rotor.radial_inertia",
                    "rotor.axial_inertia"):
            if key in cases:
                raise ConfigError(f"{key}: a flexible rotor computes it from [shaft]; vary "
                                  "the shaft's configuration instead")
    n = _length(cases)
    gain_columns = [k for k in ("control.K1", "control.K2", "control.K3", "control.K4")
                    if k in cases]
    if gain_columns and config.control.method not in ("state_feedback", "pid"):
        raise ConfigError(f"{gain_columns[0]}: per-axis gains apply to control.method = "
                          f"'state_feedback' or 'pid', not {config.control.method!r}")
    # the base configuration's values, one row per key (for a single run, one array
    # instead of 22 is a fifth of the packing's time)
    base = np.repeat(np.array([config_value(config, k, gains) for k in CONFIG_KEYS])[:, None],
                     n, axis=1)
    col = {k: (_numeric(k, cases[k], n) if k in cases else base[row])
           for row, k in enumerate(CONFIG_KEYS)}
    if "bearing.backup_clearance" not in cases and config.bearing.backup_clearance is None:
        col["bearing.backup_clearance"] = col["bearing.gap"].copy()

    # disturbance columns: built-in names expand to their kind, axis and amplitude
    names = _strings("scenario", cases.get("scenario", "step"), n,
                     tuple(KINDS) + tuple(BUILTIN_SCENARIOS))
    kind = np.array([BUILTIN_SCENARIOS[s].kind if s in BUILTIN_SCENARIOS else s for s in names],
                    dtype=object)
    default_axis = np.array([BUILTIN_SCENARIOS[s].axis if s in BUILTIN_SCENARIOS else "xc"
                             for s in names], dtype=object)
    axis = (_strings("axis", cases["axis"], n, _AXIS_ORDER) if "axis" in cases
            else default_axis)
    start = _strings("start", cases.get("start", "equilibrium"), n, ("equilibrium", "rest"))
    if "amplitude" in cases:
        amplitude = np.broadcast_to(np.asarray(cases["amplitude"], dtype=float), (n,)).copy()
        if not np.isfinite(amplitude).all():
            i = int(np.argmax(~np.isfinite(amplitude)))
            raise ScenarioError(
                f"amplitude = {float(amplitude[i])!r}{_where(i, n)}: must be finite")
    else:
        amplitude = np.array([
            BUILTIN_SCENARIOS[s].resolved_amplitude if s in BUILTIN_SCENARIOS
            else DEFAULT_AMPLITUDE.get((k, a), 0.0) for s, k, a in zip(names, kind, axis)])
    unbalance = kind == "unbalance"
    amplitude[unbalance] = 0.0
    duration = (_numeric("duration", cases["duration"], n) if "duration" in cases
                else np.full(n, config.simulation.duration))
    if (duration <= 0).any():
        i = int(np.argmax(duration <= 0))
        raise ScenarioError(f"duration = {float(duration[i])!r}{_where(i, n)}: must be positive")
    load = np.zeros((2, n))
    load[0, unbalance] = col["load.operating_x"][unbalance]
    load[1, unbalance] = col["load.operating_y"][unbalance]
    for row, key in enumerate(("load_x", "load_y")):
        if key in cases:
            load[row] = _numeric(key, cases[key], n)

    # cross-checks of the configuration
    gap = col["bearing.gap"]
    clearance = col["bearing.backup_clearance"]
    for bad, msg in (
        (col["rotor.eccentricity"] >= gap, "rotor.eccentricity = {v!r}{w}: must be "
                                          "smaller than bearing.gap = {g!r}"),
        (clearance > gap, "bearing.backup_clearance = {c!r}{w}: must not exceed "
                          "bearing.gap = {g!r}"),
        (col["bearing.coil_angle"] >= math.pi / 2, "bearing.coil_angle = {a!r}{w}: "
                                                   "must be below pi/2"),
    ):
        if bad.any():
            i = int(np.argmax(bad))
            raise ConfigError(msg.format(v=float(col["rotor.eccentricity"][i]), w=_where(i, n),
                                         g=float(gap[i]), c=float(clearance[i]),
                                         a=float(col["bearing.coil_angle"][i])))
    # bearing and sensor positions scale with the span when it is varied
    span0 = config.rotor.bearing_span
    scale = col["rotor.bearing_span"] / span0
    a0, b0, sa0, sb0 = config.levers  # signed (a flexible rotor's may be negative)
    is_angle = (axis == "theta") | (axis == "phi")  # (np.isin's overhead, for 2 values)
    lever = np.where(is_angle, tilt_lever(config) * scale, 1.0)
    moved = (kind == "step") | (kind == "initial")
    reach = np.abs(amplitude) * lever
    bad = moved & (reach >= clearance)
    if bad.any():
        i = int(np.argmax(bad))
        raise ScenarioError(
            f"amplitude = {float(amplitude[i])!r}{_where(i, n)}: a {kind[i]} of {axis[i]} moves a "
            f"bearing by {reach[i]:.3g} m, which must be smaller than the clearance "
            f"{clearance[i]:.3g} m")

    p = np.zeros((N_PARAMS, n))
    p[P_MASS] = col["rotor.mass"]
    p[P_JR] = col["rotor.radial_inertia"]
    p[P_JA] = col["rotor.axial_inertia"]
    p[P_OMEGA] = col["rotor.speed_rpm"] * math.pi / 30.0
    p[P_ECC] = np.where(unbalance, col["rotor.eccentricity"], 0.0)
    p[P_COUPLE] = np.where(unbalance, config.rotor.couple_unbalance, 0.0)
    p[P_A], p[P_B] = a0 * scale, b0 * scale
    p[P_SENSOR_A], p[P_SENSOR_B] = sa0 * scale, sb0 * scale
    p[P_K0] = electromagnet_constant(col["bearing.flux_loss_factor"], col["bearing.flux_area"],
                                     col["bearing.turns"], col["bearing.coil_angle"])
    p[P_GAP] = gap
    p[P_I0] = col["bearing.bias_current"]
    p[P_R] = col["bearing.resistance"]
    for row, key in zip((P_K1, P_K2, P_K3, P_K4), ("control.K1", "control.K2", "control.K3",
                                                   "control.K4")):
        p[row] = col[key]
    if gain_columns:
        for j in range(4):  # the per-axis structure of axis_gain_matrix, case by case
            for signal, row in enumerate((P_K1, P_K2, P_K3, P_K4)):
                p[P_KMAT + 16 * j + 4 * signal + j] = p[row]
    else:
        p[P_KMAT:P_KMAT + N_KMAT] = matrix.reshape(-1)[:, None]
    amp = config.amplifier
    bias_voltage = p[P_R] * p[P_I0]
    if amp is None:
        p[P_U_MAX], p[P_I_MAX], p[P_I_FLOOR], p[P_ANTIWINDUP] = np.inf, np.inf, -np.inf, 0.0
    else:
        p[P_U_MAX] = amp.voltage_limit - bias_voltage
        p[P_I_MAX] = amp.current_limit - p[P_I0]
        for bad, key, limit, what in ((p[P_U_MAX] <= 0, "amplifier.voltage_limit",
                                       amp.voltage_limit, "the bias voltage R*I0"),
                                      (p[P_I_MAX] <= 0, "amplifier.current_limit",
                                       amp.current_limit, "the bias current")):
            if bad.any():
                i = int(np.argmax(bad))
                raise ConfigError(f"{key} = {limit!r}{_where(i, n)}: must exceed {what}")
        p[P_I_FLOOR] = 0.0 if amp.unipolar else -np.inf
        p[P_ANTIWINDUP] = 1.0 if amp.anti_windup else 0.0
    p[P_INJ_AXIS] = -1.0
    if "injection.axis" in cases:
        inj = np.broadcast_to(np.asarray(cases["injection.axis"]), (n,))
        if not np.isin(inj, (0, 1, 2, 3)).all():
            i = int(np.argmax(~np.isin(inj, (0, 1, 2, 3))))
            raise ScenarioError(f"injection.axis = {inj[i]!r}{_where(i, n)}: must be 0..3 "
                                "(xA, xB, yA, yB)")
        p[P_INJ_AXIS] = inj
    if "injection.amplitude" in cases:
        p[P_INJ_AMP] = _numeric("injection.amplitude", cases["injection.amplitude"], n)
    if "injection.frequency_hz" in cases:
        f = _numeric("injection.frequency_hz", cases["injection.frequency_hz"], n)
        if (f < 0).any():
            i = int(np.argmax(f < 0))
            raise ScenarioError(f"injection.frequency_hz = {float(f[i])!r}{_where(i, n)}: "
                                "must be >= 0")
        p[P_INJ_OMEGA] = 2.0 * math.pi * f
    p[P_FX], p[P_FY] = load
    p[P_GX] = col["rotor.gravity_x"]
    p[P_GY] = col["rotor.gravity_y"]
    p[P_TORQUE_SIGN] = VARIANT_TORQUE_SIGN[config.model.variant]
    p[P_COIL_EXACT] = 1.0 if config.model.coils == "exact" else 0.0
    p[P_DERIV_RATE] = derivative_filter_rate(config.control)
    p[P_CLEARANCE] = clearance

    coord = np.array([COORDINATES[a] for a in axis])
    axis_index = np.array([_AXIS_ORDER.index(a) for a in axis])
    spec = np.zeros((metrics.N_SPEC, n))
    spec[metrics.SP_COORD] = coord
    spec[metrics.SP_T_END] = duration
    spec[metrics.SP_SETTLE] = np.where(unbalance, 0.0, 1.0)
    spec[metrics.SP_RUN] = (_numeric("run", cases["run"], n) if "run" in cases
                            else np.arange(n, dtype=float))
    step = kind == "step"
    cols = np.arange(n)
    p[np.array(_REF_ROWS)[axis_index[step]], cols[step]] = amplitude[step]
    spec[metrics.SP_REF, step] = amplitude[step]

    flex = flexible_rows(config)
    for row, value in flex.items():
        p[row] = value
    if config.shaft is not None:  # the disks' unbalance, in unbalance runs only
        p[P_ECC] = np.where(unbalance, col["rotor.eccentricity"]
                            + flex.disk_static / col["rotor.mass"], 0.0)
        p[P_COUPLE] = np.where(unbalance, config.rotor.couple_unbalance + flex.disk_couple,
                               0.0)
        p[P_FLEX_U:P_FLEX_U + NB_MAX] *= unbalance
    derive_params(p)

    y0 = np.zeros((N_STATES, n))
    equilibria = None
    loaded = (start == "equilibrium") & ((load != 0).any(axis=0)
                                         | (p[P_GX] != 0) | (p[P_GY] != 0))
    if loaded.any():
        at_rest = p[:, loaded].copy()  # the equilibrium before any set-point step
        at_rest[list(_REF_ROWS)] = 0.0
        try:
            equilibria = static_equilibria(at_rest)
            y0[:, loaded] = equilibria[:N_STATES]
        except ValueError as err:
            raise ScenarioError(f"{err}; use start = 'rest' to apply the load suddenly") from None
    initial = kind == "initial"
    y0[coord[initial], cols[initial]] += amplitude[initial]
    impulse = kind == "impulse"
    y0[coord[impulse] + 1, cols[impulse]] += amplitude[impulse]
    y0 = extend_states(y0, p)  # coil 2 at -i, each filter at what its sensor reads
    if equilibria is not None and y0.shape[0] > S_EX:
        y0[S_EX:, loaded] = equilibria[S_EX:]  # a loaded flexible rotor starts bent
    columns = {k: col[k] for k in CONFIG_KEYS}
    columns.update(scenario=names, kind=kind, axis=axis, amplitude=amplitude,
                   duration=duration, load_x=load[0], load_y=load[1], start=start)
    return PackedCases(p=p, y0=y0, spec=spec, columns=columns)
