"""Warren Spring curved loci: straight-line limit, parameter recovery, numerical tangency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.analysis import LocusData, evaluate_locus
from shearlab.analysis.curved import fit_warren_spring


def warren_spring(sigma, cohesion, tensile, n):
    return cohesion * ((np.asarray(sigma) + tensile) / tensile) ** (1.0 / n)


def test_straight_line_reproduces_the_linear_evaluation():
    # τ = 1 + 0.75 σ is Warren Spring with n = 1, C = 1, T = 4/3.
    curved = fit_warren_spring([2.0, 4.0, 6.0, 7.0], [2.5, 4.0, 5.5, 6.25], 8.0, 5.6)
    assert curved.exponent == pytest.approx(1.0, abs=1e-6)
    assert curved.cohesion_kpa == pytest.approx(1.0, rel=1e-6)
    assert curved.tensile_strength_kpa == pytest.approx(4.0 / 3.0, rel=1e-6)
    assert curved.sigma_c_kpa == pytest.approx(4.0, rel=1e-7)
    assert curved.sigma_1_kpa == pytest.approx(13.6, rel=1e-7)
    assert curved.sigma_2_kpa == pytest.approx(2.4, rel=1e-6)
    assert curved.phi_e_deg == pytest.approx(math.degrees(math.asin(0.7)), abs=1e-5)
    assert curved.phi_end_deg == pytest.approx(math.degrees(math.atan(0.75)), abs=1e-6)


def test_recovers_a_curved_locus_and_its_circles_are_tangent():
    cohesion, tensile, n = 0.8, 0.9, 1.4
    sigma = np.array([1.25, 2.0, 3.0, 4.0])
    tau = warren_spring(sigma, cohesion, tensile, n)
    sigma_pre = 5.0
    tau_pre = float(warren_spring(sigma_pre, cohesion, tensile, n)) * 0.99  # just below the curve
    fit = fit_warren_spring(sigma, tau, sigma_pre, tau_pre)
    assert fit.r2 == pytest.approx(1.0, abs=1e-10)
    assert (fit.cohesion_kpa, fit.tensile_strength_kpa, fit.exponent) == pytest.approx((cohesion, tensile, n), rel=1e-5)
    grid = np.linspace(-tensile, sigma_pre, 200001)
    curve = warren_spring(grid, cohesion, tensile, n)
    # σc circle: through the origin, the nearest curve point at exactly its radius
    c = fit.sigma_c_kpa / 2
    assert np.min(np.hypot(grid - c, curve)) == pytest.approx(c, rel=1e-6)
    # σ1 circle: through P, tangent to the curve (no curve point inside it)
    centre = (fit.sigma_1_kpa + fit.sigma_2_kpa) / 2
    radius = (fit.sigma_1_kpa - fit.sigma_2_kpa) / 2
    assert math.hypot(sigma_pre - centre, tau_pre) == pytest.approx(radius, rel=1e-9)
    assert np.min(np.hypot(grid - centre, curve)) == pytest.approx(radius, rel=1e-6)
    # a concave locus: the curved σc lies below the linear one drawn through the same points
    linear = evaluate_locus(LocusData("W", sigma_pre, tau_pre, tuple(sigma), tuple(tau)))
    assert fit.sigma_c_kpa < linear.sigma_c_kpa
    assert not fit.flags
    a, offset, b = fit.power_law()  # the same curve written as τ = a (σ + σt)^b
    assert np.allclose(a * (sigma + offset) ** b, fit.tau(sigma), rtol=1e-12)


def test_preshear_point_above_the_curve_is_flagged():
    sigma = np.array([1.5, 2.5, 3.5, 4.5])
    tau = warren_spring(sigma, 0.6, 0.4, 1.5)
    fit = fit_warren_spring(sigma, tau, 5.0, float(warren_spring(5.0, 0.6, 0.4, 1.5)) + 0.1)
    assert "preshear_above_curve" in {f.code for f in fit.flags}
    assert math.isfinite(fit.sigma_1_kpa)


def test_needs_three_points():
    with pytest.raises(ValueError, match="at least 3"):
        fit_warren_spring([1.0, 2.0], [1.0, 1.5], 3.0, 2.0)


def test_degenerate_fit_is_flagged_everywhere_a_user_reads_it():
    # the standard-fidelity 8 % mc locus (reports/standard/copper-ore-8mc-38.7kpa-saved):
    # curved more strongly than a Warren Spring curve with a finite T can be, so the fit runs
    # T -> 0 (a power law through the origin) and its C, T and σc mean nothing
    from shearlab.analysis import evaluate_test
    from shearlab.report.pdf import _flag_lines, _ws_mark
    from shearlab.report.tables import flow_properties_frame

    sigma = (9.964, 15.585, 21.281, 27.089, 30.943)
    tau = (25.336, 31.904, 36.689, 40.995, 43.471)
    fit = fit_warren_spring(sigma, tau, 38.718, 44.995)
    assert fit.tensile_strength_kpa < 1e-6 * 38.718
    assert "ws_degenerate" in {f.code for f in fit.flags}
    evaluation = evaluate_test(LocusData("std", 38.718, 44.995, sigma, tau))
    assert ("std (Warren Spring)", "ws_degenerate") in {(w, f.code) for w, f in evaluation.all_flags}
    assert any("ws_degenerate" in line for line in _flag_lines(evaluation))
    assert flow_properties_frame(evaluation).ws_flags.iloc[0] == "ws_degenerate"
    assert "degenerate" in _ws_mark(evaluation.loci[0].curved)
    # a well-posed curved locus keeps a clean header and an empty flag column
    tau_pre = 0.99 * float(warren_spring(5.0, 0.8, 0.9, 1.4))  # just below the curve
    good = evaluate_test(LocusData("W", 5.0, tau_pre, (1.25, 2.0, 3.0, 4.0),
                                   tuple(warren_spring([1.25, 2.0, 3.0, 4.0], 0.8, 0.9, 1.4))))
    assert _ws_mark(good.loci[0].curved) == "" and flow_properties_frame(good).ws_flags.iloc[0] == ""
