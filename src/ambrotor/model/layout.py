"""Index layout of the state, parameter, metric-spec and accumulator arrays of the rotor model.

The compiled code works on plain float arrays; the constants of this module name every
row, so that no reader has to remember indices. Each layout is one table, written once:
every row is added in order with its name and unit (:class:`Rows`), which returns its
index, a plain int (numba reads module constants as compile-time globals); the lists of
names and units (STATE_NAMES, STATE_UNITS, PARAM_NAMES, SIGNALS, SIGNAL_UNITS, INDEX_NAMES,
...) are derived from the same table. The tables: states (S_*), controller signals (G_*,
the columns of the gain matrix), parameters (P_*), the metrics' per-run spec (SP_*),
accumulators (A_*) and indices (I_*). State order follows eq. 24 of the paper.
"""

from __future__ import annotations

import numpy as np

from .kinematics import lever_displacements


class Rows:
    """One layout being defined: rows added in order, each with a name and a unit."""

    def __init__(self):
        self.names: list[str] = []
        self.units: list[str] = []

    def add(self, name: str, unit: str) -> int:
        """Append a row; returns its index."""
        self.names.append(name)
        self.units.append(unit)
        return len(self.names) - 1

    def block(self, names, unit: str) -> int:
        """Append contiguous rows of one unit; returns the first one's index."""
        first = len(self.names)
        for name in names:
            self.add(name, unit)
        return first

    def __len__(self) -> int:
        return len(self.names)


# --- the 16 states (eq. 24) --------------------------------------------------------------
_states = Rows()
S_WXC = _states.add("int_xc", "m s")          # integral of xc
S_XC = _states.add("xc", "m")                 # centre-of-mass displacement, x
S_VXC = _states.add("vxc", "m/s")             # dxc/dt
S_WYC = _states.add("int_yc", "m s")          # the same for yc
S_YC = _states.add("yc", "m")
S_VYC = _states.add("vyc", "m/s")
S_WTH = _states.add("int_theta", "rad s")     # integral of theta (tilt about y)
S_TH = _states.add("theta", "rad")
S_VTH = _states.add("omega_theta", "rad/s")   # its rate
S_WPH = _states.add("int_phi", "rad s")       # the same for phi (tilt about x)
S_PH = _states.add("phi", "rad")
S_VPH = _states.add("omega_phi", "rad/s")
S_I1 = _states.block(("i1", "i2", "i3", "i4"), "A")  # control currents: A-x, B-x, A-y, B-y
S_I2, S_I3, S_I4 = S_I1 + 1, S_I1 + 2, S_I1 + 3
N_STATES = len(_states)
# --- 8 extension states, present only where a run needs them (N_STATES_EXT rows) ----------
# The exact per-coil model of eq. 11: coil 2 of each pair has its own circuit; its current
# is I0 + j (the simplified model of eq. 12 has j = -i and no state of its own).
S_J1 = _states.block(("j1", "j2", "j3", "j4"), "A")  # coil-2 current deviations, as i1..i4
S_J2, S_J3, S_J4 = S_J1 + 1, S_J1 + 2, S_J1 + 3
# The derivative filter of a PID controller: z' = (s - z)/tau low-passes each sensor's
# displacement s; the controller's rate is (s - z)/tau, a filtered derivative of s.
S_Z1 = _states.block(("z_xA", "z_xB", "z_yA", "z_yB"), "m")  # filtered sensor displacements
S_Z2, S_Z3, S_Z4 = S_Z1 + 1, S_Z1 + 2, S_Z1 + 3
N_STATES_EXT = len(_states)
# --- the bending modes of a flexible rotor (N_STATES_FLEX rows, after the extension rows) --
# Modal coordinates of up to NB_MAX bending modes per plane of the free-free shaft (mass-
# normalised: kg^0.5 m), and their rates. A rigid rotor has none of these rows.
NB_MAX = 6
S_EX = _states.block((f"eta_x{i + 1}" for i in range(NB_MAX)), "kg^0.5 m")
S_EY = _states.block((f"eta_y{i + 1}" for i in range(NB_MAX)), "kg^0.5 m")
S_VEX = _states.block((f"veta_x{i + 1}" for i in range(NB_MAX)), "kg^0.5 m/s")
S_VEY = _states.block((f"veta_y{i + 1}" for i in range(NB_MAX)), "kg^0.5 m/s")
N_STATES_FLEX = len(_states)

