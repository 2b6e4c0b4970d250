"""The calibration's search, target and uncertainty logic on synthetic responses (no DEM):
each a known function of the parameters, so the answer is known exactly."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from shearlab.calibrate import (
    PARAMETERS,
    CalibrationTarget,
    Parameter,
    _parameter_uncertainty,
    _residuals,
    _root_search,
    _simplex_search,
    parameters_for,
    parse_bounds,
)
from shearlab.errors import InputError


def _fake(response, target, tol=1.0):
    """An ``evaluate`` whose output ``name`` is ``response(u)``; counts its calls."""
    calls = []

    def evaluate(values, seed, role):
        u = values["u"]
        outputs = response(u)
        row = {"u": u, **outputs, "role": role, "seed": seed}
        row.update({f"r_{n}": (outputs[n] - v) / tol for n, v in target.values.items()})
        calls.append(row)
        return row

    def within(row):
        return all(abs(row[f"r_{n}"]) <= 1.0 for n in target.values)

    return evaluate, within, calls


def test_root_search_finds_a_monotone_root_in_few_runs():
    target = CalibrationTarget(10.0, {"phi_lin_deg": 40.0}, "synthetic")
    # φ rises with u, steeply and nonlinearly: 30° at u = 0, 70° at u = 1; root at u ≈ 0.423
    evaluate, within, calls = _fake(lambda u: {"phi_lin_deg": 30.0 + 40.0 * u**1.5}, target, tol=0.1)
    best, note = _root_search(evaluate, within, lambda u: {"u": u[0]}, 0.9, target, 12, seed=1)
    assert note == ""
    assert abs(best["phi_lin_deg"] - 40.0) <= 0.1
    assert abs(best["u"] - (0.25) ** (2 / 3)) < 0.01
    assert len(calls) <= 7


def test_root_search_says_when_the_target_is_out_of_reach():
    target = CalibrationTarget(10.0, {"tau_c_kpa": 50.0}, "synthetic")
    evaluate, within, calls = _fake(lambda u: {"tau_c_kpa": 1.0 + 5.0 * u}, target)
    best, note = _root_search(evaluate, within, lambda u: {"u": u[0]}, 0.5, target, 10, seed=1)
    assert "out of reach" in note
    assert best["u"] == 1.0  # the nearest run is at the bound that comes closest
    assert len(calls) <= 4


def test_root_search_stops_at_the_evaluation_limit():
    target = CalibrationTarget(10.0, {"phi_e_deg": 45.0}, "synthetic")
    evaluate, within, calls = _fake(lambda u: {"phi_e_deg": 30.0 + 30.0 * u**3}, target, tol=1e-6)
    _, note = _root_search(evaluate, within, lambda u: {"u": u[0]}, 0.0, target, 3, seed=1)
    assert len(calls) == 3 and "after 3 runs" in note


def test_simplex_search_meets_two_outputs_with_two_parameters():
    calls = []

    def evaluate(values, seed, role):
        a, b = values["a"], values["b"]
        row = {"a": a, "b": b, "phi_lin_deg": 30.0 + 20.0 * a + 2.0 * b, "tau_c_kpa": 1.0 + 8.0 * b}
        row.update({"r_phi_lin_deg": (row["phi_lin_deg"] - 40.0) / 1.0,
                    "r_tau_c_kpa": (row["tau_c_kpa"] - 5.0) / 0.5})
        calls.append(row)
        return row

    def within(row):
        return abs(row["r_phi_lin_deg"]) <= 1 and abs(row["r_tau_c_kpa"]) <= 1

    best, note = _simplex_search(evaluate, within, lambda r: r["r_phi_lin_deg"] ** 2 + r["r_tau_c_kpa"] ** 2,
                                 lambda u: {"a": u[0], "b": u[1]}, [0.9, 0.9], 60, seed=1)
    assert note == "" and within(best)
    assert within(calls[-1])  # it stopped at the first run inside the tolerances


def test_parameter_uncertainty_is_the_spread_over_the_slope():
    # one log parameter: τc = 2 + 6 u exactly; replica spread 0.3 kPa → σ_u = 0.05
    p = Parameter("k_adh", 1e6, 1e8)
    us = np.array([0.2, 0.5, 0.6, 0.55])
    search = pd.DataFrame({"k_adh": [p.value(u) for u in us], "tau_c_kpa": 2 + 6 * us})
    target = CalibrationTarget(10.0, {"tau_c_kpa": 5.3}, "synthetic")
    final = {"k_adh": p.value(0.55)}
    out = _parameter_uncertainty(search, [p], final, target, {"tau_c_kpa": 0.3})
    expected = 0.05 * final["k_adh"] * math.log(100.0)  # d k / d u = k ln(high/low)
    assert out["k_adh"] == pytest.approx(expected, rel=1e-6)
    # a flat response cannot tell the parameter: no uncertainty is invented
    flat = search.assign(tau_c_kpa=5.0)
    assert _parameter_uncertainty(flat, [p], final, target, {"tau_c_kpa": 0.3})["k_adh"] is None


def test_parameter_coordinates_round_trip_and_clip():
    p = Parameter("k_adh", 1e7, 1e9)
    assert p.value(0.5) == pytest.approx(1e8)
    assert p.coordinate(p.value(0.3)) == pytest.approx(0.3)
    assert p.value(1.7) == pytest.approx(1e9)
    q = Parameter("mu_r", 0.0, 1.0)
    assert q.value(0.25) == 0.25


def test_residuals_use_degrees_for_angles_and_a_fraction_for_tau_c():
    target = CalibrationTarget(38.7, {"phi_lin_deg": 46.7, "tau_c_kpa": 10.0}, "synthetic")
    r = _residuals({"phi_lin_deg": 48.2, "tau_c_kpa": 9.0}, target, 1.0, 0.10)
    assert r["phi_lin_deg"] == pytest.approx(1.5)
    assert r["tau_c_kpa"] == pytest.approx(-1.0)
    density = CalibrationTarget(38.7, {"rho_b_kg_m3": 1500.0}, "synthetic")
    assert _residuals({"rho_b_kg_m3": 1530.0}, density, 1.0, 0.02)["rho_b_kg_m3"] == pytest.approx(1.0)


def test_target_values_parse_and_bad_targets_are_refused(tmp_path):
    t = CalibrationTarget.parse("phi_lin_deg=46.7,sigma_pre_kpa=38.7", None)
    assert t.sigma_pre_kpa == 38.7 and t.values == {"phi_lin_deg": 46.7}
    assert CalibrationTarget.parse("phi_e_deg=50", 20.0).sigma_pre_kpa == 20.0
    with pytest.raises(InputError, match="unknown output"):
        CalibrationTarget.parse("phi_deg=46.7", 38.7)
    with pytest.raises(InputError, match="allowed a number"):
        CalibrationTarget.parse("phi_lin_deg=steep", 38.7)
    with pytest.raises(InputError, match="no consolidation stress"):
        CalibrationTarget.parse("phi_lin_deg=46.7", None)
    with pytest.raises(InputError, match="allowed 0 … 90"):
        CalibrationTarget.parse("phi_lin_deg=120", 38.7)
    assert CalibrationTarget.parse("rho_b_kg_m3=1520,sigma_pre_kpa=20", None).values == {"rho_b_kg_m3": 1520.0}
    with pytest.raises(InputError, match="rho_b_kg_m3 = 40000.0: allowed 0 … 30000"):
        CalibrationTarget.parse("rho_b_kg_m3=40000", 20.0)
    with pytest.raises(InputError, match="file not found"):
        CalibrationTarget.parse(str(tmp_path / "lab.csv"), 38.7)


def test_target_from_a_laboratory_csv_is_evaluated_like_a_simulated_locus(tmp_path):
    from shearlab.analysis import evaluate_test

    csv = tmp_path / "lab.csv"
    csv.write_text("locus,kind,sigma_kpa,tau_kpa\nA,preshear,10,8\nA,shear,3,4\nA,shear,5,5.2\nA,shear,7,6.4\n"
                   "B,preshear,20,15\nB,shear,6,7\nB,shear,10,9.4\nB,shear,14,11.8\n")
    with pytest.raises(InputError, match="2 loci"):
        CalibrationTarget.from_csv(csv)
    t = CalibrationTarget.from_csv(csv, sigma_pre_kpa=19.0, match=["phi_lin_deg", "tau_c_kpa"])
    locus = next(l for l in evaluate_test(csv).loci if l.label == "B")
    assert t.sigma_pre_kpa == pytest.approx(20.0)
    assert t.values == {"phi_lin_deg": pytest.approx(locus.phi_lin_deg), "tau_c_kpa": pytest.approx(locus.tau_c_kpa)}
    assert list(t.points.kind) == ["preshear", "shear", "shear", "shear"]
    # without a bulk density column the default targets leave ρb out, and asking for it is refused
    assert "rho_b_kg_m3" not in CalibrationTarget.from_csv(csv, sigma_pre_kpa=19.0).values
    with pytest.raises(InputError, match="has no rho_b_kg_m3 for locus B"):
        CalibrationTarget.from_csv(csv, sigma_pre_kpa=19.0, match=["rho_b_kg_m3"])
    with_density = tmp_path / "lab-density.csv"
    with_density.write_text("locus,kind,sigma_kpa,tau_kpa,rho_b_kg_m3\nB,preshear,20,15,1520\nB,shear,6,7,\n"
                            "B,shear,10,9.4,\nB,shear,14,11.8,\n")
    t = CalibrationTarget.from_csv(with_density)
    locus = evaluate_test(with_density).loci[0]
    assert t.values["rho_b_kg_m3"] == pytest.approx(locus.rho_b_kg_m3) and locus.rho_b_kg_m3 > 0


def test_parameters_and_bounds_are_checked(test_material):
    m = test_material
    (k,) = parameters_for(m, ["k_adh"])
    assert (k.low, k.high) == pytest.approx((m.k_adh / 10, m.k_adh * 10))
    assert parameters_for(m, ["mu_r"], parse_bounds("mu_r=0:0.6"))[0].high == 0.6
    # Luding's plastic limit φf: a log coordinate over 1e-4 … 1e-2 by default, onto the card key
    (f,) = parameters_for(m, ["phi_f"])
    assert (f.low, f.high) == (1e-4, 1e-2) and f.value(0.5) == pytest.approx(1e-3)
    capped = m.with_(**{PARAMETERS["phi_f"][0]: f.value(0.5)})
    assert capped.to_dict()["contact"]["plastic_limit_fraction"] == pytest.approx(1e-3)
    with pytest.raises(InputError, match="unknown; allowed k_adh, mu_r, mu_s, phi_f"):
        parameters_for(m, ["k_ad"])
    with pytest.raises(InputError, match="LOW < HIGH"):
        parameters_for(m, ["k_adh"], {"k_adh": (0.0, 1e8)})
    with pytest.raises(InputError, match="NAME=LOW:HIGH"):
        parse_bounds("k_adh=1e7-1e9")
    with pytest.raises(InputError, match="no default search range from 0"):
        parameters_for(m.with_(k_adh=0.0), ["k_adh"])


class _FakeLocus:
    def __init__(self, tau_c_kpa, phi_lin_deg, flags=()):
        self.tau_c_kpa, self.phi_lin_deg, self.phi_e_deg = tau_c_kpa, phi_lin_deg, phi_lin_deg + 15.0
        self.rho_b_kg_m3 = 1000.0  # as in the points the fake run writes
        self.flags = flags


def _fake_runs(monkeypatch, offsets, flagged_seeds=(), fail=None):
    """``run_test`` replaced by a known response: τc = 2 + 4 log10(k_adh / 1e6) kPa plus a
    fixed offset per seed (the replica noise, known exactly); writes the points a report reads.
    ``calls`` gets (k_adh, seed) per run, ``calls.threads`` the engine threads it was given,
    ``calls.reports`` whether its report pages were asked for;
    ``fail(k_adh, seed)`` true makes that run stop with a SimulationError."""
    import shearlab.run
    from shearlab.errors import SimulationError

    class Calls(list):
        """(k_adh, seed) per run; ``threads``: the engine threads each run was given."""

    calls = Calls()
    calls.threads = []
    calls.reports = []

    def run_test(test, material, *, fidelity, out, seed, jobs, resume, threads=None, report=True):
        if fail is not None and fail(material.k_adh, seed):
            out.mkdir(parents=True, exist_ok=True)
            (out / "checkpoint.pkl").write_bytes(b"half done")  # a killed run leaves its checkpoint
            raise SimulationError(f"blow-up in the fake run at seed {seed}")
        calls.threads.append(threads)
        calls.reports.append(report)
        tau_c = 2.0 + 4.0 * math.log10(material.k_adh / 1e6) + offsets[seed]
        slope = math.tan(math.radians(40.0))
        out.mkdir(parents=True, exist_ok=True)
        sig = [10.0, 15.0, 20.0, 25.0]
        rows = [("L", "preshear", 30.0, tau_c + slope * 30.0)] + [("L", "shear", s, tau_c + slope * s) for s in sig]
        pd.DataFrame(rows, columns=["locus", "kind", "sigma_kpa", "tau_kpa"]).assign(rho_b_kg_m3=1000.0).to_csv(
            out / "points.csv", index=False)
        calls.append((material.k_adh, seed))

        from shearlab.analysis.flags import Flag

        flags = (Flag("shear_tau_above_preshear", "a shear point above"),) if seed in flagged_seeds else ()
        (out / "evaluation.json").write_text(json.dumps({"loci": [{"flags": [{"code": f.code} for f in flags]}]}))

        class Result:
            locus = _FakeLocus(tau_c, 40.0, flags)
            facts = {"wall_time_s": 1.0}

        return Result()

    monkeypatch.setattr(shearlab.run, "run_test", run_test)
    return calls


def test_averaging_seeds_in_the_search_removes_the_replica_noise(monkeypatch, tmp_path, test_material):
    """One seed lands where its own noise puts it; the mean over seeds lands on the truth."""
    from shearlab.calibrate import calibrate

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 1.6, 2: -1.2, 3: 0.4, 4: -0.8, 5: 0.3, 6: -0.3}  # seeds 1–4 average to 0
    calls = _fake_runs(monkeypatch, offsets)
    truth = 2e7  # τc = 2 + 4 log10(20) = 7.204 kPa
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(truth / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=3e6)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    one = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "one",
                    relative=0.01, replicas=1, seed=1, final_from="search")
    # seed 1 reads 1.6 kPa high: its match is 10^(-1.6/4) = 0.40 × the truth
    assert one.parameters["k_adh"] == pytest.approx(truth * 10 ** (-1.6 / 4), rel=0.03)
    calls.clear()
    four = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "four",
                     relative=0.01, replicas=2, seed=1, search_replicas=4, final_from="search")
    assert four.converged and four.parameters["k_adh"] == pytest.approx(truth, rel=0.03)
    # the note says how many seeds a point needs for this tolerance: ⌈(sd / 0.072 kPa)²⌉
    tolerance = target.tolerance("tau_c_kpa", 1.0, 0.01)
    needed = math.ceil((np.std(list(offsets.values()), ddof=1) / tolerance) ** 2)
    assert f"(--search-replicas {needed})" in four.message
    # every point of the search ran the same four seeds; the replicas ran two new ones
    search = four.evaluations[four.evaluations.role == "search"]
    assert all(sorted(seeds) == [1, 2, 3, 4] for seeds in search.groupby("k_adh").seed.apply(list))
    assert sorted(four.evaluations[four.evaluations.role == "replica"].seed) == [5, 6]
    assert four.facts["search_seeds"] == [1, 2, 3, 4] and four.facts["evaluations"] == search.k_adh.nunique()
    # the final point's statistics: its four search runs and the two replicas
    final_offsets = [offsets[s] for s in range(1, 7)]
    tau = four.facts["replicas"]["tau_c_kpa"]
    assert tau["mean"] == pytest.approx(target.values["tau_c_kpa"] + np.mean(final_offsets), abs=0.1)
    assert tau["spread"] == pytest.approx(np.std(final_offsets, ddof=1), rel=0.05)
    # the parameter's uncertainty: the spread of a 4-seed mean over the slope dτc/dlog k
    slope_per_u = 4.0 * math.log10(1e9 / 1e6)  # kPa over the unit coordinate
    su = tau["spread"] / 2.0 / slope_per_u
    expected = su * four.parameters["k_adh"] * math.log(1e9 / 1e6)
    assert four.uncertainty["k_adh"] == pytest.approx(expected, rel=0.1)
    assert (tmp_path / "four" / "comparison.pdf").exists()


def test_search_replicas_out_of_range_is_refused():
    from shearlab.calibrate import check_search_options

    with pytest.raises(InputError, match="--search-replicas = 0: allowed 1 … 10"):
        check_search_options(10, 2, 1.0, 0.1, search_replicas=0)
    # the ~85 seeds a quick φe needs for ± 1° at 95 % are allowed; more than 200 are not
    check_search_options(10, 85, 1.0, 0.1)
    with pytest.raises(InputError, match="--replicas = 201: allowed 0 … 200"):
        check_search_options(10, 201, 1.0, 0.1)


def test_a_card_value_that_meets_the_target_gets_its_uncertainty_from_a_slope_probe(monkeypatch, tmp_path,
                                                                                     test_material):
    """The search stops at its first run; the probe, a quarter of the bounds away, measures
    the slope that turns the replica spread into the parameter's uncertainty."""
    from shearlab.calibrate import SLOPE_STEP, calibrate

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 1.6, 2: -1.2, 3: 0.4, 4: -0.8, 5: 0.3, 6: -0.3}  # seeds 1–4 average to 0
    calls = _fake_runs(monkeypatch, offsets)
    truth = 2e7
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(truth / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=truth)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    # the search's point (the line meets the target right at the runs' edge, a tie)
    kwargs = dict(relative=0.01, replicas=2, seed=1, search_replicas=4, final_from="search")
    bare = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "bare", slope_probe=False,
                     **kwargs)
    assert bare.converged and "meets the target" in bare.message
    assert bare.uncertainty["k_adh"] is None and len(calls) == 6  # 4 search seeds + 2 replicas
    calls.clear()
    probed = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "probed", **kwargs)
    assert probed.parameters["k_adh"] == pytest.approx(truth)  # the probe does not move the answer
    probe_k = 1e6 * 1e3 ** (math.log(truth / 1e6) / math.log(1e3) + SLOPE_STEP)
    slope_runs = probed.evaluations[probed.evaluations.role == "slope"]
    assert sorted(slope_runs.seed) == [1, 2, 3, 4] and slope_runs.k_adh.to_numpy() == pytest.approx([probe_k] * 4)
    assert probed.facts["evaluations"] == 1 and probed.facts["slope_probes"] == 1
    tau = probed.facts["replicas"]["tau_c_kpa"]
    slope_per_u = 4.0 * math.log10(1e9 / 1e6)
    expected = tau["spread"] / 2.0 / slope_per_u * truth * math.log(1e9 / 1e6)
    assert probed.uncertainty["k_adh"] == pytest.approx(expected, rel=1e-6)
    # the line through all ten runs: the offsets average to zero at both values, so it meets
    # the target at the truth exactly; its interval holds the truth
    line = probed.facts["line_through_all_runs"]
    assert line["runs"] == 10 and line["value"] == pytest.approx(truth, rel=1e-9)
    assert line["low"] < truth < line["high"]
    # a restart reuses every finished run, the probe's included
    calls.clear()
    calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "probed", **kwargs)
    assert calls == []


