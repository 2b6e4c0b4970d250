"""Protocol: stage plans, a full small locus, checkpoints and resume, outputs, bad input."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from shearlab.cli import app
from shearlab.errors import InputError
from shearlab.material import Material
from shearlab.protocol import YieldLocusTest, load_protocol
from shearlab.run import CHECKPOINT

from .conftest import (
    FAST_STAGES,
    ROOT,
    TEST_CELL,
    TEST_FIDELITY,
    checkpoint_through_consolidation,
    checkpoint_through_preshear,
    small_test,
)


def test_astm_plan_represhears_before_every_point():
    test = YieldLocusTest(sigma_pre_kpa=38.7)
    labels = [label for label, _ in test.plan()]
    assert labels[:3] == ["fill", "consolidate", "preshear-0"]
    assert test.shear_stresses_kpa == pytest.approx((9.675, 15.48, 21.285, 27.09, 30.96))
    assert labels.count("shear-1") == 1 and labels.index("preshear-1") > labels.index("shear-1")
    assert sum(lbl.startswith("preshear") for lbl in labels) == 5  # one before every point
    saved = YieldLocusTest(sigma_pre_kpa=38.7, mode="saved-preshear")
    assert sum(lbl.startswith("preshear") for lbl, _ in saved.plan()) == 1


def test_shipped_protocols_load(test_material):

    ore = Material.from_yaml(ROOT / "materials" / "copper-ore-8mc.yaml")
    for name in ("astm-d6773.yaml", "saved-preshear.yaml", "saved-preshear-40mm.yaml", "demo.yaml"):
        test = load_protocol(ROOT / "protocols" / name, ore)
        assert test.sigma_pre_kpa == 38.7  # from the card's reference section
        assert all(0 < s < 38.7 for s in test.shear_stresses_kpa)
    fixed = load_protocol(ROOT / "protocols" / "saved-preshear-40mm.yaml", ore).stage("preshear", sigma_kpa=38.7)
    assert fixed.min_displacement_mm == fixed.max_displacement_mm == 40.0  # a fixed preshear length


def test_small_locus_stages_and_outputs(finished_run, test_material):
    result, out = finished_run
    kinds = [s.kind for s in result.stages]
    assert kinds == ["fill", "consolidate", "preshear", "unload", "shear", "unload", "shear", "unload", "shear"]
    points = result.shear_points
    assert (points.kind == "shear").sum() == 3 and (points.kind == "preshear").sum() == 1
    # the sheared points sit at their normal stresses, below the preshear point
    assert np.all(points.tau_kpa > 0)
    assert points[points.kind == "shear"].sigma_kpa.to_numpy() == pytest.approx([3.0, 5.0, 7.0], rel=0.1)
    assert result.locus is not None and result.locus.sigma_1_kpa > result.locus.sigma_pre_kpa
    for name in ("run.json", "records.csv", "points.csv", "flow_properties.csv", "report.pdf", CHECKPOINT):
        assert (out / name).exists(), name
    facts = json.loads((out / "run.json").read_text())
    assert facts["particles"] == TEST_CELL.particle_count(result.material)
    assert facts["mode"].startswith("every shear point sheared from one saved")
    assert facts["steps"] > 0 and all(s["wall_time_s"] > 0 for s in facts["stages"])
    # the engine source it ran on: this checkout's commit (with or without local changes)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert facts["versions"]["source"].split(" ")[0] == head
    # and the processor and compile target (two hosts' runs of one source differ by round-off)
    from shearlab.run import compile_target, numpy_simd, processor_model
    assert facts["versions"]["processor"] == processor_model()
    assert facts["versions"]["compiled for"] == compile_target()
    assert facts["versions"]["numpy simd"] == numpy_simd()
    # the card as run, in card units (calibrate runs changed copies of a card)
    assert facts["card_values"] == json.loads(json.dumps(test_material.to_dict()))
    assert Material.from_dict(facts["card_values"]).k_adh == test_material.k_adh
    assert (out / "snapshots" / "shear-3.vtk").exists()
    records = pd.read_csv(out / "records.csv")
    assert {"time_s", "sigma_kpa", "tau_kpa", "lid_height_mm", "rho_b_kg_m3",
            "shear_displacement_mm", "stage"} <= set(records.columns)
    # how each shear point was found, in points.csv and, for plateaus, in the report's facts
    written = pd.read_csv(out / "points.csv").fillna("")
    shear = [s for s in result.stages if s.kind == "shear"]
    assert written[written.kind == "shear"].failure.tolist() == [s.failure for s in shear]
    assert set(written.failure) <= {"", "peak", "plateau", "none"} and all(s.failure for s in shear)
    on_plateau = [s.label for s in shear if s.failure == "plateau"]
    assert ("shear points on a plateau" in result.report_facts()) == bool(on_plateau)


def test_killed_and_resumed_run_repeats_the_uninterrupted_one(test_material, finished_run, tmp_path):
    """Killed inside the preshear (as a kill would, after a checkpoint in that stage), resumed
    from the checkpoint: the stage continues from its last chunk and gives the same points.
    (The run starts from the finished run's checkpoint at the end of its consolidation.)"""
    from shearlab.run import run_test

    reference, reference_out = finished_run
    test = small_test()
    out = checkpoint_through_consolidation(reference_out, tmp_path / "interrupted")
    seen = []

    def killed_in_preshear(label, fraction, status):
        if label == "preshear-0":
            seen.append(fraction)
            if len(seen) == 2:
                raise KeyboardInterrupt("killed")

    with pytest.raises(KeyboardInterrupt):
        run_test(test, test_material, cell=TEST_CELL, fidelity=TEST_FIDELITY, out=out, seed=3,
                 resume=True, progress=killed_in_preshear, checkpoint_every_s=0.0, report=False)
    with open(out / CHECKPOINT, "rb") as handle:
        state = pickle.load(handle)
    assert [r.label for r in state["results"]] == ["fill", "consolidate"]
    assert state["partial"]["label"] == "preshear-0" and len(state["partial"]["frames"]) == 1
    resumed = run_test(test, test_material, cell=TEST_CELL, fidelity=TEST_FIDELITY, out=out, seed=3,
                       resume=True, report=False)
    pd.testing.assert_frame_equal(resumed.shear_points.reset_index(drop=True),
                                  reference.shear_points.reset_index(drop=True))
    preshear = [s for s in resumed.stages if s.label == "preshear-0"][0]
    reference_preshear = [s for s in reference.stages if s.label == "preshear-0"][0]
    pd.testing.assert_frame_equal(preshear.records, reference_preshear.records)
    assert preshear.steps == reference_preshear.steps


def test_a_point_killed_inside_its_shear_resumes_from_its_checkpoint(test_material, finished_run, tmp_path):
    """The points of a saved-preshear run on one process show their progress and are
    checkpointed inside their stages: killed in the second point's shear, the checkpoint holds
    the first point, the second's finished unload and its shear's loop; resumed, the run gives
    the uninterrupted one's points (a kill used to lose the whole running point). (The run
    starts from the finished run's saved preshear.)"""
    from shearlab.run import run_test

    reference, reference_out = finished_run
    out = checkpoint_through_preshear(reference_out, tmp_path / "killed-in-a-point")
    seen = []

    def killed_in_shear_2(label, fraction, status):
        seen.append(label)
        if seen.count("shear-2") == 2:
            raise KeyboardInterrupt("killed")

    with pytest.raises(KeyboardInterrupt):
        run_test(small_test(), test_material, cell=TEST_CELL, fidelity=TEST_FIDELITY, out=out, seed=3,
                 resume=True, progress=killed_in_shear_2, checkpoint_every_s=0.0, report=False)
    assert {"unload-1", "shear-1", "unload-2"} <= set(seen)  # progress from inside the points
    with open(out / CHECKPOINT, "rb") as handle:
        state = pickle.load(handle)
    assert [r.label for r in state["results"]][-2:] == ["unload-1", "shear-1"]
    held = state["point_partial"]
    assert held["key"] == "2" and [r.label for r in held["results"]] == ["unload-2"]
    assert held["loop"]["label"] == "shear-2"
    resumed = run_test(small_test(), test_material, cell=TEST_CELL, fidelity=TEST_FIDELITY, out=out, seed=3,
                       resume=True, report=False)
    pd.testing.assert_frame_equal(resumed.shear_points.reset_index(drop=True),
                                  reference.shear_points.reset_index(drop=True))
    shear_2 = [s for s in resumed.stages if s.label == "shear-2"][0]
    assert shear_2.steps == [s for s in reference.stages if s.label == "shear-2"][0].steps


def test_resume_of_another_test_is_refused(test_material, finished_run):
    _, out = finished_run
    other = YieldLocusTest(sigma_pre_kpa=10.0, sigma_sh_fractions=(0.3, 0.6, 0.8), mode="saved-preshear",
                           stage_options=FAST_STAGES)
    with pytest.raises(InputError, match="checkpoint of another test"):
        other.run(test_material, TEST_CELL, TEST_FIDELITY, out=out, seed=3, resume=True)


@pytest.mark.parametrize(
    "text, message",
    [("sigma_pre_kpa: -5\n", "sigma_pre_kpa"),
     ("sigma_pre_kpa: 10\nmode: fastest\n", "mode"),
     ("sigma_pre_kpa: 10\nsigma_sh_kpa: [2, 4, 12]\n", "shear normal stress 12"),
     ("sigma_pre_kpa: 10\nstages: {preshear: {window: 2}}\n", "stages.preshear.window"),
     ("sigma_pre_kpa: 10\nstages: {polish: {}}\n", "stages.polish"),
     ("sigma_pre_kpa: 10\nspeed: 3\n", "speed: unknown key"),
     ("sigma_pre_kpa: [10\n", "YAML syntax error")],
)
def test_bad_protocols_give_one_line(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_protocol(path)
    result = CliRunner().invoke(app, ["run", str(ROOT / "materials" / "copper-ore-8mc.yaml"),
                                      "--protocol", str(path), "--out", str(tmp_path / "never")])
    assert result.exit_code == 2
    assert len(result.stderr.strip().splitlines()) == 1 and message.split()[0] in result.stderr
    assert not (tmp_path / "never").exists()


def test_bad_card_and_fidelity_on_the_command_line(tmp_path):
    runner = CliRunner()
    card = tmp_path / "card.yaml"
    text = (ROOT / "materials" / "copper-ore-8mc.yaml").read_text()
    card.write_text(text.replace("density_kg_m3: 2481.3", "density_kg_m3: -3"))
    result = runner.invoke(app, ["run", str(card), "--out", str(tmp_path / "never")])
    assert result.exit_code == 2 and "density_kg_m3" in result.stderr
    result = runner.invoke(app, ["run", str(ROOT / "materials" / "copper-ore-8mc.yaml"),
                                 "--fidelity", "ultra", "--out", str(tmp_path / "never")])
    assert result.exit_code == 2 and "fidelity" in result.stderr
    result = runner.invoke(app, ["run", str(ROOT / "materials" / "copper-ore-8mc.yaml"),
                                 "--threads", "0", "--out", str(tmp_path / "never")])
    assert result.exit_code == 2 and "--threads = 0: allowed 1" in result.stderr
    assert not (tmp_path / "never").exists()


def test_more_threads_than_numba_allows_are_refused_not_capped(tmp_path, monkeypatch):
    """A resumed scene would silently run on NUMBA_NUM_THREADS threads; the command line
    says so instead."""
    import numba

    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 1)
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    for command in (["run", str(ROOT / "materials" / "copper-ore-8mc.yaml")],
                    ["chute", str(ROOT / "materials" / "copper-ore-8mc.yaml")]):
        result = CliRunner().invoke(app, [*command, "--threads", "2", "--out", str(tmp_path / "never")])
        assert result.exit_code == 2, result.output
        assert "--threads = 2: allowed 1 … 1 (NUMBA_NUM_THREADS=1 in the environment)" in result.output
    assert not (tmp_path / "never").exists()


@pytest.fixture(scope="module")
def single_thread_runs(test_material, finished_run, tmp_path_factory):
    """The small locus (single-threaded engines, ``TEST_FIDELITY``): the finished serial run,
    and its points again on 2 processes from the serial run's saved preshear."""
    serial, serial_out = finished_run
    out = tmp_path_factory.mktemp("single-thread")
    parallel = small_test().run(test_material, TEST_CELL, TEST_FIDELITY, seed=3, jobs=2, resume=True,
                                out=checkpoint_through_preshear(serial_out, out / "parallel"), report=False)
    return TEST_FIDELITY, serial, parallel, serial_out


def test_parallel_shear_points_equal_the_serial_ones(single_thread_runs):
    """saved-preshear with --jobs 2: the points run in two processes and give exactly the
    points of the serial run (single-threaded engines, the same saved state)."""
    _, serial, parallel, _ = single_thread_runs
    pd.testing.assert_frame_equal(serial.shear_points.reset_index(drop=True),
                                  parallel.shear_points.reset_index(drop=True))
    assert parallel.facts["jobs"] == 2


def test_shear_points_on_a_dask_cluster_equal_the_serial_ones(test_material, single_thread_runs, tmp_path):
    """--scheduler: the points go to a Dask cluster (a LocalCluster here) and come back equal."""
    distributed = pytest.importorskip("distributed")
    fidelity, serial, _, serial_out = single_thread_runs
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        result = small_test().run(test_material, TEST_CELL, fidelity, seed=3, resume=True,
                                  out=checkpoint_through_preshear(serial_out, tmp_path / "dask"),
                                  scheduler=cluster.scheduler_address, report=False)
    pd.testing.assert_frame_equal(serial.shear_points.reset_index(drop=True),
                                  result.shear_points.reset_index(drop=True))


def test_a_failed_point_costs_no_finished_point(test_material, finished_run, tmp_path, monkeypatch):
    """One shear point fails: the others are checkpointed, the run stops naming the failed
    point, and the restart computes only that point and gives the uninterrupted run's points."""
    from shearlab import run as run_module
    from shearlab.errors import SimulationError
    from shearlab.tasks import TaskFailure

    reference, reference_out = finished_run
    original = run_module._run_point_here  # the points of a one-process run
    calls = []
    failed = []

    def flaky(state, key, group, *args):
        calls.append(group[0][0])
        if group[0][0] == "unload-2" and not failed:
            failed.append(True)
            raise SimulationError("the engine stopped")
        return original(state, key, group, *args)

    monkeypatch.setattr(run_module, "_run_point_here", flaky)
    out = checkpoint_through_preshear(reference_out, tmp_path / "flaky")
    with pytest.raises(TaskFailure, match="the engine stopped"):
        small_test().run(test_material, TEST_CELL, TEST_FIDELITY, out=out, seed=3, resume=True, report=False)
    with open(out / CHECKPOINT, "rb") as handle:
        state = pickle.load(handle)
    assert {"shear-1", "shear-3"} <= {r.label for r in state["results"]}
    assert "shear-2" not in {r.label for r in state["results"]}
    calls.clear()
    resumed = small_test().run(test_material, TEST_CELL, TEST_FIDELITY, out=out, seed=3, resume=True,
                               report=False)
    assert calls == ["unload-2"]
    assert (out / "evaluation.json").exists() and not (out / "report.pdf").exists()  # report=False: tables only
    pd.testing.assert_frame_equal(resumed.shear_points.reset_index(drop=True),
                                  reference.shear_points.reset_index(drop=True))


def test_task_runner_delivers_finished_tasks_before_the_failure():
    from shearlab.tasks import TaskFailure, run_tasks

    seen = []
    with pytest.raises(TaskFailure, match="b: SimulationError"):
        for key, value in run_tasks(_fails_on_b, {"a": 1, "b": 2, "c": 3}):
            seen.append((key, value))
    assert seen == [("a", 2), ("c", 6)]


_SLEEPING_TASKS = """
import os, signal, sys, time
from pathlib import Path
from shearlab.tasks import run_tasks

# Ctrl-C as a terminal gives it: a process started in the background of a script (`cmd &`,
# as CI may launch the suite) inherits SIGINT ignored, and Python then installs no handler
signal.signal(signal.SIGINT, signal.default_int_handler)

def sleep_long(path):
    Path(path).write_text(str(os.getpid()))
    time.sleep(300)

if __name__ == "__main__":
    folder = Path(sys.argv[1])
    for _ in run_tasks(sleep_long, {k: str(folder / f"{k}.pid") for k in range(2)}, jobs=2):
        pass
"""


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT])
def test_stopping_the_caller_ends_its_task_processes(tmp_path, stop):
    """SIGTERM (a batch system's stop, ``kill``) or Ctrl-C sent to the process running a pool
    of tasks ends the pool's processes too; before, SIGTERM left them running unsupervised."""
    script = tmp_path / "tasks.py"
    script.write_text(_SLEEPING_TASKS)
    # faulthandler: should the caller hang, SIGABRT makes it print every thread's stack, so the
    # failure names where (it showed the caller waiting for its tasks, SIGINT ignored: the suite
    # had been launched in the background, 2026-12-24)
    stderr = tmp_path / "caller.err"
    with stderr.open("w") as caller_stderr:  # the child holds its own copy of the descriptor
        caller = subprocess.Popen([sys.executable, str(script), str(tmp_path)], start_new_session=True,
                                  env={**os.environ, "PYTHONFAULTHANDLER": "1"}, stderr=caller_stderr)
    pids = []
    try:
        deadline = time.monotonic() + 120
        while len(pids) < 2 and time.monotonic() < deadline and caller.poll() is None:
            time.sleep(0.2)
            pids = [int(p.read_text()) for p in tmp_path.glob("*.pid") if p.read_text()]
        assert len(pids) == 2, "the two tasks never started"
        caller.send_signal(stop)  # to the caller only, not to its process group
        try:
            code = caller.wait(timeout=60)
        except subprocess.TimeoutExpired:
            caller.send_signal(signal.SIGABRT)
            caller.wait(timeout=10)
            pytest.fail(f"the caller did not end within 60 s of {stop.name}; its threads:\n{stderr.read_text()}")
        assert code != 0
        alive = pids
        for _ in range(100):
            alive = [pid for pid in pids if _running(pid)]
            if not alive:
                break
            time.sleep(0.1)
        assert not alive, f"task processes {alive} outlived their caller"
    finally:
        caller.kill()
        for pid in pids:
            if _running(pid):
                os.kill(pid, signal.SIGKILL)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/status")
    return not (status.exists() and "\tZ" in status.read_text().split("State:")[1][:4])


