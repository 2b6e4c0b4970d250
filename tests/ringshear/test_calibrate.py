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
def recovered(test_material, tmp_path_factory):
    """k_adh found again from the bulk density its own run gave: one calibration on the tiny
    cell with real runs (short stages) that every test below reads. On the tiny cell ρb falls
    smoothly with k_adh while τc is noise (measured, short stages, seeds 3 / 4: ρb 917 / 925,
    892 / 875, 825 / 799, 731 / 730, 652 / 657 kg/m³ at k_adh 1e6, 3e6, 1e7, 3e7, 1e8): about
    130 kg/m³ per decade, so a 2 % tolerance (16 kg/m³) pins k_adh to a factor of ~1.35.

    τc cannot serve here: measured at seed 3 (servo at 100 mm/s, full fast stages) it was
    0.08, 1.3, 2.5, 2.3, 2.6, 4.0, 5.0 kPa at k_adh 0, 3e6, 1e7, 2e7, 4e7, 5e7, 8e7 with one
    engine thread, and 1.4 kPa at 5e7 with two (the same run up to round-off, then chaos);
    two earlier versions of this test asserted recovery from τc and failed in CI for that
    reason. (The search itself, the best of several runs, seed averaging and the uncertainty
    are tested on known responses in ``test_calibrate_search.py``.)"""
    truth = test_material.k_adh  # 1e7 N/m^1.5
    test = small_test(stages=SHORT_STAGES)
    made = test.run(test_material, TEST_CELL, TEST_FIDELITY, out=None, seed=3)
    target = CalibrationTarget(test.sigma_pre_kpa, {"rho_b_kg_m3": made.locus.rho_b_kg_m3}, "synthetic (ρb)")
    start = test_material.with_(**START)
    out = tmp_path_factory.mktemp("recover")
    cal = calibrate(start, test, target, parameters_for(start, ["k_adh"], BOUNDS), TEST_FIDELITY, out=out,
                    run_reports=False, **SEARCH)
    return cal, truth, out


# the search's best point as the calibrated value (the line through the runs, the default, is
# tested on known responses in test_calibrate_search.py; here the best run's plumbing)
SEARCH = {"max_evaluations": 5, "replicas": 1, "seed": 3, "relative": 0.02, "final_from": "search"}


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


def test_calibration_keeps_the_best_run_and_states_its_noise(recovered):
    cal, _, out = recovered
    log = pd.read_csv(out / "evaluations.csv")
    search = log[log.role == "search"]
    assert search.seed.eq(3).all()  # common random numbers: one seed through the search
    best = search.loc[search.r_rho_b_kg_m3.abs().idxmin()]
    assert cal.parameters["k_adh"] == pytest.approx(best.k_adh)
    assert cal.converged == (abs(best.r_rho_b_kg_m3) <= 1.0)
    # the replica statistics are those of the best run and the replica
    pair = pd.concat([search.loc[[best.name]], log[log.role == "replica"]])
    assert len(pair) == 2 and pair.k_adh.nunique() == 1
    assert cal.facts["replicas"]["rho_b_kg_m3"]["mean"] == pytest.approx(pair.rho_b_kg_m3.mean())
    assert cal.facts["replicas"]["rho_b_kg_m3"]["spread"] == pytest.approx(pair.rho_b_kg_m3.std(ddof=1))
    assert cal.facts["residuals_search"]["rho_b_kg_m3"] == pytest.approx(best.r_rho_b_kg_m3)


def test_calibration_writes_card_log_and_comparison(recovered, tmp_path):
    cal, _, out = recovered
    log = pd.read_csv(out / "evaluations.csv")
    assert {"k_adh", "phi_lin_deg", "phi_e_deg", "tau_c_kpa", "rho_b_kg_m3", "r_rho_b_kg_m3", "wall_time_s",
            "seed"} <= set(log.columns)
    assert (log.role == "replica").sum() == 1 and (log.seed != 3).sum() == 1
    card = Material.from_yaml(out / "calibrated.yaml")  # a valid card
    assert card.k_adh == pytest.approx(cal.parameters["k_adh"], rel=1e-5)
    prov = yaml.safe_load((out / "calibrated.yaml").read_text())["calibration"]
    assert prov["target"]["rho_b_kg_m3"] == pytest.approx(cal.target.values["rho_b_kg_m3"])
    assert prov["fidelity"] == TEST_FIDELITY.name and prov["tolerances"]["relative"] == 0.02
    assert "rho_b_kg_m3" in prov["residuals_search"]
    assert (out / "comparison.pdf").stat().st_size > 5000 and (out / "comparison.png").exists()
    # run_reports=False: every run's tables (its flags are read from evaluation.json), no PDF
    for folder in log.folder:
        assert (out / folder / "evaluation.json").exists() and not (out / folder / "report.pdf").exists()
    # the card round-trips with its provenance
    again = tmp_path / "again.yaml"
    again.write_text(yaml.safe_dump(card.to_dict()))
    assert Material.from_yaml(again).calibration == card.calibration


def test_a_restarted_calibration_reuses_its_runs(recovered, test_material):
    cal, _, out = recovered
    before = pd.read_csv(out / "evaluations.csv")
    start = test_material.with_(**START)
    again = calibrate(start, small_test(stages=SHORT_STAGES), cal.target, parameters_for(start, ["k_adh"], BOUNDS),
                      TEST_FIDELITY, out=out, run_reports=False, **SEARCH)
    assert again.parameters == cal.parameters
    assert len(pd.read_csv(out / "evaluations.csv")) == len(before)  # nothing recomputed


@pytest.mark.parametrize("args, message", [
    (["--target", "phi_deg=40"], "unknown output"),
    (["--target", "phi_lin_deg=40", "--parameters", "k_adhesion"], "--parameters k_adhesion: unknown"),
    (["--target", "phi_lin_deg=40", "--bounds", "k_adh=5:1"], "LOW < HIGH"),
    (["--target", "nowhere.csv"], "file not found"),
    (["--target", "phi_lin_deg=40", "--max-evaluations", "0"], "--max-evaluations = 0"),
    (["--target", "phi_lin_deg=40", "--final", "middle"], "--final = 'middle': allowed line or search"),
    (["--target", "phi_lin_deg=40", "--parallel-runs", "0"], "--parallel-runs = 0: allowed 1 … 64"),
    (["--target", "phi_lin_deg=40", "--scheduler", "localhost:8786"], "allowed a Dask scheduler address"),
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
