"""The shear-test report: ``report.pdf`` (matplotlib PdfPages), PNG figures and CSV tables.

Call :func:`write_report` from Python (the ring-shear code does)::

    from shearlab.analysis import evaluate_test
    from shearlab.report import write_report
    evaluation = evaluate_test("lab.csv")
    write_report("out/", evaluation, records=stage_records, run_facts={"fidelity": "coarse",
                 "wall_time_s": 812.0, "error_estimate": {"sigma_c_kpa": 0.12}},
                 reference=evaluate_test("jenike.csv"), material_name="copper ore, 5 % moisture")

The pages, A4 portrait: (1) title block, flow-property table with confidence intervals and the
quality flags; (2+) yield loci with the fitted lines and both Mohr circles, overview and one
panel per locus; then the flow function with the ffc = 1, 2, 4, 10 lines, ρb and φe against σ1;
the Jenike hopper design with its equations; and, when given, the stage records, the run facts
and the comparison with a reference test. Everything is rendered in memory first, so a failure
writes nothing.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib
import matplotlib.lines
import matplotlib.patches
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from shearlab.analysis.evaluation import ShearTestEvaluation
from shearlab.analysis.flags import jsonable
from shearlab.analysis.hopper import EQUATIONS
from shearlab.analysis.locus import LocusEvaluation
from shearlab.errors import InputError
from shearlab.report import figures as F
from shearlab.report.inputs import flatten_run_facts, validate_records
from shearlab.report.tables import flow_properties_frame, shear_points_frame, frame_to_csv_text

__all__ = ["ReportFiles", "build_report_pages", "build_png_figures", "match_reference", "write_report"]

A4 = (8.27, 11.69)
_MARGIN_X = 0.07
_TOP = 0.93
_BOTTOM = 0.06
_LOCI_PER_TABLE = 6
_DETAIL_PER_PAGE = 6


def _version() -> str:
    from shearlab import __version__

    return __version__


def _f(value: Any, digits: int = 3) -> str:
    """Engineering formatting: n/a for missing, inf for infinite, else `digits` significant."""
    if value is None:
        return "n/a"
    if isinstance(value, str):
        return value
    value = float(value)
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "inf"
    return f"{value:.{digits}g}"


def _deg(value: Any) -> str:
    return "n/a" if value is None or not math.isfinite(float(value)) else f"{float(value):.1f}"


def _interval(ci, key: str, fmt=_f) -> str:
    if ci is None:
        return "n/a"
    low, high = ci[key]
    return f"{fmt(low)} - {fmt(high)}"


def _wrap_cells(rows: Sequence[Sequence[str]], widths: Sequence[float], size: float) -> list[list[str]]:
    """Cell texts wrapped to their column's width (a long value was cut at the page edge).

    Characters per line from the column's share of the printable width and an average glyph
    width of 0.55 em (DejaVu Sans); a cell with mathtext (``$``) is left whole."""
    printable_pt = A4[0] * (1 - 2 * _MARGIN_X) * 72
    out = []
    for row in rows:
        wrapped = []
        for text, width in zip(row, widths):
            text = str(text)
            chars = max(8, int(width * printable_pt / (0.55 * size)) - 2)
            if "$" in text or len(text) <= chars:
                wrapped.append(text)
            else:
                wrapped.append("\n".join(textwrap.wrap(text, chars, break_long_words=False)) or text)
        out.append(wrapped)
    return out


@dataclass
class _Layout:
    """Top-down page filler: a cursor in figure coordinates, new A4 pages on demand."""

    header: str
    pages: list[tuple[str, Figure]] = field(default_factory=list)
    y: float = _TOP
    section: str | None = None

    @property
    def page(self) -> Figure:
        return self.pages[-1][1]

    def new_page(self, name: str, title: str | None = None) -> Figure:
        fig = Figure(figsize=A4)
        fig.text(_MARGIN_X, 0.965, self.header, fontsize=8, color="0.35", ha="left", va="center")
        fig.add_artist(matplotlib.lines.Line2D([_MARGIN_X, 1 - _MARGIN_X], [0.953, 0.953], color="0.6", lw=0.6))
        self.pages.append((name, fig))
        self.y = _TOP
        if title:
            self.heading(title)
            self.section = title.removesuffix(" (continued)")
        return fig

    def continue_page(self) -> None:
        """A new page for the current section, titled '... (continued)'."""
        self.new_page(self.pages[-1][0], f"{self.section} (continued)" if self.section else None)

    def ensure(self, height: float, name: str, title: str | None = None) -> None:
        if self.y - height < _BOTTOM:
            self.continue_page()

    def heading(self, text: str, size: float = 12.0) -> None:
        self.page.text(_MARGIN_X, self.y, text, fontsize=size, weight="bold", va="top")
        self.y -= size * 1.9 / 72 / A4[1]

    def text(self, lines: Sequence[str], size: float = 8.0, colour: str = "k", width: int | None = None,
             indent: float = 0.0) -> None:
        width = width or int(1050 / size)  # characters per line across the text width of A4
        wrapped: list[str] = []
        for line in lines:
            wrapped += textwrap.wrap(line, width=width, subsequent_indent="    ") or [""]
        line_height = size * 1.45 / 72 / A4[1]
        for line in wrapped:
            if self.y - line_height < _BOTTOM:
                self.continue_page()
            self.page.text(_MARGIN_X + indent, self.y, line, fontsize=size, va="top", color=colour)
            self.y -= line_height
        self.y -= 0.4 * line_height

    def table(self, header: Sequence[str], rows: Sequence[Sequence[str]], *, col_widths: Sequence[float] | None = None,
              size: float = 7.0, row_height: float = 0.0185, first_column_left: bool = True,
              header_lines: int = 1, name: str = "table") -> None:
        widths = list(col_widths) if col_widths is not None else [1.0 / len(header)] * len(header)
        # bold header glyphs are wider: wrapped as if a point larger
        (head,) = _wrap_cells([header], widths, size + 1.0)
        cells = _wrap_cells(rows, widths, size)
        lines = [max(text.count("\n") + 1 for text in row) for row in [head] + cells]
        lines[0] = max(lines[0], header_lines)
        height = row_height * sum(lines)
        self.ensure(height + 0.01, name)
        ax = self.page.add_axes([_MARGIN_X, self.y - height, 1 - 2 * _MARGIN_X, height])
        ax.axis("off")
        table = ax.table(cellText=cells, colLabels=head, colWidths=col_widths,
                         cellLoc="center", loc="upper center", bbox=[0, 0, 1, 1])
        table.auto_set_font_size(False)
        table.set_fontsize(size)
        for (r, c), cell in table.get_celld().items():
            cell.set_height(lines[r] / sum(lines))  # the bbox keeps these proportions
            cell.set_linewidth(0.3)
            cell.set_edgecolor("0.6")
            if r == 0:
                cell.set_facecolor("#e6e9ef")
                cell.set_text_props(weight="bold")
            elif r % 2 == 0:
                cell.set_facecolor("#f7f7f7")
            if c == 0 and first_column_left and r > 0:
                cell.set_text_props(ha="left")
                cell.PAD = 0.03
        self.y -= height + 0.012

    def block(self, items: Sequence[tuple[str, str]], *, size: float = 8.0, key_width: float = 0.2) -> None:
        """A title block: boxed key/value lines, keys bold."""
        line_height = size * 1.6 / 72 / A4[1]
        height = line_height * len(items) + 0.012
        self.ensure(height, self.pages[-1][0])
        top = self.y
        for key, value in items:
            self.page.text(_MARGIN_X + 0.01, self.y - 0.005, key, fontsize=size, weight="bold", va="top")
            self.page.text(_MARGIN_X + 0.01 + key_width, self.y - 0.005, value, fontsize=size, va="top")
            self.y -= line_height
        self.y -= 0.012
        self.page.add_artist(matplotlib.patches.Rectangle((_MARGIN_X, self.y + 0.004), 1 - 2 * _MARGIN_X,
                                                          top - self.y - 0.004, fill=False, ec="0.5", lw=0.6,
                                                          transform=self.page.transFigure))
        self.y -= 0.01

    def axes(self, height: float, name: str, *, left: float = 0.11, right: float = 0.04, n_cols: int = 1,
             gap: float = 0.1, title: str | None = None):
        """Axes in a band of the given height (figure fraction), with room for the labels."""
        self.ensure(height + 0.02, name, title)
        bottom = self.y - height + 0.045
        usable = 1 - left - right - gap * (n_cols - 1)
        width = usable / n_cols
        out = [self.page.add_axes([left + k * (width + gap), bottom, width, height - 0.07]) for k in range(n_cols)]
        self.y -= height
        return out


# --------------------------------------------------------------------------- page content


_PROPERTY_ROWS = (
    ("$\\sigma_{pre}$ preshear normal stress [kPa]", lambda l: _f(l.sigma_pre_kpa)),
    ("$\\tau_{pre}$ preshear shear stress [kPa]", lambda l: _f(l.tau_pre_kpa)),
    ("$\\rho_b$ bulk density [kg/m³]", lambda l: _f(l.rho_b_kg_m3, 4)),
    ("shear points (fitted points)", lambda l: f"{l.data.n_shear_points} ({l.n_fit_points})"),
    ("$\\tau_c$ cohesion [kPa]", lambda l: _f(l.tau_c_kpa)),
    ("$\\varphi_{lin}$ linearised angle [deg]", lambda l: _deg(l.phi_lin_deg)),
    ("$\\varphi_e$ effective angle [deg]", lambda l: _deg(l.phi_e_deg)),
    ("$\\varphi_{sf}$ steady-state flow angle [deg]", lambda l: _deg(l.phi_sf_deg)),
    ("$\\sigma_c$ unconfined yield strength [kPa]", lambda l: _f(l.sigma_c_kpa)),
    ("$\\sigma_1$ major principal stress [kPa]", lambda l: _f(l.sigma_1_kpa)),
    ("$\\sigma_2$ minor principal stress [kPa]", lambda l: _f(l.sigma_2_kpa)),
    ("ffc = $\\sigma_1/\\sigma_c$ [-]", lambda l: _f(l.ffc)),
    ("flowability (Jenike class)", lambda l: l.flowability),
    ("$R^2$ of the locus fit [-]", lambda l: f"{l.r2:.4f}" if math.isfinite(l.r2) else "n/a"),
    ("wall friction angle $\\varphi_x$ [deg]", lambda l: _deg(l.wall_friction_deg)),
)

_CI_ROWS = (
    ("$\\tau_c$ [kPa]", "tau_c_kpa", _f),
    ("$\\varphi_{lin}$ [deg]", "phi_lin_deg", _deg),
    ("$\\varphi_e$ [deg]", "phi_e_deg", _deg),
    ("$\\sigma_c$ [kPa]", "sigma_c_kpa", _f),
    ("$\\sigma_1$ [kPa]", "sigma_1_kpa", _f),
    ("ffc [-]", "ffc", _f),
)

_WS_ROWS = (
    ("Warren Spring C (cohesion) [kPa]", lambda c: _f(c.cohesion_kpa)),
    ("Warren Spring T (tensile strength) [kPa]", lambda c: _f(c.tensile_strength_kpa)),
    ("Warren Spring n [-]", lambda c: _f(c.exponent)),
    ("WS $\\sigma_c$ [kPa]", lambda c: _f(c.sigma_c_kpa)),
    ("WS $\\sigma_1$ [kPa]", lambda c: _f(c.sigma_1_kpa)),
    ("WS $\\varphi_e$ [deg]", lambda c: _deg(c.phi_e_deg)),
    ("WS ffc [-]", lambda c: _f(c.ffc)),
)


def _property_tables(layout: _Layout, evaluation: ShearTestEvaluation) -> None:
    loci = evaluation.loci
    level = next((l.ci.level for l in loci if l.ci is not None), evaluation.options.ci_level)
    for start in range(0, len(loci), _LOCI_PER_TABLE):
        chunk = loci[start:start + _LOCI_PER_TABLE]
        header = ["property"] + [l.title for l in chunk]
        widths = [0.40] + [0.60 / len(chunk)] * len(chunk)
        rows = [[name] + [fn(l) for l in chunk] for name, fn in _PROPERTY_ROWS]
        layout.table(header, rows, col_widths=widths, name="summary")
        rows = [[f"{name}, {level:.0%} interval"] + [_interval(l.ci, key, fmt) for l in chunk]
                for name, key, fmt in _CI_ROWS]
        layout.table(["confidence interval (" + (loci[0].ci.method if loci[0].ci else "n/a") + ")"]
                     + [l.title for l in chunk], rows, col_widths=widths, name="summary")
        if any(l.curved is not None for l in chunk):
            rows = [[name] + [fn(l.curved) if l.curved is not None else "n/a" for l in chunk] for name, fn in _WS_ROWS]
            layout.table(["curved locus (Warren Spring)"] + [l.title + _ws_mark(l.curved) for l in chunk],
                         rows, col_widths=widths, name="summary")


def _ws_mark(curved) -> str:
    """A column header's warning when the Warren Spring fit is degenerate (its C, T and σc
    then mean nothing; the flag's message says why)."""
    if curved is not None and any(f.code == "ws_degenerate" for f in curved.flags):
        return " (degenerate fit: use the linear locus)"
    return ""


