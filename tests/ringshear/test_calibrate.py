"""``shearlab calibrate`` end to end on the tiny cell: the search against a target shearlab
made itself, the best run kept, replicas, outputs and provenance, restart, and bad input
refused with one line."""

from __future__ import annotations

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from shearlab.calibrate import CalibrationTarget, calibrate, parameters_for
from shearlab.cli import app
from shearlab.material import Material

from .conftest import SHORT_STAGES, TEST_CELL, TEST_FIDELITY, small_test

START = {"k_adh": 3e6}
BOUNDS = {"k_adh": (1e6, 1e8)}


@pytest.fixture(scope="module")
def calibrated(finished_run, test_material, tmp_path_factory):
    """The machinery on the tiny cell with real runs: the finished run's τc (k_adh 1e7, seed 3)
    as the target, one search run from k_adh 3e6 with the same seed, one replica. (The search
    itself, the best of several runs, seed averaging and the uncertainty are tested on known
    responses in ``test_calibrate_search.py``.) The calibration's runs are the short stages.

    The tiny cell cannot test that k_adh is *recovered*: its τc is noise. Measured at seed 3
    (servo at 100 mm/s, full fast stages):
    τc 0.08, 1.3, 2.5, 2.3, 2.6, 4.0, 5.0 kPa at k_adh 0, 3e6, 1e7, 2e7, 4e7, 5e7, 8e7 with one
    engine thread, and 1.4 kPa at 5e7 with two (the same run up to round-off, then chaos);
    2.2, 2.2, 2.4 kPa at 1.5e7, 3.8e7, 2e8. Two earlier versions of this test asserted
    recovery and failed in CI for that reason (met at 2.6e6 for 1e7, at 5e6 for 5e7).
    Recovery is checked at quick fidelity (876 spheres, τc spread ~5 %) by a benchmark, and
    here from the bulk density, which k_adh does govern (``test_k_adh_is_recovered_from_the_bulk_density``)."""
    result, _ = finished_run
    target = CalibrationTarget(result.test.sigma_pre_kpa, {"tau_c_kpa": result.locus.tau_c_kpa}, "synthetic")
    start = test_material.with_(**START)
    out = tmp_path_factory.mktemp("calibrate")
    params = parameters_for(start, ["k_adh"], BOUNDS)
    cal = calibrate(start, small_test(stages=SHORT_STAGES), target, params, TEST_FIDELITY, out=out, max_evaluations=1,
                    replicas=1, seed=3, relative=0.10)
    return cal, out


def test_calibration_keeps_the_best_run_and_states_its_noise(calibrated):
    cal, out = calibrated
    log = pd.read_csv(out / "evaluations.csv")
    search = log[log.role == "search"]
    assert len(search) == 1 and search.seed.eq(3).all()
    best = search.loc[search.r_tau_c_kpa.abs().idxmin()]
    assert cal.parameters["k_adh"] == pytest.approx(best.k_adh)
    assert cal.converged == (abs(best.r_tau_c_kpa) <= 1.0)
    assert cal.converged or cal.message  # a miss always says why
    # the replica statistics are those of the best run and the replica
    pair = pd.concat([search.loc[[best.name]], log[log.role == "replica"]])
    assert cal.facts["replicas"]["tau_c_kpa"]["mean"] == pytest.approx(pair.tau_c_kpa.mean())
    assert cal.facts["replicas"]["tau_c_kpa"]["spread"] == pytest.approx(pair.tau_c_kpa.std(ddof=1))
    assert cal.facts["residuals_search"]["tau_c_kpa"] == pytest.approx(best.r_tau_c_kpa)


def test_calibration_writes_card_log_and_comparison(calibrated, tmp_path):
    cal, out = calibrated
    log = pd.read_csv(out / "evaluations.csv")
    assert {"k_adh", "phi_lin_deg", "phi_e_deg", "tau_c_kpa", "r_tau_c_kpa", "wall_time_s", "seed"} <= set(log.columns)
    assert (log.role == "replica").sum() == 1 and (log.seed != 3).sum() == 1
    card = Material.from_yaml(out / "calibrated.yaml")  # a valid card
    assert card.k_adh == pytest.approx(cal.parameters["k_adh"], rel=1e-5)
    prov = yaml.safe_load((out / "calibrated.yaml").read_text())["calibration"]
    assert prov["target"]["tau_c_kpa"] == pytest.approx(cal.target.values["tau_c_kpa"])
    assert prov["fidelity"] == TEST_FIDELITY.name and prov["tolerances"]["relative"] == 0.10
    assert "tau_c_kpa" in prov["residuals_search"]
    assert (out / "comparison.pdf").stat().st_size > 5000 and (out / "comparison.png").exists()
    # the card round-trips with its provenance
    again = tmp_path / "again.yaml"
    again.write_text(yaml.safe_dump(card.to_dict()))
    assert Material.from_yaml(again).calibration == card.calibration


