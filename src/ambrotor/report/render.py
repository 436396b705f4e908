"""The one place where the report becomes HTML: the jinja2 templates of
``ambrotor/report/templates`` rendered with the report's numbers.

The page is one self-contained file: every figure is inlined as a base64 PNG, the
stylesheet is inlined, and the configuration file is embedded as a download link, so the
page can be mailed as it is. Numbers are shown in one engineering unit per column (µm,
mrad, A, V, Hz, ...), converted here from the SI values of ``results.json``.
"""

from __future__ import annotations

import base64
import io
import math

import jinja2

from ..cases.scenarios import BUILTIN_SCENARIOS
from ..config.machine import dump_config
from ..model.layout import COORDINATES
from ..sim.results import Indices

__all__ = ["render_html", "render_section", "figure_png", "figure_svg", "FigureFiles",
           "environment", "SECTIONS"]

SECTIONS = ("flexible", "campbell", "sensitivity", "runup", "sweep")
"""Sections of analyses rendered from their own template (``section_KEY.html.j2``)."""

# section, key, label, factor from SI, unit
PARAMETERS = (
    ("rotor", "mass", "rotor mass m", 1.0, "kg"),
    ("rotor", "bearing_span", "bearing span L_e", 1e3, "mm"),
    ("rotor", "bearing_a", "bearing A from the centre of mass", 1e3, "mm"),
    ("rotor", "bearing_b", "bearing B from the centre of mass", 1e3, "mm"),
    ("rotor", "radial_inertia", "transverse inertia J_r", 1.0, "kg m²"),
    ("rotor", "axial_inertia", "polar inertia J_a", 1.0, "kg m²"),
    ("rotor", "speed_rpm", "spin speed", 1.0, "rpm"),
    ("rotor", "eccentricity", "unbalance eccentricity R_e", 1e6, "µm"),
    ("rotor", "couple_unbalance", "couple unbalance U_c", 1.0, "kg m²"),
    ("rotor", "gravity", "gravity (g_x, g_y)", 1.0, "m/s²"),
    ("bearing", "gap", "nominal air gap h", 1e6, "µm"),
    ("bearing", "clearance", "touchdown clearance C_min", 1e6, "µm"),
    ("bearing", "bias_current", "bias current I_0", 1.0, "A"),
    ("bearing", "resistance", "coil resistance R", 1.0, "Ω"),
    ("bearing", "turns", "turns per coil N", 1.0, ""),
    ("bearing", "flux_area", "flux cross-section S_f", 1e6, "mm²"),
    ("bearing", "coil_angle", "pole angle", 180.0 / math.pi, "°"),
    ("bearing", "flux_loss_factor", "flux loss factor K_f", 1.0, ""),
    ("control", "method", "controller", None, ""),
    ("control", "overshoot", "design overshoot M_p", 100.0, "%"),
    ("control", "settling_time", "design settling time t_s", 1e3, "ms"),
    ("load", "operating", "operating load (f_ox, f_oy)", 1.0, "N"),
    ("model", "variant", "model variant", None, ""),
    ("model", "coils", "electromagnet model", None, ""),
    ("amplifier", "voltage_limit", "amplifier voltage limit", 1.0, "V"),
    ("amplifier", "current_limit", "amplifier current limit", 1.0, "A"),
    ("amplifier", "unipolar", "unipolar coils", None, ""),
    ("sampling", "rate_hz", "controller sample rate", 1e-3, "kHz"),
    ("sampling", "delay", "one-sample delay", None, ""),
    ("simulation", "method", "integrator", None, ""),
    ("simulation", "dt", "time step", 1e6, "µs"),
    ("simulation", "duration", "duration of a run", 1.0, "s"),
)
GAIN_UNITS = ("V/(m s)", "V/m", "V s/m", "V/A")

# the unit each coordinate's displacements (and rates) are shown in
_DISP = {"xc": (1e6, "µm"), "yc": (1e6, "µm"), "theta": (1e3, "mrad"), "phi": (1e3, "mrad")}
_RATE = {"xc": (1e3, "mm/s"), "yc": (1e3, "mm/s"), "theta": (1e3, "mrad/s"),
         "phi": (1e3, "mrad/s")}


def num(x, digits: int = 3, scale: float = 1.0) -> str:
    """``x * scale`` to ``digits`` significant digits; "–" for None or NaN."""
    if x is None or isinstance(x, str):
        return "–" if x is None else x
    v = float(x) * scale
    if math.isnan(v):
        return "–"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    text = f"{v:.{digits}g}"
    if "e" in text and 1e-3 <= abs(v) < 1e7:  # 2e+04 -> 20000, no exponent in that range
        decimals = max(0, digits - 1 - math.floor(math.log10(abs(v))))
        text = f"{round(v, decimals - 0):.{decimals}f}"
    return text.replace("-", "−")