def test_bad_scheduler_address_is_one_line(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["run", str(ROOT / "materials" / "copper-ore-8mc.yaml"), "--scheduler",
                                 "localhost:8786", "--out", str(tmp_path / "never")])
    assert result.exit_code == 2 and "--scheduler" in result.stderr and "tcp://" in result.stderr
    assert not (tmp_path / "never").exists()


def _fails_on_b(value):
    from shearlab.errors import SimulationError

    if value == 2:
        raise SimulationError("no")
    return 2 * value


def test_checkpoints_from_before_the_identity_lost_the_fidelity_path_still_resume(test_material):
    """Identities written with the fidelity's file path and replica count (earlier versions)
    match today's identity of the same run; a different seed does not."""
    from shearlab.run import _identity, _same_identity

    test = small_test()
    now = _identity(test, test_material, TEST_CELL, TEST_FIDELITY, 3)
    old = json.loads(now)
    old[3] = {**old[3], "source": "/elsewhere/fidelity-test.yaml", "replicas": 2}
    assert _same_identity(json.dumps(old), now)
    assert not _same_identity(_identity(test, test_material, TEST_CELL, TEST_FIDELITY, 4), now)
    assert not _same_identity(None, now) and not _same_identity("not json", now)


def test_a_run_may_resume_on_another_thread_count(test_material):
    """Threads change a run only by round-off: a run killed on two threads resumes on one
    (beside other runs) and the other way round."""
    from dataclasses import replace

    from shearlab.run import _identity, _same_identity

    test = small_test()
    one = _identity(test, test_material, TEST_FIDELITY.cell, replace(TEST_FIDELITY, threads=1), 3)
    two = _identity(test, test_material, TEST_FIDELITY.cell, replace(TEST_FIDELITY, threads=2), 3)
    assert _same_identity(two, one)
    other_seed = _identity(test, test_material, TEST_FIDELITY.cell, TEST_FIDELITY, 4)
    assert not _same_identity(other_seed, one)


