"""Report figures (matplotlib ``Figure`` objects, no pyplot state; Agg/PDF canvases).

Every plotting axis carries a label with its unit in brackets; the report tests check it.
Each function returns a new :class:`matplotlib.figure.Figure`; the caller saves it.
"""

from __future__ import annotations

import math
import re
import textwrap
from typing import Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from shearlab.analysis.evaluation import ShearTestEvaluation
from shearlab.analysis.locus import LocusEvaluation

__all__ = [
    "FFC_LINES",
    "STYLE",
    "YIELD_LOCI_NOTE",
    "figure_density_and_phi_e",
    "figure_flow_function",
    "figure_hopper_design",
    "figure_records",
    "figure_reference_comparison",
    "figure_yield_loci",
    "figure_yield_loci_detail",
    "locus_colour",
    "plot_density_and_phi_e",
    "plot_flow_function",
    "plot_hopper_design",
    "plot_locus_detail",
    "plot_records",
    "plot_reference_loci",
    "plot_yield_loci",
    "record_panels",
]

#: ffc lines drawn in flow-function plots (Jenike's class boundaries).
FFC_LINES = (1.0, 2.0, 4.0, 10.0)
FFC_REGIONS = ("not flowing", "very cohesive", "cohesive", "easy-flowing", "free-flowing")

#: rcParams used for every report figure (applied with ``matplotlib.rc_context``).
STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "pdf.fonttype": 42,
    "savefig.dpi": 150,
}

_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
            "#7f7f7f", "#bcbd22")

SIGMA_LABEL = r"normal stress $\sigma$ [kPa]"
TAU_LABEL = r"shear stress $\tau$ [kPa]"
SIGMA_1_LABEL = r"major principal stress $\sigma_1$ [kPa]"
SIGMA_C_LABEL = r"unconfined yield strength $\sigma_c$ [kPa]"


def locus_colour(index: int) -> str:
    return _COLOURS[index % len(_COLOURS)]


def _circle_points(centre: float, radius: float, n: int = 200):
    angle = np.linspace(0.0, math.pi, n)
    return centre + radius * np.cos(angle), radius * np.sin(angle)


def _tangent_point(centre: float, radius: float, slope: float) -> tuple[float, float]:
    """Foot of the perpendicular from (centre, 0) onto a line of the given slope (its tangency)."""
    phi = math.atan(slope)
    return centre - radius * math.sin(phi), radius * math.cos(phi)


def _draw_locus(ax, locus: LocusEvaluation, colour: str, *, label: str | None = None, circles: bool = True,
                linestyle: str = "-", marker_alpha: float = 1.0, curved: bool = False) -> float:
    """Points, fitted line, σc and σ1 circles of one locus; returns the largest σ drawn."""
    data = locus.data
    sigma_1_centre = 0.5 * (locus.sigma_1_kpa + locus.sigma_2_kpa)
    sigma_1_radius = 0.5 * (locus.sigma_1_kpa - locus.sigma_2_kpa)
    end_sigma, _ = _tangent_point(sigma_1_centre, sigma_1_radius, locus.slope)
    start_sigma = 0.0
    if locus.sigma_c_kpa > 0:
        start_sigma, _ = _tangent_point(0.5 * locus.sigma_c_kpa, 0.5 * locus.sigma_c_kpa, locus.slope)
    s_solid = np.linspace(start_sigma, end_sigma, 50)
    ax.plot(s_solid, locus.locus_tau(s_solid), color=colour, lw=1.4, ls=linestyle, label=label)
    for a, b in ((0.0, start_sigma), (end_sigma, data.sigma_pre_kpa)):
        if b > a:
            s = np.linspace(a, b, 20)
            ax.plot(s, locus.locus_tau(s), color=colour, lw=0.8, ls=":")
    ax.plot(data.sigma_sh_kpa, data.tau_sh_kpa, "o", ms=4.5, mfc="white", mec=colour, mew=1.2, alpha=marker_alpha)
    ax.plot([data.sigma_pre_kpa], [data.tau_pre_kpa], "s", ms=5.5, color=colour, alpha=marker_alpha)
    if circles:
        x, y = _circle_points(sigma_1_centre, sigma_1_radius)
        ax.plot(x, y, color=colour, lw=1.0, ls=linestyle)
        if locus.sigma_c_kpa > 0:
            x, y = _circle_points(0.5 * locus.sigma_c_kpa, 0.5 * locus.sigma_c_kpa)
            ax.plot(x, y, color=colour, lw=1.0, ls="--")
    if curved and locus.curved is not None and math.isfinite(locus.curved.sigma_1_kpa):
        s = np.linspace(max(-locus.curved.tensile_strength_kpa, 0.0), data.sigma_pre_kpa, 100)
        ax.plot(s, locus.curved.tau(s), color=colour, lw=0.9, ls="-.", alpha=0.8)
    return max(locus.sigma_1_kpa, data.sigma_pre_kpa)


