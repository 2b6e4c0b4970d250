"""FlowFunctionTest: protocol files, loci as independent runs, joint evaluation, resume."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from shearlab.cli import app
from shearlab.errors import InputError
from shearlab.protocol import FlowFunctionTest, YieldLocusTest, load_protocol

from .conftest import ROOT, SHORT_STAGES, TEST_CARD, TEST_CELL, TEST_FIDELITY


def test_shipped_flow_function_protocol_loads():
    test = load_protocol(ROOT / "protocols" / "flow-function.yaml")
    assert isinstance(test, FlowFunctionTest)
    assert [locus.sigma_pre_kpa for locus in test.loci] == [10.0, 20.0, 38.7, 54.8]
    # every locus has its shear points at the protocol's fractions of its own sigma_pre
    assert test.loci[2].shear_stresses_kpa[0] == pytest.approx(0.25 * 38.7)
    assert all(locus.mode == "saved-preshear" for locus in test.loci)


@pytest.mark.parametrize("text, message", [
    ("test: flow_function\nsigma_pre_kpa: 10\n", "allowed a list"),
    ("test: flow_function\nsigma_pre_kpa: [10]\n", "at least two"),
    ("test: flow_function\nsigma_pre_kpa: [10, 10]\n", "appears twice"),
    ("test: flow_function\nsigma_pre_kpa: [10, -3]\n", "sigma_pre_kpa = -3"),
    ("test: flow_function\nsigma_pre_kpa: [10, 20]\nsigma_sh_kpa: [1, 2, 3]\n", "sigma_sh_fractions"),
    ("test: flow_curve\n", "flow_function"),
])
def test_bad_flow_function_protocols_give_one_line(tmp_path, text, message):
    path = tmp_path / "ff.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_protocol(path)


@pytest.mark.slow
def test_two_loci_give_a_flow_function_and_resume_reads_the_finished_ones(tmp_path, monkeypatch):
    card = tmp_path / "test-grains.yaml"
    card.write_text(yaml.safe_dump(TEST_CARD))
    protocol = tmp_path / "ff.yaml"
    protocol.write_text(yaml.safe_dump({"name": "small flow function", "test": "flow_function",
                                        "mode": "saved-preshear", "sigma_pre_kpa": [5.0, 10.0],
                                        "sigma_sh_fractions": [0.3, 0.5, 0.7], "stages": SHORT_STAGES}))
    fidelity = tmp_path / "fid.yaml"
    # the study test's narrower, shallower annulus: machinery, not flow properties
    cell = {"preset": "quick", "inner_radius_mm": 1e3 * TEST_CELL.inner_radius_m, "outer_radius_mm": 40.0,
            "fill_height_mm": 10.0, "bar_count": TEST_CELL.bar_count, "name": "test"}
    fidelity.write_text(yaml.safe_dump({"name": "test", "cell": cell, "shear_velocity_mm_s": TEST_FIDELITY.shear_velocity_mm_s,
                                        "servo_speed_mm_s": TEST_FIDELITY.servo_speed_mm_s,
                                        "sample_displacement_mm": TEST_FIDELITY.sample_displacement_mm,
                                        "steady_tolerance": TEST_FIDELITY.steady_tolerance}))
    out = tmp_path / "ff"
    args = ["run", str(card), "--protocol", str(protocol), "--fidelity", str(fidelity), "--out", str(out),
            "--jobs", "2"]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    assert "sigma_pre 5 kPa: phi_e" in first.output and "sigma_pre 10 kPa: phi_e" in first.output
    # before the run, its fidelity's measured error (none for this one)
    assert first.output.splitlines()[1] == "error estimate: none measured yet for this fidelity (shearlab study has not been run)"
    facts = json.loads((out / "run.json").read_text())
    assert [l["sigma_pre_kpa"] for l in facts["loci"]] == [5.0, 10.0] and all(l["evaluated"] for l in facts["loci"])
    points = pd.read_csv(out / "points.csv")
    assert set(points.locus) == {"sigma_pre 5 kPa", "sigma_pre 10 kPa"}
    flow = pd.read_csv(out / "flow_properties.csv")
    assert len(flow) >= 2 and (out / "report.pdf").stat().st_size > 10_000
    # sigma_1 grows with sigma_pre (each locus's Mohr circle through its own preshear point)
    sigma_1 = flow.set_index("locus").sigma_1_kpa
    assert sigma_1["sigma_pre 10 kPa"] > sigma_1["sigma_pre 5 kPa"]
    # a second run without --resume refuses to overwrite; with --resume it reads both loci
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 2 and "--resume" in again.stderr
    stamps = {p: p.stat().st_mtime for p in out.glob("locus-*/checkpoint.pkl")}
    resumed = CliRunner().invoke(app, args + ["--resume"])
    assert resumed.exit_code == 0, resumed.output
    assert {p: p.stat().st_mtime for p in stamps} == stamps   # nothing was recomputed
    # a resumed run's wall time continues the first one's (it is not restarted from zero;
    # the last checkpoint is written a moment before the first run ends)
    later = json.loads((out / "run.json").read_text())["loci"]
    assert all(b["wall_time_s"] == pytest.approx(a["wall_time_s"], abs=2.0) for a, b in zip(facts["loci"], later))

    # a third locus that fails: the two finished ones are still reported as the flow
    # function, the failed one is named, and the run stops with exit status 3
    from shearlab import run as run_module
    from shearlab.errors import SimulationError

    original = run_module._locus_task

    def failing_at_20(payload):
        if payload[0].sigma_pre_kpa == 20.0:
            raise SimulationError("overlap of 10.0 % of a particle radius")
        return original(payload)

    monkeypatch.setattr(run_module, "_locus_task", failing_at_20)
    three = yaml.safe_load(protocol.read_text())
    three["sigma_pre_kpa"] = [5.0, 10.0, 20.0]
    protocol.write_text(yaml.safe_dump(three))
    (out / "flow_properties.csv").unlink()
    partial = CliRunner().invoke(app, args[:-2] + ["--jobs", "1", "--resume"])
    assert partial.exit_code == 3
    assert "locus 20 kPa: SimulationError: overlap" in partial.stderr
    facts = json.loads((out / "run.json").read_text())
    assert [l["sigma_pre_kpa"] for l in facts["loci"]] == [5.0, 10.0]
    assert [l["sigma_pre_kpa"] for l in facts["failed_loci"]] == [20.0]
    assert "overlap" in facts["failed_loci"][0]["error"]
    assert set(pd.read_csv(out / "flow_properties.csv").locus) == {"sigma_pre 5 kPa", "sigma_pre 10 kPa"}
    assert {p: p.stat().st_mtime for p in stamps} == stamps   # the finished loci were read, not rerun


def test_flow_function_api_refuses_one_locus():
    locus = YieldLocusTest(sigma_pre_kpa=10.0, mode="saved-preshear")
    with pytest.raises(InputError, match="at least two"):
        FlowFunctionTest((locus,))
