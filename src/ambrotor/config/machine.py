"""Validated, frozen machine configurations: TOML in and out, built-in presets.

A configuration describes one machine: the rigid rotor, the electromagnet pair used on each
of the four bearing axes, the controller, the operating load, the model variant and the
numerical settings of a simulation. Every value is in SI units (rpm for the speed only).

Errors are raised as :class:`ConfigError`, whose message is one line naming the key, the
value and what is allowed.
"""

from __future__ import annotations

import math
import sys
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal, Optional

from pydantic import Field, ValidationError, model_validator

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

import tomli_w

from .errors import ConfigError
from .review import STANDSTILL_MAX_SPEED_RPM, ReviewConfig
from .section import Section
from .shaft import (
    RIGID_BODY_KEYS,
    DiskConfig,
    ShaftConfig,
    build_shaft,
    rigid_body_from_shaft,
    rotor_levers,
)

__all__ = [
    "MachineConfig",
    "RotorConfig",
    "BearingConfig",
    "ControlConfig",
    "LoadConfig",
    "ModelConfig",
    "SimulationConfig",
    "AmplifierConfig",
    "SamplingConfig",
    "ShaftConfig",
    "DiskConfig",
    "load_config",
    "load_preset",
    "parse_config",
    "preset_names",
    "dump_config",
    "editable_dump",
]

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Pair = Annotated[list[Finite], Field(min_length=2, max_length=2)]


class RotorConfig(Section):
    """The rigid rotor (paper Table 3).

    Attributes
    ----------
    mass : float
        Rotor mass m, kg.
    bearing_span : float
        Distance L_e between bearings A and B, m; A sits at +L_e/2, B at -L_e/2 from the
        centre of mass.
    radial_inertia : float
        Transverse moment of inertia J_r about the centre of mass, kg m^2.
    axial_inertia : float
        Polar moment of inertia J_a, kg m^2.
    speed_rpm : float
        Spin speed, rpm (zero allowed: a rotor at rest).
    eccentricity : float
        Static unbalance: distance R_e of the centre of mass from the geometric axis, m.
    gravity : [float, float]
        Gravity components (g_x, g_y), m/s^2.
    bearing_a, bearing_b : float, optional
        Distances of bearings A (+z) and B (-z) from the centre of mass, m; give both for
        an asymmetric rotor (they must add up to ``bearing_span``). Default L_e/2 each.
    sensor_a, sensor_b : float, optional
        Distances of the displacement sensors of A and B from the centre of mass, m;
        default: at the bearings.
    couple_unbalance : float
        Couple (dynamic) unbalance U_c, kg m^2: a moment U_c*omega^2 turning with the spin.
    bearing_positions : [float, float], optional
        Flexible rotor only (with ``[shaft]``): axial positions of bearings A and B, m from
        the shaft's left end (default: a ROSS file's bearing nodes).
    sensor_positions : [float, float], optional
        Flexible rotor only: axial positions of the sensors of A and B, m (default: a ROSS
        file's sensor nodes, else the bearing positions).
    """

    mass: Positive
    bearing_span: Positive
    radial_inertia: Positive
    axial_inertia: Positive
    speed_rpm: NonNegative
    eccentricity: NonNegative
    gravity: Pair = [0.0, 0.0]
    bearing_a: Optional[Positive] = None
    bearing_b: Optional[Positive] = None
    sensor_a: Optional[Positive] = None
    sensor_b: Optional[Positive] = None
    couple_unbalance: NonNegative = 0.0
    bearing_positions: Optional[Pair] = None
    sensor_positions: Optional[Pair] = None

    @model_validator(mode="after")
    def _bearing_positions(self):
        given = (self.bearing_a is not None, self.bearing_b is not None)
        if any(given) and not all(given):
            raise ValueError("rotor.bearing_a and rotor.bearing_b: give both or neither")
        if all(given) and abs(self.bearing_a + self.bearing_b - self.bearing_span) > (
                1e-9 * self.bearing_span):
            raise ValueError(
                f"rotor.bearing_a + rotor.bearing_b = {self.bearing_a + self.bearing_b!r}: "
                f"must equal rotor.bearing_span = {self.bearing_span!r}")
        return self

    @property
    def distances(self) -> tuple[float, float, float, float]:
        """(a, b, sensor a, sensor b): bearing and sensor distances from the centre of mass, m."""
        a = 0.5 * self.bearing_span if self.bearing_a is None else self.bearing_a
        b = 0.5 * self.bearing_span if self.bearing_b is None else self.bearing_b
        sa = a if self.sensor_a is None else self.sensor_a
        sb = b if self.sensor_b is None else self.sensor_b
        return a, b, sa, sb


