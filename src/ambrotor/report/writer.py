"""The design-review report of one configuration: HTML, figures (PNG and SVG), results.json.

:func:`compute_report` runs every analysis and returns the numbers; :func:`write_report`
renders them into a folder atomically (built in a temporary sibling folder and moved into
place only when complete). Nothing here prints; progress goes to an optional callback.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import control as ct
import numpy as np

from ..analysis import campbell, flexibility, runup, sensitivity
from ..analysis.review import review as design_review
from ..analysis.search import stability_limit
from ..cases.scenarios import BUILTIN_SCENARIOS, Scenario
from ..control import design_controller, dominant_poles
from ..model.layout import (
    P_OMEGA,
    P_TORQUE_SIGN,
    S_WXC,
    S_XC,
    VARIANT_TORQUE_SIGN,
)
from ..model.linear import closed_loop_matrix, static_equilibrium
from ..sim import plots
from ..sim.pack import pack_run
from ..sim.simulate import simulate, simulate_bearing
from ..sim.warmup import wait_until_warm
from ..sweep import report as sweep_report
from .claims import assemble_results
from .common import ReportData
from .hardware import hardware_sections
from .render import FigureFiles, render_html

__all__ = ["compute_report", "write_report", "ReportData"]


ANALYSIS_SECTIONS = ("flexible", "campbell", "sensitivity", "runup", "sweep")
"""Analyses whose ``report_data(config)`` adds a section (results and figures; the report
renders them through its templates)."""


_SECTION_BUILDERS = {"flexible": flexibility.report_data, "campbell": campbell.report_data,
                     "sensitivity": sensitivity.report_data,
                     "runup": runup.report_data, "sweep": sweep_report.report_data}


def _bearing_pole_zero(design):
    """Open loop of eq. 14 (x output) and the closed augmented loop (r -> x, force -> x)."""
    A, B = design.plant
    A3, B3 = A[1:, 1:], B[1:]
    C3 = np.array([[1.0, 0.0, 0.0]])
    open_sys = ct.ss(A3, B3, C3, 0.0)
    Acl = A + B @ design.gains.reshape(1, -1)
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    ref_sys = ct.ss(Acl, np.array([[-1.0], [0.0], [0.0], [0.0]]), C, 0.0)
    force_sys = ct.ss(Acl, np.array([[0.0], [0.0], [1.0 / design.design_mass], [0.0]]), C, 0.0)
    return {
        "open_loop": {"poles": ct.poles(open_sys), "zeros": ct.zeros(open_sys)},
        "closed_loop_reference": {"poles": ct.poles(ref_sys), "zeros": ct.zeros(ref_sys)},
        "closed_loop_force": {"poles": ct.poles(force_sys), "zeros": ct.zeros(force_sys)},
        "linear_step": ct.step_info(ref_sys, SettlingTimeThreshold=0.02),
    }


def _rotor_linear_step(p) -> dict:
    """Overshoot and 2 % settling time of the linearised rotor (its active states) for a
    set-point step in xc (the reference enters the integral of xc only)."""
    Acl = closed_loop_matrix(p)
    Br = np.zeros((Acl.shape[0], 1))
    Br[S_WXC, 0] = -1.0
    C = np.zeros((1, Acl.shape[0]))
    C[0, S_XC] = 1.0
    info = ct.step_info(ct.ss(Acl, Br, C, 0.0), SettlingTimeThreshold=0.02)
    return {"overshoot": info["Overshoot"] / 100.0, "settling_time": info["SettlingTime"]}


def compute_report(config, progress=None, renderer=None) -> ReportData:
    """Run every analysis of the report on ``config``.

    Parameters
    ----------
    config : MachineConfig
    progress : callable, optional
        Called as ``progress(step_label, done, total)``.
    renderer : FigureFiles, optional
        Renders the figures made so far while the report waits for the second process's
        kernels (:func:`~ambrotor.sim.warmup.wait_until_warm`).

    Returns
    -------
    ReportData
    """
    steps = 11 + len(ANALYSIS_SECTIONS)
    done = 0

    def tick(label):
        nonlocal done
        done += 1
        if progress is not None:
            progress(label, done, steps)

    figures = {}
    design = design_controller(config)
    pz = _bearing_pole_zero(design)
    zeta_d, wn_d, pair_d = dominant_poles(0.10, 0.1)
    dominant = design.closed_loop_poles[np.argmin(np.abs(design.closed_loop_poles.real))]
    zeta_g = -dominant.real / abs(dominant)
    neg_gain_poles = np.sort_complex(np.linalg.eigvals(
        design.plant[0] - design.plant[1] @ design.gains.reshape(1, -1)))
    figures["pz_open_loop"] = plots.plot_pole_zero(
        [("eq. 14 (x output)", pz["open_loop"]["poles"], pz["open_loop"]["zeros"])],
        "Linearised bearing, open loop (cf. Fig. 6)")
    figures["pz_closed_loop"] = plots.plot_pole_zero(
        [("set-point -> x", pz["closed_loop_reference"]["poles"],
          pz["closed_loop_reference"]["zeros"]),
         ("force -> x", [], pz["closed_loop_force"]["zeros"])],
        "Bearing with state feedback (cf. Fig. 7)")
    tick("design")

    # --- the paper's five cases -------------------------------------------------------
    runs = {}
    for name, scen in BUILTIN_SCENARIOS.items():
        res = simulate(config, scen)
        runs[name] = res
        figures[name] = plots.plot_response(res, title=scen.description)
    tick("paper cases")
    paper_variant = config.replace(model={"variant": "paper_torque_sign"})
    printed = {n: simulate(paper_variant, n) for n in ("fig10_step", "fig10_impulse")}
    figures["torque_sign_theta"] = plots.plot_compare(
        [runs["fig10_step"], printed["fig10_step"]],
        ["tilt moment from the kinematics (erratum 2.1)", "printed sign (eqs. 21c/21d)"],
        "theta", "Step of 0.03 mrad in theta: consistent vs printed torque sign")
    figures["torque_sign_phi"] = plots.plot_compare(
        [runs["fig10_impulse"], printed["fig10_impulse"]],
        ["tilt moment from the kinematics (erratum 2.1)", "printed sign (eqs. 21c/21d)"],
        "phi", "Impulse of 0.03 rad/s in phi: consistent vs printed torque sign")
    sudden = simulate(config, BUILTIN_SCENARIOS["fig11_unbalance"].with_(start="rest"))
    figures["fig11_sudden_load"] = plots.plot_response(
        sudden, title="Operating load applied suddenly at rest, with the unbalance")
    initial = simulate(config, Scenario("initial", "xc", 1e-4))
    tick("variants")

    # --- rotor closed-loop poles, both torque signs -----------------------------------
    # (computed after the time-domain cases, which compile the single-run kernel: the
    # linearisation's kernels are then already compiled by the CLI's second process,
    # see ambrotor.sim.warmup; the page's order does not depend on this one)
    p_ref, _, _ = pack_run(config, Scenario("initial", amplitude=0.0), gains=design.gains)
    rotor_poles = {}
    for variant, sign in VARIANT_TORQUE_SIGN.items():
        pv = p_ref.copy()
        pv[P_TORQUE_SIGN] = sign
        rotor_poles[variant] = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(pv)))
    rotor_linear_step = _rotor_linear_step(p_ref)
    p0 = p_ref.copy()
    p0[P_OMEGA] = 0.0
    rotor_poles_rest = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(p0)))
    figures["rotor_poles"] = plots.plot_rotor_poles(
        [(f"{config.rotor.speed_rpm:g} rpm, consistent sign", rotor_poles["consistent"]),
         (f"{config.rotor.speed_rpm:g} rpm, printed sign", rotor_poles["paper_torque_sign"]),
         ("0 rpm, consistent sign", rotor_poles_rest)],
        f"Closed-loop poles of the {len(rotor_poles['consistent'])}-state rotor")
    tick("rotor poles")

    # --- 1-DOF models: eq. 11 against eq. 12 ------------------------------------------
    t_e, y_e = simulate_bearing(config, exact=True, step=1e-4)
    t_s, y_s = simulate_bearing(config, exact=False, step=1e-4)
    n_common = min(len(t_e), len(t_s))
    bearing_diff = float(np.max(np.abs(y_e[:n_common, 1] - y_s[:n_common, 1])))
    figures["bearing_models"] = plots.plot_bearing_models(
        t_e, y_e[:, 1], t_s, y_s[:, 1], "1-DOF bearing, 0.1 mm servo step")
    tick("1-DOF models")

    # --- stability limits -------------------------------------------------------------
    # (the batch kernel: compiled by the CLI's second process, if one runs, see
    # ambrotor.sim.warmup; waiting for it costs less than compiling it twice at once)
    wait_until_warm("batch")
    limits = {name: stability_limit(config, BUILTIN_SCENARIOS[name])
              for name in ("fig9_step", "fig9_impulse", "fig10_step", "fig10_impulse")}
    tick("stability limits")

    # --- load held at equilibrium? ----------------------------------------------------
    p_load, _, _ = pack_run(config, BUILTIN_SCENARIOS["fig11_unbalance"], gains=design.gains)
    try:
        y_eq = static_equilibrium(p_load)
        load_eq_max_real = float(np.max(np.linalg.eigvals(
            closed_loop_matrix(p_load, y_eq)).real))
        load_eq_current = float(np.max(np.abs(y_eq[12:16])))
    except ValueError:
        load_eq_max_real, load_eq_current = None, None
    tick("load equilibrium")

    # --- speed, ISO 14839-3, run-up and sweeps: each module builds its own section ------
    # (computed before the hardware sections below, whose 24-row kernels, of the PID's
    # derivative filter and the exact coils, the CLI's second process compiles meanwhile:
    # see ambrotor.sim.warmup; figures and results keep the page's order)
    analyses = {}
    analysis_figures = {}
    analysis_results = {}
    for key in ANALYSIS_SECTIONS:
        section = _SECTION_BUILDERS[key](config)
        if section is None:  # (the flexible rotor's section, for a rigid rotor)
            tick(key)
            continue
        analysis_figures.update(section["figures"])
        analysis_results[key] = section["results"]
        analyses[key] = section.get("result")
        tick(key)

    hardware_figures = {}
    if renderer is not None:
        renderer.add(figures)
        renderer.add(analysis_figures)
    wait_until_warm("24-row", while_waiting=renderer.render_next if renderer else None)
    extra = hardware_sections(config, runs, hardware_figures)
    tick("as-built hardware, controllers, capacity")
    figures.update(hardware_figures)
    figures.update(analysis_figures)
    extra["results"].update(analysis_results)

    # --- the design review, from the results above ------------------------------------
    verdicts = design_review(config, campbell=analyses["campbell"],
                             sensitivity=analyses["sensitivity"], runup=analyses["runup"],
                             capacity=extra["capacity"], sudden=sudden, runs=runs,
                             limits=limits)
    tick("design review")

    results = assemble_results(config, design, pz, neg_gain_poles, zeta_d, wn_d, zeta_g,
                               dominant, rotor_poles, rotor_poles_rest, runs, printed, sudden,
                               initial, bearing_diff, limits, load_eq_max_real,
                               load_eq_current, rotor_linear_step)
    results.update(extra["results"])
    results["runs_peak_voltage_V"] = {n: float(np.max(np.abs(r.voltages))) for n, r in runs.items()}
    results["review"] = verdicts.to_list()
    results["review_passed"] = verdicts.passed
    tick("claims")
    return ReportData(results=results, figures=figures)


def write_report(config, out_dir, progress=None) -> Path:
    """Compute the report and write it into ``out_dir`` (created if needed).

    Files: ``report.html`` (self-contained: every figure inlined), ``results.json`` and
    each figure as PNG and SVG. They are built in a temporary folder beside ``out_dir``
    and moved in only when all are written, so an error leaves ``out_dir`` as it was.

    Returns
    -------
    Path
        The path of ``report.html``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    out_dir = Path(out_dir)
    renderer = FigureFiles()
    data = compute_report(config, progress=progress, renderer=renderer)
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        for stem, (png, svg) in renderer.files(data.figures).items():
            (tmp / f"{stem}.png").write_bytes(png)
            data.images[stem] = png
            (tmp / f"{stem}.svg").write_bytes(svg)
        (tmp / "results.json").write_text(json.dumps(data.results, indent=2, default=float),
                                          encoding="utf-8")
        (tmp / "report.html").write_text(render_html(config, data), encoding="utf-8")
        _move_into(tmp, out_dir)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out_dir / "report.html"


def _move_into(src: Path, out_dir: Path) -> None:
    """Move every file of ``src`` into ``out_dir``, all or nothing.

    Files of ``out_dir`` that would be replaced are first moved aside into ``src/.old``;
    if any move fails, the new files are taken out again and the old ones put back, so
    ``out_dir`` is left as it was. Other files of ``out_dir`` are not touched.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    backup = src / ".old"
    backup.mkdir()
    names = sorted(f.name for f in src.iterdir() if f != backup)
    saved, placed = [], []
    try:
        for name in names:
            if (out_dir / name).exists() or (out_dir / name).is_symlink():
                os.replace(out_dir / name, backup / name)
                saved.append(name)
        for name in names:
            os.replace(src / name, out_dir / name)
            placed.append(name)
    except BaseException:
        for name in placed:
            with contextlib.suppress(OSError):
                os.replace(out_dir / name, src / name)
        for name in saved:
            with contextlib.suppress(OSError):
                os.replace(backup / name, out_dir / name)
        raise
