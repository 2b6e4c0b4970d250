"""A tiny ring shear cell and a coarse, soft test material: a full yield locus in seconds.

The numbers it gives are not a material's flow properties; the tests check the machinery
(stages, measurements, checkpoints, outputs), and the physics is checked elsewhere.
"""

from __future__ import annotations

import fcntl
import os
import pickle
import shutil
from pathlib import Path
from typing import Callable

import pytest
import yaml

from shearlab.cell import RingShearCell
from shearlab.fidelity import Fidelity
from shearlab.material import Material
from shearlab.protocol import YieldLocusTest

ROOT = Path(__file__).resolve().parents[2]

TEST_CARD = {
    "name": "test-grains",
    "particles": {
        "density_kg_m3": 2500.0, "youngs_modulus_gpa": 1.0, "poisson_ratio": 0.3,
        "size_distribution": {"kind": "truncated_gaussian", "radius_mean_mm": 2.5,
                              "radius_spread_fraction": 0.1},
    },
    "contact": {"law": "mepa", "n": 1.5, "k1_n_per_m_pow_n": 2e7, "k2_n_per_m_pow_n": 1e8,
                "k_adh_n_per_m_pow_n": 1e7, "restitution": 0.5, "static_friction": 0.4,
                "rolling_friction": 0.1, "rolling_damping": 0.3},
    "walls": {"wall_friction": 0.0, "base_friction": 0.7},
    "reference": {"consolidation_stress_kpa": 10.0},
}

TEST_CELL = RingShearCell(inner_radius_m=0.02, outer_radius_m=0.045, fill_height_m=0.012,
                          bar_count=10, name="test")

# one engine thread: runs of the tiny cell repeat bit for bit however pytest is started, so
# tests may compare a run with another (thread counts are tested in tests/engine/test_threads.py)
TEST_FIDELITY = Fidelity(name="test", cell=TEST_CELL, stiffness_scale=1.0, shear_velocity_mm_s=100.0,
                         dt_safety=0.5, servo_speed_mm_s=300.0, sample_displacement_mm=0.2,
                         steady_tolerance=0.1, threads=1)

FAST_STAGES = {
    "fill": {"max_time_s": 0.15, "check_every_s": 0.01},
    "consolidate": {"max_time_s": 0.1, "tolerance": 0.05, "settle_mm": 0.05},
    "preshear": {"window_mm": 1.0, "windows": 2, "min_displacement_mm": 2.0, "max_displacement_mm": 4.0},
    "unload": {"relax_time_s": 0.005, "max_reverse_mm": 1.0},
    "shear": {"plateau_mm": 1.0, "max_displacement_mm": 3.0},
}

# shorter still: for tests of the machinery around whole runs (study ladders, flow functions)
SHORT_STAGES = {**FAST_STAGES,
                "fill": {"max_time_s": 0.08, "check_every_s": 0.01},
                "consolidate": {"max_time_s": 0.1, "tolerance": 0.1, "settle_mm": 0.1},
                "preshear": {"window_mm": 0.5, "windows": 2, "min_displacement_mm": 1.0, "max_displacement_mm": 2.0},
                "shear": {"plateau_mm": 0.5, "max_displacement_mm": 1.5}}


@pytest.fixture(scope="session")
def test_material(tmp_path_factory) -> Material:
    path = tmp_path_factory.mktemp("card") / "test-grains.yaml"
    path.write_text(yaml.safe_dump(TEST_CARD))
    return Material.from_yaml(path)


def small_test(mode: str = "saved-preshear", stages: dict = FAST_STAGES) -> YieldLocusTest:
    return YieldLocusTest(sigma_pre_kpa=10.0, sigma_sh_fractions=(0.3, 0.5, 0.7), mode=mode,
                          stage_options=stages, name="test locus")


def computed_once(tmp_path_factory, name: str, compute: Callable[[Path], object]):
    """``compute(folder)`` made once per pytest session, also across pytest-xdist workers.

    The first worker to ask computes it under a file lock in the session's shared temporary
    folder and pickles it there; the others wait for the lock and load the pickle. A folder
    left half-made by a worker that failed is made again.
    """
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # pytest-N/, shared by popen-gw0, popen-gw1, ...
    folder, done = base / name, base / f"{name}.pkl"
    with open(base / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if done.exists():
            with open(done, "rb") as handle:
                return pickle.load(handle)
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir()
        value = compute(folder)
        with open(done.with_suffix(".tmp"), "wb") as handle:
            pickle.dump(value, handle)
        done.with_suffix(".tmp").rename(done)
        return value


@pytest.fixture(scope="session")
def finished_run(test_material, tmp_path_factory):
    """One small saved-preshear locus run to the end with outputs (shared by many tests and
    by the pytest workers; tests read its folder, they do not write in it)."""
    def run(out: Path):
        from shearlab.run import CHECKPOINT

        def keep_the_consolidated_checkpoint(label, fraction, status):
            # the checkpoint written at the end of the consolidation, kept for the tests of
            # a kill inside the preshear (they need no fill of their own)
            kept = consolidated_checkpoint(out)
            if label == "preshear-0" and not kept.exists():
                shutil.copyfile(out / CHECKPOINT, kept)

        consolidated_checkpoint(out).unlink(missing_ok=True)  # left by a worker that failed
        return small_test().run(test_material, TEST_CELL, TEST_FIDELITY, out=out, seed=3,
                                progress=keep_the_consolidated_checkpoint), out

    return computed_once(tmp_path_factory, "finished-run", run)


def consolidated_checkpoint(run_dir: Path) -> Path:
    """Where the finished run keeps its checkpoint from the end of its consolidation."""
    return run_dir.with_name(run_dir.name + "-consolidated.pkl")


def checkpoint_through_consolidation(run_dir: Path, new_dir: Path) -> Path:
    """``new_dir`` holding the finished run's checkpoint from the end of its consolidation:
    resuming it runs the preshear and the points, as the uninterrupted run did."""
    from shearlab.run import CHECKPOINT

    with open(consolidated_checkpoint(run_dir), "rb") as handle:
        state = pickle.load(handle)
    assert [r.label for r in state["results"]] == ["fill", "consolidate"] and not state.get("partial")
    new_dir.mkdir(parents=True)
    shutil.copyfile(consolidated_checkpoint(run_dir), new_dir / CHECKPOINT)
    return new_dir


def checkpoint_through_preshear(run_dir: Path, new_dir: Path) -> Path:
    """``new_dir`` holding a finished saved-preshear run's checkpoint cut back to the end of
    its preshear: resuming it runs only the shear points, from the same saved state (the
    tests of where and how the points run need no fill of their own)."""
    from shearlab.run import CHECKPOINT

    with open(run_dir / CHECKPOINT, "rb") as handle:
        state = pickle.load(handle)
    state["results"] = [r for r in state["results"] if r.label in ("fill", "consolidate", "preshear-0")]
    state["partial"] = None
    new_dir.mkdir(parents=True)
    with open(new_dir / CHECKPOINT, "wb") as handle:
        pickle.dump(state, handle)
    return new_dir