class BearingConfig(Section):
    """One electromagnet pair (paper Table 1), the same on each of the four axes.

    Attributes
    ----------
    gap : float
        Nominal air gap h, m.
    bias_current : float
        Bias current I_0 of both coils, A.
    resistance : float
        Coil resistance R, ohm.
    turns : float
        Number of turns N of one coil.
    flux_area : float
        Cross-section S_f of the flux path in the gap, m^2.
    coil_angle : float
        Tilt beta of the pole axis to the bearing axis (phi_b of Table 1), rad, in [0, pi/2).
    flux_loss_factor : float
        K_f, ratio of total to useful flux (>= 1 in practice).
    backup_clearance : float, optional
        Radial clearance of the backup (touchdown) bearing, m; defaults to the gap.
    """

    gap: Positive
    bias_current: Positive
    resistance: Positive
    turns: Positive
    flux_area: Positive
    coil_angle: Annotated[float, Field(ge=0, lt=math.pi / 2, allow_inf_nan=False)]
    flux_loss_factor: Positive
    backup_clearance: Optional[Positive] = None

    @model_validator(mode="after")
    def _clearance_within_gap(self):
        if self.backup_clearance is not None and self.backup_clearance > self.gap:
            raise ValueError(
                f"bearing.backup_clearance = {self.backup_clearance!r}: must not exceed "
                f"bearing.gap = {self.gap!r} (the rotor would hit the magnet first)"
            )
        return self

    @property
    def clearance(self) -> float:
        """Touchdown clearance, m: the backup clearance or, without one, the gap."""
        return self.gap if self.backup_clearance is None else self.backup_clearance


class ControlConfig(Section):
    """The controller.

    ``method = "state_feedback"`` (default, the paper's): the same state feedback on every
    bearing axis; give either ``gains`` (K1, K2, K3, K4 of u = K1*w + K2*x + K3*v + K4*i,
    in V/(m s), V/m, V s/m, V/A) or ``overshoot`` and ``settling_time``, from which the
    gains are placed by Ackermann's formula on the 1-DOF plant of eq. 14 augmented with the
    integral state.

    ``method = "modal"``: decoupled modal control: the translation and the conical mode of
    each plane get their own gains, each placed by Ackermann's formula for ``overshoot`` and
    ``settling_time`` on the 1-DOF plant with the mode's equivalent mass per bearing.

    ``method = "pid"``: a PID controller on each bearing axis's displacement, with the
    derivative formed by a filtered differentiator s/(tau*s + 1) of the sensor signal
    (``derivative_filter_hz`` = 1/(2*pi*tau)) instead of an ideal rate sensor, plus the
    current feedback the voltage-driven coil needs: u = K1*int(x) + K2*x + K3*D(x) + K4*i.
    Gains as for ``state_feedback`` (given, or placed by Ackermann for the ideal rate; the
    filter's effect shows in the closed-loop poles ``ambrotor design`` reports).

    ``method = "lqr"``: linear-quadratic regulator (python-control) on the 16-state rotor
    linearised at ``design_speed_rpm``, with Bryson weights: 1/max^2 of ``lqr_state_max``
    (integral, displacement, rate, current of each coordinate) and of ``lqr_voltage_max``.

    Attributes
    ----------
    gains : [float, float, float, float], optional
        Feedback gains (K1, K2, K3, K4).
    overshoot : float, optional
        Design overshoot M_p of the dominant pair, a fraction in (0, 1).
    settling_time : float, optional
        Design 2 % settling time t_s = 4/(zeta*omega_n), s.
    extra_poles : [float, float], optional
        The two non-dominant real closed-loop poles, 1/s (negative). Default: 5 and 10
        times the real part of the dominant pair.
    design_mass : float, optional
        Mass of the 1-DOF design plant, kg; default the rotor mass (as the paper does).
    derivative_filter_hz : float, optional
        ``pid`` only: cut-off of the derivative filter, Hz (default 1000 Hz).
    """

    method: Literal["state_feedback", "modal", "lqr", "pid"] = "state_feedback"
    gains: Optional[Annotated[list[Finite], Field(min_length=4, max_length=4)]] = None
    overshoot: Optional[Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]] = None
    settling_time: Optional[Positive] = None
    extra_poles: Optional[Annotated[list[Annotated[float, Field(lt=0, allow_inf_nan=False)]],
                                    Field(min_length=2, max_length=2)]] = None
    design_mass: Optional[Positive] = None
    lqr_state_max: Annotated[list[Positive], Field(min_length=4, max_length=4)] = [
        1e-6, 1e-5, 1e-2, 1.0]
    lqr_voltage_max: Positive = 20.0
    design_speed_rpm: NonNegative = 0.0
    derivative_filter_hz: Optional[Positive] = None

    @model_validator(mode="after")
    def _one_way_to_gains(self):
        if self.derivative_filter_hz is not None and self.method != "pid":
            raise ValueError(f"control.derivative_filter_hz: applies to method 'pid', not "
                             f"{self.method!r}")
        if self.method == "lqr":
            if self.gains is not None or self.overshoot is not None:
                raise ValueError("control: method 'lqr' takes lqr_state_max and "
                                 "lqr_voltage_max, not gains or overshoot")
            return self
        if self.method == "modal" and self.gains is not None:
            raise ValueError("control.gains: method 'modal' places its gains from overshoot "
                             "and settling_time")
        spec = self.overshoot is not None or self.settling_time is not None
        if self.gains is not None and (spec or self.extra_poles is not None):
            raise ValueError(
                "control: give either gains or overshoot/settling_time (+ extra_poles), not both"
            )
        if self.gains is None:
            if self.overshoot is None or self.settling_time is None:
                missing = "overshoot" if self.overshoot is None else "settling_time"
                raise ValueError(
                    f"control.{missing}: missing; give control.gains, or both "
                    "control.overshoot and control.settling_time"
                )
        return self


