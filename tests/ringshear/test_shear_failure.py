"""How ShearToFailure finds its point, on scripted τ curves (no DEM): a peak that falls, a
curve that levels off (a plateau), and one that never stops rising (the displacement limit)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shearlab.fidelity import Fidelity
from shearlab.protocol import ShearToFailure
from shearlab.run import shear_points_frame

VELOCITY_MM_S = 10.0


class _ScriptedScene:
    dt = 1e-3  # s: 0.01 mm of shear per step at 10 mm/s

    def __init__(self):
        self.step = 0

    def advance(self, n, sample_every):
        first = self.step
        self.step += n
        return np.arange(first + sample_every, self.step + 1, sample_every)


class _ScriptedModel:
    """A cell whose τ follows ``curve(displacement_mm)``; σ is held exactly."""

    def __init__(self, curve, sigma_kpa):
        self.scene, self.curve, self.sigma_kpa = _ScriptedScene(), curve, sigma_kpa

    def set_normal_stress(self, *_):
        pass

    def set_shear_velocity(self, *_):
        pass

    def records(self, steps, label):
        mm = steps * self.scene.dt * VELOCITY_MM_S
        return pd.DataFrame({"stage": label, "shear_displacement_mm": mm, "tau_kpa": self.curve(mm),
                             "sigma_kpa": self.sigma_kpa, "rho_b_kg_m3": 1000.0})


@pytest.fixture(scope="module")
def fidelity():
    level = Fidelity.load("quick")
    return type(level)(**{**level.__dict__, "shear_velocity_mm_s": VELOCITY_MM_S, "sample_displacement_mm": 0.05})


def _shear(curve, fidelity, **options):
    stage = ShearToFailure(sigma_kpa=10.0, **options)
    return stage.run(_ScriptedModel(curve, 10.0), fidelity)


def test_a_peak_that_falls_is_a_peak(fidelity):
    result = _shear(lambda d: 8.0 * np.exp(-((d - 3.0) / 2.0) ** 2) + 2.0, fidelity)
    assert ShearToFailure.failure(result) == "peak" and result.note == ""
    assert result.tau_kpa == pytest.approx(10.0, abs=0.05)  # the smoothed peak (0.5 mm window)


def test_a_curve_that_levels_off_is_a_plateau(fidelity):
    result = _shear(lambda d: 1.0 + 9.0 * np.minimum(d / 2.0, 1.0), fidelity)  # flat at 10 kPa from 2 mm
    assert ShearToFailure.failure(result) == "plateau" and result.note.startswith("plateau")
    assert result.reached and result.tau_kpa == pytest.approx(10.0, abs=0.05)
    frame = shear_points_frame([result], "L")
    assert frame.failure.tolist() == ["plateau"]


def test_a_curve_that_keeps_rising_stops_at_the_limit(fidelity):
    # slowly, as a hardening bed's does: it never levels off for the plateau's 2 mm
    result = _shear(lambda d: 10.0 - 8.0 * np.exp(-d / 0.5), fidelity, max_displacement_mm=5.0)
    assert ShearToFailure.failure(result) == "none" and not result.reached
    assert "no peak within 5.0 mm" in result.note
