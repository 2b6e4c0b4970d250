"""Jenike mass-flow hopper design from φe, the wall friction angle φx and the flow function.

Equations (half angles θ from the vertical, degrees; Jenike 1964, *Storage and flow of
solids*, Bulletin 123; Schulze, *Powders and Bulk Solids*, ch. 10):

(J1) conical mass-flow limit (Arnold & McLean 1976 approximation of Jenike's chart):
     θc = 90° − ½ arccos[(1 − sin φe)/(2 sin φe)] − β,  β = ½ [φx + arcsin(sin φx / sin φe)]
(J2) plane-flow (wedge) limit: θp = θc + 10° — a rule of thumb (wedge walls may be about
     10° flatter than conical ones); read Jenike's plane-flow chart before building.
(J3) flow factor (Jenike's arching criterion with the approximate stress field of Enstad
     1975 / Arnold & McLean 1976), m = 1 conical, m = 0 plane, β as in (J1):
     ff = H(θ) (1 + sin φe) Y / [2 (X − 1) sin θ]
     X = 2^m sin φe / (1 − sin φe) · [sin(2β + θ)/sin θ + 1]
     Y = [2 (1 − cos(β + θ))^m (β + θ)^(1−m) sin θ + sin β sin^(1+m)(β + θ)]
         / [(1 − sin φe) sin^(2+m)(β + θ)]          ((β + θ) in radians where it stands alone)
(J4) arching function H(θ) = 2 + θ/60° (conical), 1 + θ/180° (plane) (Jenike's fit).
(J5) critical point: σc,crit where the flow function meets the flow-factor line,
     σc(σ1) = σ1/ff.
(J6) minimum outlet: B = H(θ) σc,crit / (ρb g) — diameter (conical) or slot width (plane;
     slot length ≥ 3 B).

The design half angle is the limit minus a safety margin (3° by default, common practice).
φe is taken at the critical σ1 (interpolated between loci, held constant outside them; the
loop is iterated), φx is the largest measured wall friction angle (the outlet sees the lowest
wall stresses, where φx is highest), ρb from the compaction fit at the critical σ1.

>>> round(mass_flow_half_angle_deg(50.0, 20.0, "conical"), 2)
26.13
>>> round(flow_factor(50.0, 20.0, 20.0, "conical"), 3)
1.286
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shearlab.analysis.flags import Flag, jsonable
from shearlab.analysis.flow_function import FlowFunction

__all__ = [
    "EQUATIONS",
    "HopperDesign",
    "HopperGeometryDesign",
    "arching_function",
    "critical_point",
    "design_hopper",
    "flow_factor",
    "mass_flow_half_angle_deg",
    "minimum_outlet_m",
]

STANDARD_GRAVITY = 9.81  # m/s², as in Jenike's and Schulze's worked examples
GEOMETRIES = ("conical", "plane")
PLANE_FLOW_OFFSET_DEG = 10.0

EQUATIONS = (
    ("J1", "theta_c = 90 deg - 0.5 arccos[(1 - sin phi_e)/(2 sin phi_e)] - beta, "
           "beta = 0.5 [phi_x + arcsin(sin phi_x / sin phi_e)]  (Jenike conical mass-flow limit; "
           "Arnold & McLean 1976 approximation)"),
    ("J2", "theta_p = theta_c + 10 deg  (plane-flow limit, rule of thumb; check Jenike's plane-flow chart)"),
    ("J3", "ff = H(theta) (1 + sin phi_e) Y / [2 (X - 1) sin theta]  (Jenike arching criterion, "
           "stress field of Enstad 1975 / Arnold & McLean 1976; m = 1 conical, 0 plane)"),
    ("J4", "H(theta) = 2 + theta/60 deg (conical), 1 + theta/180 deg (plane)  (Jenike 1964)"),
    ("J5", "sigma_c,crit: sigma_c(sigma_1) = sigma_1 / ff  (flow function meets the flow-factor line)"),
    ("J6", "B_min = H(theta) sigma_c,crit / (rho_b g)  (outlet diameter, conical; slot width, plane)"),
)


def _check_geometry(geometry: str) -> int:
    if geometry not in GEOMETRIES:
        raise ValueError(f"hopper geometry {geometry!r} (allowed: conical, plane)")
    return 1 if geometry == "conical" else 0


def _beta_rad(phi_e: float, phi_x: float) -> float:
    """β = ½ [φx + arcsin(sin φx / sin φe)] in radians (NaN when φx ≥ φe)."""
    ratio = math.sin(phi_x) / math.sin(phi_e)
    if ratio >= 1.0:
        return math.nan
    return 0.5 * (phi_x + math.asin(ratio))


def mass_flow_half_angle_deg(phi_e_deg: float, wall_friction_deg: float, geometry: str = "conical",
                             *, plane_offset_deg: float = PLANE_FLOW_OFFSET_DEG) -> float:
    """Largest hopper half angle for mass flow, (J1) conical or (J2) plane; NaN if none.

    Mass flow is impossible when φx ≥ φe, or when the limit is ≤ 0.
    """
    _check_geometry(geometry)
    phi_e, phi_x = math.radians(phi_e_deg), math.radians(wall_friction_deg)
    if not (0.0 < phi_e < math.pi / 2):
        return math.nan
    beta = _beta_rad(phi_e, phi_x)
    if math.isnan(beta):
        return math.nan
    sin_e = math.sin(phi_e)
    theta = 90.0 - 0.5 * math.degrees(math.acos(min(1.0, (1.0 - sin_e) / (2.0 * sin_e)))) - math.degrees(beta)
    if geometry == "plane":
        theta += plane_offset_deg
    return theta if theta > 0.0 else math.nan


def arching_function(half_angle_deg: float, geometry: str = "conical") -> float:
    """(J4) Jenike's H(θ): 2 + θ/60° conical, 1 + θ/180° plane."""
    m = _check_geometry(geometry)
    return 2.0 + half_angle_deg / 60.0 if m == 1 else 1.0 + half_angle_deg / 180.0