def plot_yield_loci(ax, evaluation: ShearTestEvaluation, *, title: str = "Yield loci and Mohr circles") -> None:
    """All loci on one plot: shear points (open), preshear points (filled squares), fitted
    lines (solid between the two tangency points, dotted beyond), σ1 circles (solid), σc circles
    (dashed), and the effective yield loci (grey, through the origin at slope tan φe)."""
    sigma_max = tau_max = 0.0
    for i, locus in enumerate(evaluation.loci):
        colour = locus_colour(i)
        label = (f"{locus.label}: $\\sigma_{{pre}}$ = {locus.sigma_pre_kpa:.3g} kPa, "
                 f"$\\sigma_1$ = {locus.sigma_1_kpa:.3g}, $\\sigma_c$ = {locus.sigma_c_kpa:.3g} kPa, "
                 f"ffc = {_fmt_ffc(locus.ffc)}")
        sigma_max = max(sigma_max, _draw_locus(ax, locus, colour, label=label))
        tau_max = max(tau_max, 0.5 * (locus.sigma_1_kpa - locus.sigma_2_kpa), locus.tau_pre_kpa)
        # effective yield locus: through the origin, touching the σ1 circle at x cos²φe
        centre = 0.5 * (locus.sigma_1_kpa + locus.sigma_2_kpa)
        phi_e = math.radians(locus.phi_e_deg)
        if math.isfinite(phi_e):
            s = np.array([0.0, centre * math.cos(phi_e) ** 2])
            ax.plot(s, s * math.tan(phi_e), color="0.55", lw=0.6, ls=(0, (6, 3)))
    ax.set_xlim(0.0, sigma_max * 1.05)
    ax.set_ylim(0.0, tau_max * 1.45)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(TAU_LABEL)
    ax.set_title(title)
    ax.legend(loc="upper left", frameon=False)


#: What the line styles of the yield-locus plots mean (printed under them).
YIELD_LOCI_NOTE = ("open circles: shear points; squares: preshear points; solid circle: consolidation "
                   "(sigma_1, sigma_2); dashed circle: unconfined yield strength (sigma_c); grey dashed line: effective "
                   "yield locus (phi_e); dotted: linearised locus beyond its tangency points; dash-dot: Warren Spring fit")


def figure_yield_loci(evaluation: ShearTestEvaluation, *, size: tuple[float, float] = (7.5, 4.6)) -> Figure:
    """:func:`plot_yield_loci` on its own figure."""
    fig = Figure(figsize=size)
    plot_yield_loci(fig.add_subplot(1, 1, 1), evaluation)
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap(YIELD_LOCI_NOTE, 150)), fontsize=6, color="0.3", va="bottom")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig


def _fmt_ffc(ffc: float) -> str:
    return "inf" if not math.isfinite(ffc) else f"{ffc:.2f}"


def plot_locus_detail(ax, locus: LocusEvaluation, colour: str) -> None:
    """One locus with its numbers beside the construction and the Warren Spring curve
    (dash-dot) where it was fitted."""
    sigma_max = _draw_locus(ax, locus, colour, curved=True)
    radius = 0.5 * (locus.sigma_1_kpa - locus.sigma_2_kpa)
    ax.set_xlim(0.0, sigma_max * 1.04)
    ax.set_ylim(0.0, max(radius, locus.tau_pre_kpa) * 1.75)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(TAU_LABEL)
    # a long label (a run's test name) wraps instead of running off the page
    label = "\n".join(textwrap.wrap(locus.title, 48))
    ax.set_title(f"{label} ($\\sigma_{{pre}}$ = {locus.sigma_pre_kpa:.3g} kPa)", fontsize=9)
    text = (f"$\\tau_c$ = {locus.tau_c_kpa:.3g} kPa,  $\\varphi_{{lin}}$ = {locus.phi_lin_deg:.1f}°\n"
            f"$\\sigma_c$ = {locus.sigma_c_kpa:.3g} kPa,  $\\sigma_1$ = {locus.sigma_1_kpa:.3g} kPa\n"
            f"$\\varphi_e$ = {locus.phi_e_deg:.1f}°,  ffc = {_fmt_ffc(locus.ffc)}\n$R^2$ = {locus.r2:.4f}")
    if locus.curved is not None:
        text += f"\nWarren Spring (dash-dot): $\\sigma_c$ = {locus.curved.sigma_c_kpa:.3g} kPa, n = {locus.curved.exponent:.2f}"
    warnings = [f.code for f in locus.flags if f.severity == "warning"]
    if warnings:
        text += "\nflags: " + ", ".join(warnings)
    ax.text(0.98, 0.97, text, transform=ax.transAxes, va="top", ha="right", multialignment="left", fontsize=6.2,
            color="#b22222" if warnings else "k",
            bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "0.8", "alpha": 0.9})