def test_a_preshear_that_never_becomes_steady_stops_at_its_maximum_displacement(finished_run):
    """Four windows of 0.25 mm for a maximum of 1 mm, not five: a window of whole time steps
    falls a hair short of 0.25 mm, and the sum of four must still count as 1 mm."""
    import dataclasses
    import pickle

    from shearlab.protocol import Preshear
    from shearlab.run import CHECKPOINT

    _, out = finished_run
    with open(out / CHECKPOINT, "rb") as handle:
        model = pickle.loads(pickle.load(handle)["saved_preshear"])
    never = dataclasses.replace(TEST_FIDELITY, steady_tolerance=1e-12)   # no τ is ever steady
    base = model.scene.wall_index("base")
    angle0 = float(model.scene.wall_angle[base])
    result = Preshear(sigma_kpa=10.0, window_mm=0.25, windows=2, min_displacement_mm=0.5,
                      max_displacement_mm=1.0).run(model, never)
    moved_mm = (float(model.scene.wall_angle[base]) - angle0) * TEST_CELL.shear_radius_m * 1e3
    assert not result.reached and "no steady state within 1.0 mm" in result.note
    assert moved_mm == pytest.approx(1.0, abs=0.01)


def test_source_revision_outside_a_checkout_is_unknown(tmp_path):
    from shearlab.run import source_revision

    assert source_revision(tmp_path) == "unknown"
    here = source_revision()
    assert here == "unknown" or len(here.split(" ")[0]) == 40


