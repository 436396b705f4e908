"""Result objects: named signals with units, performance indices, table export."""

from __future__ import annotations

import csv
import math
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..cases.scenarios import KINDS
from ..config.errors import ScenarioError
from ..model.layout import AXES, INDEX_UNITS, STATE_NAMES_EXT, STATE_UNITS_EXT
from ..solvers.metrics import INDEX_NAMES

__all__ = ["Indices", "SimulationResult", "atomic_write", "INDEX_UNITS",
           "TOUCHDOWN_AXIS_NAMES"]

TOUCHDOWN_AXIS_NAMES = {-1: None, 0: "xA", 1: "xB", 2: "yA", 3: "yB", 4: "diverged"}

_ALWAYS = ("stable", "touchdown_time", "touchdown_axis", "peak_current", "peak_power")
_MEANINGFUL = {
    # a step has an overshoot and a settling; a step, an impulse or an initial offset a
    # peak of the disturbed coordinate; only the unbalance a steady orbit (the other runs
    # settle, their "orbit" is the rounding of the settled state)
    "step": _ALWAYS + ("overshoot", "settling_time", "peak_displacement"),
    "impulse": _ALWAYS + ("settling_time", "peak_displacement"),
    "initial": _ALWAYS + ("settling_time", "peak_displacement"),
    "unbalance": _ALWAYS + ("orbit_amplitude",),
}



def _none_if_nan(x):
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else x


@dataclass(frozen=True)
class Indices:
    """Performance indices of one run (definitions in :mod:`ambrotor.solvers.metrics`).

    The fields are the rows of the layout's index table
    (:data:`ambrotor.model.layout.INDEX_NAMES`), in its order; :meth:`from_array` fills
    them by those names (a test checks the two agree).

    Attributes
    ----------
    stable : bool
    touchdown_time : float or None
        s; None when the rotor never reached the clearance.
    touchdown_axis : str or None
        ``xA``, ``xB``, ``yA``, ``yB``, ``diverged`` (non-finite state) or None.
    overshoot : float or None
        Fraction of the step; None for runs without a step.
    settling_time : float or None
        2 % settling time, s; None if the run does not settle or has no settling index.
    peak_displacement : float
        m (xc, yc) or rad (theta, phi), of the disturbed coordinate.
    peak_current : float
        Largest control current of the four axes, A.
    peak_power : float
        Largest R*i^2 of the four axes, W.
    orbit_amplitude : float or None
        Half the peak-to-peak of xc over the last 40 % of the run, m.
    """

    stable: bool
    touchdown_time: float | None
    touchdown_axis: str | None
    overshoot: float | None
    settling_time: float | None
    peak_displacement: float
    peak_current: float
    peak_power: float
    orbit_amplitude: float | None

    @classmethod
    def from_array(cls, values) -> "Indices":
        """Build from one column of the compiled ``finalize`` output (rows in the order of
        the layout's index table, :data:`ambrotor.model.layout.INDEX_NAMES`)."""
        return cls(**{name: _FROM_FLOAT.get(name, _none_if_nan)(float(x))
                      for name, x in zip(INDEX_NAMES, values, strict=True)})

    def to_dict(self) -> dict:
        """Plain dict, JSON-ready (NaN already turned into None)."""
        return asdict(self)

    @classmethod
    def names_for(cls, kind: str) -> tuple[str, ...]:
        """The indices that mean something for a run of scenario kind ``kind``.

        The overshoot only for a ``step``; the settling time and the peak displacement for
        a ``step``, an ``impulse`` or an ``initial`` offset; the orbit amplitude only for
        the steady whirl of an ``unbalance`` (a run that settles has an "orbit" of rounding
        level); stability, touchdown, peak current and power for every kind.

        Parameters
        ----------
        kind : str
            One of ``step``, ``initial``, ``impulse``, ``unbalance``.

        Returns
        -------
        tuple of str
            Field names, in the order of the fields.

        Raises
        ------
        ScenarioError
            For an unknown kind.
        """
        if kind not in _MEANINGFUL:
            raise ScenarioError(f"scenario {kind!r}: unknown; choose one of {', '.join(KINDS)}")
        keep = _MEANINGFUL[kind]
        return tuple(f for f in cls.__dataclass_fields__ if f in keep)

    def for_kind(self, kind: str) -> dict:
        """:meth:`to_dict` restricted to :meth:`names_for` ``(kind)``."""
        d = self.to_dict()
        return {k: d[k] for k in self.names_for(kind)}


