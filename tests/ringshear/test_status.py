"""``shearlab status``: finished and unfinished runs read from their folders (the checkpoints
are the real ones of the session's small run, not made up)."""

from __future__ import annotations

import json
import os
import pickle
import shutil

import pandas as pd
from typer.testing import CliRunner

from shearlab.cli import app
from shearlab.run import CHECKPOINT
from shearlab.status import run_status, status_lines

from .conftest import checkpoint_through_consolidation


def test_status_tells_finished_from_unfinished_runs(finished_run, tmp_path, monkeypatch):
    result, run_dir = finished_run
    study = tmp_path / "study"
    shutil.copytree(run_dir, study / "quick" / "seed-1")
    between = checkpoint_through_consolidation(run_dir, study / "quick" / "seed-2")
    inside = checkpoint_through_consolidation(run_dir, study / "quick" / "seed-3")
    with open(inside / CHECKPOINT, "rb") as handle:
        state = pickle.load(handle)
    preshear = pd.read_csv(run_dir / "records" / "preshear-0.csv")  # as the stage's loop holds it
    half = preshear.iloc[: len(preshear) // 2]
    start = float(preshear.shear_displacement_mm.iloc[0])
    state["partial"] = {"label": "preshear-0", "wall_time_s": 42.0, "steps": 1000, "frames": [half], "start": start}
    with open(inside / CHECKPOINT, "wb") as handle:
        pickle.dump(state, handle)
    broken = study / "quick" / "seed-4"
    broken.mkdir()
    (broken / CHECKPOINT).write_bytes(b"not a pickle")
    saved = (inside / CHECKPOINT).stat().st_mtime
    for folder in (between, inside, broken):
        os.utime(folder / CHECKPOINT, (saved, saved))

    table = run_status(study, now=saved + 600.0)
    assert [p.rsplit("/", 1)[1] for p in table.folder] == ["seed-1", "seed-2", "seed-3", "seed-4"]
    assert list(table.state) == ["finished", "unfinished", "unfinished", "unreadable"]
    plan = len(result.test.plan())
    first, second, third, fourth = table.itertuples()
    facts = json.loads((run_dir / "run.json").read_text())
    assert first.wall_time_s == facts["wall_time_s"] and first.stages_done == first.stages == len(facts["stages"])
    assert (second.stages_done, second.stages, second.stage) == (2, plan, "next: preshear-0")
    assert (third.stage, third.stage_wall_s) == ("preshear-0", 42.0)
    assert second.wall_time_s == state["elapsed_s"] > 0.0
    assert second.saved_s_ago == third.saved_s_ago == fourth.saved_s_ago == 600.0
    assert "UnpicklingError" in fourth.note

    lines = status_lines(table)
    assert lines[0].endswith(f"seed-1: finished, {facts['wall_time_s']:.0f} s")
    assert f"stages 2 of {plan} done, next: preshear-0," in lines[1] and lines[1].endswith("checkpoint saved 10 min ago")
    moved = half.shear_displacement_mm.iloc[-1] - start
    limit = result.test.stage_options["preshear"]["max_displacement_mm"]
    assert moved > 0.1 and third.note == f"sheared {moved:.1f} mm of at most {limit:g}"
    assert f"stages 2 of {plan} done, in preshear-0, 42 s into it, {third.note}," in lines[2]
    assert second.note == ""  # between stages: nothing sheared to tell
    assert lines[-1] == "1 finished, 2 unfinished, 1 unreadable of 4 runs"
    # no study of the test fidelity: the run time so far stands alone
    assert second.fidelity == "test" and pd.isna(second.study_run_s) and "run took" not in lines[1]

    # a committed study of this card with the rung: its run time beside the one so far
    import shearlab.study

    studies = tmp_path / "repo" / "reports" / "study"
    (studies / "grains").mkdir(parents=True)
    (studies / "grains" / "error_estimates.json").write_text(json.dumps({
        "material": "test-grains", "finest": "fine", "test": {"name": "a locus", "sigma_pre_kpa": 10.0}, "rungs": {
            "test": {"replicas": 3, "wall_time_s": 5400.0, "phi_e_deg_error": 1.0},
            "fine": {"replicas": 2, "wall_time_s": 20000.0}}}))
    monkeypatch.setattr(shearlab.study, "STUDY_DIR", studies)
    table = run_status(study, now=saved + 600.0)
    second = list(table.itertuples())[1]
    assert second.study_run_s == 5400.0 and second.study == "reports/study/grains/error_estimates.json"
    lines = status_lines(table)
    assert lines[1].endswith(f"{second.wall_time_s:.0f} s of run time so far (a test run of a locus at σpre 10 kPa took 1.5 h in "
                             "reports/study/grains/error_estimates.json); checkpoint saved 10 min ago")
    assert "run took" not in lines[0] and "run took" not in lines[3]   # finished and unreadable runs


def test_status_command_prints_the_runs_and_refuses_a_missing_folder(finished_run, tmp_path):
    _, run_dir = finished_run
    shutil.copytree(run_dir, tmp_path / "run")
    runner = CliRunner()
    out = runner.invoke(app, ["status", str(tmp_path), "--csv", str(tmp_path / "status.csv")])
    assert out.exit_code == 0, out.output
    assert out.output.splitlines()[-1] == "1 finished, 0 unfinished of 1 run"
    assert (tmp_path / "status.csv").read_text().startswith("folder,state,")
    missing = runner.invoke(app, ["status", str(tmp_path / "nowhere")])
    assert missing.exit_code == 2 and "nowhere: not a folder" in missing.output
    assert "Traceback" not in missing.output and len(missing.output.strip().splitlines()) == 1