STATE_NAMES_FLEX = tuple(_states.names)
STATE_UNITS_FLEX = tuple(_states.units)
STATE_NAMES_EXT = STATE_NAMES_FLEX[:N_STATES_EXT]
STATE_UNITS_EXT = STATE_UNITS_FLEX[:N_STATES_EXT]
STATE_NAMES = STATE_NAMES_EXT[:N_STATES]
STATE_UNITS = STATE_UNITS_EXT[:N_STATES]

# The four bearing axes, in the order of the currents i1..i4.
AXES = ("xA", "xB", "yA", "yB")
# Rotor coordinates a disturbance may act on, and the state index of each.
COORDINATES = {"xc": S_XC, "yc": S_YC, "theta": S_TH, "phi": S_PH}
COORDINATE_UNITS = {"xc": "m", "yc": "m", "theta": "rad", "phi": "rad"}
# Position, velocity and integral rows of each coordinate xc, yc, theta, phi.
POSITION_ROWS = (S_XC, S_YC, S_TH, S_PH)
VELOCITY_ROWS = (S_VXC, S_VYC, S_VTH, S_VPH)
INTEGRAL_ROWS = (S_WXC, S_WYC, S_WTH, S_WPH)

# --- controller input signals s_m (columns of the gain matrix KMAT) ----------------------
# The local integral, displacement and rate of each sensor (axes in the order of AXES),
# then the four control currents. KMAT row j, column m is at P_KMAT + N_SIGNALS*j + m.
_signals = Rows()
G_INT = _signals.block((f"int_{ax}" for ax in AXES), "m s")   # integrals of the readings
G_POS = _signals.block(AXES, "m")                             # sensor displacements
G_VEL = _signals.block((f"v{ax}" for ax in AXES), "m/s")      # their rates
G_CUR = _signals.block(("i1", "i2", "i3", "i4"), "A")        # control currents
N_SIGNALS = len(_signals)
SIGNAL_GROUPS = (G_INT, G_POS, G_VEL, G_CUR)  # first signal of each kind, axis j at + j
SIGNALS = tuple(_signals.names)
SIGNAL_UNITS = tuple(_signals.units)

# --- parameters (one column per run) ------------------------------------------------------
_params = Rows()
P_MASS = _params.add("mass", "kg")
P_JR = _params.add("radial_inertia", "kg m^2")
P_JA = _params.add("axial_inertia", "kg m^2")
P_OMEGA = _params.add("omega", "rad/s")                 # spin speed
P_ECC = _params.add("eccentricity", "m")                # static unbalance eccentricity
P_A = _params.add("bearing_a", "m")                     # centre of mass -> bearing A (at +z)
P_B = _params.add("bearing_b", "m")                     # centre of mass -> bearing B (at -z)
P_K0 = _params.add("K0", "H m")                         # electromagnet constant
P_GAP = _params.add("gap", "m")                         # nominal air gap h
P_I0 = _params.add("bias_current", "A")
P_R = _params.add("resistance", "ohm")                  # coil resistance
P_K1 = _params.block(("K1", "K2", "K3", "K4"), "")      # feedback gains (per axis)
P_K2, P_K3, P_K4 = P_K1 + 1, P_K1 + 2, P_K1 + 3
P_FX = _params.add("load_x", "N")                       # constant load on the centre of mass
P_FY = _params.add("load_y", "N")
P_GX = _params.add("gravity_x", "m/s^2")
P_GY = _params.add("gravity_y", "m/s^2")
P_REF_XC = _params.add("ref_xc", "m")                   # set-points
P_REF_YC = _params.add("ref_yc", "m")
P_REF_TH = _params.add("ref_theta", "rad")
P_REF_PH = _params.add("ref_phi", "rad")
# +1 consistent tilt moment, -1 the sign printed in eqs. 21c/21d
P_TORQUE_SIGN = _params.add("torque_sign", "")
P_CLEARANCE = _params.add("clearance", "m")             # touchdown clearance
P_SENSOR_A = _params.add("sensor_a", "m")               # centre of mass -> sensor of bearing A
P_SENSOR_B = _params.add("sensor_b", "m")               # centre of mass -> sensor of bearing B
P_COUPLE = _params.add("couple_unbalance", "kg m^2")    # U_c: moment U_c*omega^2
P_U_MAX = _params.add("voltage_margin", "V")            # largest |u| the amplifier adds (inf)
P_I_MAX = _params.add("current_margin", "A")            # largest |i| the amplifier allows (inf)
P_I_FLOOR = _params.add("coil_current_floor", "A")      # 0 unipolar coils, -inf bipolar
P_ANTIWINDUP = _params.add("antiwindup", "")            # 1: a plane's integrators hold while
                                                        # one of its axes saturates
