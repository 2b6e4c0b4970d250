"""``shearlab calibrate`` end to end on the tiny cell: a k_adh recovered from a target that
shearlab made itself, outputs and provenance, and bad input refused with one line."""

from __future__ import annotations

import math

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from shearlab.calibrate import CalibrationTarget, calibrate, parameters_for
from shearlab.cli import app
from shearlab.material import Material

from .conftest import TEST_FIDELITY, small_test


@pytest.fixture(scope="module")
def recovered(finished_run, test_material, tmp_path_factory):
    """The finished run's τc (k_adh of the test card, 1e7, seed 3: τc 2.5 kPa) as the target;
    the search starts from k_adh / 3 (τc 1.3 kPa) with the same seed, bounds k_adh / 10 … × 10.
    (Measured on this cell at seed 3: τc 0.08, 1.3, 2.5, 2.3, 2.6, 4.0, 5.0 kPa at k_adh 0,
    3e6, 1e7, 2e7, 4e7, 5e7, 8e7: rising, with ±0.3 kPa of noise; another seed at 4e7: 1.9.)"""
    result, _ = finished_run
    true_k = test_material.k_adh
    target = CalibrationTarget(result.test.sigma_pre_kpa, {"tau_c_kpa": result.locus.tau_c_kpa}, "synthetic")
    start = test_material.with_(k_adh=true_k / 3.0)
    out = tmp_path_factory.mktemp("calibrate")
    params = parameters_for(start, ["k_adh"], {"k_adh": (true_k / 10.0, true_k * 10.0)})
    cal = calibrate(start, small_test(), target, params, TEST_FIDELITY, out=out, max_evaluations=6,
                    replicas=1, seed=3, relative=0.10)
    return cal, true_k, out


def test_calibration_recovers_a_known_k_adh(recovered):
    cal, true_k, _ = recovered
    assert cal.converged, cal.message
    k = cal.parameters["k_adh"]
    assert abs(cal.facts["residuals_search_seed"]["tau_c_kpa"]) <= 1.0
    # the known value lies within the calibration's own stated uncertainty (2 σ), and the
    # search found it inside a factor 3 of the factor-100 range it was given
    sigma = cal.uncertainty["k_adh"]
    assert sigma is not None and sigma > 0
    assert abs(k - true_k) <= 2.0 * sigma, (k, true_k, sigma)
    assert abs(math.log(k / true_k)) < math.log(3.0), (k, true_k)
    assert cal.facts["evaluations"] <= 6


def test_calibration_writes_card_log_and_comparison(recovered, tmp_path):
    cal, _, out = recovered
    log = pd.read_csv(out / "evaluations.csv")
    assert {"k_adh", "phi_lin_deg", "phi_e_deg", "tau_c_kpa", "r_tau_c_kpa", "wall_time_s", "seed"} <= set(log.columns)
    assert (log.role == "replica").sum() == 1 and (log.seed != 3).sum() == 1
    card = Material.from_yaml(out / "calibrated.yaml")  # a valid card
    assert card.k_adh == pytest.approx(cal.parameters["k_adh"], rel=1e-5)
    prov = yaml.safe_load((out / "calibrated.yaml").read_text())["calibration"]
    assert prov["target"]["tau_c_kpa"] == pytest.approx(cal.target.values["tau_c_kpa"])
    assert prov["fidelity"] == TEST_FIDELITY.name and prov["tolerances"]["relative"] == 0.10
    assert "tau_c_kpa" in prov["residuals_search_seed"]
    assert (out / "comparison.pdf").stat().st_size > 5000 and (out / "comparison.png").exists()
    # the card round-trips with its provenance
    again = tmp_path / "again.yaml"
    again.write_text(yaml.safe_dump(card.to_dict()))
    assert Material.from_yaml(again).calibration == card.calibration


def test_a_restarted_calibration_reuses_its_runs(recovered, test_material):
    cal, true_k, out = recovered
    before = pd.read_csv(out / "evaluations.csv")
    start = test_material.with_(k_adh=true_k / 3.0)
    params = parameters_for(start, ["k_adh"], {"k_adh": (true_k / 10.0, true_k * 10.0)})
    again = calibrate(start, small_test(), cal.target, params, TEST_FIDELITY, out=out, max_evaluations=6,
                      replicas=1, seed=3, relative=0.10)
    assert again.parameters == cal.parameters
    assert len(pd.read_csv(out / "evaluations.csv")) == len(before)  # nothing recomputed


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