def test_line_inverse_meets_the_target_and_its_interval_covers_the_truth():
    from shearlab.calibrate import line_inverse

    # an exact line on a log axis: φ = 30 + 10 log10(k / 1e8)
    k = np.array([1e8, 2e8, 5e8, 1e9])
    exact = line_inverse(k, 30.0 + 10.0 * np.log10(k / 1e8), 35.0, log=True)
    assert exact["value"] == pytest.approx(1e8 * 10**0.5, rel=1e-9)
    assert exact["high"] / exact["low"] == pytest.approx(1.0, abs=1e-6) and exact["inside_runs"]
    outside = line_inverse(k, 30.0 + 10.0 * np.log10(k / 1e8), 50.0, log=True)
    assert outside["value"] == pytest.approx(1e10, rel=1e-9) and not outside["inside_runs"]
    # noisy sweeps on a linear axis (three values, two seeds, sd 2): the 95 % interval holds
    # the truth in 95 % of them
    rng = np.random.default_rng(7)
    mu = np.repeat([0.2, 0.6, 1.0], 2)
    truth = 0.5  # output = 20 + 15 μ: the target 27.5 is met at μ = 0.5
    hits = 0
    trials = 1000
    for _ in range(trials):
        est = line_inverse(mu, 20.0 + 15.0 * mu + rng.normal(0.0, 2.0, mu.size), 27.5, log=False)
        hits += est["low"] <= truth <= est["high"]
    assert 0.93 <= hits / trials <= 0.97
    # too few runs, or one value only: no line
    assert line_inverse([1.0, 2.0], [3.0, 4.0], 3.5, log=False) is None
    assert line_inverse([1.0, 1.0, 1.0], [3.0, 4.0, 5.0], 3.5, log=False) is None


