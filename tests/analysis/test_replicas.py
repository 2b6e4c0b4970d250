"""Replicated flow functions: the lack-of-fit test and the two-material comparison
(shearlab.analysis.replicas) against independent computations and known error rates."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from shearlab.analysis.replicas import collect_replicas, compare_levels, lack_of_fit, level_summary, mean_interval
from shearlab.errors import InputError

LEVELS = (10.0, 20.0, 38.7, 54.8)


def frame(values: dict) -> pd.DataFrame:
    """{level: [replica values]} -> the replica table the module reads."""
    rows = [{"sigma_pre_nominal_kpa": level, "tau_c_kpa": v} for level, vs in values.items() for v in vs]
    return pd.DataFrame(rows)


def synthetic(rng, step=0.0, sd=1.0, n=3):
    """τc = 2 + 0.3 σpre + noise, with ``step`` added at the 38.7 kPa level."""
    return frame({lv: list(2.0 + 0.3 * lv + (step if lv == 38.7 else 0.0) + sd * rng.standard_normal(n))
                  for lv in LEVELS})


def test_lack_of_fit_equals_the_nested_model_f_test():
    # independent path: the line against the one-mean-per-level model, two lstsq fits
    data = synthetic(np.random.default_rng(7), step=2.5)
    x = data["sigma_pre_nominal_kpa"].to_numpy()
    y = data["tau_c_kpa"].to_numpy()
    line = np.column_stack([np.ones_like(x), x])
    cells = np.column_stack([(x == lv).astype(float) for lv in LEVELS])
    rss_line = np.sum((y - line @ np.linalg.lstsq(line, y, rcond=None)[0]) ** 2)
    rss_cells = np.sum((y - cells @ np.linalg.lstsq(cells, y, rcond=None)[0]) ** 2)
    f_ref = ((rss_line - rss_cells) / (4 - 2)) / (rss_cells / (len(y) - 4))
    result = lack_of_fit(data, "tau_c_kpa")
    assert result.f == pytest.approx(f_ref, rel=1e-10)
    assert result.p_value == pytest.approx(stats.f.sf(f_ref, 2, len(y) - 4), rel=1e-10)
    assert (result.levels, result.values, result.dof_lack_of_fit, result.dof_pure_error) == (4, 12, 2, 8)
    assert result.ss_pure_error == pytest.approx(rss_cells, rel=1e-12)
    assert result.coefficients == pytest.approx(tuple(np.polyfit(x, y, 1)), rel=1e-12)


def test_a_smooth_trend_is_rejected_at_the_stated_rate_and_a_step_is_found():
    rng = np.random.default_rng(2026)
    trials = 400
    false_alarms = sum(not lack_of_fit(synthetic(rng), "tau_c_kpa").smooth() for _ in range(trials))
    # 5 % nominal: the binomial 99.9 % band for 400 trials is about 2 … 37
    assert 2 <= false_alarms <= 37
    found = [lack_of_fit(synthetic(rng, step=4.0), "tau_c_kpa") for _ in range(100)]
    assert sum(not r.smooth() for r in found) >= 85
    assert sum(r.worst_level_kpa == 38.7 for r in found) >= 85


def test_the_worst_level_and_its_standardised_residual():
    data = frame({10.0: [5.0, 5.2], 20.0: [8.0, 8.2], 38.7: [20.0, 20.2], 54.8: [18.5, 18.7]})
    result = lack_of_fit(data, "tau_c_kpa")
    summary = level_summary(data, "tau_c_kpa")
    fitted = np.polyval(result.coefficients, summary["sigma_pre_nominal_kpa"])
    z = (summary["mean"] - fitted) / (result.pure_error_sd / np.sqrt(summary["n"]))
    assert result.worst_level_kpa == summary["sigma_pre_nominal_kpa"][np.argmax(np.abs(z))]
    assert result.worst_residual_se == pytest.approx(z[np.argmax(np.abs(z))])
    assert not result.smooth()


def test_too_few_levels_or_no_replicas_are_refused():
    with pytest.raises(InputError, match="allowed at least 3 levels"):
        lack_of_fit(frame({10.0: [1, 2], 20.0: [3, 4]}), "tau_c_kpa")
    with pytest.raises(InputError, match="no level has two replicas"):
        lack_of_fit(frame({10.0: [1], 20.0: [3], 30.0: [4]}), "tau_c_kpa")


def test_welch_comparison_matches_scipy_and_borrows_a_variance_for_one_replica():
    rng = np.random.default_rng(3)
    a = {lv: list(10 + rng.standard_normal(3)) for lv in LEVELS}
    b = {lv: list(12 + 2 * rng.standard_normal(4)) for lv in LEVELS}
    table = compare_levels(frame(a), frame(b), "tau_c_kpa")
    for _, row in table.iterrows():
        ref = stats.ttest_ind(b[row["sigma_pre_nominal_kpa"]], a[row["sigma_pre_nominal_kpa"]], equal_var=False)
        assert row["t"] == pytest.approx(ref.statistic, rel=1e-10)
        assert row["p_value"] == pytest.approx(ref.pvalue, rel=1e-8)
        assert row["variance"] == "welch"
    single = compare_levels(frame({10.0: [9.0]}), frame({10.0: [11.0, 12.0, 13.0]}), "tau_c_kpa").iloc[0]
    # the single replica takes the other side's variance (1.0): t = 3 / sqrt(1/1 + 1/3)
    assert single["variance"] == "variance of the second"
    assert single["t"] == pytest.approx(3.0 / np.sqrt(1.0 + 1.0 / 3.0))
    none = compare_levels(frame({10.0: [9.0]}), frame({10.0: [11.0]}), "tau_c_kpa").iloc[0]
    assert np.isnan(none["t"])


def test_replicas_are_collected_from_run_folders(tmp_path):
    for seed, tau in ((1, 3.7), (2, 4.1)):
        folder = tmp_path / f"seed-{seed}"
        folder.mkdir()
        pd.DataFrame({"locus": ["sigma_pre 10 kPa", "sigma_pre 38.7 kPa"],
                      "sigma_pre_kpa": [10.04, 38.45], "tau_c_kpa": [tau, 4 * tau],
                      "phi_lin_deg": [40.0, 41.0]}).to_csv(folder / "flow_properties.csv", index=False)
        (folder / "run.json").write_text(json.dumps({"seed": seed}))
    # seed 2's 38.7 kPa consolidation circle reaches tension: no σ1, φe or ffc from it
    flagged = pd.read_csv(tmp_path / "seed-2" / "flow_properties.csv")
    flagged["phi_e_deg"] = [55.0, 90.0]
    flagged["sigma_1_kpa"] = [20.0, 17.2]
    flagged["flags"] = ["rho_b_mean", "rho_b_mean;sigma_2_not_positive"]
    flagged.to_csv(tmp_path / "seed-2" / "flow_properties.csv", index=False)
    # a yield-locus run (not a flow function) at a planned 30 kPa, measured 30.14
    single = tmp_path / "seed-1-30kpa"
    single.mkdir()
    pd.DataFrame({"locus": ["yield locus (points from one saved preshear)"], "sigma_pre_kpa": [30.14],
                  "tau_c_kpa": [11.1]}).to_csv(single / "flow_properties.csv", index=False)
    (single / "run.json").write_text(json.dumps({"seed": 1, "test": {"sigma_pre_kpa": 30.0}}))
    table = collect_replicas(sorted(tmp_path.iterdir()))
    extra = table[table["replica"] == "seed-1-30kpa"]
    assert extra["sigma_pre_nominal_kpa"].tolist() == [30.0] and extra["seed"].tolist() == [1]
    table = table[table["replica"] != "seed-1-30kpa"].reset_index(drop=True)
    assert table["phi_e_deg"].iloc[2] == 55.0 and np.isnan(table["phi_e_deg"].iloc[3])
    assert np.isnan(table["sigma_1_kpa"].iloc[3]) and table["tau_c_kpa"].iloc[3] == pytest.approx(16.4)
    assert list(table["sigma_pre_nominal_kpa"]) == [10.0, 38.7, 10.0, 38.7]
    assert list(table["seed"]) == [1, 1, 2, 2]
    assert table["tau_c_kpa"].tolist() == pytest.approx([3.7, 14.8, 4.1, 16.4])
    assert table["ffc"].isna().all()  # a column the tables lack is NaN, not an error
    with pytest.raises(InputError, match="no flow_properties.csv"):
        collect_replicas([tmp_path])


def test_blocks_absorb_a_common_offset_per_seed():
    rng = np.random.default_rng(11)
    data = synthetic(rng, step=1.5)
    data["seed"] = np.tile([1, 2, 3], len(LEVELS))
    plain = lack_of_fit(data, "tau_c_kpa", blocks="seed")
    shifted = data.copy()
    shifted["tau_c_kpa"] += shifted["seed"].map({1: -30.0, 2: 5.0, 3: 60.0})
    blocked = lack_of_fit(shifted, "tau_c_kpa", blocks="seed")
    # an offset per seed changes nothing once the seeds are blocks ...
    assert blocked.f == pytest.approx(plain.f, rel=1e-9)
    assert (blocked.dof_lack_of_fit, blocked.dof_pure_error) == (2, 6)  # 12 - (3 seeds + 4 levels - 1)
    # ... and drowns the step in scatter when they are not
    unblocked = lack_of_fit(shifted, "tau_c_kpa")
    assert unblocked.pure_error_sd > 10 * blocked.pure_error_sd
    assert unblocked.p_value > 0.5
    # balanced design: the blocked pure error is the two-way interaction sum of squares
    table = data.pivot(index="sigma_pre_nominal_kpa", columns="seed", values="tau_c_kpa").to_numpy()
    interaction = table - table.mean(1, keepdims=True) - table.mean(0, keepdims=True) + table.mean()
    assert plain.ss_pure_error == pytest.approx(np.sum(interaction**2), rel=1e-10)


def test_mean_interval_is_students_t_and_covers_the_mean_at_its_rate():
    # 1, 2, 3: mean 2, sd 1, t(0.975, 2) = 4.30265: 2 ± 4.30265/√3
    low, high = mean_interval([1.0, 2.0, 3.0])
    assert (low, high) == pytest.approx((2.0 - 2.48414, 2.0 + 2.48414), abs=1e-5)
    assert all(math.isnan(v) for v in mean_interval([5.0]))
    # NaN dropped: 1, 3 have sd √2, and √2/√2 times t(0.975, 1) = 12.7062
    assert mean_interval([1.0, np.nan, 3.0]) == pytest.approx((2.0 - 12.7062, 2.0 + 12.7062), abs=1e-3)
    # coverage: 4000 samples of 6 from N(10, 2): 95 % hold 10 (binomial sd 0.34 %)
    rng = np.random.default_rng(7)
    hits = sum(lo <= 10.0 <= hi for lo, hi in (mean_interval(rng.normal(10.0, 2.0, 6)) for _ in range(4000)))
    assert 0.94 <= hits / 4000 <= 0.96