P_INJ_AXIS = _params.add("injection_axis", "")          # bearing axis 0..3 of a sensor
                                                        # injection, -1: none
P_INJ_AMP = _params.add("injection_amplitude", "m")     # of the sinusoid added to that sensor
P_INJ_OMEGA = _params.add("injection_omega", "rad/s")   # its angular frequency
P_COIL_EXACT = _params.add("coil_exact", "")            # 1: both coils of a pair have their
                                                        # own circuit (eq. 11); 0: eq. 12
P_DERIV_RATE = _params.add("derivative_filter_rate", "1/s")  # 1/tau of the derivative filter
                                                        # (0: the ideal rate is measured)
# 4 x N_SIGNALS rows: gain matrix, u_j = sum_m KMAT[j, m] * s_m (s: SIGNALS), row-major
N_KMAT = len(AXES) * N_SIGNALS
P_KMAT = len(_params)
for _j in range(len(AXES)):
    for _m, _unit in enumerate(SIGNAL_UNITS):
        _params.add(f"K[{_j},{_m}]", f"V/({_unit})" if " " in _unit or "/" in _unit
                    else f"V/{_unit}")
del _j, _m, _unit
# Derived rows, set by derive_params from the rows above: divisions are the dearest
# operations of the right-hand side, so the constant ones are done once per run.
P_INV_MASS = _params.add("inverse_mass", "1/kg")
P_INV_JR = _params.add("inverse_radial_inertia", "1/(kg m^2)")
P_INV_K0 = _params.add("inverse_K0", "1/(H m)")
P_INJ_INV_OMEGA = _params.add("injection_inverse_omega", "s/rad")  # 0 when Omega = 0
# The flexible rotor (model.flexible): its bending modes, NB_MAX rows each, mode i at
# row + i. A rigid rotor has P_NMODES = 0 and never reads the others.
P_NMODES = _params.add("bending_modes", "")             # bending modes per plane, 0..NB_MAX
_mode = [f"{{}}[{i + 1}]" for i in range(NB_MAX)]
P_FLEX_K = _params.block((m.format("omega2") for m in _mode), "1/s^2")   # omega_i^2
P_FLEX_C = _params.block((m.format("damping") for m in _mode), "1/s")    # 2 zeta omega_i
P_FLEX_A = _params.block((m.format("shape_A") for m in _mode), "kg^-0.5")   # at bearing A
P_FLEX_B = _params.block((m.format("shape_B") for m in _mode), "kg^-0.5")   # at bearing B
P_FLEX_SA = _params.block((m.format("shape_sA") for m in _mode), "kg^-0.5")  # at sensor A
P_FLEX_SB = _params.block((m.format("shape_sB") for m in _mode), "kg^-0.5")  # at sensor B
P_FLEX_CM = _params.block((m.format("shape_cm") for m in _mode), "kg^-0.5")  # at the CM
P_FLEX_U = _params.block((m.format("unbalance") for m in _mode), "kg^0.5 m")  # disks' m e phi
# what the integrators of x_c and theta add per mode, so that the integrals of the
# sensors' readings follow from the two: w_xc' = xc + sum WX_i eta_i, w_th' likewise
P_FLEX_WX = _params.block((m.format("integral_xc") for m in _mode), "kg^-0.5")
P_FLEX_WT = _params.block((m.format("integral_theta") for m in _mode), "kg^-0.5 / m")
# gyroscopic coupling of the reduced model (kg^0.5 m or kg): G[theta, eta_y j],
# G[eta_x i, phi] and G[eta_x i, eta_y j] (row-major)
P_FLEX_GTH = _params.block((m.format("gyro_theta_eta") for m in _mode), "kg^0.5 m")
P_FLEX_GPH = _params.block((m.format("gyro_eta_phi") for m in _mode), "kg^0.5 m")
P_FLEX_G = _params.block((f"gyro_eta[{i + 1},{j + 1}]" for i in range(NB_MAX)
                          for j in range(NB_MAX)), "kg")