def figure_yield_loci_detail(loci: Sequence[LocusEvaluation], *, start_index: int = 0,
                             size: tuple[float, float] = (7.5, 9.0)) -> Figure:
    """:func:`plot_locus_detail` panels, two per row."""
    fig = Figure(figsize=size)
    n = len(loci)
    cols = 2 if n > 1 else 1
    rows = max(1, math.ceil(n / cols))
    for k, locus in enumerate(loci):
        plot_locus_detail(fig.add_subplot(rows, cols, k + 1), locus, locus_colour(start_index + k))
    fig.tight_layout()
    return fig


def _ffc_lines(ax, x_max: float, y_max: float) -> None:
    for ffc in FFC_LINES:
        x_end = min(x_max, ffc * y_max)
        ax.plot([0.0, x_end], [0.0, x_end / ffc], color="0.6", lw=0.7, ls="--", zorder=1)
        ax.text(x_end, x_end / ffc, f" ffc = {ffc:g}", fontsize=7, color="0.4",
                ha="left" if x_end < x_max * 0.97 else "right", va="bottom")
    # class names between the lines, on the ray of the geometric-mean ffc of each class
    mids = (0.6, math.sqrt(2.0), math.sqrt(8.0), math.sqrt(40.0), 25.0)
    for name, ffc in zip(FFC_REGIONS, mids):
        x = min(0.85 * x_max, 0.85 * y_max * ffc)
        y = x / ffc
        if 0.05 * y_max < y < 0.95 * y_max:
            ax.text(x, y, name, fontsize=6.5, color="0.5", ha="center", va="center", style="italic",
                    rotation=0, bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.5})


def plot_flow_function(ax, evaluation: ShearTestEvaluation, *, reference: ShearTestEvaluation | None = None) -> None:
    """σc(σ1) per locus (with the confidence intervals as error bars), the linear and power-law
    fits, and the ffc = 1, 2, 4, 10 lines with the class names."""
    flow = evaluation.flow_function
    s1 = np.asarray(flow.sigma_1_kpa)
    sc = np.asarray(flow.sigma_c_kpa)
    x_max = float(np.max(s1)) * 1.2
    y_max = max(float(np.max(sc)) * 1.6, 1e-6)
    if reference is not None:
        x_max = max(x_max, float(np.max(reference.flow_function.sigma_1_kpa)) * 1.2)
        y_max = max(y_max, float(np.max(reference.flow_function.sigma_c_kpa)) * 1.6)
    _ffc_lines(ax, x_max, y_max)
    x = np.linspace(0.0, x_max, 200)
    if flow.linear is not None:
        ax.plot(x, flow.linear(x), color="k", lw=1.2,
                label=f"linear: $\\sigma_c$ = {flow.linear.slope:.3f} $\\sigma_1$ + {flow.linear.intercept_kpa:.3f} kPa "
                      f"($R^2$ {flow.linear.r2:.3f})")
    if flow.power_law is not None:
        xp = x[x > 0]
        ax.plot(xp, flow.power_law(xp), color="k", lw=1.0, ls="-.",
                label=f"power law: $\\sigma_c$ = {flow.power_law.coefficient_kpa:.3f} $\\sigma_1^{{{flow.power_law.exponent:.3f}}}$ "
                      f"($R^2_{{log}}$ {flow.power_law.r2:.3f})")
    for i, locus in enumerate(evaluation.loci):
        xerr = yerr = None
        if locus.ci is not None:
            lo, hi = locus.ci["sigma_1_kpa"]
            xerr = [[max(locus.sigma_1_kpa - lo, 0.0)], [max(hi - locus.sigma_1_kpa, 0.0)]]
            lo, hi = locus.ci["sigma_c_kpa"]
            yerr = [[max(locus.sigma_c_kpa - lo, 0.0)], [max(hi - locus.sigma_c_kpa, 0.0)]]
        ax.errorbar([locus.sigma_1_kpa], [locus.sigma_c_kpa], xerr=xerr, yerr=yerr, fmt="o", ms=6,
                    color=locus_colour(i), capsize=2.5, lw=0.9, zorder=5, label=locus.title)
    if reference is not None:
        ax.plot(reference.flow_function.sigma_1_kpa, reference.flow_function.sigma_c_kpa, "D", ms=5, mfc="none",
                mec="0.2", label="reference")
        if reference.flow_function.linear is not None:
            ax.plot(x, reference.flow_function.linear(x), color="0.35", lw=1.0, ls="--", label="reference, linear fit")
    ax.set_xlim(0.0, x_max)
    ax.set_ylim(0.0, y_max)
    ax.set_xlabel(SIGMA_1_LABEL)
    ax.set_ylabel(SIGMA_C_LABEL)
    ax.set_title("Flow function")
    ax.legend(loc="upper left", frameon=False)


