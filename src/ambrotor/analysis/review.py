"""The design review: each criterion of the ``[review]`` section with the value found, the
limit, and whether the machine passes.

:func:`review` takes the results of the analyses it judges (and computes those not
given), so that the report's verdicts are the numbers of its own sections. The limits and
their sources are documented in :mod:`ambrotor.config.review`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..cases.scenarios import BUILTIN_SCENARIOS
from ..config.review import ISO_14839_2_ZONE_FRACTIONS, ISO_14839_3_ZONE_PEAKS

__all__ = ["Criterion", "ReviewResult", "review", "DISTURBANCE_CASES"]

DISTURBANCE_CASES = ("fig9_step", "fig9_impulse", "fig10_step", "fig10_impulse",
                     "fig11_unbalance")
"""The paper's cases whose voltage and current are held against the amplifier's limits."""

BENCH_VOLTAGE_LIMIT = 20.0
BENCH_CURRENT_LIMIT = 5.0


@dataclass(frozen=True)
class Criterion:
    """One line of the review.

    Attributes
    ----------
    key : str
        Identifier (``stability``, ``sensitivity``, ...), also the anchor of its evidence
        section in the report.
    criterion : str
        What is judged, in words.
    value, limit : float or None
        The value found and the limit, in ``unit`` (None where there is none, e.g. an
        unstable loop has no finite sensitivity peak).
    unit : str
    passed : bool
    comparison : str
        ``"<"``, ``"<="`` or ``">="``: how the value must relate to the limit.
    basis : str
        Where the limit comes from.
    detail : str
        A sentence on the finding.
    evidence : str
        Anchor of the report section with the evidence.
    value_text : str
        What the table shows for a criterion without a value (``value`` None), e.g.
        ``touchdown``; empty otherwise.
    """

    key: str
    criterion: str
    value: float | None
    limit: float | None
    unit: str
    passed: bool
    comparison: str
    basis: str
    detail: str = ""
    evidence: str = ""
    value_text: str = ""

    def to_dict(self) -> dict:
        return {"criterion": self.criterion, "value": self.value, "limit": self.limit,
                "unit": self.unit, "passed": bool(self.passed), "key": self.key,
                "comparison": self.comparison, "basis": self.basis, "detail": self.detail,
                "evidence": self.evidence, "value_text": self.value_text}


@dataclass(frozen=True)
class ReviewResult:
    """The verdicts of a design review."""

    criteria: list = field(default_factory=list)
    label: str = ""

    @property
    def passed(self) -> bool:
        """Whether every criterion passes."""
        return all(c.passed for c in self.criteria)

    @property
    def failed(self) -> list:
        """The criteria that fail."""
        return [c for c in self.criteria if not c.passed]

    def __getitem__(self, key: str) -> Criterion:
        for c in self.criteria:
            if c.key == key:
                return c
        raise KeyError(key)

    def to_list(self) -> list[dict]:
        """``results.json``'s ``review``: one dict per criterion."""
        return [c.to_dict() for c in self.criteria]

    def to_dict(self) -> dict:
        return {"label": self.label, "passed": self.passed,
                "failed": [c.key for c in self.failed], "criteria": self.to_list()}


