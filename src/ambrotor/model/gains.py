"""How a controller's gains enter the parameter rows: the gain matrix of per-axis state
feedback and the rate of the PID's derivative filter."""

from __future__ import annotations

import math

import numpy as np

from .layout import AXES, N_SIGNALS, SIGNAL_GROUPS

__all__ = ["axis_gain_matrix", "PID_FILTER_HZ", "derivative_filter_rate"]


def axis_gain_matrix(gains) -> np.ndarray:
    """The gain matrix (4 x 16, over layout.SIGNALS) of the same state feedback
    u = K1*w + K2*x + K3*v + K4*i on every bearing axis."""
    M = np.zeros((len(AXES), N_SIGNALS))
    for first, gain in zip(SIGNAL_GROUPS, gains, strict=True):
        for j in range(len(AXES)):
            M[j, first + j] = float(gain)
    return M


PID_FILTER_HZ = 1000.0
"""Default cut-off of the PID's derivative filter, Hz."""


def derivative_filter_rate(control) -> float:
    """1/tau (1/s) of the derivative filter of a ``[control]`` section: method ``pid``
    only (``derivative_filter_hz``, default :data:`PID_FILTER_HZ`); 0 otherwise (the
    controller reads the ideal rate)."""
    if control.method != "pid":
        return 0.0
    return 2.0 * math.pi * (control.derivative_filter_hz or PID_FILTER_HZ)