def flow_factor(phi_e_deg: float, wall_friction_deg: float, half_angle_deg: float,
                geometry: str = "conical") -> float:
    """(J3) Flow factor ff of a mass-flow hopper; NaN outside the formula's domain."""
    m = _check_geometry(geometry)
    phi_e, phi_x, theta = (math.radians(v) for v in (phi_e_deg, wall_friction_deg, half_angle_deg))
    if not (0.0 < theta < math.pi / 2 and 0.0 < phi_e < math.pi / 2):
        return math.nan
    beta = _beta_rad(phi_e, phi_x)
    if math.isnan(beta):
        return math.nan
    sin_e = math.sin(phi_e)
    x = (2.0**m) * sin_e / (1.0 - sin_e) * (math.sin(2.0 * beta + theta) / math.sin(theta) + 1.0)
    bt = beta + theta
    y = (2.0 * (1.0 - math.cos(bt)) ** m * bt ** (1 - m) * math.sin(theta)
         + math.sin(beta) * math.sin(bt) ** (1 + m)) / ((1.0 - sin_e) * math.sin(bt) ** (2 + m))
    if x <= 1.0:
        return math.nan
    h = arching_function(half_angle_deg, geometry)
    return h * (1.0 + sin_e) * y / (2.0 * (x - 1.0) * math.sin(theta))


def critical_point(flow: FlowFunction, ff: float, model: str = "linear") -> tuple[float, float, str]:
    """(J5) σ1,crit and σc,crit (kPa) where σc(σ1) = σ1/ff, and a status.

    Status ``ok``; ``no_arching`` (the flow function stays below the ff line: any outlet
    discharges, σc,crit = 0); ``always_arching`` (it never falls below: no outlet size is
    enough, values inf); ``unsupported`` (a power law with exponent ≥ 1: σc/σ1 does not fall
    as σ1 grows, so no outlet is the smallest that discharges; values NaN).
    """
    inverse = 1.0 / ff
    if model == "linear":
        if flow.linear is None:
            raise ValueError("no linear flow-function fit (needs 2 loci)")
        a, b = flow.linear.slope, flow.linear.intercept_kpa
        if a >= inverse:
            # The flow function is at least as steep as the ff line: above it at high σ1.
            return (0.0, 0.0, "no_arching") if (a == inverse and b <= 0) else (math.inf, math.inf, "always_arching")
        if b <= 0:
            return 0.0, 0.0, "no_arching"
        sigma_1 = b / (inverse - a)
        return sigma_1, sigma_1 * inverse, "ok"
    if model == "power_law":
        if flow.power_law is None:
            raise ValueError("no power-law flow-function fit (needs 2 loci with sigma_c > 0)")
        k, n = flow.power_law.coefficient_kpa, flow.power_law.exponent
        if n < 1.0:
            sigma_1 = (k * ff) ** (1.0 / (1.0 - n))  # kPa, since the fit's reference stress is 1 kPa
            return sigma_1, sigma_1 * inverse, "ok"
        return math.nan, math.nan, "unsupported"
    raise ValueError(f"flow-function model {model!r} (allowed: linear, power_law)")


