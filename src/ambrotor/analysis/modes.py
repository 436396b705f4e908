"""Modes of the rotor: the free-free bending modes of a flexible shaft and the closed-loop
modes of the linearised machine at one speed, with the mode shapes.

The free-free frequencies are those the modal reduction keeps (``shaft.modes`` per plane,
non-rotating, no bearing); the closed-loop modes are the eigenvalues of the linearised
rotor with its bearings, coils and controller at the given speed, each classified by the
complex-coordinate analysis of :mod:`ambrotor.analysis.whirl` (whirl from the sign of
its frequency, shape from where its kinetic energy lies).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..cases.scenarios import Scenario
from ..config.errors import ConfigError
from ..model.flexible import modal_model
from ..model.layout import P_A, P_B, P_NMODES, P_OMEGA
from ..model.linear import closed_loop_matrix
from ..sim.pack import pack_run
from .whirl import modal_analysis, mode_shape, whirl_label

__all__ = ["ModesResult", "modes"]


@dataclass
class ModesResult:
    """Free-free and closed-loop modes of one configuration at one speed.

    Attributes
    ----------
    free_free_hz : list of float
        Kept lateral bending frequencies of the free-free, non-rotating rotor, Hz, each
        once, ascending ([] for a rigid rotor).
    speed_rpm : float
        Spin speed of the linearisation, rpm.
    poles : ndarray, complex
        Every eigenvalue of the linearised closed loop, 1/s (real part) and rad/s (imag).
    modes : list of dict
        One entry per mode of the complex-coordinate analysis: ``frequency_hz``,
        ``damping_ratio``, ``whirl`` (forward, backward or none), ``kind`` (cylindrical,
        conical or bending).
    shape_z : ndarray
        Axial positions of the mode-shape curves, m from the shaft's left end (flexible).
    shapes : ndarray, shape (n_modes, len(shape_z))
        Free-free bending mode shapes at ``shape_z``, scaled to a largest value of 1.
    outline : list of (z_left, z_right, outer diameter)
        The shaft's elements, m (flexible rotor; [] for a rigid one).
    bearings, sensors : tuple of float
        Axial positions of bearings A, B and their sensors, m (rigid rotor: from the
        centre of mass, A at +a, B at -b).
    label : str
    """

    free_free_hz: list
    speed_rpm: float
    poles: np.ndarray
    modes: list
    shape_z: np.ndarray = field(repr=False)
    shapes: np.ndarray = field(repr=False)
    outline: list = field(repr=False)
    bearings: tuple = ()
    sensors: tuple = ()
    label: str = ""

    def to_dict(self) -> dict:
        """JSON-ready: ``free_free_hz``, ``speed_rpm``, ``poles`` ([re, im] pairs),
        ``modes``."""
        return {
            "free_free_hz": [float(f) for f in self.free_free_hz],
            "speed_rpm": float(self.speed_rpm),
            "poles": [[float(z.real), float(z.imag)] for z in self.poles],
            "modes": list(self.modes),
        }

    def plot(self):
        """Mode shapes along the rotor (outline, bearings and sensors marked); returns a
        matplotlib Figure."""
        from .modes_plot import plot_modes

        return plot_modes(self)


def modes(config, *, speed_rpm: float | None = None) -> ModesResult:
    """Free-free bending modes and closed-loop modes of a configuration.

    Parameters
    ----------
    config : MachineConfig
    speed_rpm : float, optional
        Spin speed of the closed loop, rpm (default ``rotor.speed_rpm``).

    Returns
    -------
    ModesResult

    Raises
    ------
    ConfigError
        A negative or non-finite speed.
    """
    speed = float(config.rotor.speed_rpm if speed_rpm is None else speed_rpm)
    if not (math.isfinite(speed) and speed >= 0):
        raise ConfigError(f"speed = {speed_rpm!r}: must be a number of rpm >= 0")
    p, _, _ = pack_run(config, Scenario("initial", amplitude=0.0))
    p = p.copy()
    p[P_OMEGA] = speed * math.pi / 30.0
    A = closed_loop_matrix(p)
    poles = np.linalg.eigvals(A)
    poles = poles[np.lexsort((poles.imag, poles.real))]
    nb = int(p[P_NMODES])
    bending = (nb, config.rotor.mass, config.rotor.radial_inertia) if nb else None
    lam, vec, _ = modal_analysis(A, float(p[P_A]), float(p[P_B]), nb)
    entries = []
    for k in np.argsort(np.abs(lam.imag)):
        z = complex(lam[k])
        entries.append({
            "frequency_hz": abs(z.imag) / (2 * math.pi),
            "damping_ratio": -z.real / abs(z) if abs(z) > 0 else 0.0,
            "whirl": whirl_label(z),
            "kind": mode_shape(vec[:, k], float(p[P_A]), float(p[P_B]), bending),
        })
    model = modal_model(config)
    if model is None:
        a, b = float(p[P_A]), float(p[P_B])
        return ModesResult([], speed, poles, entries, np.array([-b, a]), np.zeros((0, 2)), [],
                           (a, -b), (float(config.levers[2]), -float(config.levers[3])),
                           label=config.name)
    structure = config.structure()
    z = np.linspace(0.0, structure.length, 401)
    rows, _ = model.displacement_rows(z)
    shapes = rows[:, 4:4 + model.n_modes].T
    shapes = shapes / np.abs(shapes).max(axis=1, keepdims=True)
    nodes = structure.nodes_z
    outline = [(float(nodes[i]), float(nodes[i + 1]), float(e.od_left))
               for i, e in enumerate(structure.elements)]
    return ModesResult([float(f) for f in model.freq_hz], speed, poles, entries, z, shapes,
                       outline, tuple(config.rotor.bearing_positions),
                       tuple(config.rotor.sensor_positions), label=config.name)
