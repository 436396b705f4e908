"""State-feedback design of one bearing axis by Ackermann's formula (paper eqs. 16-19).

The design plant is the 1-DOF bearing linearised about the centre (eq. 14) augmented with
the integral of the displacement, states [w, x, v, i]. The paper's gains act as
u = +K*x (docs/corrections.md, Sign of the gains); python-control's ``acker`` returns K
for u = -K*x, so the sign is flipped here, once.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, fields

import numpy as np

from ..cases.packing import pack_table, tilt_lever
from ..cases.scenarios import Scenario, scenario_case
from ..model.gains import PID_FILTER_HZ, axis_gain_matrix, derivative_filter_rate
from ..model.layout import (
    AXES,
    INTEGRAL_ROWS,
    N_SIGNALS,
    P_COIL_EXACT,
    P_DERIV_RATE,
    P_OMEGA,
    POSITION_ROWS,
    S_I1,
    SIGNAL_GROUPS,
    VELOCITY_ROWS,
)
from ..model.linear import (
    augmented_bearing_plant,
    rotor_jacobians,
    signal_matrix,
)
from ..model.magnet import MagnetConstants, magnet_constants

__all__ = [
    "ControllerDesign", "dominant_poles", "design_controller", "design_controller_uncached",
    "closed_loop_poles", "axis_gain_matrix", "modal_gain_matrix", "alternative_designs",
    "derivative_filter_rate", "PID_FILTER_HZ",
]


def modal_gain_matrix(translation, conical) -> np.ndarray:
    """Gain matrix of decoupled modal control (4 x 16, over layout.SIGNALS).

    In each plane the translation signal (s_A + s_B)/2 and the conical signal
    (s_A - s_B)/2 of every signal kind (integral, displacement, rate, current) get their
    own gains; the bearing voltages are u_A = u_t + u_c and u_B = u_t - u_c.
    """
    M = np.zeros((len(AXES), N_SIGNALS))
    for plane in (0, 2):  # axes (0, 1) = xA, xB and (2, 3) = yA, yB
        A, B = plane, plane + 1
        for kind, first in enumerate(SIGNAL_GROUPS):
            gt, gc = float(translation[kind]), float(conical[kind])
            cA, cB = first + A, first + B
            M[A, cA] += 0.5 * (gt + gc)
            M[A, cB] += 0.5 * (gt - gc)
            M[B, cA] += 0.5 * (gt - gc)
            M[B, cB] += 0.5 * (gt + gc)
    return M


def dominant_poles(overshoot: float, settling_time: float) -> tuple[float, float, np.ndarray]:
    """Damping ratio, natural frequency and poles of the dominant pair.

    Parameters
    ----------
    overshoot : float
        Overshoot M_p of a second-order step response, fraction in (0, 1).
    settling_time : float
        2 % settling time t_s = 4/(zeta*omega_n), s.

    Returns
    -------
    zeta : float
    omega_n : float
        rad/s.
    poles : ndarray of complex, shape (2,)
        -zeta*omega_n +/- j*omega_n*sqrt(1 - zeta^2), 1/s.
    """
    lm = math.log(overshoot)
    zeta = -lm / math.sqrt(math.pi**2 + lm**2)
    omega_n = 4.0 / (zeta * settling_time)
    sigma = zeta * omega_n
    wd = omega_n * math.sqrt(1.0 - zeta**2)
    return zeta, omega_n, np.array([-sigma + 1j * wd, -sigma - 1j * wd])


def closed_loop_poles(A: np.ndarray, B: np.ndarray, gains) -> np.ndarray:
    """Eigenvalues of A + B*K (u = +K*x), sorted by real part, 1/s."""
    Acl = A + B @ np.asarray(gains, dtype=float).reshape(1, -1)
    return np.sort_complex(np.linalg.eigvals(Acl))


@dataclass(frozen=True)
class ControllerDesign:
    """The gains of one bearing axis and the linear facts behind them.

    Attributes
    ----------
    constants : MagnetConstants
        K0 (H m), L0 (H), kx (N/m), ki (N/A).
    design_mass : float
        Mass of the 1-DOF design plant, kg.
    open_loop_poles : ndarray
        Poles of eq. 14, 1/s.
    gains : ndarray, shape (4,)
        K1 (V/(m s)), K2 (V/m), K3 (V s/m), K4 (V/A) of u = K1*w + K2*x + K3*v + K4*i.
    closed_loop_poles : ndarray
        Poles of the augmented loop with these gains, 1/s.
    requested_poles : ndarray or None
        The poles asked of Ackermann's formula (None when gains were given).
    zeta, omega_n : float or None
        Damping ratio and natural frequency (rad/s) of the requested dominant pair.
    source : str
        ``"gains"`` (given) or ``"ackermann"`` (placed).
    """

    constants: MagnetConstants
    design_mass: float
    open_loop_poles: np.ndarray
    gains: np.ndarray
    closed_loop_poles: np.ndarray
    requested_poles: np.ndarray | None = None
    zeta: float | None = None
    omega_n: float | None = None
    source: str = "gains"
    plant: tuple = field(default=(), repr=False)
    matrix: np.ndarray | None = None
    method: str = "state_feedback"
    mode_gains: dict | None = None
    derivative_filter_rate: float = 0.0
    """1/tau of the PID's derivative filter, 1/s (0: the ideal rate is measured)."""

    def __post_init__(self):
        if self.matrix is None and self.gains is not None:
            object.__setattr__(self, "matrix", axis_gain_matrix(self.gains))

    @property
    def stable(self) -> bool:
        """True if every closed-loop pole of the augmented 1-DOF loop has a negative real part."""
        return bool(np.all(self.closed_loop_poles.real < 0))

    @property
    def unstable_poles(self) -> np.ndarray:
        return self.closed_loop_poles[self.closed_loop_poles.real >= 0]