N_PARAMS = len(_params)

PARAM_NAMES = tuple(_params.names)
PARAM_UNITS = tuple(_params.units)

# --- per-run disturbance description (rows of the metrics' `spec`) -------------------------
_spec = Rows()
SP_COORD = _spec.add("coordinate", "")    # state index of the disturbed coordinate
SP_REF = _spec.add("reference", "m or rad")  # its set-point (non-zero for a step run)
SP_T_END = _spec.add("duration", "s")     # duration of the run
SP_SETTLE = _spec.add("settles", "")      # 1: settling time is defined (0: unbalance)
SP_RUN = _spec.add("run", "")             # identifier of the run (keys its sensor noise)
N_SPEC = len(_spec)
SPEC_NAMES = tuple(_spec.names)

# --- accumulators of the metrics (rows of `acc`) --------------------------------------------
_acc = Rows()
A_PEAK_DISP = _acc.add("peak_displacement", "m or rad")
A_PEAK_CURRENT = _acc.add("peak_current", "A")
A_PEAK_POWER = _acc.add("peak_power", "W")
A_QMAX = _acc.add("max_signed_coordinate", "m or rad")  # max sign(r)*q
A_SETTLE = _acc.add("settling_candidate", "s")          # candidate settling time
A_ORB_MAX = _acc.add("orbit_max", "m")
A_ORB_MIN = _acc.add("orbit_min", "m")
A_WIN1 = _acc.add("deviation_third_quarter", "m")       # max deviation over [T/2, 3T/4)
A_WIN2 = _acc.add("deviation_last_quarter", "m")        # max deviation over [3T/4, T]
A_TOUCH_T = _acc.add("touchdown_time", "s")
A_TOUCH_AXIS = _acc.add("touchdown_axis", "")
A_T_LAST = _acc.add("last_sample_time", "s")            # time of the last sample
A_ACTIVE = _acc.add("active", "")       # 1 while the run is going, 0 once finished/touched
N_ACC = len(_acc)
ACC_NAMES = tuple(_acc.names)

# --- finalised performance indices (rows of the metrics' `out`) -----------------------------
_indices = Rows()
I_STABLE = _indices.add("stable", "")
I_TOUCH_T = _indices.add("touchdown_time", "s")
I_TOUCH_AXIS = _indices.add("touchdown_axis", "")
I_OVERSHOOT = _indices.add("overshoot", "fraction")
I_SETTLE = _indices.add("settling_time", "s")
I_PEAK_DISP = _indices.add("peak_displacement", "m or rad")
I_PEAK_CURRENT = _indices.add("peak_current", "A")
I_PEAK_POWER = _indices.add("peak_power", "W")
I_ORBIT = _indices.add("orbit_amplitude", "m")
INDEX_NAMES = tuple(_indices.names)
INDEX_UNITS = dict(zip(_indices.names, _indices.units))
N_INDICES = len(_indices)