class AmplifierConfig(Section):
    """Power amplifier of each coil (the L75 bench: 20 V and 5 A per electromagnet).

    Without an ``[amplifier]`` section the model is the paper's: unlimited and bipolar.

    Attributes
    ----------
    voltage_limit : float
        Largest coil voltage magnitude, V (bias voltage R*I0 plus control voltage).
    current_limit : float
        Largest coil current, A.
    unipolar : bool
        A coil current cannot reverse (each coil carries max(I0 +- i, 0)); false: the
        paper's bipolar differential drive.
    anti_windup : bool
        Hold the integrators of a plane while one of its voltages saturates.
    """

    voltage_limit: Positive = 20.0
    current_limit: Positive = 5.0
    unipolar: bool = False
    anti_windup: bool = True


class SamplingConfig(Section):
    """Digital controller hardware (the L75 acquisition: 10 kHz).

    With a ``[sampling]`` section the controller is sampled: it reads the sensors every
    1/rate_hz and holds its voltage (zero-order hold).

    Attributes
    ----------
    rate_hz : float
        Sample rate, Hz.
    delay : bool
        One-sample computation delay.
    noise_std : float
        Standard deviation of the displacement sensors' noise, m.
    adc_bits : int
        ADC resolution, bits (0: no quantisation).
    adc_range : float, optional
        ADC full input range, m (default twice the gap: -h .. +h).
    seed : int
        Seed of the sensor noise.
    """

    rate_hz: Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False)] = 1e4
    delay: bool = False
    noise_std: NonNegative = 0.0
    adc_bits: Annotated[int, Field(ge=0, le=32)] = 0
    adc_range: Optional[Positive] = None
    seed: Annotated[int, Field(ge=0)] = 0


class LoadConfig(Section):
    """Constant external loads on the centre of mass.

    Attributes
    ----------
    operating : [float, float]
        Operating load (f_ox, f_oy), N, applied in the unbalance scenario (the paper's 10 N).
    """

    operating: Pair = [0.0, 0.0]


class ModelConfig(Section):
    """Model variant.

    Attributes
    ----------
    variant : {"consistent", "paper_torque_sign"}
        ``consistent`` uses the tilt moment derived from the kinematics of eq. 23
        (docs/corrections.md, Torque sign); ``paper_torque_sign`` keeps the sign printed in eqs.
        21c/21d, which makes every tilt disturbance grow.
    coils : {"simplified", "exact"}
        ``simplified``: the electromagnet pair of eq. 12 (coil 2 carries I0 - i, one
        circuit per axis: the paper's 16 states). ``exact``: eq. 11, both coils of every
        pair with their own circuit (the differential drive gives coil 2 the bias voltage
        minus the control voltage): eight circuits, 4 current states more (20 with the
        paper's controller, 24 with the PID's filters).
    """

    variant: Literal["consistent", "paper_torque_sign"] = "consistent"
    coils: Literal["simplified", "exact"] = "simplified"