def _flag_lines(evaluation: ShearTestEvaluation) -> list[str]:
    lines = []
    for where, flag in evaluation.all_flags:
        mark = "WARNING" if flag.severity == "warning" else "note"
        lines.append(f"[{mark}] {where}: {flag.code} - {flag.message}")
    return lines or ["none"]


def _summary_pages(layout: _Layout, evaluation: ShearTestEvaluation, *, material: str, date: str,
                   source: str, run_facts: Mapping | None) -> None:
    layout.new_page("summary")
    layout.heading("Shear test report: flow properties", size=16)
    layout.section = "Flow properties"
    conventions = evaluation.options.conventions()
    origin = "simulation (DEM, shearlab)" if run_facts else "as supplied (laboratory or simulation)"
    block = [
        ("material", material),
        ("date", date),
        ("data source", source or "n/a"),
        ("data origin", origin),
        ("test", "ring shear test, yield loci per ASTM D6773 / Schulze"),
        ("evaluation", f"shearlab {_version()}"),
        ("yield locus fit", conventions["fit"]),
        ("sigma_c", conventions["sigma_c"]),
        ("sigma_1, sigma_2", conventions["sigma_1"]),
        ("phi_sf", conventions["phi_sf"]),
        ("confidence intervals", conventions["ci"]),
    ]
    layout.block(block)
    layout.heading("Flow properties per yield locus", size=11)
    _property_tables(layout, evaluation)
    layout.ensure(0.06, "summary")
    layout.heading("Quality flags", size=11)
    layout.text(_flag_lines(evaluation), size=7.0)


