"""Particles added and removed between advances (inflow, deletion): the others keep their
state and contact history, identities follow the particles, bad additions are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, plane
from shearlab.errors import InputError

R = 1e-3
RHO = 2500.0
LAW = ContactLaw("linear", kn=1e4, restitution=0.3, mu_s=0.5)
FAR = [0.5, 0.5, 0.5]


def _pyramid_scene(extra=()):
    """Three spheres, two on the floor and one in the groove between them: the floor's and
    the pairs' tangential springs (history) hold the base apart; plus ``extra`` spheres far
    away that touch nothing."""
    pos = [[-R, 0, R], [R, 0, R], [0, 0, R + math.sqrt(3) * R]] + list(extra)
    return Scene([R] * len(pos), pos, density=RHO, law=LAW, walls=[plane((0, 0, 0), (0, 0, 1), name="floor")],
                 threads=1, impact_speed=0.1, dt=2e-6)


def test_removing_and_adding_far_particles_leaves_the_rest_as_it_was():
    ref = _pyramid_scene([FAR])
    cut = _pyramid_scene([FAR])
    for s in (ref, cut):
        s.advance(20000)  # settle: the springs now hold the spheres on the slope
    assert cut.contact_count() >= 4  # two on the floor, two pairs with the top sphere
    removed = cut.remove_particles([False, False, False, True])
    assert removed == 1 and cut.n == 3 and list(cut.identities) == [0, 1, 2]
    ref.advance(20000)
    cut.advance(20000)
    assert cut.positions == pytest.approx(ref.positions[:3], abs=1e-15)
    uids = cut.add_particles([R], [FAR], density=RHO)
    assert list(uids) == [4] and list(cut.identities) == [0, 1, 2, 4]
    ref.advance(20000)
    cut.advance(20000)
    assert cut.positions[:3] == pytest.approx(ref.positions[:3], abs=1e-15)
    # the history was needed: wiped, the spheres creep while the springs load again
    wiped = _pyramid_scene([FAR])
    wiped.advance(20000)
    wiped.hist[:] = 0.0
    wiped.wall_hist[:] = 0.0
    wiped.advance(20000)
    creep = np.abs(wiped.positions[:3] - ref.positions[:3]).max()
    assert creep > 1e-11  # measured 6.4e-10 m (pair or wall history alone: the same)


def test_identities_follow_the_particles_through_removals():
    pos = [[0.01 * k, 0.0, 0.002] for k in range(6)]
    scene = Scene([R] * 6, pos, density=RHO, law=LAW, gravity=(0, 0, 0), dt=1e-6, threads=1)
    scene.advance(10)
    scene.remove_particles(np.array([True, False, True, False, False, True]))
    assert list(scene.identities) == [1, 3, 4]
    assert scene.positions[:, 0] == pytest.approx([0.01, 0.03, 0.04])
    new = scene.add_particles([R, R], [[0.1, 0, 0.002], [0.2, 0, 0.002]], density=RHO, vel=[[1, 0, 0], [0, 0, 0]])
    assert list(new) == [6, 7] and scene.velocities[3, 0] == pytest.approx(1.0)
    assert scene.remove_particles(np.ones(scene.n, dtype=bool)) == 5 and scene.n == 0
    scene.advance(10)  # an empty scene still runs
    scene.add_particles([R], [[0, 0, 0.002]], density=RHO)
    scene.advance(10)
    assert scene.n == 1 and list(scene.identities) == [8]


def test_particles_the_time_step_was_not_made_for_are_refused():
    scene = Scene([R], [[0, 0, R]], density=RHO, law=LAW, walls=[plane((0, 0, 0), (0, 0, 1))])
    with pytest.raises(InputError, match=r"add_particles: the new particles \(smallest radius 1e-05 m\) need dt"):
        scene.add_particles([1e-5], [[0.0, 0.0, 0.01]], density=RHO)
    with pytest.raises(InputError, match="allowed one entry per particle"):
        scene.remove_particles([True, False])
    with pytest.raises(InputError, match="add_particles: radius min"):
        scene.add_particles([-1.0], [[0.0, 0.0, 0.01]], density=RHO)
