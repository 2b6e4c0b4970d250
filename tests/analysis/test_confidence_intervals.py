"""Confidence intervals: reproducible, exact where the theory is exact, and honest coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from shearlab.analysis import EvaluationOptions, LocusData, evaluate_locus
from shearlab.analysis.uncertainty import confidence_intervals

SIGMA = np.array([2.5, 4.0, 5.5, 7.0, 8.5])
TAU = np.array([2.62, 3.31, 4.27, 4.88, 5.79])


def test_seeded_and_reproducible():
    a = confidence_intervals(SIGMA, TAU, 10.0, 6.6, seed=3)
    b = confidence_intervals(SIGMA, TAU, 10.0, 6.6, seed=3)
    c = confidence_intervals(SIGMA, TAU, 10.0, 6.6, seed=4)
    assert a == b
    assert a["sigma_1_kpa"] != c["sigma_1_kpa"]
    assert a["sigma_1_kpa"] == pytest.approx(c["sigma_1_kpa"], rel=0.02)


def test_tau_c_interval_is_the_student_t_interval():
    ci = confidence_intervals(SIGMA, TAU, 10.0, 6.6, level=0.9)
    design = np.column_stack([np.ones_like(SIGMA), SIGMA])
    beta, rss, *_ = np.linalg.lstsq(design, TAU, rcond=None)
    s2 = float(rss[0]) / (SIGMA.size - 2)
    se = np.sqrt(s2 * np.diag(np.linalg.inv(design.T @ design)))
    t = stats.t.ppf(0.95, SIGMA.size - 2)
    assert ci["tau_c_kpa"] == pytest.approx((beta[0] - t * se[0], beta[0] + t * se[0]), rel=1e-12)
    slope_bounds = (beta[1] - t * se[1], beta[1] + t * se[1])
    assert ci["phi_lin_deg"] == pytest.approx(tuple(math.degrees(math.atan(v)) for v in slope_bounds), rel=1e-12)


@pytest.mark.parametrize("method", ["parametric", "bootstrap"])
def test_intervals_bracket_the_estimate(method):
    locus = LocusData("A", 10.0, 6.6, tuple(SIGMA), tuple(TAU))
    r = evaluate_locus(locus, EvaluationOptions(ci_method=method, curved_model=None))
    assert r.ci.method == method
    for name in ("tau_c_kpa", "phi_lin_deg", "phi_e_deg", "sigma_c_kpa", "sigma_1_kpa", "ffc"):
        low, high = r.ci[name]
        assert low < getattr(r, name) < high, name


def test_exact_data_gives_zero_width_and_two_points_give_none():
    exact = confidence_intervals([2.0, 4.0, 6.0], [2.5, 4.0, 5.5], 8.0, 5.6)
    low, high = exact["sigma_1_kpa"]
    assert low == pytest.approx(13.6, abs=1e-9) and high == pytest.approx(13.6, abs=1e-9)
    assert confidence_intervals([2.0, 6.0], [2.5, 5.5], 8.0, 5.6) is None
    r = evaluate_locus(LocusData("A", 8.0, 5.6, (2.0, 6.0), (2.5, 5.5)))
    assert r.ci is None and "no_ci" in r.flag_codes


def test_parametric_coverage_on_synthetic_loci():
    """Known truth plus normal scatter: the 95 % intervals must cover about 95 % of the time."""
    rng = np.random.default_rng(2024)
    tau_c, slope, noise = 1.2, 0.6, 0.08
    sigma_pre, tau_pre = 10.0, 1.2 + 0.6 * 10.0 - 0.2
    truth_sigma_c = 2 * tau_c * (math.hypot(1, slope) + slope)
    trials, covered_tau, covered_sigma_c = 300, 0, 0
    for k in range(trials):
        tau = tau_c + slope * SIGMA + rng.normal(0.0, noise, SIGMA.size)
        ci = confidence_intervals(SIGMA, tau, sigma_pre, tau_pre, n_resamples=400, seed=k)
        covered_tau += ci["tau_c_kpa"][0] <= tau_c <= ci["tau_c_kpa"][1]
        covered_sigma_c += ci["sigma_c_kpa"][0] <= truth_sigma_c <= ci["sigma_c_kpa"][1]
    assert 0.90 <= covered_tau / trials <= 0.99
    assert 0.88 <= covered_sigma_c / trials <= 0.99


@pytest.mark.parametrize("rows", [1, 4])
def test_preshear_spread_widens_sigma_1_by_the_standard_error_of_the_mean(rows):
    """With exact shear points the only uncertainty left is τpre's: k preshear rows of sd s
    give τpre ~ N(τpre, s/√k), and σ1 (monotonic in τpre at a fixed locus) has the interval
    σ1(τpre ± z s/√k), z the normal quantile; one row adds none (its sd is not known)."""
    from shearlab.analysis.uncertainty import derived_properties

    sigma, tau = [2.0, 4.0, 6.0], [2.5, 4.0, 5.5]  # τ = 1 + 0.75 σ exactly
    sigma_pre, tau_pre, sd = 8.0, 5.6, 0.4
    ci = confidence_intervals(sigma, tau, sigma_pre, tau_pre, tau_pre_sd=sd, n_preshear_rows=rows,
                              n_resamples=20000, seed=1)
    se = sd / math.sqrt(rows) if rows > 1 else 0.0
    z = stats.norm.ppf(0.975)
    expected = [float(derived_properties(1.0, 0.75, sigma_pre, tau_pre + q * se)["sigma_1_kpa"])
                for q in (-z, z)]
    width = expected[1] - expected[0]
    assert ci["sigma_1_kpa"] == pytest.approx(expected, abs=max(0.02 * width, 1e-9))
    assert ci["tau_c_kpa"] == pytest.approx((1.0, 1.0), abs=1e-9)  # the locus itself is exact


def test_bootstrap_coverage_on_synthetic_loci():
    """The residual bootstrap on 8 points of known truth covers τc in 88 % of 300 trials at
    a nominal 95 % (percentile intervals use the normal, not the t quantile, of a spread
    estimated from few residuals; on 4 points the same trials give 80 %, which is why the
    module prefers ``parametric`` for lab data). Broken resampling would leave this band."""
    rng = np.random.default_rng(7)
    sigma = np.linspace(2.0, 9.0, 8)
    tau_c, slope, noise = 1.2, 0.6, 0.08
    trials, covered = 300, 0
    for k in range(trials):
        tau = tau_c + slope * sigma + rng.normal(0.0, noise, sigma.size)
        ci = confidence_intervals(sigma, tau, 10.0, 6.9, method="bootstrap", n_resamples=400, seed=k)
        covered += ci["tau_c_kpa"][0] <= tau_c <= ci["tau_c_kpa"][1]
    assert 0.85 <= covered / trials <= 0.99