def test_seeds_for_tolerance_is_the_square_of_spread_over_tolerance():
    from shearlab.calibrate import seeds_for_tolerance

    target = CalibrationTarget(38.7, {"phi_e_deg": 46.7, "tau_c_kpa": 12.0}, "synthetic")
    # φe: sd 4.5° against 1° → 21 seeds (4.5² = 20.25); τc: sd 0.6 kPa against 10 % of 12 → 1
    need = seeds_for_tolerance({"phi_e_deg": 4.5, "tau_c_kpa": 0.6, "phi_lin_deg": 9.0}, target, 1.0, 0.1)
    assert need == {"phi_e_deg": 21, "tau_c_kpa": 1}
    assert seeds_for_tolerance({"phi_e_deg": 2.0, "tau_c_kpa": 2.4}, target, 1.0, 0.1) == {"phi_e_deg": 4,
                                                                                            "tau_c_kpa": 4}
    assert seeds_for_tolerance({"phi_e_deg": float("nan")}, target, 1.0, 0.1) == {}


def test_seeds_for_interval_narrows_the_t_interval_to_the_tolerance():
    from scipy import stats

    from shearlab.calibrate import seeds_for_interval

    target = CalibrationTarget(38.7, {"phi_e_deg": 46.7, "tau_c_kpa": 10.0}, "synthetic")
    need = seeds_for_interval({"phi_e_deg": 4.7, "tau_c_kpa": 0.5}, target, 1.0, 0.1)
    half = lambda n, sd: stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)
    n = need["phi_e_deg"]
    assert half(n, 4.7) <= 1.0 < half(n - 1, 4.7)  # the fewest seeds that do it
    assert 85 <= n <= 90  # about (1.96 × 4.7)² = 85 at large n
    assert need["tau_c_kpa"] == 2 or half(need["tau_c_kpa"] - 1, 0.5) > 1.0  # 10 % of 10 kPa: a few seeds
    assert half(need["tau_c_kpa"], 0.5) <= 1.0
    assert seeds_for_interval({"phi_e_deg": float("nan")}, target, 1.0, 0.1) == {}


