"""Sub-commands ``campbell`` and ``sensitivity``: speed and ISO 14839-3 analyses.

Thin layer over :func:`ambrotor.analysis.campbell` and :func:`ambrotor.analysis.sensitivity`;
registered by
:func:`ambrotor.cli.build_parser` through :data:`ambrotor.cli.app.COMMAND_MODULES`.
"""

from __future__ import annotations

import math

import ambrotor as amb

from .common import load_args_config, print_json

__all__ = ["register", "cmd_campbell", "cmd_sensitivity", "cmd_modes"]


def cmd_campbell(args) -> int:

    config = load_args_config(args)
    if args.max_speed is not None and (not math.isfinite(args.max_speed)
                                       or args.max_speed <= 0):
        raise amb.ConfigError(f"--max-speed {args.max_speed!r}: must be a positive number of rpm")
    if args.points < 2:
        raise amb.ConfigError(f"--points {args.points}: need at least 2 speeds")
    res = amb.campbell(config, max_speed_rpm=args.max_speed, points=args.points)
    if args.json:
        data = res.to_dict()
        print_json(data)
        return 0
    speeds = [0.0, float(config.rotor.speed_rpm), float(res.speed_rpm[-1])]
    cols = sorted({float(res.speed_rpm[res.at(s)]) for s in speeds})
    rows = amb.campbell_summary_rows(res, cols)
    print(f"Campbell diagram: {res.label}, 0 .. {res.speed_rpm[-1]:.0f} rpm "
          f"({len(res.speed_rpm)} speeds)")
    head = "".join(f" | {s:>7.0f} rpm: f [Hz]  zeta  whirl  " for s in cols)
    print(f"  {'mode':<14}{head}")
    for row in rows:
        cells = "".join(
            f" | {row[f'{s:.0f}']['frequency_hz']:>13.3f} {row[f'{s:.0f}']['damping_ratio']:6.3f}"
            f"  {row[f'{s:.0f}']['whirl']:<8}" for s in cols)
        print(f"  {row['mode']:<14}{cells}")
    inst = res.instability_speed_rpm
    print("instability speed: " + ("none in range" if inst is None else f"{inst:.0f} rpm"))
    if res.critical:
        print("forward modes on the 1x line: " + ", ".join(
            f"{c['mode']} at {c['speed_rpm']:.0f} rpm (zeta {c['damping_ratio']:.3f})"
            for c in res.critical))
    return 0


def cmd_sensitivity(args) -> int:

    config = load_args_config(args)
    if args.speed is not None and (not math.isfinite(args.speed) or args.speed < 0):
        raise amb.ConfigError(f"--speed {args.speed!r}: must be a number of rpm >= 0")
    res = amb.sensitivity(config, speed_rpm=args.speed)
    data = res.to_dict()
    if args.json:
        print_json(data)
        return 0
    print(f"ISO 14839-3 sensitivity at {res.speed_rpm:.0f} rpm: {res.label}")
    if not res.stable:
        print("  the closed loop is unstable: no stability margin (zone D)")
    for ax, d in data["axes"].items():
        if d["peak"] is None:
            print(f"  {ax}: unstable loop, zone {d['zone']}")
        else:
            print(f"  {ax}: peak |S| = {d['peak']:.3f} ({d['peak_db']:.2f} dB) at "
                  f"{d['peak_frequency_hz']:.1f} Hz, zone {d['zone']}")
    print("  zones: A < 3 (9.5 dB), B < 4 (12 dB), C < 5 (14 dB), D above")
    return 0


