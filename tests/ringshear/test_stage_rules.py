"""End conditions of the stages against a scripted cell (no DEM): what stops a stage, when."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shearlab.fidelity import Fidelity
from shearlab.protocol import Consolidate

from .conftest import TEST_CELL


class ScriptedScene:
    """Time only: ``advance`` moves the clock and returns one row per sample."""

    def __init__(self, dt: float = 1e-4) -> None:
        self.dt = dt
        self.step_count = 0

    @property
    def time(self) -> float:
        return self.step_count * self.dt

    def advance(self, n_steps: int, sample_every: int) -> pd.DataFrame:
        steps = self.step_count + sample_every * np.arange(1, n_steps // sample_every + 1)
        self.step_count += n_steps
        return pd.DataFrame({"step": steps, "time_s": steps * self.dt})


class ScriptedCell:
    """A cell whose lid load σ(t) and height h(t) are given functions of time."""

    def __init__(self, sigma_kpa, height_mm) -> None:
        self.scene = ScriptedScene()
        self.sigma_kpa, self.height_mm = sigma_kpa, height_mm

    def set_shear_velocity(self, v):
        pass

    def set_normal_stress(self, sigma_pa, speed):
        pass

    def lid_height_m(self) -> float:
        return 1e-3 * self.height_mm(self.scene.time)

    def records(self, frame: pd.DataFrame, label: str) -> pd.DataFrame:
        t = frame.time_s.to_numpy()
        return pd.DataFrame({"stage": label, "time_s": t, "sigma_kpa": [self.sigma_kpa(x) for x in t],
                             "lid_height_mm": [self.height_mm(x) for x in t], "rho_b_kg_m3": 900.0})


FIDELITY = Fidelity(name="scripted", cell=TEST_CELL, stiffness_scale=1.0, shear_velocity_mm_s=50.0, dt_safety=0.5,
                    servo_speed_mm_s=50.0, sample_displacement_mm=0.1, steady_tolerance=0.03)


def _descending(stop_s: float):
    """The lid at 50 mm/s from 50 mm until ``stop_s``, then at rest."""
    return lambda t: 50.0 - 50.0 * min(t, stop_s)


def test_consolidation_runs_past_its_cap_while_the_lid_compacts_the_bed():
    """A loose bed takes the load only after 0.6 s of compaction at full servo speed: a fixed
    0.1 s cap would stop at 2 % of the load; the cap counts from loading instead."""
    sigma = lambda t: 0.0 if t < 0.6 else min(10.0, 10.0 * (t - 0.6) / 0.1)
    model = ScriptedCell(sigma, _descending(0.7))
    result = Consolidate(sigma_kpa=10.0, max_time_s=0.1, check_every_s=0.01).run(model, FIDELITY)
    assert result.reached and result.sigma_kpa == pytest.approx(10.0)
    assert 0.7 <= model.scene.time <= 0.75


def test_consolidation_stops_max_time_after_loading():
    """Loaded (80 % of σ) at 0.3 s but never settled: stopped 0.1 s later, flagged."""
    sigma = lambda t: 0.0 if t < 0.3 else 9.0 + 0.5 * np.sin(200 * t)
    model = ScriptedCell(sigma, _descending(10.0))
    result = Consolidate(sigma_kpa=10.0, max_time_s=0.1, check_every_s=0.01).run(model, FIDELITY)
    assert not result.reached and "0.1 s after loading" in result.note
    assert 0.4 <= model.scene.time <= 0.42


def test_consolidation_of_a_bed_that_never_takes_the_load_ends_at_the_descent_limit():
    """No load at all (an empty cell): the lid's descent bounds the stage, 50 mm at 50 mm/s
    plus the cap, and the stage says why it stopped."""
    model = ScriptedCell(lambda t: 0.0, _descending(10.0))
    result = Consolidate(sigma_kpa=10.0, max_time_s=0.1, check_every_s=0.01).run(model, FIDELITY)
    assert not result.reached and "descent limit" in result.note
    assert 1.1 <= model.scene.time <= 1.12


@pytest.mark.parametrize("loads", [True, False])
def test_a_consolidation_resumed_from_its_checkpoint_ends_where_the_uninterrupted_one_did(loads):
    """Also when its limit is the descent: that is the lid's height at the stage's start, not
    at the resume."""
    sigma = (lambda t: 0.0 if t < 0.6 else min(10.0, 10.0 * (t - 0.6) / 0.1)) if loads else (lambda t: 0.0)
    whole = ScriptedCell(sigma, _descending(0.7))
    reference = Consolidate(sigma_kpa=10.0, max_time_s=0.1, check_every_s=0.01).run(whole, FIDELITY)
    saved = []
    stage = Consolidate(sigma_kpa=10.0, max_time_s=0.1, check_every_s=0.01)
    part = ScriptedCell(sigma, _descending(0.7))

    def kill_at_0_3_s(loop):
        saved.append({**loop, "frames": list(loop["frames"])})
        if part.scene.time >= 0.3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        stage.run(part, FIDELITY, checkpoint=kill_at_0_3_s)
    resumed = stage.run(part, FIDELITY, resume=saved[-1])
    pd.testing.assert_frame_equal(resumed.records, reference.records)