def cplx(pair, digits: int = 4) -> str:
    re_, im = pair
    if im == 0:
        return num(re_, digits)
    return f"{num(re_, digits)} {'+' if im > 0 else '−'} {num(abs(im), digits)}j"


def figure_png(fig, dpi: int = 110) -> bytes:
    """A matplotlib Figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def figure_svg(fig) -> bytes:
    """A matplotlib Figure as SVG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="svg")
    return buf.getvalue()


class FigureFiles:
    """The report's figures as PNG (110 dpi) and SVG bytes, each rendered once: while the
    report waits for the second process's kernels (:meth:`render_next`, one figure a
    call), or at the end (:meth:`files`). Rendering is a fifth of a cold report's time
    and would otherwise follow everything else. A figure is rendered as it is when its
    turn comes: the report does not change a figure once it is made."""

    def __init__(self):
        self.pending = {}  # stem -> Figure, in the order they were made
        self.done = {}  # stem -> (png, svg)

    def add(self, figures: dict) -> None:
        """Queue ``figures`` (stem -> Figure) not yet rendered."""
        for stem, fig in figures.items():
            if stem not in self.done:
                self.pending.setdefault(stem, fig)

    def render_next(self) -> bool:
        """Render the next queued figure; whether any is left."""
        if self.pending:
            stem = next(iter(self.pending))
            fig = self.pending.pop(stem)
            self.done[stem] = (figure_png(fig, dpi=110), figure_svg(fig))
        return bool(self.pending)

    def files(self, figures: dict) -> dict:
        """stem -> (png, svg) of ``figures``, rendering those not rendered yet."""
        self.add(figures)
        while self.render_next():
            pass
        return {stem: self.done[stem] for stem in figures}


_ENV = None


def environment() -> jinja2.Environment:
    """The templates' environment (autoescaped, strict about undefined names)."""
    global _ENV
    if _ENV is None:
        env = jinja2.Environment(
            loader=jinja2.PackageLoader("ambrotor.report", "templates"),
            autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
            undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
            keep_trailing_newline=True)
        env.filters.update(num=num, cplx=cplx)
        _ENV = env
    return _ENV


def _images(data) -> dict:
    images = dict(getattr(data, "images", None) or {})
    for stem, fig in data.figures.items():
        if stem not in images:
            images[stem] = figure_png(fig)
    return {k: base64.b64encode(v).decode("ascii") for k, v in images.items()}


def _parameters(config) -> list:
    rows = []
    for section, key, label, factor, unit in PARAMETERS:
        sec = getattr(config, section)
        if sec is None:
            continue
        value = getattr(sec, key)
        if value is None:
            continue
        if factor is None or isinstance(value, bool):
            text = ("yes" if value else "no") if isinstance(value, bool) else str(value)
        elif isinstance(value, (list, tuple)):
            text = ", ".join(num(v, 4, factor) for v in value)
        else:
            text = num(value, 4, factor)
        rows.append({"section": section, "label": label, "value": text, "unit": unit})
        if (section, key) == ("control", "method") and config.control.gains is not None:
            for k, (g, g_unit) in enumerate(zip(config.control.gains, GAIN_UNITS), 1):
                rows.append({"section": "control", "label": f"gain K{k}", "value": num(g, 4),
                             "unit": g_unit})
    return rows


def _case_rows(runs: dict) -> list:
    """Per paper case: only the indices that mean something for its kind, in their unit."""
    rows = []
    for name, ind in runs.items():
        scen = BUILTIN_SCENARIOS.get(name)
        kind = scen.kind if scen is not None else "step"
        axis = scen.axis if scen is not None else "xc"
        scale, _ = _DISP.get(axis, (1e6, "µm"))
        tilt = axis in ("theta", "phi")
        keep = Indices.names_for(kind)
        peak = ind["peak_displacement"] * scale if "peak_displacement" in keep else None
        rows.append({
            "name": name, "description": scen.description if scen is not None else name,
            "kind": kind, "axis": axis, "stable": ind["stable"],
            "touchdown": ind["touchdown_time"],
            "overshoot": ind["overshoot"] if "overshoot" in keep else None,
            "settling": ind["settling_time"] if "settling_time" in keep else None,
            "peak_um": None if tilt else peak,
            "peak_mrad": peak if tilt else None,
            "orbit_um": (None if "orbit_amplitude" not in keep or ind["orbit_amplitude"] is None
                         else 1e6 * ind["orbit_amplitude"]),
            "current": ind["peak_current"], "power": ind["peak_power"]})
    return rows


