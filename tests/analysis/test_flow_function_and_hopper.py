"""Flow function fits and the Jenike mass-flow hopper design."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shearlab.analysis import (
    DesignOptions,
    LocusData,
    arching_function,
    critical_point,
    evaluate_test,
    flow_factor,
    flow_function_from_points,
    mass_flow_half_angle_deg,
    minimum_outlet_m,
)

DATA = Path(__file__).parent / "data"


def test_flow_function_fits_recover_exact_relations():
    s1 = np.array([4.0, 8.0, 16.0, 32.0])
    power = flow_function_from_points(s1, 0.7 * s1**0.8, rho_b_kg_m3=list(1500 * (s1 / 1.0) ** 0.05))
    assert power.power_law.coefficient_kpa == pytest.approx(0.7, rel=1e-12)
    assert power.power_law.exponent == pytest.approx(0.8, rel=1e-12)
    assert power.compaction.rho_b0_kg_m3 == pytest.approx(1500, rel=1e-12)
    assert power.compaction.beta == pytest.approx(0.05, rel=1e-10)
    linear = flow_function_from_points(s1, 0.25 * s1 + 0.6)
    assert (linear.linear.slope, linear.linear.intercept_kpa, linear.linear.r2) == pytest.approx((0.25, 0.6, 1.0))
    assert linear.ffc == pytest.approx(tuple(s1 / (0.25 * s1 + 0.6)))


def test_phi_e_interpolation_is_held_constant_outside():
    ff = flow_function_from_points([4.0, 8.0], [2.0, 3.0], phi_e_deg=[50.0, 46.0])
    assert ff.phi_e_at(6.0) == pytest.approx(48.0)
    assert ff.phi_e_at(1.0) == 50.0 and ff.phi_e_at(100.0) == 46.0


def test_one_locus_has_no_fits_and_says_so():
    ff = flow_function_from_points([8.0], [3.0])
    assert ff.linear is None and ff.power_law is None
    assert "few_loci" in {f.code for f in ff.flags}


def test_worked_example_critical_outlet():
    """Published worked example of Jenike's outlet sizing.

    Source: "Answer Tutorial 2" (university tutorial solutions, public at
    https://www.scribd.com/document/380917158/Answer-Tutorial-2). Question 1: flow function
    σc = σ1^0.68 (kPa), flow factor ff = 1.4, conical half angle θ = 35°, ρb = 1800 kg/m³,
    g = 9.81 m/s². Its answers: σc,crit = 2.043 kN/m² (it rounds the exponent 1/0.68 − 1 to
    0.471; unrounded 2.0442), H = 2.5833, B = 0.299 m. Question 2: σc,crit = 1.82 kN/m²,
    θ = 29.5°, ρb = 900 kg/m³: H = 2.492, B = 0.514 m; plane flow H = 1.1639. (Its plane-flow
    width for question 1, 0.2249 m, does not follow from its own inputs, 1.1944 · 2043 /
    (1800 · 9.81) = 0.138 m, so only H is checked there.)
    """
    flow = flow_function_from_points([1.0, 10.0, 30.0], [1.0, 10.0**0.68, 30.0**0.68])
    sigma_1, sigma_c, status = critical_point(flow, 1.4, "power_law")
    assert status == "ok"
    assert sigma_c == pytest.approx(1.4 ** (1 / (1 / 0.68 - 1)), rel=1e-12)
    assert sigma_c == pytest.approx(2.043, abs=0.002)
    assert sigma_1 == pytest.approx(1.4 * sigma_c, rel=1e-12)
    assert arching_function(35.0, "conical") == pytest.approx(2.5833, abs=5e-5)
    assert arching_function(35.0, "plane") == pytest.approx(1.1944, abs=5e-5)
    assert minimum_outlet_m(2.043, 1800.0, 35.0, "conical") == pytest.approx(0.299, abs=0.0005)
    assert minimum_outlet_m(2.043, 1800.0, 35.0, "plane") == pytest.approx(0.1382, abs=0.0001)
    assert arching_function(29.5, "conical") == pytest.approx(2.492, abs=0.0005)
    assert arching_function(29.5, "plane") == pytest.approx(1.1639, abs=5e-5)
    assert minimum_outlet_m(1.82, 900.0, 29.5, "conical") == pytest.approx(0.514, abs=0.0005)


def test_conical_limit_exact_cases():
    # φx = 0: β = 0 and θc = 90° − ½ arccos[(1 − sin φe)/(2 sin φe)]; φe = 30° gives arccos(0.5) = 60°.
    assert mass_flow_half_angle_deg(30.0, 0.0, "conical") == pytest.approx(60.0, abs=1e-12)
    # φx → φe: β → ½(φe + 90°), θc → 90 − 30 − 60 = 0 for φe = 30°; at φx ≥ φe no mass flow at all.
    assert 0.0 < mass_flow_half_angle_deg(30.0, 29.99, "conical") < 1.0
    assert math.isnan(mass_flow_half_angle_deg(30.0, 30.0, "conical"))
    assert math.isnan(mass_flow_half_angle_deg(40.0, 45.0, "conical"))
    # steeper hoppers for rougher walls
    angles = [mass_flow_half_angle_deg(45.0, w, "conical") for w in (10.0, 20.0, 30.0)]
    assert angles[0] > angles[1] > angles[2] > 0
    assert mass_flow_half_angle_deg(45.0, 20.0, "plane") == pytest.approx(angles[1] + 10.0)


def test_flow_factor_matches_leung_et_al_conical_outlet_stress():
    """Conical case against eqs. (19)–(21) of Leung et al., J. Pharm. Sci. 108 (2019) 464–475:
    σ1,outlet = (1 + sin φe) Y ρb g B / (2 (X − 1) sin θ), with the arch stress ρb g B / H(θ)."""
    phi_e, phi_x, theta = 45.0, 18.0, 20.0
    d, w, t = map(math.radians, (phi_e, phi_x, theta))
    beta = 0.5 * (w + math.asin(math.sin(w) / math.sin(d)))
    x = 2 * math.sin(d) / (1 - math.sin(d)) * (math.sin(2 * beta + t) / math.sin(t) + 1)
    y = ((2 * (1 - math.cos(beta + t)) * math.sin(t) + math.sin(beta) * math.sin(beta + t) ** 2)
         / ((1 - math.sin(d)) * math.sin(beta + t) ** 3))
    rho_g_b = 1.0
    sigma_outlet = (1 + math.sin(d)) * y * rho_g_b / (2 * (x - 1) * math.sin(t))
    sigma_arch = rho_g_b / (2 + theta / 60)
    assert flow_factor(phi_e, phi_x, theta, "conical") == pytest.approx(sigma_outlet / sigma_arch, rel=1e-12)


@pytest.mark.parametrize("geometry, h0", [("conical", 2.0), ("plane", 1.0)])
def test_flow_factor_vertical_wall_limit(geometry, h0):
    # θ → 0: ff → H(0)(1 + sin φe) / (2^(m+1) sin φe sin 2β), the same for both geometries
    phi_e, phi_x = 50.0, 20.0
    d, w = math.radians(phi_e), math.radians(phi_x)
    beta = 0.5 * (w + math.asin(math.sin(w) / math.sin(d)))
    m = 1 if geometry == "conical" else 0
    limit = h0 * (1 + math.sin(d)) / (2 ** (m + 1) * math.sin(d) * math.sin(2 * beta))
    assert flow_factor(phi_e, phi_x, 1e-5, geometry) == pytest.approx(limit, rel=1e-4)


def test_flow_factor_in_the_range_of_jenikes_charts():
    for phi_e in (35.0, 45.0, 55.0):
        for phi_x in (10.0, 20.0):
            theta = mass_flow_half_angle_deg(phi_e, phi_x, "conical") - 3.0
            assert 1.05 < flow_factor(phi_e, phi_x, theta, "conical") < 2.0


def test_conical_limit_and_flow_factor_against_a_published_chart_reading():
    """Rhodes, *Introduction to Particle Technology* (2nd ed.), hopper design worked example
    (public slides "Hopper Design Worked Example", scribd 556213411): Jenike's conical chart
    for δ = 30°, φw = 19° gives the mass-flow limit 30.5° and, at 27.5° (3° margin), ff = 1.8.
    The approximations (J1) and (J3) give 30.19° and 1.954 (measured): the limit within the
    chart's reading, ff 8.6 % high (on the safe side: a larger outlet)."""
    limit = mass_flow_half_angle_deg(30.0, 19.0, "conical")
    assert limit == pytest.approx(30.5, abs=0.5)
    assert flow_factor(30.0, 19.0, 27.5, "conical") == pytest.approx(1.8, abs=0.2)
    assert flow_factor(30.0, 19.0, 27.5, "conical") > 1.8


def test_critical_point_statuses():
    flow = flow_function_from_points([4.0, 16.0], [1.6, 4.0])  # σc = 0.2 σ1 + 0.8
    sigma_1, sigma_c, status = critical_point(flow, 1.5)
    assert status == "ok"
    assert sigma_c == pytest.approx(0.2 * sigma_1 + 0.8) and sigma_c == pytest.approx(sigma_1 / 1.5)
    assert critical_point(flow, 6.0)[2] == "always_arching"  # 1/ff < slope
    no_cohesion = flow_function_from_points([4.0, 16.0], [0.4, 1.6])  # through the origin
    assert critical_point(no_cohesion, 1.5)[:3] == (0.0, 0.0, "no_arching")


def test_a_power_law_at_least_linear_has_no_critical_point_and_the_design_says_so():
    """σc = k σ1^m with m ≥ 1: σc/σ1 does not fall as σ1 grows, so there is no smallest
    outlet that discharges (Jenike's construction needs the flow function to fall below the
    ff line at high σ1). Status ``unsupported``, a flag naming the fix, no outlet."""
    from shearlab.analysis import design_hopper

    s1 = np.array([4.0, 8.0, 16.0])
    for exponent in (1.0, 1.2):
        flow = flow_function_from_points(s1, 0.3 * s1**exponent, phi_e_deg=[50.0, 48.0, 46.0],
                                         rho_b_kg_m3=[1500.0, 1550.0, 1600.0])
        assert flow.power_law.exponent == pytest.approx(exponent, rel=1e-12)
        sigma_1, sigma_c, status = critical_point(flow, 1.4, "power_law")
        assert status == "unsupported" and math.isnan(sigma_1) and math.isnan(sigma_c)
        design = design_hopper(flow, 20.0, flow_function_model="power_law")
        for g in (design.conical, design.plane):
            assert g.status == "unsupported" and math.isnan(g.outlet_m) and g.rho_b_crit_kg_m3 is None
            assert "critical_point_unsupported" in {f.code for f in g.flags}
        # the same points through the linear model: σc = 0.3 σ1 + 0 (m = 1) has no cohesion
        if exponent == 1.0:
            assert design_hopper(flow, 20.0).conical.status == "no_arching"


def test_the_bulk_density_at_the_critical_point_without_a_compaction_fit():
    """ρb(σ1,crit): the compaction fit where two loci at different σ1 have a density; else the
    mean of the measured ones (one locus, or all at one σ1); else none, and the outlet is not
    computed (flag ``no_bulk_density``)."""
    from shearlab.analysis import design_hopper

    s1, sc, phi_e = [4.0, 16.0], [1.6, 4.0], [50.0, 46.0]  # σc = 0.2 σ1 + 0.8
    fitted = flow_function_from_points(s1, sc, phi_e_deg=phi_e, rho_b_kg_m3=[1500.0, 1600.0])
    assert fitted.rho_b_at(8.0) == pytest.approx(1500.0 * 2.0 ** (math.log(1600 / 1500) / math.log(4.0)), rel=1e-12)
    one = flow_function_from_points(s1, sc, phi_e_deg=phi_e, rho_b_kg_m3=[None, 1600.0])
    assert one.compaction is None and one.rho_b_at(8.0) == 1600.0 and one.rho_b_at(1e3) == 1600.0
    same_stress = flow_function_from_points([8.0, 8.0], [2.0, 2.2], rho_b_kg_m3=[1500.0, 1600.0])
    assert same_stress.compaction is None and same_stress.rho_b_at(3.0) == pytest.approx(1550.0)
    design = design_hopper(one, 20.0)
    assert design.conical.rho_b_crit_kg_m3 == 1600.0
    assert design.conical.outlet_m == pytest.approx(
        minimum_outlet_m(design.conical.sigma_c_crit_kpa, 1600.0, design.conical.half_angle_deg), rel=1e-12)
    none = flow_function_from_points(s1, sc, phi_e_deg=phi_e)
    assert none.rho_b_at(8.0) is None
    blind = design_hopper(none, 20.0).conical
    assert blind.status == "ok" and blind.sigma_c_crit_kpa > 0 and math.isnan(blind.outlet_m)
    assert "no_bulk_density" in {f.code for f in blind.flags}


def test_design_end_to_end_is_self_consistent():
    result = evaluate_test(DATA / "lab_three_loci.csv")
    design = result.design
    assert design is not None and design.wall_friction_deg == 28.0  # the largest measured φx
    for g in (design.conical, design.plane):
        assert g.status == "ok"
        assert g.half_angle_deg == pytest.approx(g.half_angle_limit_deg - 3.0)
        assert g.flow_factor == pytest.approx(flow_factor(g.phi_e_deg, 28.0, g.half_angle_deg, g.geometry))
        assert float(result.flow_function.sigma_c_at(g.sigma_1_crit_kpa)) == pytest.approx(g.sigma_1_crit_kpa / g.flow_factor)
        assert g.phi_e_deg == pytest.approx(result.flow_function.phi_e_at(g.sigma_1_crit_kpa))
        h = arching_function(g.half_angle_deg, g.geometry)
        assert g.outlet_m == pytest.approx(h * g.sigma_c_crit_kpa * 1e3 / (g.rho_b_crit_kg_m3 * 9.81))
        assert "critical_point_extrapolated" in {f.code for f in g.flags}  # σ1,crit below the lowest locus
    assert design.plane.half_angle_deg > design.conical.half_angle_deg
    keys = set(result.to_dict()["design"])
    assert {"available", "conical", "plane", "equations", "wall_friction_deg"} <= keys
    power = evaluate_test(DATA / "lab_three_loci.csv", design=DesignOptions(flow_function_model="power_law"))
    assert power.design.conical.sigma_c_crit_kpa < design.conical.sigma_c_crit_kpa  # through the origin


def test_design_needs_wall_friction_and_mass_flow():
    loci = [LocusData("A", 5.0, 3.3, (1.5, 2.5, 4.0), (1.7, 2.2, 3.0)),
            LocusData("B", 10.0, 6.2, (3.0, 5.0, 8.0), (3.0, 4.0, 5.5))]
    result = evaluate_test(loci)
    assert result.design is None
    assert result.to_dict()["design"]["available"] is False
    assert "no_design" in {f.code for f in result.flags}
    rough = evaluate_test(loci, design=DesignOptions(wall_friction_deg=60.0))
    assert rough.design.conical.status == "no_mass_flow"
    assert math.isnan(rough.design.conical.outlet_m)


def test_bulk_density_of_the_annular_specimen():
    from shearlab.analysis import bulk_density_kg_m3
    from shearlab.errors import InputError

    # standard cell, Ri 50 mm, Ro 100 mm, 40 mm high: volume 9.42e-4 m³ (DESIGN.md)
    volume = math.pi * (0.1**2 - 0.05**2) * 0.04
    assert volume == pytest.approx(9.42e-4, rel=1e-3)
    assert bulk_density_kg_m3(1.8, 0.04, 0.05, 0.1) == pytest.approx(1.8 / volume, rel=1e-14)
    with pytest.raises(InputError, match="allowed: 0 <= Ri < Ro"):
        bulk_density_kg_m3(1.8, 0.04, 0.1, 0.05)
