"""The stages' end criteria on scripted τ curves (no DEM): how ShearToFailure finds its point
(a peak that falls, a curve that levels off, one that never stops rising) and when the
preshear's steady-state test holds."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shearlab.fidelity import Fidelity
from shearlab.protocol import Preshear, ShearToFailure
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
    assert result.failure == "peak" and result.note == ""
    assert result.tau_kpa == pytest.approx(10.0, abs=0.05)  # the smoothed peak (0.5 mm window)


def test_a_curve_that_levels_off_is_a_plateau(fidelity):
    result = _shear(lambda d: 1.0 + 9.0 * np.minimum(d / 2.0, 1.0), fidelity)  # flat at 10 kPa from 2 mm
    assert result.failure == "plateau" and "flat for 2 mm" in result.note
    assert result.reached and result.tau_kpa == pytest.approx(10.0, abs=0.05)
    frame = shear_points_frame([result], "L")
    assert frame.failure.tolist() == ["plateau"]


def test_a_curve_that_keeps_rising_stops_at_the_limit(fidelity):
    # slowly, as a hardening bed's does: it never levels off for the plateau's 2 mm
    result = _shear(lambda d: 10.0 - 8.0 * np.exp(-d / 0.5), fidelity, max_displacement_mm=5.0)
    assert result.failure == "none" and not result.reached
    assert "no peak within 5.0 mm" in result.note


def _windows(tau_per_window, window_mm=2.0, samples=20, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    frames, start = [], 0.0
    for level in tau_per_window:
        mm = start + np.linspace(window_mm / samples, window_mm, samples)
        frames.append(pd.DataFrame({"shear_displacement_mm": mm, "tau_kpa": level + rng.normal(0.0, noise, samples)}))
        start += window_mm
    return frames


def test_the_preshear_is_steady_only_when_its_trend_and_last_step_are_within_the_tolerance():
    stage = Preshear(sigma_kpa=10.0)  # 3 windows of 2 mm
    assert stage.steady(_windows([20.0, 30.0, 30.0, 30.0]), 0.03)
    assert not stage.steady(_windows([30.0, 30.0]), 0.03)  # fewer windows than the trend needs
    # 2 % per window: within 3 %, not within 1 %
    rising = _windows([29.4, 30.0, 30.6])
    assert stage.steady(rising, 0.03) and not stage.steady(rising, 0.01)
    # a trend just within the tolerance, but a last step of 4 %: not steady
    assert not stage.steady(_windows([30.6, 29.4, 30.0, 31.2]), 0.03)
    assert Preshear(sigma_kpa=10.0, windows=5).steady(_windows([30.0] * 5, noise=0.3), 0.03)