def test_the_line_through_the_search_runs_decides_the_calibrated_value(monkeypatch, tmp_path, test_material):
    """Two seeds per point, one of them 2.4 kPa high: the search stops at the first point
    whose two-seed mean happens to meet the tolerance; the line through all its runs lands on
    the truth, and the final point runs the search's seeds again plus the replicas there."""
    from shearlab.analysis.replicas import mean_interval
    from shearlab.calibrate import calibrate, line_inverse

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 1.2, 2: -1.2, 3: 0.9, 4: -0.9}  # pairs (1, 2) and (3, 4) average to 0
    calls = _fake_runs(monkeypatch, offsets)
    truth = 2e7
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(truth / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=3e6)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    # a loose tolerance (10 % of 7.2 kPa) lets the search stop short of the truth
    kwargs = dict(relative=0.10, replicas=2, seed=1, search_replicas=2)
    searched = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "s", final_from="search",
                         **kwargs)
    calls.clear()
    lined = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "l", **kwargs)
    assert lined.facts["final_from"] == "line" and searched.facts["final_from"] == "search"
    # the search's runs are paired seeds whose offsets cancel: the line is the true response
    search = lined.evaluations[lined.evaluations.role == "search"]
    line = line_inverse(search.k_adh, search.tau_c_kpa, target.values["tau_c_kpa"], log=True)
    assert lined.facts["line_through_search_runs"]["value"] == pytest.approx(line["value"], rel=1e-12)
    assert lined.parameters["k_adh"] == pytest.approx(truth, rel=1e-6)
    assert abs(math.log10(searched.parameters["k_adh"] / truth)) > 0.01  # the search's point is off
    # at the line's value: the search's seeds 1, 2 again, then seeds 3, 4 as replicas
    final = lined.evaluations[lined.evaluations.k_adh == lined.parameters["k_adh"]]
    assert sorted(final.seed) == [1, 2, 3, 4]
    assert sorted(final.role) == ["final", "final", "replica", "replica"]
    assert lined.facts["replicas"]["tau_c_kpa"]["mean"] == pytest.approx(target.values["tau_c_kpa"], abs=1e-9)
    # the final point's mean holds the target: the 95 % interval of its four seeds (t, 3 dof)
    low, high = mean_interval(final.tau_c_kpa)
    rep = lined.facts["replicas"]["tau_c_kpa"]
    assert (rep["low_95"], rep["high_95"]) == pytest.approx((low, high), rel=1e-12)
    assert low < target.values["tau_c_kpa"] < high and lined.facts["target_inside_final_interval"] == {"tau_c_kpa": True}
    assert "lies inside the 95 % interval of the final point's mean over 4 seeds" in lined.message
    # sd 1.22 kPa over four seeds: the interval is ± 1.9 kPa, wider than the ± 10 % asked, and the note says so
    tol = 0.10 * target.values["tau_c_kpa"]
    assert (high - low) / 2.0 > tol
    assert (f"{low:.4g} … {high:.4g} (± {(high - low) / 2.0:.2g}: wider than ± the tolerance {tol:.3g})"
            in lined.message)
    assert "from the line through the 4 runs at the search's points" in lined.message
    # the card and its provenance carry the line's value; a restart runs nothing again
    import yaml

    card = yaml.safe_load((tmp_path / "l" / "calibrated.yaml").read_text())
    assert card["contact"]["k_adh_n_per_m_pow_n"] == pytest.approx(truth, rel=1e-6)
    assert card["calibration"]["final_from"] == "line"
    calls.clear()
    calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "l", **kwargs)
    assert calls == []
    # the crossing lies past the runs (both points below the truth); without the reach the
    # line is not followed there and the search's point stays
    import shearlab.calibrate

    monkeypatch.setattr(shearlab.calibrate, "LINE_REACH", 0.0)
    strict = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "strict", **kwargs)
    assert strict.facts["final_from"] == "search"
    assert strict.parameters["k_adh"] == pytest.approx(searched.parameters["k_adh"], rel=1e-12)