def _limit_columns(limits: dict) -> list:
    cols = []
    for name, lim in limits.items():
        scen = BUILTIN_SCENARIOS.get(name)
        axis = lim["axis"]
        scale, unit = (_RATE if lim["kind"] == "impulse" else _DISP).get(axis, (1.0, lim["unit"]))
        cols.append({"name": name, "heading": f"{lim['kind']} in {axis} [{unit}]",
                     "paper": None if scen is None else scen.resolved_amplitude * scale,
                     "amplitude": None if lim["amplitude"] is None else lim["amplitude"] * scale,
                     "first_unstable": (None if lim["first_unstable"] is None
                                        else lim["first_unstable"] * scale),
                     "cases": lim["cases"]})
    return cols


def _coil_rows(coils: dict) -> list:
    rows = []
    for name in coils["simplified"]["cases"]:
        s_ind, e_ind = (coils[m]["cases"][name] for m in ("simplified", "exact"))
        scen = BUILTIN_SCENARIOS.get(name)
        axis = scen.axis if scen is not None else "xc"
        scale, unit = _DISP.get(axis, (1e6, "µm"))
        tilt = axis in ("theta", "phi")
        ps, pe = s_ind["peak_displacement"], e_ind["peak_displacement"]
        rows.append({"name": name, "tilt": tilt, "simplified": ps * scale, "exact": pe * scale,
                     "difference": 100 * (pe - ps) / ps if ps else None,
                     "current_simplified": s_ind["peak_current"],
                     "current_exact": e_ind["peak_current"],
                     "stable_simplified": s_ind["stable"], "stable_exact": e_ind["stable"]})
    return rows


def _largest_stable_at(entry: dict, speed: float):
    speeds = entry["speed_rpm"]
    j = min(range(len(speeds)), key=lambda k: abs(speeds[k] - speed))
    a = entry["largest_stable_amplitude"][j]
    if a is None:
        return "none"
    if entry["amplitude_unit"] == "rad":
        return f"{num(a, 3, 1e3)} mrad"
    return f"{num(a, 3, 1e6)} µm"


def model_facts(config) -> dict:
    """What the report's model section says about the rotor: ``flexible`` (bool), the
    number of ``states`` of its linearised closed loop (simplified coils, no filter), and
    for a flexible rotor its finite-element shaft: ``elements``, ``disks``, ``length_mm``,
    ``modes`` (bending modes kept per plane), ``damping_ratio`` (modal) and ``ross_file``
    (None unless the shaft comes from one)."""
    if config.shaft is None:
        return {"flexible": False, "states": 16}
    shaft = config.structure()
    modes = int(config.shaft.modes)
    return {"flexible": True, "states": 16 + 4 * modes, "elements": len(shaft.elements),
            "disks": len(shaft.disks), "length_mm": 1e3 * float(shaft.length),
            "modes": modes, "damping_ratio": float(config.shaft.damping_ratio),
            "ross_file": config.shaft.ross_file}


def _context(config, results: dict, images: dict) -> dict:
    return {"config": config, "r": results, "images": images, "mf": model_facts(config),
            "scenarios": BUILTIN_SCENARIOS, "coordinates": COORDINATES,
            "largest_stable_at": _largest_stable_at}


def render_section(key: str, config, results: dict, images: dict) -> str:
    """One analysis section (``campbell``, ``sensitivity``, ``runup``, ``sweep``) alone,
    from its results and its figures (stem -> PNG bytes or base64 text)."""
    enc = {k: v if isinstance(v, str) else base64.b64encode(v).decode("ascii")
           for k, v in images.items()}
    ctx = _context(config, {key: results}, enc)
    return environment().get_template(f"section_{key}.html.j2").render(**ctx)


def render_html(config, data) -> str:
    """The report page: one self-contained HTML file (figures inlined)."""
    r = data.results
    images = _images(data)
    toml_text = dump_config(config)
    ctx = _context(config, r, images)
    review = r.get("review", [])
    ctx.update(
        review=review, failed=[c for c in review if not c["passed"]],
        parameters=_parameters(config), case_rows=_case_rows(r["runs"]),
        limit_columns=_limit_columns(r["stability_limits"]),
        coil_rows=_coil_rows(r["coil_models"]) if "coil_models" in r else [],
        sections=[k for k in SECTIONS if k in r],
        config_toml=toml_text,
        config_b64=base64.b64encode(toml_text.encode("utf-8")).decode("ascii"),
        figure_stems=sorted(images))
    return environment().get_template("report.html.j2").render(**ctx)