def figure_flow_function(evaluation: ShearTestEvaluation, *, reference: ShearTestEvaluation | None = None,
                         size: tuple[float, float] = (7.5, 4.8)) -> Figure:
    """:func:`plot_flow_function` on its own figure."""
    fig = Figure(figsize=size)
    plot_flow_function(fig.add_subplot(1, 1, 1), evaluation, reference=reference)
    fig.tight_layout()
    return fig


def plot_density_and_phi_e(ax_rho, ax_phi, evaluation: ShearTestEvaluation) -> None:
    """Bulk density ρb(σ1) with the compaction fit, and φe, φlin, φsf against σ1."""
    flow = evaluation.flow_function
    s1 = np.asarray(flow.sigma_1_kpa)
    x_max = float(np.max(s1)) * 1.15
    rho = [(l.sigma_1_kpa, l.rho_b_kg_m3) for l in evaluation.loci if l.rho_b_kg_m3 is not None]
    if rho:
        ax_rho.plot([r[0] for r in rho], [r[1] for r in rho], "o", color="k", ms=5, label="measured")
        if flow.compaction is not None:
            x = np.linspace(x_max * 0.02, x_max, 200)
            c = flow.compaction
            ax_rho.plot(x, c(x), color="k", lw=1.0,
                        label=f"$\\rho_b$ = {c.rho_b0_kg_m3:.0f} ($\\sigma_1$/1 kPa)$^{{{c.beta:.3f}}}$ kg/m³")
        ax_rho.legend(loc="lower right", frameon=False)
    else:
        ax_rho.text(0.5, 0.5, "no bulk density data", transform=ax_rho.transAxes, ha="center", va="center",
                    color="0.4")
    ax_rho.set_xlim(0.0, x_max)
    ax_rho.set_xlabel(SIGMA_1_LABEL)
    ax_rho.set_ylabel(r"bulk density $\rho_b$ [kg/m³]")
    ax_rho.set_title("Compaction")
    order = np.argsort(s1)
    loci = [evaluation.loci[i] for i in order]
    x = [l.sigma_1_kpa for l in loci]
    ax_phi.plot(x, [l.phi_e_deg for l in loci], "o-", color="k", ms=5, lw=1.0, label=r"$\varphi_e$")
    ax_phi.plot(x, [l.phi_lin_deg for l in loci], "s--", color="#1f77b4", ms=4, lw=0.9, label=r"$\varphi_{lin}$")
    ax_phi.plot(x, [l.phi_sf_deg for l in loci], "^:", color="#2ca02c", ms=4, lw=0.9, label=r"$\varphi_{sf}$")
    for l in loci:
        if l.ci is not None:
            lo, hi = l.ci["phi_e_deg"]
            ax_phi.plot([l.sigma_1_kpa] * 2, [lo, hi], color="k", lw=0.8)
    ax_phi.set_xlim(0.0, x_max)
    ax_phi.set_xlabel(SIGMA_1_LABEL)
    ax_phi.set_ylabel("angle [deg]")
    ax_phi.set_title("Friction angles")
    ax_phi.legend(loc="best", frameon=False)


def figure_density_and_phi_e(evaluation: ShearTestEvaluation, *, size: tuple[float, float] = (7.5, 3.4)) -> Figure:
    """:func:`plot_density_and_phi_e` on its own figure."""
    fig = Figure(figsize=size)
    plot_density_and_phi_e(fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2), evaluation)
    fig.tight_layout()
    return fig