def _ackermann(A, B, c):
    """Gains (u = +K x) placing the dominant pair of ``c`` and its extra poles."""
    import control as ct  # imported here: python-control takes a second to import

    zeta, omega_n, pair = dominant_poles(c.overshoot, c.settling_time)
    sigma = zeta * omega_n
    extra = np.array(c.extra_poles if c.extra_poles is not None else [-5 * sigma, -10 * sigma])
    requested = np.concatenate([pair, extra.astype(complex)])
    gains = -np.asarray(ct.acker(A, B, requested), dtype=float).ravel()
    return gains, requested, zeta, omega_n


DESIGN_CACHE_SIZE = 32
"""Designs kept by :func:`design_controller` (the most recently used)."""
_designs: OrderedDict = OrderedDict()
_designs_lock = threading.Lock()


def _read_only(design: ControllerDesign) -> ControllerDesign:
    """``design`` with its arrays made read-only (a cached design is shared by callers)."""
    for f in fields(design):
        value = getattr(design, f.name)
        for arr in (value if isinstance(value, tuple) else (value,)):
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)
    return design


def design_controller(config) -> ControllerDesign:
    """The controller of a :class:`~ambrotor.config.MachineConfig`, designed once.

    Designs are cached by the configuration's content (its JSON, about 8 us to write):
    a machine designed again, as every single run, report section and CLI command does,
    costs a look-up instead of the design (about 45 us for given gains, more for a
    placement or LQR). The arrays of the returned design are read-only, since callers
    share it. See :func:`design_controller_uncached` for the design itself.
    """
    key = config.model_dump_json()
    with _designs_lock:
        design = _designs.get(key)
        if design is not None:
            _designs.move_to_end(key)
            return design
    design = _read_only(design_controller_uncached(config))
    with _designs_lock:
        # (threads that missed at once all keep the first design stored: equal
        # configurations share one object)
        design = _designs.setdefault(key, design)
        _designs.move_to_end(key)
        while len(_designs) > DESIGN_CACHE_SIZE:
            _designs.popitem(last=False)
    return design


def design_controller_uncached(config) -> ControllerDesign:
    """The controller of a :class:`~ambrotor.config.MachineConfig`.

    ``state_feedback``: gains given, or placed by Ackermann: with ``control.overshoot``
    and ``control.settling_time`` the dominant pair follows from :func:`dominant_poles`;
    the two other poles are ``control.extra_poles`` or, by default, 5 and 10 times the
    real part of the dominant pair. ``modal``: the same placement for the translation
    mode (equivalent mass m/2 per bearing) and the conical mode (J_r/(a(a+b)) per
    bearing) separately. ``lqr``: LQR on the linearised 16-state rotor.
    """
    constants = magnet_constants(config.bearing)
    c = config.control
    mass = c.design_mass if c.design_mass is not None else config.rotor.mass
    A, B = augmented_bearing_plant(constants, mass, config.bearing.resistance)
    open_loop = np.sort_complex(np.linalg.eigvals(A[1:, 1:]))
    if c.method == "modal":
        a, b = (abs(v) for v in config.levers[:2])  # (a flexible rotor's are signed)
        masses = {"translation": config.rotor.mass / 2.0,
                  "conical": config.rotor.radial_inertia / (a * (a + b))}
        gains = {}
        for mode, m_eq in masses.items():
            Am, Bm = augmented_bearing_plant(constants, m_eq, config.bearing.resistance)
            gains[mode], requested, zeta, omega_n = _ackermann(Am, Bm, c)
        matrix = modal_gain_matrix(gains["translation"], gains["conical"])
        At, Bt = augmented_bearing_plant(constants, masses["translation"],
                                         config.bearing.resistance)
        return ControllerDesign(constants, masses["translation"], open_loop,
                                gains["translation"],
                                closed_loop_poles(At, Bt, gains["translation"]),
                                requested_poles=np.sort_complex(requested), zeta=zeta,
                                omega_n=omega_n, source="ackermann", plant=(At, Bt),
                                matrix=matrix, method="modal",
                                mode_gains={k: tuple(v.tolist()) for k, v in gains.items()})
    if c.method == "lqr":
        matrix = _lqr_matrix(config, constants)
        return ControllerDesign(constants, mass, open_loop, None, np.array([], dtype=complex),
                                source="lqr", plant=(A, B), matrix=matrix, method="lqr")
    if c.gains is not None:
        gains = np.asarray(c.gains, dtype=float)
        requested = zeta = omega_n = None
        source = "gains"
    else:
        gains, requested, zeta, omega_n = _ackermann(A, B, c)
        requested = np.sort_complex(requested)
        source = "ackermann"
    rate = derivative_filter_rate(c)
    poles = (filtered_closed_loop_poles(A, B, gains, rate) if rate > 0.0
             else closed_loop_poles(A, B, gains))
    return ControllerDesign(constants, mass, open_loop, gains, poles,
                            requested_poles=requested, zeta=zeta, omega_n=omega_n,
                            source=source, plant=(A, B), method=c.method,
                            derivative_filter_rate=rate)