def _loci_pages(layout: _Layout, evaluation: ShearTestEvaluation) -> None:
    layout.new_page("yield loci", "Yield loci with fitted lines and Mohr circles")
    (ax,) = layout.axes(0.42, "yield loci", left=0.1, right=0.05)
    F.plot_yield_loci(ax, evaluation, title="All loci")
    layout.text([F.YIELD_LOCI_NOTE], size=6.5, colour="0.3")
    loci = evaluation.loci
    index = 0
    while index < len(loci):
        space = layout.y - _BOTTOM
        rows_fit = int(space // 0.27)
        if rows_fit < 1:
            layout.new_page("yield loci", "Yield loci, one panel per locus")
            rows_fit = int((layout.y - _BOTTOM) // 0.27)
        chunk = loci[index:index + 2 * rows_fit]
        for r in range(0, len(chunk), 2):
            pair = chunk[r:r + 2]
            axes = layout.axes(0.27, "yield loci", left=0.09, right=0.04, n_cols=2, gap=0.1)
            for k, locus in enumerate(pair):
                F.plot_locus_detail(axes[k], locus, F.locus_colour(index + r + k))
            for extra in axes[len(pair):]:
                extra.remove()
        index += len(chunk)


def _flow_function_page(layout: _Layout, evaluation: ShearTestEvaluation, reference: ShearTestEvaluation | None) -> None:
    layout.new_page("flow function", "Flow function, compaction and friction angles")
    (ax,) = layout.axes(0.40, "flow function", left=0.1, right=0.05)
    F.plot_flow_function(ax, evaluation, reference=reference)
    ax_rho, ax_phi = layout.axes(0.27, "flow function", left=0.1, right=0.04, n_cols=2, gap=0.11)
    F.plot_density_and_phi_e(ax_rho, ax_phi, evaluation)
    flow = evaluation.flow_function
    rows = [[l.label, _f(l.sigma_1_kpa), _f(l.sigma_c_kpa), _f(l.ffc), l.flowability, _deg(l.phi_e_deg),
             _f(l.rho_b_kg_m3, 4)] for l in evaluation.loci]
    layout.table(["locus", "$\\sigma_1$ [kPa]", "$\\sigma_c$ [kPa]", "ffc [-]", "class", "$\\varphi_e$ [deg]",
                  "$\\rho_b$ [kg/m³]"], rows, name="flow function")
    lines = []
    if flow.linear is not None:
        lines.append(f"Linear flow function: sigma_c = {flow.linear.slope:.4g} sigma_1 + {flow.linear.intercept_kpa:.4g} kPa "
                     f"(R2 = {flow.linear.r2:.4f}).")
    if flow.power_law is not None:
        lines.append(f"Power-law flow function: sigma_c = {flow.power_law.coefficient_kpa:.4g} kPa (sigma_1 / 1 kPa)^"
                     f"{flow.power_law.exponent:.4g} (R2 in log-log = {flow.power_law.r2:.4f}).")
    if flow.compaction is not None:
        c = flow.compaction
        lines.append(f"Compaction: rho_b = {c.rho_b0_kg_m3:.5g} kg/m3 (sigma_1 / {c.sigma_0_kpa:g} kPa)^{c.beta:.4g} "
                     f"(R2 in log-log = {c.r2:.4f}).")
    if not lines:
        lines.append("One locus only: no flow-function fit.")
    layout.text(lines, size=7.5)


def _design_page(layout: _Layout, evaluation: ShearTestEvaluation) -> None:
    design = evaluation.design
    layout.new_page("hopper design", "Mass-flow hopper design (Jenike)")
    if design is None:
        reasons = [f.message for f in evaluation.flags if f.code == "no_design"] or ["not computed"]
        layout.text([f"Hopper design not computed: {reasons[0]}."], size=8.5)
        return
    (ax,) = layout.axes(0.27, "hopper design", left=0.1, right=0.05)
    F.plot_hopper_design(ax, evaluation)
    c, p = design.conical, design.plane
    rows = [
        ["effective angle $\\varphi_e$ used [deg]", _deg(c.phi_e_deg), _deg(p.phi_e_deg)],
        ["wall friction angle $\\varphi_x$ [deg]", _deg(design.wall_friction_deg), _deg(design.wall_friction_deg)],
        ["mass-flow limit half angle [deg] (J1, J2)", _deg(c.half_angle_limit_deg), _deg(p.half_angle_limit_deg)],
        [f"design half angle (limit - {design.safety_margin_deg:g} deg) [deg]", _deg(c.half_angle_deg), _deg(p.half_angle_deg)],
        ["flow factor ff [-] (J3)", _f(c.flow_factor), _f(p.flow_factor)],
        ["arching function H [-] (J4)", _f(c.arching_function_h), _f(p.arching_function_h)],
        ["$\\sigma_{1,crit}$ [kPa] (J5)", _f(c.sigma_1_crit_kpa), _f(p.sigma_1_crit_kpa)],
        ["$\\sigma_{c,crit}$ [kPa] (J5)", _f(c.sigma_c_crit_kpa), _f(p.sigma_c_crit_kpa)],
        ["$\\rho_b$ at $\\sigma_{1,crit}$ [kg/m³]", _f(c.rho_b_crit_kg_m3, 4), _f(p.rho_b_crit_kg_m3, 4)],
        ["minimum outlet [m] (J6)", f"{_f(c.outlet_m)} (diameter)", f"{_f(p.outlet_m)} (slot width; length >= 3 x)"],
        ["status", c.status, p.status],
    ]
    layout.table(["quantity", "conical hopper", "plane-flow (wedge) hopper"], rows,
                 col_widths=[0.46, 0.24, 0.30], row_height=0.0165, name="hopper design")
    layout.text([f"Flow function model: {design.flow_function_model.replace('_', ' ')}; g = {design.gravity_m_s2:g} m/s2. "
                 "phi_e is taken at the critical sigma_1 (interpolated between loci, constant outside them); "
                 "phi_x is the largest measured wall friction angle."], size=7.5)
    layout.heading("Equations", size=10)
    layout.text([f"({key}) {text}" for key, text in EQUATIONS]
                + ["X = 2^m sin(phi_e)/(1 - sin(phi_e)) [sin(2 beta + theta)/sin(theta) + 1];  "
                   "Y = [2 (1 - cos(beta + theta))^m (beta + theta)^(1-m) sin(theta) + sin(beta) sin^(1+m)(beta + theta)] "
                   "/ [(1 - sin(phi_e)) sin^(2+m)(beta + theta)]."
                   , "Sources: Jenike (1964) Bulletin 123; Arnold & McLean (1976); Enstad (1975); Schulze, Powders and "
                     "Bulk Solids, ch. 10; Leung et al., J. Pharm. Sci. 108 (2019) 464, eqs. 19-21 (conical case)."],
                size=7.0)
    flags = [f"[{'WARNING' if f.severity == 'warning' else 'note'}] {g.geometry}: {f.code} - {f.message}"
             for g in (c, p) for f in g.flags] + [f"[note] design: {f.code} - {f.message}" for f in design.flags]
    if flags:
        layout.heading("Design flags", size=10)
        layout.text(flags, size=7.0)
    layout.text(["The design uses approximations of Jenike's charts; check the limit angle and flow factor "
                 "against the charts before building, and size the outlet also for discharge rate and particle size."],
                size=7.0, colour="0.3")


def _records_page(layout: _Layout, records) -> None:
    layout.new_page("records", "Stage records")
    n = F.record_panels(records)
    axes = []
    for _ in range(n):
        axes += layout.axes(0.36, "records", left=0.1, right=0.05)
    F.plot_records(axes, records)
    stages = sorted(set(map(str, records["stage"]))) if "stage" in records.columns else []
    layout.text([f"{len(records)} samples" + (f"; stages: {', '.join(stages)}" if stages else "") + "."], size=7.5)


def _run_facts_page(layout: _Layout, run_facts: Mapping) -> None:
    rows = flatten_run_facts(run_facts)
    layout.new_page("run facts", "Run facts (simulation)")
    layout.table(["item", "value"], [[k, v] for k, v in rows], col_widths=[0.35, 0.65], size=7.5, name="run facts")
    layout.text(["The error estimate is the simulation's own estimate against its finest fidelity rung "
                 "(shearlab study); it does not include the difference to the real material."], size=7.0, colour="0.3")


def match_reference(evaluation: ShearTestEvaluation, reference: ShearTestEvaluation) -> list[tuple[LocusEvaluation, LocusEvaluation]]:
    """Pairs (this locus, reference locus): same label first, else the nearest σpre within 25 %."""
    pairs = []
    used: set[int] = set()
    by_label = {l.label: k for k, l in enumerate(reference.loci)}
    for locus in evaluation.loci:
        k = by_label.get(locus.label)
        if k is None or k in used:
            candidates = [(abs(r.sigma_pre_kpa - locus.sigma_pre_kpa) / locus.sigma_pre_kpa, j)
                          for j, r in enumerate(reference.loci) if j not in used]
            candidates = [c for c in candidates if c[0] <= 0.25]
            k = min(candidates)[1] if candidates else None
        if k is not None:
            used.add(k)
            pairs.append((locus, reference.loci[k]))
    return pairs


_COMPARE = (
    ("$\\sigma_{pre}$ [kPa]", "sigma_pre_kpa"),
    ("$\\tau_c$ [kPa]", "tau_c_kpa"),
    ("$\\varphi_{lin}$ [deg]", "phi_lin_deg"),
    ("$\\varphi_e$ [deg]", "phi_e_deg"),
    ("$\\sigma_c$ [kPa]", "sigma_c_kpa"),
    ("$\\sigma_1$ [kPa]", "sigma_1_kpa"),
    ("ffc [-]", "ffc"),
    ("$\\rho_b$ [kg/m³]", "rho_b_kg_m3"),
)


def _difference(a, b) -> tuple[str, str]:
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return "n/a", "n/a"
    diff = a - b
    rel = f"{100.0 * diff / b:+.1f}" if b != 0 else "n/a"
    return f"{diff:+.3g}" if abs(diff) < 1000 else f"{diff:+.0f}", rel


def _reference_pages(layout: _Layout, evaluation: ShearTestEvaluation, reference: ShearTestEvaluation) -> None:
    layout.new_page("reference", "Comparison with the reference test")
    layout.text([f"Reference: {reference.source or 'n/a'} ({len(reference.loci)} loci). Loci are paired by label, "
                 "else by the nearest preshear stress (within 25 %). Difference = this test - reference."], size=7.5)
    (ax,) = layout.axes(0.38, "reference", left=0.1, right=0.05)
    F.plot_reference_loci(ax, evaluation, reference)
    pairs = match_reference(evaluation, reference)
    rows = []
    for ours, ref in pairs:
        for name, key in _COMPARE:
            a, b = getattr(ours, key), getattr(ref, key)
            rows.append([f"{ours.label} / {ref.label}", name, _f(a, 4), _f(b, 4), *_difference(a, b)])
    if rows:
        layout.table(["locus (this / ref.)", "property", "this test", "reference", "difference", "difference [%]"],
                     rows, col_widths=[0.2, 0.22, 0.14, 0.14, 0.15, 0.15], size=6.8, row_height=0.0165,
                     name="reference")
    unmatched = [l.label for l in evaluation.loci if l not in [p[0] for p in pairs]]
    if unmatched:
        layout.text([f"No reference locus for: {', '.join(unmatched)}."], size=7.5)


def build_report_pages(
    evaluation: ShearTestEvaluation,
    *,
    records=None,
    run_facts: Mapping | None = None,
    reference: ShearTestEvaluation | None = None,
    material_name: str | None = None,
    data_source: str | None = None,
    date: str | None = None,
) -> list[tuple[str, Figure]]:
    """The report pages as (name, Figure), in order, with header and page footer."""
    material = material_name or "not stated"
    date = date or _dt.date.today().isoformat()
    source = data_source if data_source is not None else evaluation.source
    if records is not None:
        validate_records(records)
    if run_facts is not None:
        flatten_run_facts(run_facts)
    with matplotlib.rc_context(F.STYLE):
        short = material if len(material) <= 80 else material[:77] + "..."
        layout = _Layout(header=f"Shear test report - {short} - {date}")
        _summary_pages(layout, evaluation, material=material, date=date, source=source, run_facts=run_facts)
        _loci_pages(layout, evaluation)
        _flow_function_page(layout, evaluation, reference)
        _design_page(layout, evaluation)
        if records is not None:
            _records_page(layout, records)
        if run_facts is not None:
            _run_facts_page(layout, run_facts)
        if reference is not None:
            _reference_pages(layout, evaluation, reference)
        total = len(layout.pages)
        for number, (_, fig) in enumerate(layout.pages, start=1):
            fig.text(_MARGIN_X, 0.025, f"shearlab {_version()} - source: {source or 'n/a'}", fontsize=7, color="0.4")
            fig.text(1 - _MARGIN_X, 0.025, f"page {number} of {total}", fontsize=7, color="0.4", ha="right")
    return layout.pages


def build_png_figures(evaluation: ShearTestEvaluation, *, records=None,
                      reference: ShearTestEvaluation | None = None) -> dict[str, Figure]:
    """The stand-alone figures written as PNG, by file stem."""
    with matplotlib.rc_context(F.STYLE):
        out = {
            "yield_loci": F.figure_yield_loci(evaluation),
            "yield_loci_detail": F.figure_yield_loci_detail(evaluation.loci,
                                                            size=(7.5, 3.2 * max(1, math.ceil(len(evaluation.loci) / 2)))),
            "flow_function": F.figure_flow_function(evaluation, reference=reference),
            "density_phi_e": F.figure_density_and_phi_e(evaluation),
        }
        if evaluation.design is not None:
            out["hopper_design"] = F.figure_hopper_design(evaluation)
        if records is not None:
            out["records"] = F.figure_records(validate_records(records))
        if reference is not None:
            out["reference_comparison"] = F.figure_reference_comparison(evaluation, reference)
    return out


@dataclass(frozen=True)
class ReportFiles:
    """Paths written by :func:`write_report`."""

    out_dir: Path
    pdf: Path | None  # None: written without pages (``write_report(..., pages=False)``)
    flow_properties_csv: Path
    shear_points_csv: Path
    evaluation_json: Path
    figures: dict[str, Path]

    def all(self) -> list[Path]:
        pdf = [] if self.pdf is None else [self.pdf]
        return [*pdf, self.flow_properties_csv, self.shear_points_csv, self.evaluation_json, *self.figures.values()]


def write_report(
    out_dir: str | Path,
    evaluation: ShearTestEvaluation,
    records=None,
    run_facts: Mapping | None = None,
    reference: ShearTestEvaluation | None = None,
    material_name: str | None = None,
    *,
    data_source: str | None = None,
    date: str | None = None,
    png: bool = True,
    pages: bool = True,
) -> ReportFiles:
    """Write ``report.pdf``, ``flow_properties.csv``, ``shear_points.csv``, ``evaluation.json``
    and the PNG figures into ``out_dir`` (created if needed). ``pages`` False: the three
    tables only, nothing rendered (the PDF and figures cost seconds; batches of runs skip them).

    ``records``: stage records DataFrame (see :mod:`shearlab.report.inputs`); ``run_facts``:
    dict (fidelity, wall_time_s, error_estimate, ...); ``reference``: the evaluation of a
    reference test (e.g. a laboratory Jenike test) for the side-by-side comparison.
    Everything is rendered in memory before the first file is written.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder (allowed: a folder for the report)")
    pdf_buffer = None
    if pages:
        rendered = build_report_pages(evaluation, records=records, run_facts=run_facts, reference=reference,
                                      material_name=material_name, data_source=data_source, date=date)
        pdf_buffer = io.BytesIO()
        with matplotlib.rc_context(F.STYLE):
            with PdfPages(pdf_buffer, metadata={"Title": f"Shear test report - {material_name or 'not stated'}",
                                                "Creator": f"shearlab {_version()}"}) as pdf:
                for _, fig in rendered:
                    pdf.savefig(fig)
    png_bytes: dict[str, bytes] = {}
    if png and pages:
        for stem, fig in build_png_figures(evaluation, records=records, reference=reference).items():
            buffer = io.BytesIO()
            fig.savefig(buffer, format="png", dpi=150)
            png_bytes[stem] = buffer.getvalue()
    texts = {
        "flow_properties.csv": frame_to_csv_text(flow_properties_frame(evaluation)),
        "shear_points.csv": frame_to_csv_text(shear_points_frame(evaluation)),
        "evaluation.json": json.dumps(jsonable(evaluation.to_dict()), indent=2) + "\n",
    }
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        for name, text in texts.items():
            (out_dir / name).write_text(text, encoding="utf-8")
        if pdf_buffer is not None:
            (out_dir / "report.pdf").write_bytes(pdf_buffer.getvalue())
        figures = {}
        for stem, data in png_bytes.items():
            figures[stem] = out_dir / f"{stem}.png"
            figures[stem].write_bytes(data)
    except OSError as error:
        raise InputError(f"{out_dir}: cannot write the report ({error.strerror})") from None
    return ReportFiles(
        out_dir=out_dir,
        pdf=out_dir / "report.pdf" if pdf_buffer is not None else None,
        flow_properties_csv=out_dir / "flow_properties.csv",
        shear_points_csv=out_dir / "shear_points.csv",
        evaluation_json=out_dir / "evaluation.json",
        figures=figures,
    )