def test_a_restart_with_final_line_draws_its_line_through_the_earlier_replicas(monkeypatch, tmp_path,
                                                                             test_material):
    """A `--final search` calibration ran replicas at its point; the same folder restarted
    with `--final line` draws the line through those seeds too (they are runs at a searched
    value), runs the final point where that line meets the target, and a second restart runs
    nothing (the final point's own runs are not at a searched value, so the line stays)."""
    from shearlab.calibrate import calibrate, line_inverse

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 1.2, 2: -1.2, 3: 2.0, 4: 1.0, 5: 1.5, 6: -0.5}  # seeds 3-6 lie high, by +1 kPa on average
    calls = _fake_runs(monkeypatch, offsets)
    truth = 2e7
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(truth / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=3e6)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    out = tmp_path / "cal"
    searched = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=out, final_from="search",
                         relative=0.10, replicas=4, seed=1, search_replicas=2)
    best = searched.parameters["k_adh"]
    assert searched.facts["more_seeds_at_search_points"] == 0
    calls.clear()
    lined = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=out, relative=0.10, replicas=2,
                      seed=1, search_replicas=2)
    log = pd.read_csv(out / "evaluations.csv")
    at_searched = log[log.role.isin(["search", "replica"]) & (log.k_adh.isin(searched.evaluations.k_adh))]
    n_search = int((log.role == "search").sum())
    assert len(at_searched) == n_search + 4
    expected = line_inverse(at_searched.k_adh, at_searched.tau_c_kpa, target.values["tau_c_kpa"], log=True)
    assert lined.facts["line_through_search_runs"]["runs"] == n_search + 4
    assert lined.facts["line_through_search_runs"]["value"] == pytest.approx(expected["value"], rel=1e-12)
    assert lined.facts["more_seeds_at_search_points"] == 4
    # the replicas at the search's point lie high: the line moves below the searched runs' own line
    own = line_inverse(log[log.role == "search"].k_adh, log[log.role == "search"].tau_c_kpa,
                       target.values["tau_c_kpa"], log=True)
    assert expected["value"] < own["value"]
    assert lined.facts["final_from"] == "line" and lined.parameters["k_adh"] == pytest.approx(expected["value"])
    assert lined.parameters["k_adh"] != pytest.approx(best)
    # only the final point ran: seeds 1, 2 again and 3, 4 as replicas, at the line's value
    assert sorted(seed for _, seed in calls) == [1, 2, 3, 4]
    assert [k for k, _ in calls] == pytest.approx([lined.parameters["k_adh"]] * 4)
    assert len(lined.evaluations) == len(log)  # every run counts in the comparison
    calls.clear()
    again = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=out, relative=0.10, replicas=2,
                      seed=1, search_replicas=2)
    assert calls == []
    assert again.parameters["k_adh"] == pytest.approx(lined.parameters["k_adh"], rel=1e-12)