def _finite(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _amplifier_limits(config) -> tuple[float, float, str]:
    rv, amp = config.review, config.amplifier
    if amp is not None:
        v, i, src = amp.voltage_limit, amp.current_limit, "the [amplifier] section"
    else:
        v, i, src = BENCH_VOLTAGE_LIMIT, BENCH_CURRENT_LIMIT, "the L75 bench amplifier"
    if rv.voltage_limit is not None:
        v, src_v = rv.voltage_limit, "review.voltage_limit"
    else:
        src_v = src
    if rv.current_limit is not None:
        i, src_i = rv.current_limit, "review.current_limit"
    else:
        src_i = src
    return (v, src_v), (i, src_i)


def _sampled_stability(config, rv) -> Criterion:
    """The closed loop as built: the controller sampled at ``sampling.rate_hz`` with its
    zero-order hold (and delay), linearised at the centre at the configured speed. The
    Campbell diagram judges the continuous loop; sampling lags every mode, and a bending
    mode near the Nyquist frequency can be destabilised by it alone."""
    from ..cases.scenarios import Scenario
    from ..model.linear import sampled_closed_loop
    from ..sim.pack import pack_run

    s = config.sampling
    p, _, _ = pack_run(config, Scenario("initial", amplitude=0.0))
    eig = sampled_closed_loop(p, 1.0 / s.rate_hz, s.delay)
    eig = eig[np.isfinite(eig.real)]
    k = int(np.argmax(eig.real))
    worst = float(eig.real[k])
    hold = "zero-order hold" + (", one-sample computation delay" if s.delay else "")
    return Criterion(
        "sampled_stability", f"stability of the sampled loop at {config.rotor.speed_rpm:.0f} "
        "rpm (largest growth rate of the discrete closed-loop eigenvalues)", worst,
        float(rv.max_real_part), "1/s", worst < rv.max_real_part, "<",
        f"the controller as configured: sampled at {s.rate_hz:.0f} Hz, {hold}; linearised "
        "at the centre (review.max_real_part)",
        f"largest growth rate {worst:.4g} 1/s at {abs(eig.imag[k]) / (2 * math.pi):.0f} Hz",
        "campbell")


def review(config, *, campbell=None, sensitivity=None, runup=None, capacity=None,
           sudden=None, runs=None, limits=None) -> ReviewResult:
    """Judge ``config`` against the limits of its ``[review]`` section.

    Parameters
    ----------
    config : MachineConfig
    campbell : CampbellResult, optional
        Default :func:`ambrotor.analysis.campbell.campbell`: 0 to 1.2 x the
        configuration's maximum speed (:attr:`~ambrotor.config.MachineConfig.max_speed_rpm`:
        ``review.max_speed_rpm``, default the configured speed).
    sensitivity : list of SensitivityResult, optional
        Default: at the configured speed and at standstill.
    runup : RunupResult, optional
        Default :func:`ambrotor.analysis.runup.runup` of the configured eccentricity, over
        the same speed range.
    capacity : LoadCapacity, optional
        Default :func:`ambrotor.analysis.capacity.max_static_load`.
    sudden : SimulationResult, optional
        The unbalance case with the load applied at t = 0 from rest.
    runs : dict, optional
        Name -> SimulationResult of the paper's cases (:data:`DISTURBANCE_CASES`).
    limits : dict, optional
        ``fig9_step`` and ``fig9_impulse`` -> StabilityLimit.

    Returns
    -------
    ReviewResult
    """
    from ..sim.simulate import simulate
    from . import campbell as campbell_mod
    from . import capacity as capacity_mod
    from . import runup as runup_mod
    from . import search
    from . import sensitivity as sensitivity_mod

    rv = config.review
    if campbell is None:
        campbell = campbell_mod.campbell(config)
    if sensitivity is None:
        sensitivity = [sensitivity_mod.sensitivity(config),
                       sensitivity_mod.sensitivity(config, speed_rpm=0.0)]
    if runup is None:
        runup = runup_mod.runup(config)
    if capacity is None:
        capacity = capacity_mod.max_static_load(config)
    if sudden is None:
        sudden = simulate(config, BUILTIN_SCENARIOS["fig11_unbalance"].with_(start="rest"))
    runs = dict(runs or {})
    for name in DISTURBANCE_CASES:
        if name not in runs:
            runs[name] = simulate(config, name)
    limits = dict(limits or {})
    for name in ("fig9_step", "fig9_impulse"):
        if name not in limits:
            limits[name] = search.stability_limit(config, BUILTIN_SCENARIOS[name])

    out = []
    # --- stability over the speed range -------------------------------------------------
    worst = float(np.max(campbell.max_real_part))
    top = float(campbell.speed_rpm[-1])
    k = int(np.argmax(campbell.max_real_part))
    if campbell.max_speed_rpm != config.max_speed_rpm:
        speed_source = "the Campbell diagram given"
    elif rv.max_speed_rpm is not None and rv.max_speed_rpm >= config.rotor.speed_rpm:
        speed_source = "review.max_speed_rpm"
    elif config.rotor.speed_rpm > 0:
        speed_source = "the configured rotor.speed_rpm"
    else:
        speed_source = "a rotor at standstill: the default of review.max_speed_rpm"
    out.append(Criterion(
        "stability", f"stability from 0 to {top:.0f} rpm (largest real part of the "
        "closed-loop eigenvalues)", worst, float(rv.max_real_part), "1/s", worst < rv.max_real_part,
        "<", f"no unstable mode up to {top / campbell.max_speed_rpm:.2g} x the maximum speed "
        f"of {campbell.max_speed_rpm:.0f} rpm ({speed_source}; review.max_real_part)",
        f"largest real part {worst:.4g} 1/s at {campbell.speed_rpm[k]:.0f} rpm"
        + ("" if campbell.instability_speed_rpm is None else
           f"; a mode is unstable from {campbell.instability_speed_rpm:.0f} rpm"),
        "campbell"))

    # --- the sampled controller as configured ---------------------------------------------
    if config.sampling is not None:
        out.append(_sampled_stability(config, rv))

    # --- ISO 14839-3 ----------------------------------------------------------------------
    peaks = [(r.peak[ax], ax, r.speed_rpm, r.peak_frequency_hz[ax], r.zone[ax])
             for r in sensitivity for ax in r.peak]
    pk, ax, at, f_pk, zone = max(peaks, key=lambda x: (x[0] if math.isfinite(x[0]) else math.inf))
    limit = ISO_14839_3_ZONE_PEAKS[rv.sensitivity_zone]
    allowed = "A" if rv.sensitivity_zone == "A" else f"A to {rv.sensitivity_zone}"
    out.append(Criterion(
        "sensitivity", "stability margin: largest sensitivity peak (ISO 14839-3)",
        _finite(pk), limit, "", bool(math.isfinite(pk) and pk < limit), "<",
        f"ISO 14839-3:2006, zones {allowed} allowed (review.sensitivity_zone)",
        (f"{pk:.3g} ({20 * math.log10(pk):.1f} dB) on {ax} at {at:.0f} rpm, "
         f"{f_pk:.0f} Hz: zone {zone}") if math.isfinite(pk) else
        f"the loop of {ax} is unstable at {at:.0f} rpm: zone D", "sensitivity"))

    # --- unbalance response against the clearance ------------------------------------------
    c_min = config.bearing.clearance
    frac = ISO_14839_2_ZONE_FRACTIONS[rv.displacement_zone]
    peak, peak_at = runup.peak
    all_stable = bool(np.all(runup.stable))
    allowed = "A" if rv.displacement_zone == "A" else f"A to {rv.displacement_zone}"
    out.append(Criterion(
        "unbalance_response", f"unbalance orbit amplitude over 0 to "
        f"{runup.speed_rpm[-1]:.0f} rpm against the clearance (ISO 14839-2)",
        1e6 * peak, 1e6 * frac * c_min, "µm", bool(all_stable and peak <= frac * c_min),
        "<=", f"ISO 14839-2:2004, zones {allowed} allowed: {frac:g} x C_min, "
        f"C_min = {1e6 * c_min:.4g} µm (review.displacement_zone)",
        f"largest orbit amplitude {1e6 * peak:.3g} µm at {peak_at:.0f} rpm"
        + ("" if all_stable else "; some speeds of the run-up are unstable"),
        "runup"))

    # --- static load capacity ----------------------------------------------------------------
    required = (math.hypot(*config.load.operating) if rv.required_load is None
                else rv.required_load)
    need = (1.0 + rv.load_margin) * required
    cap = capacity.max_static_load
    margin = (cap / required - 1.0) if required > 0 else math.inf
    out.append(Criterion(
        "load_capacity", "static load capacity against the required load",
        float(cap), float(need), "N", bool(cap >= need), ">=",
        ("the operating load |load.operating|" if rv.required_load is None else
         "review.required_load") + (f" x (1 + {rv.load_margin:g}) (review.load_margin)"
                                   if rv.load_margin else ""),
        f"largest static load held {cap:.4g} N, required {required:.4g} N: margin "
        + (f"{100 * margin:+.0f} %" if math.isfinite(margin) else "unbounded (no load)"),
        "capacity"))

    # --- sudden application of the load ------------------------------------------------------
    ind = sudden.indices
    disp = float(np.max(np.abs(sudden.displacements))) if len(sudden.t) else math.nan
    landed = ind.touchdown_time is not None
    ok = not landed and ind.stable
    if landed:
        # the run stops at touchdown, on the backup bearing (its last sample may lie past
        # the clearance): its largest displacement is no margin to report
        value, value_text = None, "touchdown"
        detail = (f"touchdown at {1e3 * ind.touchdown_time:.3g} ms on {ind.touchdown_axis}: "
                  f"the rotor reaches the clearance of {1e6 * c_min:.4g} µm and lands on "
                  "the backup bearing")
    elif not ind.stable:
        value, value_text = _finite(1e6 * disp), ("" if math.isfinite(disp) else "unstable")
        detail = "unstable without touchdown"
    else:
        value, value_text = 1e6 * disp, ""
        detail = (f"no touchdown: largest bearing displacement {1e6 * disp:.3g} µm, "
                  f"{100 * disp / c_min:.0f} % of the clearance")
    out.append(Criterion(
        "sudden_load", f"operating load of {required:.4g} N applied suddenly at rest "
        "(largest bearing displacement)", value, 1e6 * c_min, "µm", bool(ok),
        "<", "no touchdown: the displacement stays inside the clearance C_min",
        detail, "capacity", value_text))

    # --- amplifier ---------------------------------------------------------------------------
    (v_lim, v_src), (i_lim, i_src) = _amplifier_limits(config)
    bias_v = config.bearing.resistance * config.bearing.bias_current
    v_case = {n: bias_v + float(np.max(np.abs(r.voltages))) for n, r in runs.items()}
    i_case = {n: config.bearing.bias_current + r.indices.peak_current for n, r in runs.items()}
    nv = max(v_case, key=v_case.get)
    ni = max(i_case, key=i_case.get)
    out.append(Criterion(
        "peak_voltage", "peak coil voltage of the paper's disturbance cases (R I0 + control)",
        v_case[nv], float(v_lim), "V", bool(v_case[nv] <= v_lim), "<=",
        f"the amplifier's voltage limit ({v_src})",
        f"largest in {nv}" + ("" if config.amplifier is not None else
                              " (the demand of the unlimited model; the amplifier's runs are "
                              "in the as-built section)"), "responses"))
    out.append(Criterion(
        "peak_current", "peak coil current of the paper's disturbance cases (I0 + control)",
        i_case[ni], float(i_lim), "A", bool(i_case[ni] <= i_lim), "<=",
        f"the amplifier's current limit ({i_src})", f"largest in {ni}", "responses"))

    # --- largest stable disturbances ---------------------------------------------------------
    for key, name, req, scale, unit, what, src in (
            ("stable_step", "fig9_step", rv.step_amplitude, 1e6, "µm",
             "largest stable set-point step in x_c", "review.step_amplitude"),
            ("stable_impulse", "fig9_impulse", rv.impulse_amplitude, 1e3, "mm/s",
             "largest stable impulse in the rate of y_c", "review.impulse_amplitude")):
        lim = limits[name]
        a = lim.amplitude
        out.append(Criterion(
            key, what, None if a is None else scale * a, scale * req, unit,
            bool(a is not None and a >= req * (1 - 1e-9)), ">=",
            ("the paper's amplitude" if req == BUILTIN_SCENARIOS[name].resolved_amplitude else
             "the required amplitude") + f" ({src})",
            f"bracketed by {lim.cases} nonlinear runs"
            + ("" if lim.first_unstable is None else
               f"; smallest unstable found {scale * lim.first_unstable:.3g} {unit}"),
            "limits"))
    return ReviewResult(criteria=out, label=f"{config.name}, {config.model.variant} model")
