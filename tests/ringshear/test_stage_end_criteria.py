"""The stages' end criteria on scripted curves (no DEM): how ShearToFailure finds its point
(a peak that falls, a curve that levels off, one that never stops rising), when the
preshear's steady-state test holds, where Unload stops reversing and when Fill calls the
bed settled."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shearlab.fidelity import Fidelity
from shearlab.protocol import Fill, Preshear, ShearToFailure, Unload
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


class _ReversingModel:
    """A cell whose τ follows ``curve(reversed_mm)`` while the ring turns backwards (the
    displacement integrates the ring speed the stage sets); the servo calls are recorded."""

    def __init__(self, curve):
        self.scene, self.curve = _ScriptedScene(), curve
        self.velocity_mm_s, self.position_mm, self.servo = 0.0, 0.0, None

    def set_shear_velocity(self, velocity_m_s):
        self.velocity_mm_s = 1e3 * velocity_m_s

    def set_normal_stress(self, sigma_pa, max_speed_m_s):
        self.servo = sigma_pa

    def records(self, steps, label):
        first = steps[0] - (steps[1] - steps[0] if len(steps) > 1 else steps[0])
        mm = self.position_mm + (steps - first) * self.scene.dt * self.velocity_mm_s
        self.position_mm = float(mm[-1])
        return pd.DataFrame({"stage": label, "shear_displacement_mm": mm, "tau_kpa": self.curve(-mm),
                             "sigma_kpa": 10.0, "rho_b_kg_m3": 1000.0})


@pytest.mark.parametrize("curve, reversed_mm", [
    (lambda r: 10.0 * np.clip(1.0 - r / 0.5, 0.0, None) + 0.1, 0.6),  # relieved at 0.48 mm: stops after 2 steps of 0.3
    (lambda r: np.full_like(r, 10.0), 3.0),                           # never relieved: stops at max_reverse_mm
])
def test_unload_reverses_until_tau_is_relieved_then_holds_sigma(fidelity, curve, reversed_mm):
    """Unload turns the ring back in steps of a tenth of ``max_reverse_mm`` until τ is at
    most ``relieve_fraction`` (5 %) of its value at the first sample, then stops the ring and
    servoes the lid to σ for the relaxation."""
    model = _ReversingModel(curve)
    result = Unload(sigma_kpa=7.0).run(model, fidelity)
    reverse = result.records[result.records.shear_displacement_mm.diff().fillna(-1.0) < 0]
    assert -reverse.shear_displacement_mm.min() == pytest.approx(reversed_mm, abs=1e-9)
    assert model.velocity_mm_s == 0.0 and model.servo == pytest.approx(7e3)
    assert result.kind == "unload" and result.sigma_kpa == 10.0


class _SettlingScene(_ScriptedScene):
    """A scripted scene with a clock and a contact law that can be switched."""

    law = None

    @property
    def time(self):
        return self.step * self.dt

    def set_law(self, law):
        self.law = law


class _SettlingModel:
    """A bed whose kinetic energy and mean height follow scripted curves of time."""

    free_mass_kg = 2.0

    def __init__(self, kinetic_energy, height_m):
        self.scene, self.kinetic_energy, self.height_m = _SettlingScene(), kinetic_energy, height_m
        self.material = type("Card", (), {"contact_law": staticmethod(lambda: "full adhesion")})
        self.lowered = False

    def mean_height_m(self):
        return self.height_m(self.scene.time)

    def lower_lid_onto_bed(self):
        self.lowered = True

    def records(self, steps, label):
        t = steps * self.scene.dt
        return pd.DataFrame({"stage": label, "time_s": t, "kinetic_energy_j": self.kinetic_energy(t)})


def _fill(kinetic_energy, height_m, **options):
    model = _SettlingModel(kinetic_energy, height_m)
    return Fill(**options).run(model, None), model


def test_fill_ends_when_the_bed_is_at_rest_by_energy_or_by_height():
    """Fill checks every ``check_every_s`` (20 ms) after ``min_time_s`` (50 ms): done when the
    kinetic energy is below that of the whole bed at ``settle_speed_mm_s`` (½ m v², here
    2.5e-5 J for 2 kg at 5 mm/s) or the mean height moved less than ``settle_height_mm``
    over the last check; else at ``max_time_s``. Full adhesion and the lid follow."""
    threshold = 0.5 * 2.0 * 0.005**2
    # energy decays through the threshold at t = 0.2 s; the height keeps sinking 1 mm per check
    result, model = _fill(lambda t: threshold * np.exp(-(t - 0.2) / 0.05), lambda t: -0.05 * t)
    assert result.reached and result.records.time_s.iloc[-1] == pytest.approx(0.22, abs=1e-9)
    assert model.scene.law == "full adhesion" and model.lowered
    # energy stays high (a rattling adhesive bed) but the height stops moving at 0.3 s
    result, _ = _fill(lambda t: np.full_like(t, 10 * threshold), lambda t: -0.05 * np.minimum(t, 0.3))
    assert result.reached and result.records.time_s.iloc[-1] == pytest.approx(0.32, abs=1e-9)
    # already at rest at once: not before min_time_s
    result, _ = _fill(lambda t: np.zeros_like(t), lambda t: 0.0 * t)
    assert result.reached and result.records.time_s.iloc[-1] == pytest.approx(0.06, abs=1e-9)
    # never at rest: stops at max_time_s, not reached, and says so
    result, model = _fill(lambda t: np.full_like(t, 10 * threshold), lambda t: -0.05 * t, max_time_s=0.3)
    assert not result.reached and "still settling at 0.3 s" in result.note
    assert result.records.time_s.iloc[-1] == pytest.approx(0.3, abs=1e-9) and model.lowered