def plot_hopper_design(ax, evaluation: ShearTestEvaluation) -> None:
    """The flow function with the flow-factor lines σc = σ1/ff of both hopper geometries and
    their critical points (J5)."""
    design = evaluation.design
    flow = evaluation.flow_function
    model = design.flow_function_model if design is not None else "linear"
    crit = [g.sigma_1_crit_kpa for g in (design.conical, design.plane)] if design is not None else []
    finite = [c for c in crit if math.isfinite(c)]
    x_max = max([float(np.max(flow.sigma_1_kpa))] + finite) * 1.15
    x = np.linspace(0.0, x_max, 200)
    fit = flow.linear if model == "linear" else flow.power_law
    if fit is not None:
        xx = x if model == "linear" else x[x > 0]
        ax.plot(xx, fit(xx), color="k", lw=1.2, label=f"flow function ({model.replace('_', ' ')} fit)")
    ax.plot(flow.sigma_1_kpa, flow.sigma_c_kpa, "o", color="k", ms=5, label="loci")
    if design is not None:
        for g, colour in ((design.conical, "#d62728"), (design.plane, "#1f77b4")):
            if math.isfinite(g.flow_factor):
                ax.plot(x, x / g.flow_factor, color=colour, lw=1.0, ls="--",
                        label=f"{g.geometry}: $\\sigma_1$/ff, ff = {g.flow_factor:.2f} ($\\theta$ = {g.half_angle_deg:.1f}°)")
            if g.status == "ok":
                ax.plot([g.sigma_1_crit_kpa], [g.sigma_c_crit_kpa], "X", color=colour, ms=8,
                        label=f"{g.geometry} critical: $\\sigma_{{c,crit}}$ = {g.sigma_c_crit_kpa:.3g} kPa")
    y_top = max(list(flow.sigma_c_kpa) + [c for c in ((design.conical.sigma_c_crit_kpa, design.plane.sigma_c_crit_kpa)
                                                         if design is not None else ()) if math.isfinite(c)])
    ax.set_xlim(0.0, x_max)
    ax.set_ylim(0.0, 1.6 * y_top if y_top > 0 else 1.0)
    ax.set_xlabel(SIGMA_1_LABEL)
    ax.set_ylabel(SIGMA_C_LABEL)
    ax.set_title("Critical point for arching (Jenike)")
    ax.legend(loc="upper left", frameon=False)


def figure_hopper_design(evaluation: ShearTestEvaluation, *, size: tuple[float, float] = (7.5, 3.6)) -> Figure:
    """:func:`plot_hopper_design` on its own figure."""
    fig = Figure(figsize=size)
    plot_hopper_design(fig.add_subplot(1, 1, 1), evaluation)
    fig.tight_layout()
    return fig


def record_panels(records: pd.DataFrame) -> int:
    """Number of panels :func:`plot_records` needs (τ, and σ when recorded)."""
    return 2 if "sigma_kpa" in records.columns else 1


def plot_records(axes, records: pd.DataFrame) -> None:
    """Shear stress (first axes) and normal stress (second) against time, or against shear
    displacement when there is no ``time_s`` column; coloured by ``stage``, one line per
    ``locus`` if given."""
    x_column = "time_s" if "time_s" in records.columns else "shear_displacement_mm"
    x_label = "time $t$ [s]" if x_column == "time_s" else "shear displacement [mm]"
    panels = [("tau_kpa", TAU_LABEL)]
    if "sigma_kpa" in records.columns:
        panels.append(("sigma_kpa", SIGMA_LABEL))
    stages = list(dict.fromkeys(records["stage"].astype(str))) if "stage" in records.columns else [None]
    styles = stage_styles(stages)
    groups = list(records.groupby("locus", sort=False)) if "locus" in records.columns else [(None, records)]
    for k, (column, label) in enumerate(panels):
        ax = axes[k]
        for locus, part in groups:
            if "stage" in records.columns:
                for stage, chunk in part.groupby(part["stage"].astype(str), sort=False):
                    colour, dashes, legend = styles[stage]
                    ax.plot(chunk[x_column], chunk[column], lw=0.8, color=colour, ls=dashes,
                            label=legend if (k == 0 and locus == groups[0][0]) else None)
            else:
                ax.plot(part[x_column], part[column], lw=0.8, color="k")
        ax.set_ylabel(label)
        ax.set_xlabel(x_label)
    axes[0].set_title("Stage records: shear stress" + (" and normal stress" if len(panels) > 1 else ""))
    if "stage" in records.columns:
        entries = sum(legend is not None for _, _, legend in styles.values())
        axes[0].legend(loc="best", frameon=False, ncol=min(4, entries), fontsize=7)