def filtered_closed_loop_poles(A: np.ndarray, B: np.ndarray, gains, rate: float) -> np.ndarray:
    """Poles (1/s) of the augmented 1-DOF loop [w, x, v, i] when the rate the controller
    reads is the filtered derivative (x - z)*rate of the displacement, z' = (x - z)*rate:
    the PID of ``method = "pid"``; the loop has one state more, z."""
    K1, K2, K3, K4 = (float(g) for g in gains)
    M = np.zeros((5, 5))
    M[:4, :4] = A
    # u = K1 w + K2 x + K3 (x - z) rate + K4 i enters through B
    M[:4, 0] += B[:, 0] * K1
    M[:4, 1] += B[:, 0] * (K2 + K3 * rate)
    M[:4, 3] += B[:, 0] * K4
    M[:4, 4] += B[:, 0] * (-K3 * rate)
    M[4, 1] = rate
    M[4, 4] = -rate
    return np.sort_complex(np.linalg.eigvals(M))


def _signal_map(config) -> np.ndarray:
    """States -> controller signals for the configuration's sensor positions (its signed
    levers: a flexible rotor's come from the axial positions along the shaft)."""
    _, _, sa, sb = config.levers
    return signal_matrix(sa, sb)


def _lqr_matrix(config, constants) -> np.ndarray:
    """LQR gain matrix over SIGNALS (python-control ``lqr`` on the linearised rotor)."""
    import control as ct


    c = config.control
    zero = np.zeros(4)
    packed = pack_table(config, scenario_case(config, Scenario("initial", amplitude=0.0)),
                        zero, axis_gain_matrix(zero))
    p = packed.p[:, 0].copy()
    p[P_OMEGA] = c.design_speed_rpm * np.pi / 30.0
    # designed on the 16 states of eq. 24 (its gains act on those signals)
    p[P_COIL_EXACT] = 0.0
    p[P_DERIV_RATE] = 0.0
    A, B, _ = rotor_jacobians(p)
    # a flexible rotor: designed on its rigid-body motion (the first 16 rows; the bending
    # modal coordinates follow them), as the gains of the other methods are
    A, B = A[:16, :16], B[:16]
    lever = tilt_lever(config)
    w_max, x_max, v_max, i_max = c.lqr_state_max
    q = np.zeros(16)
    for coord in range(4):
        scale = 1.0 if coord < 2 else 1.0 / lever  # angles: the displacement at a bearing
        q[INTEGRAL_ROWS[coord]] = 1.0 / (w_max * scale) ** 2
        q[POSITION_ROWS[coord]] = 1.0 / (x_max * scale) ** 2
        q[VELOCITY_ROWS[coord]] = 1.0 / (v_max * scale) ** 2
    q[S_I1:S_I1 + 4] = 1.0 / i_max**2
    R = np.eye(4) / c.lqr_voltage_max**2
    K, _, _ = ct.lqr(A, B, np.diag(q), R)
    return -np.asarray(K) @ np.linalg.inv(_signal_map(config))


def alternative_designs(config) -> dict:
    """The configured controller and the other designs on the same machine.

    Returns ``{"configured": cfg, "ackermann": cfg, "modal": cfg, "lqr": cfg, "pid": cfg}``
    of configurations: the Ackermann, modal and PID designs use the configured
    ``overshoot``/``settling_time`` (default the paper's 10 % and 0.1 s), the LQR design its
    defaults, the PID the configured derivative filter (default 1000 Hz).
    """
    c = config.control
    overshoot = c.overshoot if c.overshoot is not None else 0.10
    settling = c.settling_time if c.settling_time is not None else 0.1
    base = {"gains": None, "overshoot": None, "settling_time": None, "extra_poles": None,
            "derivative_filter_hz": None}
    return {
        "configured": config,
        "ackermann": config.replace(control={**base, "method": "state_feedback",
                                             "overshoot": overshoot,
                                             "settling_time": settling,
                                             "extra_poles": c.extra_poles}),
        "modal": config.replace(control={**base, "method": "modal", "overshoot": overshoot,
                                         "settling_time": settling,
                                         "extra_poles": c.extra_poles}),
        "lqr": config.replace(control={**base, "method": "lqr"}),
        "pid": config.replace(control={**base, "method": "pid", "overshoot": overshoot,
                                       "settling_time": settling,
                                       "extra_poles": c.extra_poles,
                                       "derivative_filter_hz": c.derivative_filter_hz}),
    }