def minimum_outlet_m(sigma_c_crit_kpa: float, rho_b_kg_m3: float, half_angle_deg: float,
                     geometry: str = "conical", gravity: float = STANDARD_GRAVITY) -> float:
    """(J6) B = H(θ) σc,crit / (ρb g) in metres (σc,crit converted from kPa to Pa)."""
    return arching_function(half_angle_deg, geometry) * sigma_c_crit_kpa * 1e3 / (rho_b_kg_m3 * gravity)


@dataclass(frozen=True)
class HopperGeometryDesign:
    """Mass-flow design of one hopper geometry (conical: outlet diameter; plane: slot width)."""

    geometry: str
    phi_e_deg: float
    half_angle_limit_deg: float
    half_angle_deg: float
    flow_factor: float
    arching_function_h: float
    sigma_1_crit_kpa: float
    sigma_c_crit_kpa: float
    rho_b_crit_kg_m3: float | None
    outlet_m: float
    status: str
    flags: tuple[Flag, ...] = ()

    def to_dict(self) -> dict:
        outlet_key = "outlet_diameter_m" if self.geometry == "conical" else "outlet_width_m"
        return jsonable({
            "geometry": self.geometry,
            "phi_e_deg": self.phi_e_deg,
            "half_angle_limit_deg": self.half_angle_limit_deg,
            "half_angle_deg": self.half_angle_deg,
            "flow_factor": self.flow_factor,
            "H": self.arching_function_h,
            "sigma_1_crit_kpa": self.sigma_1_crit_kpa,
            "sigma_c_crit_kpa": self.sigma_c_crit_kpa,
            "rho_b_crit_kg_m3": self.rho_b_crit_kg_m3,
            outlet_key: self.outlet_m,
            "status": self.status,
            "flags": [f.to_dict() for f in self.flags],
        })


@dataclass(frozen=True)
class HopperDesign:
    """Conical and plane-flow mass-flow designs with the inputs and equations used."""

    wall_friction_deg: float
    safety_margin_deg: float
    flow_function_model: str
    gravity_m_s2: float
    conical: HopperGeometryDesign
    plane: HopperGeometryDesign
    flags: tuple[Flag, ...] = ()

    @property
    def equations(self) -> tuple[tuple[str, str], ...]:
        return EQUATIONS

    def to_dict(self) -> dict:
        return jsonable({
            "wall_friction_deg": self.wall_friction_deg,
            "safety_margin_deg": self.safety_margin_deg,
            "flow_function_model": self.flow_function_model,
            "gravity_m_s2": self.gravity_m_s2,
            "conical": self.conical.to_dict(),
            "plane": self.plane.to_dict(),
            "equations": [f"({key}) {text}" for key, text in EQUATIONS],
            "flags": [f.to_dict() for f in self.flags],
        })