_STAGE_KIND = re.compile(r"^(preshear|shear|unload)(?:-(\d+))?$")


def stage_styles(stages: list[str]) -> dict[str, tuple[str, str, str | None]]:
    """Colour, line style and legend entry (None: no entry of its own) of each stage.

    The ASTM sequence has 13 or more stages, more than a palette tells apart, so a stage is
    styled by its kind: fill and consolidation in greys, every preshear in black under one
    legend entry, shear point K in the K-th locus colour and the unloading before it in the
    same colour, dashed, so that an unloading reads as its point's. Stages with other names
    take the palette in order."""
    point_colours = [c for c in _COLOURS if c != "#7f7f7f"]
    styles: dict[str, tuple[str, str, str | None]] = {}
    preshear_named = unload_named = False
    others = 0
    for stage in stages:
        match = _STAGE_KIND.match(stage or "")
        if stage == "fill":
            styles[stage] = ("0.65", "-", stage)
        elif stage == "consolidate":
            styles[stage] = ("0.4", "-", stage)
        elif match and match.group(1) == "preshear":
            styles[stage] = ("k", "-", None if preshear_named else "preshear")
            preshear_named = True
        elif match and match.group(2) is not None:
            colour = point_colours[(int(match.group(2)) - 1) % len(point_colours)]
            if match.group(1) == "shear":
                styles[stage] = (colour, "-", stage)
            else:
                styles[stage] = (colour, "--", None if unload_named else "unload (dashed)")
                unload_named = True
        else:
            styles[stage] = (locus_colour(others), "-", stage)
            others += 1
    return styles


def figure_records(records: pd.DataFrame, *, size: tuple[float, float] = (7.5, 6.5)) -> Figure:
    """:func:`plot_records` on its own figure."""
    fig = Figure(figsize=size)
    n = record_panels(records)
    axes = [fig.add_subplot(n, 1, k + 1) for k in range(n)]
    plot_records(axes, records)
    fig.tight_layout()
    return fig


def plot_reference_loci(ax, evaluation: ShearTestEvaluation, reference: ShearTestEvaluation) -> None:
    """This test's loci (solid) over the reference's (dashed, diamonds), same colours per locus
    order, with the consolidation circles."""
    sigma_max = 0.0
    for i, locus in enumerate(evaluation.loci):
        sigma_max = max(sigma_max, _draw_locus(ax, locus, locus_colour(i), label=f"{locus.label} (this test)"))
    for i, locus in enumerate(reference.loci):
        colour = locus_colour(i)
        data = locus.data
        s = np.linspace(0.0, data.sigma_pre_kpa, 50)
        ax.plot(s, locus.locus_tau(s), color=colour, lw=1.1, ls="--", label=f"{locus.label} (reference)")
        ax.plot(data.sigma_sh_kpa, data.tau_sh_kpa, "D", ms=4, mfc="none", mec=colour)
        ax.plot([data.sigma_pre_kpa], [data.tau_pre_kpa], "D", ms=5, color=colour)
        centre = 0.5 * (locus.sigma_1_kpa + locus.sigma_2_kpa)
        radius = 0.5 * (locus.sigma_1_kpa - locus.sigma_2_kpa)
        x, y = _circle_points(centre, radius)
        ax.plot(x, y, color=colour, lw=0.7, ls="--")
        sigma_max = max(sigma_max, locus.sigma_1_kpa)
    ax.set_xlim(0.0, sigma_max * 1.05)
    ax.set_ylim(0.0, None)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(TAU_LABEL)
    ax.set_title("Yield loci: this test (solid) and reference (dashed)")
    ax.legend(loc="upper left", frameon=False, ncol=2)


def figure_reference_comparison(evaluation: ShearTestEvaluation, reference: ShearTestEvaluation,
                                *, size: tuple[float, float] = (7.5, 4.4)) -> Figure:
    """:func:`plot_reference_loci` on its own figure."""
    fig = Figure(figsize=size)
    plot_reference_loci(fig.add_subplot(1, 1, 1), evaluation, reference)
    fig.tight_layout()
    return fig
