"""Command-line interface: a thin layer over the library.

Every command takes ``--config FILE`` (default: the built-in ``l75`` preset). Errors are one
line on stderr with exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings

import ambrotor as amb

from . import analysis, daemon, sweep
from .common import Parser, load_args_config, print_json

COMMAND_MODULES = (sweep, analysis)
"""Modules that add sub-commands (each defines ``register(sub, common)``)."""

__all__ = ["main", "build_parser"]


def _pairs(values):
    return [[float(v.real), float(v.imag)] for v in values]


def _warn_unstable(design):
    if not design.stable:
        poles = ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" for p in design.unstable_poles)
        print(f"ambrotor: warning: the gains do not stabilise the linearised 1-DOF loop; "
              f"unstable poles: {poles}", file=sys.stderr)


def cmd_design(args) -> int:

    config = load_args_config(args)
    d = amb.design_controller(config)
    _warn_unstable(d)
    c = d.constants
    data = {"K0": c.K0, "L0": c.L0, "kx": c.kx, "ki": c.ki,
            "open_loop_poles": _pairs(d.open_loop_poles),
            "gains": None if d.gains is None else d.gains.tolist(),
            "closed_loop_poles": _pairs(d.closed_loop_poles), "source": d.source,
            "method": d.method, "design_mass": d.design_mass,
            "gain_matrix": d.matrix.tolist()}
    if d.method == "pid":
        data["derivative_filter_hz"] = d.derivative_filter_rate / (2 * math.pi)
    if d.requested_poles is not None:
        data["requested_poles"] = _pairs(d.requested_poles)
    if d.mode_gains is not None:
        data["mode_gains"] = d.mode_gains
    designs = amb.alternative_designs(config) if args.compare else {"configured": config}
    data["rotor_poles"] = {}
    for name, cfg in designs.items():
        poles = amb.rotor_closed_loop_poles(cfg)
        data["rotor_poles"][name] = {k: _pairs(v) for k, v in poles.items()}
    if args.json:
        print_json(data)
        return 0
    print(f"configuration: {config.name}")
    print(f"K0 = {c.K0:.6g} H m    L0 = {c.L0:.6g} H    kx = {c.kx:.6g} N/m    ki = {c.ki:.6g} N/A")
    print("open-loop poles (eq. 14) [1/s]: " + ", ".join(f"{p:.5g}" for p in d.open_loop_poles))
    if d.gains is not None:
        src = {"gains": "given", "ackermann": "Ackermann (eq. 17)"}[d.source]
        label = "translation-mode gains" if d.method == "modal" else "gains"
        print(f"{label} ({src}): K1 = {d.gains[0]:.5g} V/(m s), K2 = {d.gains[1]:.5g} V/m, "
              f"K3 = {d.gains[2]:.5g} V s/m, K4 = {d.gains[3]:.5g} V/A")
    else:
        print(f"controller: {d.method} (gain matrix over the 16 sensor and current signals)")
    if d.method == "pid":
        print(f"derivative filter: {d.derivative_filter_rate / (2 * math.pi):.5g} Hz "
              f"(1/tau = {d.derivative_filter_rate:.5g} 1/s)")
    if d.gains is not None:
        loop = "with the derivative filter " if d.method == "pid" else ""
        print(f"closed-loop poles of the 1-DOF design loop {loop}[1/s]: "
              + ", ".join(f"{p:.5g}" for p in d.closed_loop_poles))
    for name, poles in data["rotor_poles"].items():
        for label, values in poles.items():
            worst = max(v[0] for v in values)
            print(f"{len(values)}-state rotor, {name} design, {label}: largest real part "
                  f"{worst:.4g} 1/s ({'stable' if worst < 0 else 'UNSTABLE'})")
    return 0


def _scenario_from_args(args):

    if args.scenario in amb.BUILTIN_SCENARIOS:
        scen = amb.BUILTIN_SCENARIOS[args.scenario]
        changes = {}
        if args.axis is not None:
            changes["axis"] = args.axis
        if args.amplitude is not None:
            changes["amplitude"] = args.amplitude
        if args.load is not None:
            changes["load"] = tuple(args.load)
        if args.start is not None:
            changes["start"] = args.start
        return scen.with_(**changes) if changes else scen
    return amb.Scenario(args.scenario, axis=args.axis or "xc", amplitude=args.amplitude,
                        load=tuple(args.load) if args.load is not None else None,
                        start=args.start or "equilibrium")


def cmd_simulate(args) -> int:

    config = load_args_config(args)
    if args.variant is not None:
        config = config.replace(model={"variant": args.variant})
    scenario = _scenario_from_args(args)
    _warn_unstable(amb.design_controller(config))
    result = amb.simulate(config, scenario, duration=args.duration, method=args.method, dt=args.dt)
    if args.csv:
        result.to_csv(args.csv)
    if args.mat:
        result.to_mat(args.mat)
    ind = result.indices.to_dict()
    if args.json:
        print_json(ind)
        return 0
    unit = {"xc": "m", "yc": "m", "theta": "rad", "phi": "rad"}[scenario.axis]
    print(f"scenario: {scenario.label()}  ({config.name}, {config.model.variant} model)")
    rows = [("stable", "yes" if ind["stable"] else "no", ""),
            ("touchdown time", ind["touchdown_time"], "s"),
            ("touchdown axis", ind["touchdown_axis"], ""),
            ("overshoot", ind["overshoot"], "of the step"),
            ("settling time (2 %)", ind["settling_time"], "s"),
            ("peak displacement", ind["peak_displacement"], unit),
            ("peak current", ind["peak_current"], "A"),
            ("peak power", ind["peak_power"], "W"),
            ("orbit amplitude", ind["orbit_amplitude"], "m")]
    for name, value, u in rows:
        text = ("-" if value is None
                else f"{value:.4g}" if isinstance(value, float) else str(value))
        print(f"  {name:<22} {text} {u}")
    return 0


def cmd_capacity(args) -> int:

    config = load_args_config(args)
    result = amb.max_static_load(config)
    data = {**result.to_dict(), "unit": "N"}
    if args.bias:
        if any(not (b > 0 and math.isfinite(b)) for b in args.bias):
            raise amb.AmbrotorError(f"--bias {args.bias}: bias currents must be positive, in A")
        data["bias_sweep"] = [r.to_dict() for r in amb.capacity_vs_bias(config, args.bias)]
    if args.json:
        print_json(data)
        return 0
    print(f"largest static x load held stably: {result.max_static_load:.4g} N at "
          f"{result.bias_current:g} A bias (control current {result.control_current:.3g} A); "
          f"beyond it: {result.reason}")
    for r in data.get("bias_sweep", []):
        print(f"  bias {r['bias_current']:g} A: {r['max_static_load']:.4g} N ({r['reason']})")
    return 0


def cmd_report(args) -> int:
    from tqdm import tqdm

    config = load_args_config(args)
    # the kernels the report needs last compile on the other core meanwhile (ambrotor.sim.warmup)
    warmup = amb.start_background_warmup(config)
    try:
        _warn_unstable(amb.design_controller(config))
        bar = tqdm(total=10, desc="report", unit="step", file=sys.stderr, disable=None)

        def progress(label, done, total):
            bar.set_postfix_str(label)
            bar.update(done - bar.n)

        try:
            path = amb.write_report(config, args.out, progress=progress)
        finally:
            bar.close()
    finally:
        amb.finish_warmup(warmup)
    print(f"report written to {path}")
    return 0


def cmd_app(args) -> int:
    import importlib

    config = load_args_config(args)
    # the app subpackage (and Panel) is imported by this command only
    importlib.import_module("ambrotor.app").serve(config, port=args.port,
                                                  show=not args.no_browser,
                                                  config_path=args.config)
    return 0


def _common(p):
    p.add_argument("--config", metavar="FILE",
                   help="machine configuration (TOML); default: the built-in l75 preset")


def _design_options(p):
    _common(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--compare", action="store_true",
                   help="also the Ackermann, modal, LQR and PID designs' rotor poles")
    p.set_defaults(func=cmd_design)


def _capacity_options(p):
    _common(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--bias", type=float, nargs="+", metavar="A",
                   help="also the capacity at these bias currents, A")
    p.set_defaults(func=cmd_capacity)


def _simulate_options(p):
    _common(p)
    p.add_argument("--scenario", default="step",
                   choices=list(amb.KINDS) + list(amb.BUILTIN_SCENARIOS),
                   help="disturbance kind, or a built-in case of the paper (default: step)")
    p.add_argument("--axis", choices=list(amb.COORDINATES),
                   help="disturbed coordinate (default xc)")
    p.add_argument("--amplitude", type=float, metavar="A",
                   help="m or rad (step, initial), m/s or rad/s (impulse); default the paper's")
    p.add_argument("--load", type=float, nargs=2, metavar=("FX", "FY"),
                   help="constant load on the centre of mass, N (default: 0, or load.operating "
                        "for unbalance)")
    p.add_argument("--start", choices=["equilibrium", "rest"],
                   help="start from the loaded equilibrium (default) or from rest (sudden load)")
    p.add_argument("--duration", type=float, metavar="T", help="simulated time, s")
    p.add_argument("--variant", choices=list(amb.VARIANT_TORQUE_SIGN), help="model variant")
    p.add_argument("--method", choices=["rk4", "dopri5"], help="integrator")
    p.add_argument("--dt", type=float, help="step / sample period, s")
    p.add_argument("--json", action="store_true", help="print the indices as JSON")
    p.add_argument("--csv", metavar="FILE", help="write the time series as CSV")
    p.add_argument("--mat", metavar="FILE", help="write the time series as a MATLAB file")
    p.set_defaults(func=cmd_simulate)


def _report_options(p):
    _common(p)
    p.add_argument("--out", default="report", metavar="DIR", help="output folder (default: report)")
    p.set_defaults(func=cmd_report)


def _app_options(p):
    _common(p)
    p.add_argument("--port", type=int, default=5006, metavar="N", help="TCP port (default 5006)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.set_defaults(func=cmd_app)


def cmd_daemon(args) -> int:
    try:
        if args.action == "start":
            record = daemon.start(idle_minutes=args.idle_minutes)
            state = "already running" if record["already_running"] else "started"
            print(f"ambrotor daemon {state}: pid {record['pid']}, serving {record['package']}; "
                  f"it stops after {record['idle_minutes']:g} min without a command")
        elif args.action == "stop":
            pids = daemon.stop(every=args.all)
            print("stopped: " + (", ".join(f"pid {p}" for p in pids) if pids else "none"))
        elif args.json:
            print_json(daemon.status())
        else:
            state = daemon.status()
            if not state["daemons"]:
                print("no daemon running")
            for w in state["daemons"]:
                which = ("serves this installation" if w["current"]
                         else "serves other sources or settings")
                started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(w["started"]))
                print(f"pid {w['pid']}: {which} ({w['package']}), started {started}, "
                      f"commands run: {w['commands']}")
    except daemon.DaemonError as err:
        print(f"ambrotor: error: {err}", file=sys.stderr)
        return 2
    return 0


def _daemon_options(p):
    p.description = (
        "A background process that has imported and initialised the library once: while it "
        "runs, each ambrotor command is handed to it and starts in about 0.1 s instead of "
        "about 1.5 s, with the same output, files and exit status. It serves the "
        "installation it was started from, and stops after --idle-minutes without a "
        "command. AMBROTOR_DAEMON=off runs a command in-process.")
    p.add_argument("action", choices=["start", "stop", "status"],
                   help="start this installation's daemon, stop it, or list this user's")
    p.add_argument("--idle-minutes", type=float, default=daemon.DEFAULT_IDLE_MINUTES,
                   metavar="MIN", help="start: stop after this long without a command, min "
                                       f"(default {daemon.DEFAULT_IDLE_MINUTES:g})")
    p.add_argument("--all", action="store_true", help="stop: every daemon of this user")
    p.add_argument("--json", action="store_true", help="status: print JSON")
    p.set_defaults(func=cmd_daemon)


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser.

    Each sub-command's options are added the first time its parser is used (see
    :class:`ambrotor.cli.common.Parser`): parsing ``simulate ...`` imports what the
    ``simulate`` options need, and no other command's. Call a sub-parser's ``populate()``
    to inspect its actions without parsing.
    """
    parser = Parser(prog="ambrotor", description="Rotors on active magnetic bearings.")
    parser.add_argument("--version", action="version", version=f"ambrotor {amb.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    sub.add_parser("design", help="electromagnet constants, gains and poles",
                   populate=_design_options)
    sub.add_parser("capacity", help="largest static load held stably",
                   populate=_capacity_options)
    sub.add_parser("simulate", help="one nonlinear run and its indices",
                   populate=_simulate_options)
    sub.add_parser("report", help="the design-review report (HTML, figures, JSON)",
                   populate=_report_options)
    sub.add_parser("app", help="the live design page (a local web app; extra 'app')",
                   populate=_app_options)
    sub.add_parser("daemon", help="start, stop or list the resident daemon (faster start-up)",
                   populate=_daemon_options)
    # commands living in their own modules: each module has register(sub, common)
    for module in COMMAND_MODULES:
        module.register(sub, _common)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``ambrotor`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return args.func(args)
    except amb.AmbrotorError as err:
        print(f"ambrotor: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"ambrotor: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