def derive_params(p):
    """Fill the derived rows (P_INV_*) of parameter columns ``p`` (N_PARAMS, ...) in place
    from the primary rows; call it after changing mass, J_r, K0 or the injection frequency.
    Returns ``p``."""
    p[P_INV_MASS] = 1.0 / p[P_MASS]
    p[P_INV_JR] = 1.0 / p[P_JR]
    p[P_INV_K0] = 1.0 / p[P_K0]
    omega = p[P_INJ_OMEGA]
    p[P_INJ_INV_OMEGA] = np.where(omega > 0.0, 1.0 / np.where(omega > 0.0, omega, 1.0), 0.0)
    return p


def n_states(p) -> int:
    """Rows of the state arrays of parameter columns ``p`` (an ndarray, (N_PARAMS, ...)):
    N_STATES_FLEX if any run is a flexible rotor, N_STATES_EXT if any uses the exact coil
    model or a derivative filter, else N_STATES."""
    # (the array methods, not np.any: np.any's dispatch costs more than the test itself on
    # the single run's one column, and this runs at every simulate call)
    if (p[P_NMODES] > 0.0).any():
        return N_STATES_FLEX
    extended = (p[P_COIL_EXACT] != 0.0).any() or (p[P_DERIV_RATE] > 0.0).any()
    return N_STATES_EXT if extended else N_STATES


def has_extension_rows(y, p) -> bool:
    """Whether the state array ``y`` (rows, ...) of runs with parameters ``p`` has the
    extension rows. A row count other than :func:`n_states` of ``p`` raises ValueError: a
    compiled kernel would read past the rows, or silently run without the exact coils or
    the filter."""
    need = n_states(p)
    if y.shape[0] != need:
        raise ValueError(f"states: {y.shape[0]} rows; these runs' parameters need {need} "
                         "(layout.n_states, layout.extend_states)")
    return need != N_STATES


def active_states(p):
    """Indices of the states one run (``p``: shape (N_PARAMS,)) uses: the 16 of eq. 24,
    then its coil-2 currents (exact coil model) and filter states (derivative filter), in
    layout order. The other extension rows stay constant and are left out of linear
    models (they would add zero eigenvalues)."""
    rows = list(range(N_STATES))
    if p[P_COIL_EXACT] != 0.0:
        rows += [S_J1, S_J2, S_J3, S_J4]
    if p[P_DERIV_RATE] > 0.0:
        rows += [S_Z1, S_Z2, S_Z3, S_Z4]
    nb = int(p[P_NMODES])
    for first in (S_EX, S_EY, S_VEX, S_VEY):
        rows += list(range(first, first + nb))
    return np.array(rows)


def extend_states(y0, p):
    """Initial states (N_STATES, N) of runs with parameter columns ``p``, completed to
    :func:`n_states` rows: each coil 2 starts at I0 - i (as in eq. 12), each filter at its
    sensor's displacement (filtered rate 0). Returns ``y0`` itself when no row is added."""
    ns = n_states(p)
    if ns == y0.shape[0]:
        return y0
    y = np.zeros((ns,) + y0.shape[1:])
    y[:N_STATES] = y0
    y[S_J1:S_J1 + 4] = -y0[S_I1:S_I1 + 4]
    sa, sb = p[P_SENSOR_A], p[P_SENSOR_B]
    y[S_Z1:S_Z1 + 4] = lever_displacements.py_func(y0[S_XC], y0[S_YC], y0[S_TH], y0[S_PH],
                                                   sa, sb)
    return y  # the bending modes start at rest (a rigid-body motion does not excite them)


# Torque-sign values of the model variants (the printed sign: docs/corrections.md).
VARIANT_TORQUE_SIGN = {"consistent": 1.0, "paper_torque_sign": -1.0}
