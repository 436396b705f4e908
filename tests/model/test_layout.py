"""The layout tables: the controller signals' names, units and rows agree with the state
rows they are read from and with the gain matrices built over them."""

from __future__ import annotations

import numpy as np
import pytest

from ambrotor.control.design import modal_gain_matrix
from ambrotor.model.gains import axis_gain_matrix
from ambrotor.model.layout import (
    AXES,
    N_KMAT,
    N_SIGNALS,
    P_KMAT,
    PARAM_NAMES,
    PARAM_UNITS,
    SIGNAL_UNITS,
    SIGNALS,
    STATE_NAMES,
    STATE_UNITS,
)
from ambrotor.model.linear import signal_matrix


def test_each_signal_has_the_unit_of_the_centre_coordinate_it_is_read_from():
    """Signal m reads the centre coordinate of its plane with weight 1 (the lever arms
    multiply the tilt): that state's unit is the signal's."""
    S = signal_matrix(0.13, 0.17)
    assert S.shape == (N_SIGNALS, len(STATE_NAMES))
    for m, name in enumerate(SIGNALS):
        unit_rows = np.flatnonzero(S[m] == 1.0)
        assert unit_rows.size == 1, name
        assert SIGNAL_UNITS[m] == STATE_UNITS[unit_rows[0]], name


def test_signal_names_follow_the_axes():
    for j, ax in enumerate(AXES):
        rows = [SIGNALS.index(n) for n in (f"int_{ax}", ax, f"v{ax}", f"i{j + 1}")]
        assert rows == [j, 4 + j, 8 + j, 12 + j]


def test_gain_matrix_rows_carry_volts_per_signal_unit():
    assert N_KMAT == len(AXES) * N_SIGNALS
    assert PARAM_NAMES[P_KMAT + N_SIGNALS + 5] == "K[1,5]"
    units = PARAM_UNITS[P_KMAT:P_KMAT + N_KMAT]
    assert units[:N_SIGNALS] == ("V/(m s)",) * 4 + ("V/m",) * 4 + ("V/(m/s)",) * 4 + ("V/A",) * 4
    assert units[N_SIGNALS:] == units[:N_SIGNALS] * (len(AXES) - 1)


def test_axis_gain_matrix_feeds_each_axis_its_own_signals():
    s = np.arange(1.0, N_SIGNALS + 1.0) ** 2   # distinct signal values
    K = (1.22e7, 2.59e5, 3.21e3, -81.9)
    u = axis_gain_matrix(K) @ s
    for j, ax in enumerate(AXES):
        own = [s[SIGNALS.index(n)] for n in (f"int_{ax}", ax, f"v{ax}", f"i{j + 1}")]
        assert u[j] == pytest.approx(np.dot(K, own), rel=1e-14)
    with pytest.raises(ValueError):
        axis_gain_matrix(K[:3])


def test_modal_gain_matrix_acts_on_half_sum_and_half_difference_of_a_plane():
    """Translation gains see (s_A + s_B)/2, conical gains (s_A - s_B)/2, per signal kind."""
    gt, gc = (1.0, 2.0, 3.0, 4.0), (10.0, 20.0, 30.0, 40.0)
    M = modal_gain_matrix(gt, gc)
    s = np.zeros(N_SIGNALS)
    s[SIGNALS.index("vxA")] = 1.0            # a rate at bearing A alone
    u = M @ s
    assert u[AXES.index("xA")] == pytest.approx(0.5 * (3.0 + 30.0))
    assert u[AXES.index("xB")] == pytest.approx(0.5 * (3.0 - 30.0))
    assert u[AXES.index("yA")] == 0.0 and u[AXES.index("yB")] == 0.0
