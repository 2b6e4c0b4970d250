"""One-locus evaluation: exact loci, invariances, conventions, every quality flag."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from shearlab.analysis import EvaluationOptions, LocusData, evaluate_locus, evaluate_test, read_shear_csv
from shearlab.errors import InputError

DATA = Path(__file__).parent / "data"
FAST = EvaluationOptions(ci_method="none", curved_model=None)

# τ = 1 + 0.75 σ through three exact points; P = (8, 5.6) is the top of the σ1 circle.
EXACT = LocusData("X", 8.0, 5.6, (2.0, 4.0, 6.0), (2.5, 4.0, 5.5))

ISSUE_KEYS = ("locus", "sigma_pre_kpa", "tau_pre_kpa", "tau_c_kpa", "phi_lin_deg", "sigma_c_kpa", "sigma_1_kpa",
              "sigma_2_kpa", "phi_e_deg", "phi_sf_deg", "ffc", "flowability", "r2", "flags", "ci")


def codes(result):
    return set(result.flag_codes)


def test_exact_locus_values():
    r = evaluate_locus(EXACT)
    assert r.tau_c_kpa == pytest.approx(1.0, abs=1e-12)
    assert r.slope == pytest.approx(0.75, abs=1e-12)
    assert r.phi_lin_deg == pytest.approx(math.degrees(math.atan(0.75)), abs=1e-10)
    assert r.sigma_c_kpa == pytest.approx(4.0, abs=1e-12)
    assert r.sigma_1_kpa == pytest.approx(13.6, abs=1e-12)
    assert r.sigma_2_kpa == pytest.approx(2.4, abs=1e-12)
    assert r.phi_e_deg == pytest.approx(math.degrees(math.asin(0.7)), abs=1e-10)
    assert r.ffc == pytest.approx(3.4, abs=1e-12)
    assert r.flowability == "cohesive"
    assert r.r2 == pytest.approx(1.0, abs=1e-14)
    # φsf: the line through P = (8, 5.6) and the highest shear point (6, 5.5)
    assert r.phi_sf_deg == pytest.approx(math.degrees(math.atan(0.1 / 2.0)), abs=1e-10)
    assert not [f for f in r.flags if f.severity == "warning"]


def test_exact_loci_from_csv():
    """The hand-computed loci of tests/analysis/data/exact_loci.csv (values in its header)."""
    result = evaluate_test(DATA / "exact_loci.csv")
    expected = {"X": (4.0, 13.6, 2.4, math.asin(0.7)), "Y": (10.0, 34.0, 6.0, math.asin(0.7)),
                "Z": (0.0, 16.0, 4.0, math.atan(0.75))}
    for label, (sigma_c, sigma_1, sigma_2, phi_e) in expected.items():
        locus = result.locus(label)
        assert locus.sigma_c_kpa == pytest.approx(sigma_c, abs=1e-10)
        assert locus.sigma_1_kpa == pytest.approx(sigma_1, abs=1e-10)
        assert locus.sigma_2_kpa == pytest.approx(sigma_2, abs=1e-10)
        assert locus.phi_e_deg == pytest.approx(math.degrees(phi_e), abs=1e-9)
    z = result.locus("Z")
    assert z.phi_e_deg == pytest.approx(z.phi_lin_deg, abs=1e-9)  # no cohesion: φe = φlin
    assert math.isinf(z.ffc) and z.flowability == "free-flowing"
    assert "no_cohesion" in codes(z)
    assert result.meta("material").startswith("hand-computable")


def test_tau_offset_changes_only_tau_c():
    base = evaluate_locus(EXACT, FAST)
    delta = 0.37
    shifted = evaluate_locus(replace(EXACT, tau_sh_kpa=tuple(t + delta for t in EXACT.tau_sh_kpa)), FAST)
    assert shifted.tau_c_kpa == pytest.approx(base.tau_c_kpa + delta, abs=1e-12)
    assert shifted.slope == pytest.approx(base.slope, abs=1e-12)
    assert shifted.phi_lin_deg == pytest.approx(base.phi_lin_deg, abs=1e-10)
    assert shifted.r2 == pytest.approx(base.r2, abs=1e-12)


@pytest.mark.parametrize("factor", [0.01, 0.4, 3.0, 250.0])
def test_scaling_all_stresses(factor):
    noisy = LocusData("N", 10.0, 6.3, (2.5, 4.0, 6.0, 8.0), (2.41, 3.22, 4.35, 5.29))
    base = evaluate_locus(noisy)
    scaled = evaluate_locus(noisy.scaled(factor))
    for name in ("sigma_c_kpa", "sigma_1_kpa", "sigma_2_kpa", "tau_c_kpa"):
        assert getattr(scaled, name) == pytest.approx(getattr(base, name) * factor, rel=1e-10)
    for name in ("phi_e_deg", "phi_lin_deg", "phi_sf_deg", "ffc", "r2"):
        assert getattr(scaled, name) == pytest.approx(getattr(base, name), rel=1e-10)
    assert scaled.flag_codes == base.flag_codes
    low, high = scaled.ci["sigma_c_kpa"]
    base_low, base_high = base.ci["sigma_c_kpa"]
    assert (low, high) == pytest.approx((base_low * factor, base_high * factor), rel=1e-9)
    assert scaled.ci["ffc"] == pytest.approx(base.ci["ffc"], rel=1e-9)
    assert scaled.curved.sigma_c_kpa == pytest.approx(base.curved.sigma_c_kpa * factor, rel=1e-6)


def test_include_preshear_option():
    locus = LocusData("A", 10.0, 6.0, (2.5, 5.0, 7.5), (2.5, 4.0, 5.5))
    excluded = evaluate_locus(locus, FAST)
    included = evaluate_locus(locus, replace(FAST, include_preshear=True))
    assert excluded.n_fit_points == 3 and included.n_fit_points == 4
    assert included.slope != pytest.approx(excluded.slope)
    assert "preshear point excluded" in excluded.options.conventions()["fit"]
    assert "and the preshear point" in included.options.conventions()["fit"]
    # with the preshear point included one shear point is enough for a line
    one = LocusData("B", 10.0, 6.0, (3.0,), (2.8,))
    with pytest.raises(InputError, match="1 point"):
        evaluate_locus(one, FAST)
    assert evaluate_locus(one, replace(FAST, include_preshear=True)).slope == pytest.approx((6.0 - 2.8) / 7.0)


def test_locus_end_convention_touches_the_locus_end():
    locus = LocusData("A", 10.0, 6.0, (2.5, 5.0, 7.5), (2.5, 4.0, 5.5))  # τ = 1 + 0.6 σ, P below
    r = evaluate_locus(locus, replace(FAST, sigma_1_method="locus_end"))
    end_tau = r.tau_c_kpa + r.slope * 10.0
    centre = (r.sigma_1_kpa + r.sigma_2_kpa) / 2
    radius = (r.sigma_1_kpa - r.sigma_2_kpa) / 2
    assert math.hypot(10.0 - centre, end_tau) == pytest.approx(radius, rel=1e-12)
    assert "preshear_above_locus" not in codes(r)
    assert r.options.conventions()["sigma_1_method"] == "locus_end"
    through = evaluate_locus(locus, FAST)
    assert r.sigma_1_kpa > through.sigma_1_kpa  # the end point lies above the measured P


def test_phi_sf_locus_slope_convention():
    r = evaluate_locus(EXACT, replace(FAST, phi_sf_method="locus_slope"))
    assert r.phi_sf_deg == pytest.approx(r.phi_lin_deg)


@pytest.mark.parametrize(
    "locus, code",
    [
        (LocusData("A", 8.0, 5.6, (2.0, 6.0), (2.5, 5.5)), "few_shear_points"),
        (LocusData("A", 8.0, 5.6, (2.0, 4.0, 8.5), (2.5, 4.0, 5.4)), "shear_sigma_not_below_preshear"),
        (LocusData("A", 8.0, 5.6, (2.0, 4.0, 7.5), (2.5, 4.0, 6.0)), "shear_tau_above_preshear"),
        (LocusData("A", 8.0, 4.0, (2.0, 4.0, 6.0), (0.9, 2.4, 3.9)), "negative_tau_c"),
        (LocusData("A", 8.0, 5.6, (2.0, 4.0, 6.0, 7.0), (2.5, 4.6, 4.0, 5.6)), "low_r2"),
        (LocusData("A", 8.0, 5.6, (4.0, 5.0, 6.0), (4.0, 4.75, 5.5)), "range_not_standard"),
        (LocusData("A", 8.0, 5.6, (0.8, 1.2, 1.6), (1.6, 1.9, 2.2)), "range_not_standard"),
        (LocusData("A", 8.0, 7.5, (2.0, 4.0, 6.0), (2.5, 4.0, 5.5)), "preshear_above_locus"),
        (LocusData("A", 2.0, 6.6, (0.5, 1.0, 1.5), (5.4, 5.8, 6.2)), "sigma_2_not_positive"),
        (LocusData("A", 8.0, 5.6, (2.0, 4.0, 6.0), (2.5, 4.0, 5.5), n_preshear_rows=1), None),
    ],
)
def test_quality_flags(locus, code):
    r = evaluate_locus(locus, FAST)
    warnings = {f.code for f in r.flags if f.severity == "warning"}
    if code is None:
        assert warnings == set()
    else:
        assert code in warnings
        message = next(f.message for f in r.flags if f.code == code)
        assert any(ch.isdigit() for ch in message)  # flags state the numbers they are about


def test_negative_tau_c_means_no_strength():
    r = evaluate_locus(LocusData("A", 8.0, 4.0, (2.0, 4.0, 6.0), (0.9, 2.4, 3.9)), FAST)
    assert r.tau_c_kpa < 0
    assert r.sigma_c_kpa == 0.0 and math.isinf(r.ffc)
    d = r.to_dict()
    assert d["ffc"] is None  # JSON has no infinity: None, and the flag says why
    json.dumps(d, allow_nan=False)


def test_preshear_above_locus_still_gives_a_circle_through_p():
    r = evaluate_locus(LocusData("A", 8.0, 7.5, (2.0, 4.0, 6.0), (2.5, 4.0, 5.5)), FAST)
    centre = (r.sigma_1_kpa + r.sigma_2_kpa) / 2
    radius = (r.sigma_1_kpa - r.sigma_2_kpa) / 2
    assert math.hypot(8.0 - centre, 7.5) == pytest.approx(radius, rel=1e-12)


def test_unfittable_loci_raise_input_errors():
    with pytest.raises(InputError, match="locus 'A': 1 point"):
        evaluate_locus(LocusData("A", 8.0, 5.6, (2.0,), (2.5,)), FAST)
    with pytest.raises(InputError, match="same|different normal stresses"):
        evaluate_locus(LocusData("A", 8.0, 5.6, (4.0, 4.0), (3.9, 4.1)), FAST)


def test_option_validation():
    with pytest.raises(InputError, match="sigma_1_method"):
        EvaluationOptions(sigma_1_method="tangent")
    with pytest.raises(InputError, match="ci_level"):
        EvaluationOptions(ci_level=1.5)


def test_to_dict_has_the_issue_keys_and_is_strict_json():
    r = evaluate_locus(EXACT)
    d = r.to_dict()
    for key in ISSUE_KEYS:
        assert key in d
    assert set(d["ci"]) >= {"tau_c_kpa", "phi_lin_deg", "phi_e_deg", "sigma_c_kpa", "sigma_1_kpa", "ffc", "level"}
    json.dumps(d, allow_nan=False)


def test_lab_csv_reads_and_evaluates():
    test = read_shear_csv(DATA / "lab_three_loci.csv")
    assert [l.label for l in test.loci] == ["L1", "L2", "L3"]
    assert [l.n_shear_points for l in test.loci] == [4, 4, 4]
    result = evaluate_test(test)
    s1 = [l.sigma_1_kpa for l in result.loci]
    assert s1 == sorted(s1)
    for l in result.loci:
        assert l.sigma_1_kpa > l.sigma_pre_kpa > l.sigma_2_kpa > 0
        assert l.phi_e_deg > l.phi_lin_deg
        assert 1.0 < l.ffc < 10.0
        assert l.r2 > 0.99


def test_a_locus_heading_names_the_locus_once():
    by_stress = evaluate_locus(LocusData("38.7 kPa", 10.0, 6.0, (2.5, 5.0, 7.5), (2.5, 4.0, 5.5)), FAST)
    by_test = evaluate_locus(LocusData("yield locus (points from one saved preshear)", 10.0, 6.0,
                                       (2.5, 5.0, 7.5), (2.5, 4.0, 5.5)), FAST)
    assert by_stress.title == "locus 38.7 kPa"
    assert by_test.title == "yield locus (points from one saved preshear)"


def test_the_interval_conventions_say_what_the_seed_draws():
    assert EvaluationOptions().conventions()["ci"] == (
        "parametric, 95%, Monte-Carlo draws for the derived properties, random seed 0")
    boot = EvaluationOptions(ci_method="bootstrap", n_resamples=500, seed=7, ci_level=0.9)
    assert boot.conventions()["ci"] == "bootstrap, 90%, 500 resamples, random seed 7"
    assert EvaluationOptions(ci_method="none").conventions()["ci"] == "not computed"