def _design_geometry(flow: FlowFunction, geometry: str, wall_friction_deg: float, *, safety_margin_deg: float,
                     model: str, gravity: float, plane_offset_deg: float) -> HopperGeometryDesign:
    flags: list[Flag] = []
    lowest = int(min(range(len(flow.sigma_1_kpa)), key=lambda i: flow.sigma_1_kpa[i]))
    phi_e = flow.phi_e_deg[lowest]
    limit = theta = ff = h = math.nan
    sigma_1 = sigma_c = math.nan
    status = "ok"
    for _ in range(50):
        limit = mass_flow_half_angle_deg(phi_e, wall_friction_deg, geometry, plane_offset_deg=plane_offset_deg)
        theta = limit - safety_margin_deg
        if not (theta > 0.0):
            status = "no_mass_flow"
            break
        ff = flow_factor(phi_e, wall_friction_deg, theta, geometry)
        h = arching_function(theta, geometry)
        sigma_1, sigma_c, status = critical_point(flow, ff, model)
        if status != "ok":
            break
        new_phi_e = flow.phi_e_at(sigma_1)
        if abs(new_phi_e - phi_e) < 1e-9:
            break
        phi_e = new_phi_e
    rho = None
    outlet = math.nan
    if status == "no_mass_flow":
        flags.append(Flag("no_mass_flow", f"no {geometry} mass-flow hopper: phi_x = {wall_friction_deg:.1f} deg "
                                          f"with phi_e = {phi_e:.1f} deg leaves no half angle above the "
                                          f"{safety_margin_deg:g} deg margin"))
    elif status == "no_arching":
        outlet = 0.0
        flags.append(Flag("no_arching", "the flow function lies below the flow-factor line: no cohesive arch; "
                                        "size the outlet for the discharge rate and particle size", "info"))
    elif status == "always_arching":
        outlet = math.inf
        flags.append(Flag("always_arching", "the flow function never falls below the flow-factor line: "
                                            "a cohesive arch forms at any outlet size (flow aids needed)"))
    elif status == "unsupported":
        flags.append(Flag("critical_point_unsupported", "power-law flow function with exponent >= 1: "
                                                        "no critical point; use the linear model"))
    else:
        rho = flow.rho_b_at(sigma_1)
        low, high = flow.sigma_1_range_kpa
        if sigma_1 < low or sigma_1 > high:
            flags.append(Flag("critical_point_extrapolated",
                              f"sigma_1,crit = {sigma_1:.3g} kPa lies outside the measured "
                              f"{low:.3g}-{high:.3g} kPa: flow function, phi_e and rho_b extrapolated "
                              "(add a locus at lower consolidation stress)"))
        if rho is None or not (rho > 0):
            flags.append(Flag("no_bulk_density", "no bulk density: minimum outlet not computed"))
            rho = None
        else:
            outlet = minimum_outlet_m(sigma_c, rho, theta, geometry, gravity)
    if geometry == "plane":
        flags.append(Flag("plane_flow_rule_of_thumb",
                          f"plane-flow limit = conical limit + {plane_offset_deg:g} deg (J2); confirm on "
                          "Jenike's plane-flow chart", "info"))
    return HopperGeometryDesign(
        geometry=geometry, phi_e_deg=phi_e, half_angle_limit_deg=limit, half_angle_deg=theta,
        flow_factor=ff, arching_function_h=h, sigma_1_crit_kpa=sigma_1, sigma_c_crit_kpa=sigma_c,
        rho_b_crit_kg_m3=rho, outlet_m=outlet, status=status, flags=tuple(flags),
    )


def design_hopper(
    flow: FlowFunction,
    wall_friction_deg: float,
    *,
    safety_margin_deg: float = 3.0,
    flow_function_model: str = "linear",
    gravity: float = STANDARD_GRAVITY,
    plane_offset_deg: float = PLANE_FLOW_OFFSET_DEG,
) -> HopperDesign:
    """Conical and plane-flow mass-flow hopper design, equations (J1)–(J6) of this module.

    ``flow_function_model``: ``linear`` (default; a straight flow function through the loci,
    the usual Jenike construction) or ``power_law``.
    """
    if not (0.0 <= wall_friction_deg < 90.0):
        raise ValueError(f"wall friction angle {wall_friction_deg} deg (allowed: 0 <= angle < 90)")
    if flow_function_model not in ("linear", "power_law"):
        raise ValueError(f"flow-function model {flow_function_model!r} (allowed: linear, power_law)")
    designs = {
        g: _design_geometry(flow, g, wall_friction_deg, safety_margin_deg=safety_margin_deg,
                            model=flow_function_model, gravity=gravity, plane_offset_deg=plane_offset_deg)
        for g in GEOMETRIES
    }
    flags = []
    if len(flow.sigma_1_kpa) < 3:
        flags.append(Flag("few_loci", f"hopper design from {len(flow.sigma_1_kpa)} loci (at least 3 recommended)"))
    return HopperDesign(
        wall_friction_deg=wall_friction_deg, safety_margin_deg=safety_margin_deg,
        flow_function_model=flow_function_model, gravity_m_s2=gravity,
        conical=designs["conical"], plane=designs["plane"], flags=tuple(flags),
    )
