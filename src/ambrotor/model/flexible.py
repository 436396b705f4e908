"""The flexible rotor's reduced model, as parameter rows of the compiled right-hand side.

A ``[shaft]`` configuration is reduced (:func:`ambrotor.structure.reduce`) to the rigid-body
coordinates of the rigid rotor, (x_c, y_c, theta, phi) about the centre of mass, plus
``shaft.modes`` free-free bending modes per plane, mass-normalised. The rigid rotor of the
paper is the case of no bending mode: the same right-hand side (:mod:`ambrotor.model.rotor`)
integrates both. Per mode i and plane, with eta_i its coordinate:

    eta_i'' + 2 zeta omega_i eta_i' + omega_i^2 eta_i + Omega (gyroscopic couplings)
        = phi_i(z_A) f_A + phi_i(z_B) f_B + phi_i(z_cm) F + sum_d phi_i(z_d) m_d e_d w^2

and the displacement at an axial position z is x_c + (z - z_cm) theta + sum phi_i(z) eta_i
(so the bearings' air gaps and the sensors' readings include the bending). Bending modes
are mass-orthogonal to the rigid motions: a uniform eccentricity of the whole rotor and
gravity do not excite them.
"""

from __future__ import annotations

import numpy as np

from ..config import ConfigError
from ..structure import ModalModel, reduce
from .layout import (
    NB_MAX,
    P_FLEX_A,
    P_FLEX_B,
    P_FLEX_C,
    P_FLEX_CM,
    P_FLEX_G,
    P_FLEX_GPH,
    P_FLEX_GTH,
    P_FLEX_K,
    P_FLEX_SA,
    P_FLEX_SB,
    P_FLEX_U,
    P_FLEX_WT,
    P_FLEX_WX,
    P_NMODES,
)

__all__ = ["modal_model", "flexible_rows", "FlexibleRows", "max_bending_omega"]


_CACHE: dict = {}
_CACHE_SIZE = 16


def _modal_model(key: str, config) -> ModalModel:
    model = _CACHE.get(key)
    if model is None:
        model = reduce(config.structure(), config.shaft.modes, config.shaft.damping_ratio)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        model = _CACHE.setdefault(key, model)
    return model


def modal_model(config) -> ModalModel | None:
    """The reduced model of a flexible configuration (None for a rigid rotor), cached by
    the shaft's content."""
    if config.shaft is None:
        return None
    key = config.model_dump_json(include={"shaft", "disk"})
    try:
        return _modal_model(key, config)
    except ValueError as err:
        raise ConfigError(str(err)) from None


class FlexibleRows(dict):
    """Parameter rows of a flexible rotor: {row: value} for one run, plus the static and
    couple unbalance the disks add to the rigid-body rows (``disk_static``, kg m, and
    ``disk_couple``, kg m^2)."""

    disk_static: float = 0.0
    disk_couple: float = 0.0


_ROWS: dict = {}


def flexible_rows(config) -> FlexibleRows:
    """:func:`_flexible_rows`, computed once per shaft, disks and rotor section (do not
    modify the result)."""
    if config.shaft is None:
        return _RIGID
    key = config.model_dump_json(include={"shaft", "disk", "rotor"})
    rows = _ROWS.get(key)
    if rows is None:
        rows = _flexible_rows(config)
        if len(_ROWS) >= _CACHE_SIZE:
            _ROWS.pop(next(iter(_ROWS)))
        rows = _ROWS.setdefault(key, rows)
    return rows


def _flexible_rows(config) -> FlexibleRows:
    """The parameter rows (layout.P_NMODES, P_FLEX_*) of a configuration.

    A rigid rotor gives {P_NMODES: 0}. Mode shapes are evaluated at the bearing and sensor
    positions (``rotor.bearing_positions``, ``rotor.sensor_positions``), the centre of mass
    and the disks; the gyroscopic blocks are those of the reduced model.
    """
    rows = FlexibleRows()
    model = modal_model(config)
    if model is None or model.n_modes == 0:
        rows[P_NMODES] = 0.0
        return rows
    nb = model.n_modes
    if nb > NB_MAX:  # the configuration allows no more; kept as a guard
        raise ValueError(f"shaft.modes = {nb}: at most {NB_MAX}")
    ex = slice(4, 4 + nb)          # eta_x in the reduced coordinates

    za, zb = config.rotor.bearing_positions
    sa, sb = config.rotor.sensor_positions
    shape = {}
    for name, z in (("A", za), ("B", zb), ("sA", sa), ("sB", sb), ("cm", model.z_cm)):
        row_x, _ = model.displacement_rows(z)
        shape[name] = row_x[ex]
    rows[P_NMODES] = float(nb)
    for i in range(nb):
        rows[P_FLEX_K + i] = float(model.omega[i] ** 2)
        rows[P_FLEX_C + i] = float(model.C[4 + i, 4 + i])
        rows[P_FLEX_A + i] = float(shape["A"][i])
        rows[P_FLEX_B + i] = float(shape["B"][i])
        rows[P_FLEX_SA + i] = float(shape["sA"][i])
        rows[P_FLEX_SB + i] = float(shape["sB"][i])
        rows[P_FLEX_CM + i] = float(shape["cm"][i])
    # integral states: w_xc' = xc + sum WX eta, w_th' = theta + sum WT eta, so that the
    # sensors' lever of the integrals is the integral of what they read
    lsa, lsb = sa - model.z_cm, model.z_cm - sb  # signed sensor levers
    for i in range(nb):
        rows[P_FLEX_WX + i] = float((lsb * shape["sA"][i] + lsa * shape["sB"][i])
                                    / (lsa + lsb))
        rows[P_FLEX_WT + i] = float((shape["sA"][i] - shape["sB"][i]) / (lsa + lsb))
    # gyroscopic couplings between the x-plane coordinates (theta, eta_x) and the y-plane
    # ones (phi, eta_y)
    G = model.G
    for j in range(nb):
        rows[P_FLEX_GTH + j] = float(G[2, 4 + nb + j])
        rows[P_FLEX_GPH + j] = float(G[4 + j, 3])
        for i in range(nb):
            rows[P_FLEX_G + NB_MAX * i + j] = float(G[4 + i, 4 + nb + j])
    # disk unbalance, all disks' eccentricities in phase with the rotor's
    u = np.zeros(nb)
    for d in config.disk:
        if d.eccentricity > 0.0:
            row_x, _ = model.displacement_rows(d.position)
            u += row_x[ex] * d.mass * d.eccentricity
            rows.disk_static += d.mass * d.eccentricity
            rows.disk_couple += (d.position - model.z_cm) * d.mass * d.eccentricity
    for i in range(nb):
        rows[P_FLEX_U + i] = float(u[i])
    return rows


_RIGID = FlexibleRows({P_NMODES: 0.0})


def max_bending_omega(p) -> float:
    """Largest kept bending frequency (rad/s) of parameter columns ``p``; 0 if none."""
    p = np.asarray(p)
    nb = int(np.max(p[P_NMODES])) if p.size else 0
    if nb == 0:
        return 0.0
    return float(np.sqrt(np.max(p[P_FLEX_K:P_FLEX_K + nb])))