def test_a_final_point_whose_seeds_all_lie_high_misses_the_target_beyond_its_noise(monkeypatch, tmp_path,
                                                                                    test_material):
    """Four seeds 3 kPa high with a spread of 0.1 kPa: the search matched one of them inside a
    loose tolerance, but the 95 % interval of the final point's mean leaves the target out,
    and the note says so."""
    from shearlab.calibrate import calibrate

    from .conftest import TEST_FIDELITY, small_test

    _fake_runs(monkeypatch, {1: 3.0, 2: 3.1, 3: 2.9, 4: 3.05})
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(2e7 / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=3e6)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    cal = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path, relative=0.5, replicas=3,
                    seed=1, slope_probe=False, final_from="search")
    rep = cal.facts["replicas"]["tau_c_kpa"]
    assert rep["high_95"] - rep["low_95"] < 0.5
    assert not rep["low_95"] <= target.values["tau_c_kpa"] <= rep["high_95"]
    assert cal.facts["target_inside_final_interval"] == {"tau_c_kpa": False}
    assert "lies outside the 95 % interval of the final point's mean over 4 seeds" in cal.message
    assert "needs" not in cal.message  # sd 0.08 kPa: four seeds already narrow it inside ± 0.5·7.2 kPa
    half = (rep["high_95"] - rep["low_95"]) / 2.0
    assert f"(± {half:.2g}: within ± the tolerance {0.5 * target.values['tau_c_kpa']:.3g})" in cal.message
    import yaml

    card = yaml.safe_load((tmp_path / "calibrated.yaml").read_text())
    assert card["calibration"]["target_inside_final_interval"] == {"tau_c_kpa": False}
    assert card["calibration"]["final_point_mean_95"]["tau_c_kpa"] == pytest.approx(
        [rep["low_95"], rep["high_95"]], rel=1e-3)