class SimulationConfig(Section):
    """Numerical settings of a time-domain run.

    Attributes
    ----------
    method : {"rk4", "dopri5"}
        Fixed-step classical Runge-Kutta, or adaptive Dormand-Prince 5(4).
    dt : float
        Step (rk4) or output/maximum step (dopri5), s. Also the controller period when
        ``control = "sampled"``.
    substeps : int
        RK4 sub-steps per ``dt`` (the held voltage stays constant over them).
    control : {"continuous", "sampled"}
        Continuous state feedback, or a zero-order hold of the voltage over each ``dt``.
    rtol, atol : float
        Relative and absolute tolerances of ``dopri5``.
    duration : float
        Default simulated time of one run, s.
    """

    method: Literal["rk4", "dopri5"] = "rk4"
    dt: Annotated[float, Field(gt=0, le=1e-2, allow_inf_nan=False)] = 1e-4
    substeps: Annotated[int, Field(ge=1, le=1000)] = 1
    control: Literal["continuous", "sampled"] = "continuous"
    rtol: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] = 1e-8
    atol: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1e-12
    duration: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = 0.5


class MachineConfig(Section):
    """A whole machine: rotor, bearing, controller, loads, model variant, numerics."""

    rotor: RotorConfig
    bearing: BearingConfig
    control: ControlConfig
    load: LoadConfig = LoadConfig()
    model: ModelConfig = ModelConfig()
    simulation: SimulationConfig = SimulationConfig()
    amplifier: Optional[AmplifierConfig] = None
    sampling: Optional[SamplingConfig] = None
    shaft: Optional[ShaftConfig] = None
    disk: list[DiskConfig] = []
    review: ReviewConfig = ReviewConfig()
    name: str = "custom"

    @model_validator(mode="before")
    @classmethod
    def _rigid_body_from_the_shaft(cls, data):
        """With a [shaft], compute the rotor's mass, inertias and span from it."""
        if not isinstance(data, dict) or data.get("shaft") is None:
            if isinstance(data, dict) and isinstance(data.get("rotor"), dict):
                for key in ("bearing_positions", "sensor_positions"):
                    if data["rotor"].get(key) is not None:
                        raise ValueError(f"rotor.{key}: only with a [shaft] section (a rigid "
                                         "rotor places its bearings by bearing_a/bearing_b)")
            if isinstance(data, dict) and data.get("disk"):
                raise ValueError("disk: only with a [shaft] section")
            return data
        try:
            shaft = ShaftConfig.model_validate(data["shaft"])
        except ValidationError as err:
            raise ValueError(_format_error(err, data, prefix="shaft")) from None
        disks = []
        for i, d in enumerate(data.get("disk") or []):
            try:
                disks.append(DiskConfig.model_validate(d))
            except ValidationError as err:
                raise ValueError(_format_error(err, data, prefix=f"disk[{i}]")) from None
        return {**data, "rotor": rigid_body_from_shaft(data.get("rotor") or {}, shaft, disks)}

    @property
    def max_speed_rpm(self) -> float:
        """Maximum operating speed, rpm: the design review's stability criterion (its
        Campbell diagram) and unbalance run-up cover 0 to 1.2 times it.

        ``review.max_speed_rpm`` if given, else the configured ``rotor.speed_rpm`` (a
        configuration describes the machine at its speed; without a stated maximum, that
        speed is the top of its operating range, and the factor 1.2 is the margin above
        it); never below the configured speed, which the review must cover. A rotor
        configured at standstill without the key: :data:`STANDSTILL_MAX_SPEED_RPM`.
        """
        speed = float(self.rotor.speed_rpm)
        given = self.review.max_speed_rpm
        if given is not None:
            return max(float(given), speed)
        return speed if speed > 0 else STANDSTILL_MAX_SPEED_RPM

    @property
    def levers(self) -> tuple[float, float, float, float]:
        """Signed lever arms (a, b, sensor a, sensor b) of the rigid-body kinematics, m:
        x_A = x_c + a theta, x_B = x_c - b theta (likewise for the sensors). The rigid
        rotor's distances (:attr:`RotorConfig.distances`); for a flexible rotor
        a = z_A - z_cm, b = z_cm - z_B from the axial positions."""
        if self.shaft is None:
            return self.rotor.distances
        return rotor_levers(self.structure().z_cm, self.rotor.bearing_positions,
                            self.rotor.sensor_positions)

    def structure(self):
        """The :class:`ambrotor.structure.Shaft` of a flexible rotor (None if rigid)."""
        if self.shaft is None:
            return None
        return build_shaft(self.shaft, self.disk)

    @model_validator(mode="after")
    def _unbalance_within_gap(self):
        if self.rotor.eccentricity >= self.bearing.gap:
            raise ValueError(
                f"rotor.eccentricity = {self.rotor.eccentricity!r}: must be smaller than "
                f"bearing.gap = {self.bearing.gap!r}"
            )
        return self

    def replace(self, **sections) -> "MachineConfig":
        """Return a copy with some values changed, validated again.

        Parameters
        ----------
        **sections : dict
            ``section={key: value}`` pairs, e.g. ``replace(rotor={"speed_rpm": 0})``.
        """
        data = editable_dump(self)
        for section, values in sections.items():
            if section == "name":
                data["name"] = values
                continue
            if section not in data:
                raise ConfigError(f"{section}: unknown section")
            if values is None:  # drop an optional section
                data[section] = None
                continue
            if not isinstance(values, dict):
                raise ConfigError(f"{section}: give a dict of values (or None)")
            data[section] = {**(data[section] or {}), **values}
        return parse_config(data, source=self.name)