def test_a_run_names_its_processor_and_compile_target(tmp_path, monkeypatch):
    """The processor's model comes from /proc/cpuinfo's first "model name" line; the compile
    target is Numba's processor name with the result-changing extensions it may use, the
    host's by default and NUMBA_CPU_NAME / NUMBA_CPU_FEATURES when set."""
    import numba
    from llvmlite import binding

    from shearlab.run import compile_target, processor_model

    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nvendor_id\t: X\nmodel name\t: Example CPU 9000 @ 3.0GHz\n"
                       "processor\t: 1\nmodel name\t: Example CPU 9000 @ 3.0GHz\n")
    assert processor_model(cpuinfo) == "Example CPU 9000 @ 3.0GHz"
    assert processor_model(tmp_path / "absent") != ""  # platform's answer, or 'unknown'

    monkeypatch.setattr(numba.config, "CPU_NAME", None)
    monkeypatch.setattr(numba.config, "CPU_FEATURES", None)
    host = compile_target()
    assert host.startswith(binding.get_host_cpu_name() + " (")
    has_fma = binding.get_host_cpu_features().get("fma", False)
    assert ("fma" in host.split("(")[1]) == bool(has_fma)
    monkeypatch.setattr(numba.config, "CPU_NAME", "haswell")
    monkeypatch.setattr(numba.config, "CPU_FEATURES", "+avx2,+fma,-avx512f,+sse4.2")
    assert compile_target() == "haswell (avx2, fma)"
    monkeypatch.setattr(numba.config, "CPU_FEATURES", "-fma")
    assert compile_target() == "haswell (no avx512f, avx2, fma)"
    monkeypatch.setattr(numba.config, "CPU_FEATURES", "")
    assert compile_target() == "haswell (the extensions of haswell)"

    # numpy's dispatch levels, limited the way NPY_DISABLE_CPU_FEATURES limits them
    import numpy._core._multiarray_umath as umath
    from shearlab.run import numpy_simd

    monkeypatch.setattr(umath, "__cpu_dispatch__", ["X86_V3", "X86_V4"])
    monkeypatch.setattr(umath, "__cpu_features__", {"X86_V3": True, "X86_V4": False})
    assert numpy_simd() == "X86_V3"
    monkeypatch.setattr(umath, "__cpu_features__", {"X86_V3": False, "X86_V4": False})
    assert numpy_simd() == "baseline"


def test_inertial_number_of_a_ten_diameter_shear_band():
    """I = (v/10d) d / sqrt(σ/ρp) = v / (10 sqrt(σ/ρp)): independent of d. The quick cell's
    20 mm/s at 38.7 kPa on ore of 2481 kg/m³ is I ≈ 5e-4, quasi-static."""
    from shearlab.run import inertial_number

    for d in (1e-3, 6.35e-3):
        assert inertial_number(0.02, 38.7e3, d, 2481.3) == pytest.approx(0.02 / (10 * (38.7e3 / 2481.3) ** 0.5), rel=1e-12)
    assert 4e-4 < inertial_number(0.02, 38.7e3, 6.35e-3, 2481.3) < 6e-4