def cmd_modes(args) -> int:

    config = load_args_config(args)
    if args.speed is not None and (not math.isfinite(args.speed) or args.speed < 0):
        raise amb.ConfigError(f"--speed {args.speed!r}: must be a number of rpm >= 0")
    res = amb.modes(config, speed_rpm=args.speed)
    if args.json:
        print_json(res.to_dict())
        return 0
    if res.free_free_hz:
        print("free-free bending modes (non-rotating, no bearing): "
              + ", ".join(f"{f:.1f} Hz" for f in res.free_free_hz))
    else:
        print("rigid rotor: no bending mode")
    print(f"closed-loop modes at {res.speed_rpm:.0f} rpm: {res.label}")
    print(f"  {'kind':<12} {'whirl':<9} {'f [Hz]':>10} {'zeta':>8}")
    for m in res.modes:
        if m["whirl"] != "none":
            print(f"  {m['kind']:<12} {m['whirl']:<9} {m['frequency_hz']:>10.2f} "
                  f"{m['damping_ratio']:>8.4f}")
    worst = max(z.real for z in res.poles)
    print(f"largest real part: {worst:.4g} 1/s ({'stable' if worst < 0 else 'UNSTABLE'})")
    return 0


def _campbell_options(p, common):
    p.description = ("Eigenvalues of the linearised closed loop from 0 to "
                     f"{amb.CAMPBELL_SPEED_MARGIN:g} x the maximum speed: damped frequencies, "
                     "damping ratios, forward/backward whirl, the speed at which a mode turns "
                     "unstable.")
    common(p)
    p.add_argument("--max-speed", type=float, default=None, metavar="RPM",
                   help="maximum operating speed, rpm (default: the configuration's, "
                        "review.max_speed_rpm or else rotor.speed_rpm; 24000 for the l75 "
                        f"preset); the diagram runs to {amb.CAMPBELL_SPEED_MARGIN:g} x it")
    p.add_argument("--points", type=int, default=amb.CAMPBELL_POINTS, metavar="N",
                   help=f"number of speeds (default {amb.CAMPBELL_POINTS})")
    p.add_argument("--json", action="store_true",
                   help="print JSON: modes (speed_rpm, mode, frequency_hz, damping_ratio, "
                        "whirl, ...) and instability_speed_rpm")
    p.set_defaults(func=cmd_campbell)


def _sensitivity_options(p, common):
    common(p)
    p.add_argument("--speed", type=float, metavar="RPM",
                   help="spin speed, rpm (default: the configured rotor.speed_rpm)")
    p.add_argument("--json", action="store_true",
                   help="print JSON: axes {xA, xB, yA, yB: peak, peak_frequency_hz, zone}, "
                        "speed_rpm")
    p.set_defaults(func=cmd_sensitivity)


def _modes_options(p, common):
    common(p)
    p.add_argument("--speed", type=float, metavar="RPM",
                   help="spin speed, rpm (default: the configured rotor.speed_rpm)")
    p.add_argument("--json", action="store_true",
                   help="print JSON: free_free_hz, speed_rpm, poles ([re, im]), modes "
                        "(frequency_hz, damping_ratio, whirl, kind)")
    p.set_defaults(func=cmd_modes)


def register(sub, common) -> None:
    """Add the ``campbell``, ``sensitivity`` and ``modes`` sub-commands (their options are
    added when the sub-command is used: :class:`ambrotor.cli.common.Parser`)."""
    sub.add_parser(
        "campbell", help="Campbell diagram: closed-loop modes against the spin speed",
        populate=lambda p: _campbell_options(p, common))
    sub.add_parser(
        "sensitivity", help="ISO 14839-3 sensitivity peaks and zones of the four axes",
        description="Sensitivity function of each bearing axis (a signal added to its "
                    "measured displacement, all loops closed) of the linearised rotor, its "
                    "peak and the ISO 14839-3 zone.",
        populate=lambda p: _sensitivity_options(p, common))
    sub.add_parser(
        "modes", help="free-free bending modes and closed-loop modes at one speed",
        description="The kept free-free bending frequencies of a flexible rotor and every "
                    "eigenvalue of the linearised closed loop at one speed, each mode with "
                    "its frequency, damping ratio, whirl and kind.",
        populate=lambda p: _modes_options(p, common))