def test_runs_on_a_dask_cluster_equal_the_serial_ones_with_one_engine_thread_each(monkeypatch, tmp_path,
                                                                                   test_material):
    """--scheduler: the seeds of each point and the final point's replicas go to a Dask
    cluster (a LocalCluster of threads here, so the fake run is seen) and the calibration
    comes out as the serial one, each run told to use one engine thread."""
    distributed = pytest.importorskip("distributed")
    from shearlab.calibrate import calibrate

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 1.2, 2: -1.2, 3: 0.9, 4: -0.9, 5: 0.3}
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(2e7 / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=3e6)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    kwargs = dict(relative=0.10, replicas=3, seed=1, search_replicas=2)
    calls = _fake_runs(monkeypatch, offsets)
    serial = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "serial", **kwargs)
    assert set(calls.threads) == {None}  # alone: the fidelity's threads
    assert set(calls.reports) == {True}  # each run's report by default
    calls = _fake_runs(monkeypatch, offsets)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        spread = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "dask",
                           scheduler=cluster.scheduler_address, run_reports=False, **kwargs)
    assert set(calls.threads) == {1}
    assert set(calls.reports) == {False}  # run_reports=False reaches the runs on the workers
    assert spread.parameters == serial.parameters
    assert spread.facts["replicas"] == serial.facts["replicas"]
    columns = ["key", "index", "role", "seed", "folder", "k_adh", "tau_c_kpa"]
    log = {name: pd.read_csv(tmp_path / name / "evaluations.csv")[columns] for name in ("serial", "dask")}
    pd.testing.assert_frame_equal(log["serial"], log["dask"])


def test_a_failed_run_costs_no_finished_run_and_the_restart_resumes_it_in_its_folder(monkeypatch, tmp_path,
                                                                                    test_material):
    """One replica of the final point fails: the others are logged, the calibration stops
    naming the failed run's folder; the restart runs only that one, in the same folder (from
    its checkpoint), and ends as an uninterrupted calibration."""
    from shearlab.calibrate import KEY_FILE, calibrate
    from shearlab.errors import SimulationError

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 1.2, 2: -1.2, 3: 0.9, 4: -0.9, 5: 0.3}
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(2e7 / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=3e6)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    kwargs = dict(relative=0.10, replicas=3, seed=1, search_replicas=2)
    _fake_runs(monkeypatch, offsets)
    whole = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "whole", **kwargs)
    final_k = whole.parameters["k_adh"]
    _fake_runs(monkeypatch, offsets, fail=lambda k, s: s == 4 and abs(k / final_k - 1) < 1e-9)
    with pytest.raises(SimulationError, match=r"runs/\d+-seed4"):
        calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "cut", **kwargs)
    log = pd.read_csv(tmp_path / "cut" / "evaluations.csv")
    at_final = log[(log.k_adh - final_k).abs() < 1e-6 * final_k]
    assert sorted(at_final.seed) == [1, 2, 3, 5]  # seed 5 ran after seed 4 failed
    failed = [f for f in (tmp_path / "cut" / "runs").glob("*-seed4") if str(f.relative_to(tmp_path / "cut"))
              not in set(log.folder)]
    assert len(failed) == 1 and (failed[0] / "checkpoint.pkl").exists() and (failed[0] / KEY_FILE).exists()
    calls = _fake_runs(monkeypatch, offsets)
    again = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "cut", **kwargs)
    assert calls == [(pytest.approx(final_k), 4)]
    log = pd.read_csv(tmp_path / "cut" / "evaluations.csv")
    assert str(failed[0].relative_to(tmp_path / "cut")) in set(log.folder)
    assert log["index"].is_unique and len(log) == len(pd.read_csv(tmp_path / "whole" / "evaluations.csv"))
    assert again.parameters == whole.parameters and again.facts["replicas"] == whole.facts["replicas"]