def test_a_restarted_calibration_reuses_its_runs(calibrated, test_material):
    cal, out = calibrated
    before = pd.read_csv(out / "evaluations.csv")
    start = test_material.with_(**START)
    params = parameters_for(start, ["k_adh"], BOUNDS)
    again = calibrate(start, small_test(stages=SHORT_STAGES), cal.target, params, TEST_FIDELITY, out=out, max_evaluations=1,
                      replicas=1, seed=3, relative=0.10)
    assert again.parameters == cal.parameters
    assert len(pd.read_csv(out / "evaluations.csv")) == len(before)  # nothing recomputed


@pytest.fixture(scope="module")
def recovered(test_material, tmp_path_factory):
    """k_adh found again from the bulk density its own run gave. On the tiny cell ρb falls
    smoothly with k_adh while τc is noise (measured, short stages, seeds 3 / 4: ρb 917 / 925,
    892 / 875, 825 / 799, 731 / 730, 652 / 657 kg/m³ at k_adh 1e6, 3e6, 1e7, 3e7, 1e8): about
    130 kg/m³ per decade, so a 2 % tolerance (16 kg/m³) pins k_adh to a factor of ~1.35."""
    truth = test_material.k_adh  # 1e7 N/m^1.5
    test = small_test(stages=SHORT_STAGES)
    made = test.run(test_material, TEST_CELL, TEST_FIDELITY, out=None, seed=3)
    target = CalibrationTarget(test.sigma_pre_kpa, {"rho_b_kg_m3": made.locus.rho_b_kg_m3}, "synthetic (ρb)")
    start = test_material.with_(**START)
    out = tmp_path_factory.mktemp("recover")
    cal = calibrate(start, test, target, parameters_for(start, ["k_adh"], BOUNDS), TEST_FIDELITY, out=out,
                    max_evaluations=5, replicas=1, seed=3, relative=0.02)
    return cal, truth, out


def test_k_adh_is_recovered_from_the_bulk_density(recovered):
    cal, truth, out = recovered
    assert cal.converged, cal.message
    assert truth / 1.5 < cal.parameters["k_adh"] < truth * 1.5
    log = pd.read_csv(out / "evaluations.csv")
    search = log[log.role == "search"]
    assert 2 <= len(search) <= 5 and (search.r_rho_b_kg_m3.abs() <= 1.0).any()
    # the start (k_adh 3e6, less adhesion) packs denser than the target
    assert search.rho_b_kg_m3.iloc[0] > cal.target.values["rho_b_kg_m3"]
    uncertainty = cal.uncertainty["k_adh"]
    assert uncertainty is not None and 0.0 < uncertainty < cal.parameters["k_adh"]


@pytest.mark.parametrize("args, message", [
    (["--target", "phi_deg=40"], "unknown output"),
    (["--target", "phi_lin_deg=40", "--parameters", "k_adhesion"], "--parameters k_adhesion: unknown"),
    (["--target", "phi_lin_deg=40", "--bounds", "k_adh=5:1"], "LOW < HIGH"),
    (["--target", "nowhere.csv"], "file not found"),
    (["--target", "phi_lin_deg=40", "--max-evaluations", "0"], "--max-evaluations = 0"),
])
def test_bad_calibration_input_gets_one_line_and_exit_2(test_material, tmp_path, args, message):
    card = tmp_path / "card.yaml"
    card.write_text(yaml.safe_dump(test_material.to_dict() | {"name": "test-grains"}))
    result = CliRunner().invoke(app, ["calibrate", str(card), "--sigma-pre-kpa", "10", *args,
                                      "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert message in result.stderr
    assert "Traceback" not in result.output and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "calibrated.yaml").exists()
