"""The ``[review]`` section: the limits of the design review that opens the report.

Every limit has a default taken from a standard or from the paper, so that a configuration
without a ``[review]`` section is reviewed against:

* stability: every closed-loop mode of the linearised rotor has a real part below
  ``max_real_part`` (0 1/s) from standstill to 1.2 times the maximum speed
  (``max_speed_rpm``, default the configured ``rotor.speed_rpm``: see
  :attr:`ambrotor.config.MachineConfig.max_speed_rpm`); the unbalance run-up below covers
  the same range;
* ISO 14839-3:2006 (stability margin): the peak of every axis's sensitivity function in
  zone ``sensitivity_zone`` or better (default ``"B"``: zones A and B allowed; the zone
  boundaries are 3, 4 and 5, i.e. 9.5, 12 and 14 dB). Zone A is where newly commissioned
  machines normally fall, zone B is acceptable for unrestricted long-term operation;
* ISO 14839-2:2004 (evaluation of vibration): the largest unbalance orbit amplitude of
  the run-up in zone ``displacement_zone`` or better (default ``"B"``); the zone
  boundaries are fractions of the minimum radial clearance C_min: A/B 0.3, B/C 0.4,
  C/D 0.5;
* static load capacity: at least ``(1 + load_margin)`` times the required load
  (``required_load``, default the magnitude of ``load.operating``);
* a sudden application of that load (the run from rest) ends without touchdown;
* the peak coil voltage and current of the paper's disturbance cases within the
  amplifier's limits (``voltage_limit``, ``current_limit``; default those of the
  ``[amplifier]`` section, or without one the L75 bench's 20 V and 5 A);
* the largest stable step in x_c and impulse in the rate of y_c at least
  ``step_amplitude`` (the paper's 0.1 mm) and ``impulse_amplitude`` (0.02 m/s).
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ReviewConfig", "ISO_14839_2_ZONE_FRACTIONS", "ISO_14839_3_ZONE_PEAKS",
           "STANDSTILL_MAX_SPEED_RPM"]

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Zone = Literal["A", "B", "C"]

ISO_14839_2_ZONE_FRACTIONS = {"A": 0.3, "B": 0.4, "C": 0.5}
"""ISO 14839-2:2004: upper boundary of each zone, a fraction of the minimum clearance."""

ISO_14839_3_ZONE_PEAKS = {"A": 3.0, "B": 4.0, "C": 5.0}
"""ISO 14839-3:2006: upper boundary of each zone, peak of the sensitivity function."""

STANDSTILL_MAX_SPEED_RPM = 24000.0
"""Maximum speed of a rotor configured at standstill (``rotor.speed_rpm = 0``) without
``review.max_speed_rpm``, rpm: the l75 preset's (its speed range needs a top)."""


class ReviewConfig(BaseModel):
    """Limits of the design review (``[review]``; every key optional).

    Attributes
    ----------
    max_speed_rpm : float, optional
        Maximum operating speed, rpm: the stability criterion's Campbell diagram and the
        unbalance run-up cover 0 to 1.2 times it, or 1.2 times the configured
        ``rotor.speed_rpm`` if that is higher (default: the configured speed; see
        :attr:`ambrotor.config.MachineConfig.max_speed_rpm`).
    max_real_part : float
        Largest allowed real part of a closed-loop eigenvalue over the speed range, 1/s
        (default 0: no unstable mode).
    sensitivity_zone : {"A", "B", "C"}
        Worst ISO 14839-3 zone allowed for the sensitivity peak (default ``"B"``).
    displacement_zone : {"A", "B", "C"}
        Worst ISO 14839-2 zone allowed for the unbalance orbit (default ``"B"``).
    required_load : float, optional
        Static load the bearing must hold, N (default: ``|load.operating|``).
    load_margin : float
        Required margin of the load capacity over the required load, a fraction (default 0).
    voltage_limit, current_limit : float, optional
        Largest coil voltage (V) and current (A) the amplifier delivers (default: the
        ``[amplifier]`` section's, or 20 V and 5 A without one).
    step_amplitude : float
        Step in x_c the rotor must survive, m (default the paper's 1e-4).
    impulse_amplitude : float
        Impulse in the rate of y_c the rotor must survive, m/s (default the paper's 0.02).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    max_speed_rpm: Optional[Positive] = None
    max_real_part: Finite = 0.0
    sensitivity_zone: Zone = "B"
    displacement_zone: Zone = "B"
    required_load: Optional[NonNegative] = None
    load_margin: NonNegative = 0.0
    voltage_limit: Optional[Positive] = None
    current_limit: Optional[Positive] = None
    step_amplitude: Positive = 1e-4
    impulse_amplitude: Positive = 0.02