# How an index row's float becomes its attribute; any other row: NaN becomes None.
_FROM_FLOAT = {
    "stable": bool,
    "touchdown_axis": lambda x: TOUCHDOWN_AXIS_NAMES[int(x)],
    "peak_displacement": float,
    "peak_current": float,
    "peak_power": float,
}


def atomic_write(path: str | Path, write, mode: str = "w", **open_kwargs) -> None:
    """Write a file through a temporary sibling and rename it into place.

    Nothing half-written is left at ``path`` if ``write`` raises.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class SimulationResult:
    """Time series and indices of one run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    states : ndarray, shape (n, ns)
        States in eq. 24 order (see :attr:`state_names`), 16, or 24 with the extension
        rows (coil-2 currents of the exact coil model, derivative-filter states).
    voltages : ndarray, shape (n, 4)
        Control voltages of axes xA, xB, yA, yB, V.
    displacements : ndarray, shape (n, 4)
        Local bearing displacements xA, xB, yA, yB, m.
    indices : Indices
    scenario : Scenario
    config : MachineConfig
    """

    def __init__(self, t, states, voltages, displacements, indices, scenario, config, info=None):
        self.t = t
        self.states = states
        self.voltages = voltages
        self.displacements = displacements
        self.indices = indices
        self.scenario = scenario
        self.config = config
        self.info = info or {}

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state columns (layout.STATE_NAMES, + the extension rows if any)."""
        return STATE_NAMES_EXT[:self.states.shape[1]]

    @property
    def signals(self) -> dict[str, tuple[np.ndarray, str]]:
        """Every recorded signal by name, as (values, unit)."""
        out = {"t": (self.t, "s")}
        for j, (name, unit) in enumerate(zip(self.state_names, STATE_UNITS_EXT)):
            out[name] = (self.states[:, j], unit)
        for j, ax in enumerate(AXES):
            out[ax] = (self.displacements[:, j], "m")
        for j, ax in enumerate(AXES):
            out[f"u_{ax}"] = (self.voltages[:, j], "V")
        return out

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name][0]

    def column_names(self) -> list[str]:
        """Column headers of the table export, ``name [unit]``."""
        return [f"{n} [{u}]" if u else n for n, (_, u) in self.signals.items()]

    def table(self) -> np.ndarray:
        """All signals as one (n, columns) array in :meth:`column_names` order."""
        return np.column_stack([v for v, _ in self.signals.values()])

    def to_csv(self, path) -> None:
        """Write the time series as CSV with named columns (written atomically)."""
        def write(fh):
            w = csv.writer(fh)
            w.writerow(self.column_names())
            for row in self.table():
                w.writerow([f"{x:.10g}" for x in row])
        atomic_write(path, write, newline="")

    def to_mat(self, path) -> None:
        """Write the time series as a MATLAB file (one variable per signal, plus units)."""
        from scipy.io import savemat

        data = {n: v for n, (v, _) in self.signals.items()}
        data["units"] = np.array([u for _, u in self.signals.values()], dtype=object)
        data["names"] = np.array(list(self.signals), dtype=object)
        atomic_write(path, lambda fh: savemat(fh, data), mode="wb")

    def to_pandas(self):
        """The time series as a pandas DataFrame indexed by time (needs pandas)."""
        import pandas as pd

        cols = self.column_names()
        return pd.DataFrame(self.table()[:, 1:], index=pd.Index(self.t, name=cols[0]),
                            columns=cols[1:])

    def to_dict(self) -> dict:
        """Indices and scenario as a JSON-ready dict."""
        return self.indices.to_dict()

    def plot(self, **kwargs):
        """Time responses and centre-of-mass trajectory; returns a matplotlib Figure."""
        from .plots import plot_response  # matplotlib only where figures are drawn

        return plot_response(self, **kwargs)

    def __repr__(self) -> str:
        return (f"SimulationResult({self.scenario.label()!r}, {len(self.t)} samples, "
                f"stable={self.indices.stable})")