def editable_dump(config: MachineConfig, **kwargs) -> dict:
    """The configuration as a dict that validates again (:func:`parse_config`): its
    ``model_dump(**kwargs)`` without the rigid-body keys a shaft computes (a flexible
    rotor's mass, inertias and bearing levers), which a configuration must not give."""
    data = config.model_dump(**kwargs)
    if config.shaft is not None:
        for key in RIGID_BODY_KEYS:
            data["rotor"].pop(key, None)
    return data


def _format_error(err: ValidationError, data: dict, prefix: str = "") -> str:
    first = err.errors()[0]
    loc = ".".join([prefix] * bool(prefix)
                   + [str(p) for p in first["loc"] if not isinstance(p, int)])
    kind = first["type"]
    msg = first["msg"]
    if kind == "extra_forbidden":
        return f"{loc}: unknown key"
    if kind == "missing":
        return f"{loc}: missing key"
    if kind == "value_error":
        # Our own validators already wrote a full sentence after "Value error, ".
        return msg.removeprefix("Value error, ")
    value = first.get("input")
    if isinstance(value, dict):
        return f"{loc}: {msg}"
    return f"{loc} = {value!r}: {msg.lower()}"


def parse_config(data: dict, source: str = "custom") -> MachineConfig:
    """Validate a configuration given as a nested dict.

    Parameters
    ----------
    data : dict
        Sections as in the TOML file.
    source : str
        Name recorded as ``MachineConfig.name`` unless ``data`` has one.

    Raises
    ------
    ConfigError
        One line naming the key, the value and what is allowed.
    """
    data = dict(data)
    data.setdefault("name", source)
    # TOML integers are valid for float keys; strict mode keeps strings and booleans out.
    try:
        return MachineConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_error(err, data)) from None


def load_config(path: str | Path) -> MachineConfig:
    """Read and validate a TOML configuration file.

    Raises
    ------
    ConfigError
        If the file is missing, is not valid TOML, or fails validation.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{path}: cannot read configuration ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {err.start}); TOML files are "
                          "UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    shaft = data.get("shaft")
    if isinstance(shaft, dict) and isinstance(shaft.get("ross_file"), str):
        ross = Path(shaft["ross_file"])
        if not ross.is_absolute():  # relative to the configuration file
            data["shaft"] = {**shaft, "ross_file": str((path.parent / ross).resolve())}
    return parse_config(data, source=path.stem)


def preset_names() -> list[str]:
    """Names of the built-in presets."""
    files = resources.files("ambrotor") / "presets"
    return sorted(p.name.removesuffix(".toml") for p in files.iterdir() if p.name.endswith(".toml"))


def load_preset(name: str = "l75") -> MachineConfig:
    """Return a built-in preset by name (``l75``: the paper's machine)."""
    if name not in preset_names():
        raise ConfigError(f"preset {name!r}: unknown; available: {', '.join(preset_names())}")
    text = (resources.files("ambrotor") / "presets" / f"{name}.toml").read_text(encoding="utf-8")
    return parse_config(tomllib.loads(text), source=name)


def dump_config(config: MachineConfig) -> str:
    """Return the configuration as TOML text (every key, defaults included)."""
    data = editable_dump(config, exclude_none=True)
    if not data.get("disk"):
        data.pop("disk", None)
    return tomli_w.dumps(data)