def test_a_run_killed_under_a_version_without_key_files_is_resumed_in_its_folder(monkeypatch, tmp_path,
                                                                                test_material):
    """Before key files, a run's folder was numbered by the runs logged so far: a folder of
    that number with a checkpoint and no key file is the killed run, resumed there."""
    from shearlab.calibrate import KEY_FILE, calibrate
    from shearlab.errors import SimulationError

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 1.2, 2: -1.2, 3: 0.9, 4: -0.9}
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(2e7 / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=3e6)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    kwargs = dict(relative=0.10, replicas=2, seed=1, search_replicas=2)
    _fake_runs(monkeypatch, offsets, fail=lambda k, s: s == 4)  # the last run of all
    with pytest.raises(SimulationError):
        calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path, **kwargs)
    logged = len(pd.read_csv(tmp_path / "evaluations.csv"))
    killed = tmp_path / "runs" / f"{logged:02d}-seed4"
    assert (killed / "checkpoint.pkl").exists()
    (killed / KEY_FILE).unlink()  # as the version before key files left it
    calls = _fake_runs(monkeypatch, offsets)
    calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path, **kwargs)
    assert [seed for _, seed in calls] == [4]
    log = pd.read_csv(tmp_path / "evaluations.csv")
    assert f"runs/{logged:02d}-seed4" in set(log.folder) and len(list((tmp_path / "runs").iterdir())) == len(log)


def test_parallel_runs_out_of_range_and_a_bad_scheduler_are_refused(tmp_path, test_material):
    from shearlab.calibrate import calibrate

    from .conftest import TEST_FIDELITY, small_test

    target = CalibrationTarget(10.0, {"tau_c_kpa": 5.0}, "synthetic")
    params = parameters_for(test_material, ["k_adh"], {"k_adh": (1e6, 1e9)})
    with pytest.raises(InputError, match="--parallel-runs = 0: allowed 1 … 64"):
        calibrate(test_material, small_test(), target, params, TEST_FIDELITY, out=tmp_path, parallel_runs=0)
    with pytest.raises(InputError, match="--scheduler = 'localhost:8786'"):
        calibrate(test_material, small_test(), target, params, TEST_FIDELITY, out=tmp_path,
                  scheduler="localhost:8786")


def test_final_from_is_checked():
    from shearlab.calibrate import check_search_options

    with pytest.raises(InputError, match="--final = 'middle': allowed line or search"):
        check_search_options(10, 2, 1.0, 0.1, final_from="middle")


def test_loci_with_a_shear_point_above_the_preshear_are_counted_at_the_final_point(monkeypatch, tmp_path,
                                                                                   test_material):
    """Their φe is not the same quantity (the locus crosses the steady-state circle): the
    calibration counts them and gives the final point's statistics without them too, also
    for a log written before the flags column (read from each run's evaluation.json)."""
    from shearlab.calibrate import calibrate

    from .conftest import TEST_FIDELITY, small_test

    offsets = {1: 0.0, 2: 0.0, 3: 2.0, 4: -1.0, 5: 1.0}
    _fake_runs(monkeypatch, offsets, flagged_seeds={3, 5})
    truth = 2e7
    target = CalibrationTarget(10.0, {"tau_c_kpa": 2.0 + 4.0 * math.log10(truth / 1e6)}, "synthetic")
    start = test_material.with_(k_adh=truth)
    params = parameters_for(start, ["k_adh"], {"k_adh": (1e6, 1e9)})
    kwargs = dict(relative=0.01, replicas=4, seed=1, slope_probe=False, final_from="search")
    result = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "c", **kwargs)
    assert result.facts["final_point_flagged"] == {"shear_tau_above_preshear": 2, "runs": 5}
    clean = result.facts["replicas_without_flagged"]["tau_c_kpa"]
    assert clean["mean"] == pytest.approx(target.values["tau_c_kpa"] + np.mean([0.0, 0.0, -1.0]), abs=1e-9)
    assert clean["spread"] == pytest.approx(np.std([0.0, 0.0, -1.0], ddof=1), rel=1e-9)
    assert "2 of the final point's 5 loci have a shear point above their preshear" in result.message
    log = pd.read_csv(tmp_path / "c" / "evaluations.csv")
    assert sorted(log[log["flags"].fillna("") != ""].seed) == [3, 5]
    # an older log without the column: the flags come from the runs' evaluation.json
    log.drop(columns="flags").to_csv(tmp_path / "c" / "evaluations.csv", index=False)
    again = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=tmp_path / "c", **kwargs)
    assert again.facts["final_point_flagged"] == result.facts["final_point_flagged"]
