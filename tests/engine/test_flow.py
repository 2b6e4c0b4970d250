"""Inflow at a mass rate and deletion boxes: mass in = mass in the scene + mass out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, estimate_time_step, plane
from shearlab.engine.flow import Deletion, Inflow
from shearlab.errors import InputError

RHO = 2500.0
LAW = ContactLaw("linear", kn=1e4, restitution=0.3, mu_s=0.5)


def _radii(count, rng):
    return rng.uniform(0.8e-3, 1.2e-3, count)


def _empty_scene():
    # the time step of the smallest particle the inflow brings, at the speed it will reach
    r_min = np.array([0.8e-3])
    limit = estimate_time_step([LAW, LAW], r_min, 4 / 3 * math.pi * r_min**3 * RHO, max_stress=0.0,
                               impact_speed=3.0).dt_limit
    return Scene([], np.zeros((0, 3)), density=RHO, law=LAW, walls=[plane((0, 0, -0.2), (0, 0, 1), name="floor")],
                 dt=0.5 * limit, skin=1e-4, threads=1, impact_speed=3.0, max_stress=0.0)


def test_the_inflow_delivers_its_mass_rate_and_deletion_takes_what_falls_through():
    scene = _empty_scene()
    rate = 0.05  # kg/s: about 4 particles per ms
    inflow = Inflow((-0.01, 0.01, -0.01, 0.01, 0.0, 0.01), rate, _radii, RHO, velocity=(0, 0, -1.0), seed=3)
    outflow = Deletion((-1, 1, -1, 1, -0.2, -0.1))
    interval = 2e-3
    steps = int(round(interval / scene.dt))
    inserted = []
    for k in range(100):
        inflow.feed(scene, steps * scene.dt)
        scene.advance(steps)
        outflow.apply(scene)
        inserted.append(inflow.inserted_kg)
    t = 100 * steps * scene.dt
    particle = 4 / 3 * math.pi * 1.2e-3**3 * RHO
    assert inflow.inserted_kg == pytest.approx(rate * t, abs=2 * particle)
    assert 0 <= inflow.owed_kg < 2 * particle  # the box cleared between calls
    # mass balance: in = in the scene + out
    in_scene = float((4 / 3 * math.pi * scene.radii**3 * RHO).sum())
    assert inflow.inserted_kg == pytest.approx(in_scene + outflow.removed_kg, rel=1e-12)
    assert outflow.removed > 0  # the first particles fell through: 0.1 m at 1 m/s and g
    assert np.all(scene.positions[:, 2] > -0.1)
    # and no particle was placed overlapping another
    p, r = scene.positions, scene.radii
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(r))
    assert np.all(d > 0.9 * (r[:, None] + r[None]))


def test_a_blocked_inflow_owes_what_it_could_not_place():
    scene = _empty_scene()
    inflow = Inflow((0, 0.004, 0, 0.004, 0, 0.004), 10.0, _radii, RHO, seed=1)  # a box for ~1 sphere
    inflow.feed(scene, 1e-3)
    assert inflow.inserted >= 1 and inflow.owed_kg > 0.5 * 10.0 * 1e-3


def test_bad_boxes_and_rates_are_refused():
    with pytest.raises(InputError, match=r"inflow: box: .*allowed \(x0, x1, y0, y1, z0, z1\)"):
        Inflow((0, 1, 0, 1, 1, 0), 1.0, _radii, RHO)
    with pytest.raises(InputError, match="inflow: mass_rate = -1.0: allowed a finite number >= 0 kg/s"):
        Inflow((0, 1, 0, 1, 0, 1), -1.0, _radii, RHO)
    with pytest.raises(InputError, match="deletion: box"):
        Deletion((0, 1, 0, 1))
