"""Adhesion of a particle to a triangle wall (the chute's build-up) against the MEPA pull-off.

A sphere is pressed on a triangle's face by a strong gravity, then the gravity is turned
round, slowly, to pull it off. MEPA (eqs. 1-3 of the seed, choices of ``engine.laws``): after
loading to ``x_max = δmax^n`` the unloading line ``k2 (δ^n - x_p)``, ``x_p = (1 - k1/k2) x_max``,
meets the adhesive line ``-k_adh δ^n`` at the largest tension the contact can hold,

    F_pull-off = k_adh k2 x_p / (k2 + k_adh).

A pull below it holds the sphere on the wall; a pull above it tears it off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, plane, triangle
from shearlab.engine.laws import history_columns

R = 1e-3
RHO = 2500.0
MASS = 4 / 3 * math.pi * R**3 * RHO
K1 = 1e6
# rolling resistance and a conveyor far away: the physics of the chute scene, so this file
# reuses its compiled kernel (no torque acts here: nothing rolls)
LAW = ContactLaw("mepa", k1=K1, k2=5 * K1, k_adh=1.25 * K1, n=1.5, restitution=0.5, mu_s=0.3, mu_r=0.3,
                 rolling_damping=0.3)
PRESS = 10 * 9.81  # m/s², towards the wall


def _pressed(law: ContactLaw) -> tuple[Scene, float]:
    """The sphere at rest on the face after the press, and its wall contact's x_max."""
    tri = triangle((-0.01, -0.01, 0), (0.02, -0.01, 0), (-0.01, 0.02, 0), law=law, name="tri")
    far = plane((0, 0, -1.0), (0, 0, 1), law=law, surface_velocity=(1e-9, 0, 0), name="far")
    scene = Scene([R], [[0.0, 0.0, R]], density=RHO, law=LAW, walls=[tri, far], gravity=(0, 0, -PRESS),
                  impact_speed=0.1)
    assert scene.physics["triangles"] and scene.physics["conveyors"] and scene.physics["adhesive"]
    scene.advance(int(0.02 / scene.dt))
    assert abs(scene.velocities[0, 2]) < 1e-6  # settled
    x_max_column = history_columns(True, True, False)  # after the tangential and rolling springs
    return scene, float(scene.wall_hist[0, x_max_column])


def _pull(scene: Scene, acceleration: float, ramp_s: float = 0.02, hold_s: float = 0.01) -> None:
    """Turn the gravity from the press to ``acceleration`` away from the wall over ``ramp_s``
    (quasi-static: ~100 periods of the contact), then hold it."""
    start = -PRESS
    for k in range(1, 101):
        scene.gravity[2] = start + (acceleration - start) * k / 100
        scene.advance(max(1, int(ramp_s / 100 / scene.dt)))
    scene.advance(int(hold_s / scene.dt))


def pull_off_force(law: ContactLaw, x_max: float) -> float:
    x_p = (1.0 - law.k1 / law.k2) * x_max
    return law.k_adh * law.k2 * x_p / (law.k2 + law.k_adh)


def test_the_press_loads_the_contact_to_the_static_force():
    """At rest the wall carries m g: the sphere sits on the k2 line through the history
    (x_max at least the virgin-loading overlap of m g)."""
    scene, x_max = _pressed(LAW)
    assert x_max >= (MASS * PRESS / K1) * (1 - 1e-9)
    delta = R - scene.positions[0, 2]
    x_p = (1.0 - LAW.k1 / LAW.k2) * x_max
    assert LAW.k2 * (delta**1.5 - x_p) == pytest.approx(MASS * PRESS, rel=1e-3)


@pytest.mark.parametrize("fraction, holds", [(0.9, True), (1.1, False)])
def test_a_pull_below_the_pull_off_force_holds_the_sphere_and_above_it_tears_it_off(fraction, holds):
    scene, x_max = _pressed(LAW)
    force = pull_off_force(LAW, x_max)
    assert force > 0.5 * MASS * PRESS  # a pull-off worth testing: half the press
    _pull(scene, fraction * force / MASS)
    z = scene.positions[0, 2]
    if holds:
        assert z < R and abs(scene.velocities[0, 2]) < 1e-5  # still in contact, at rest
        # on the unloading line through the press's history, in tension: it holds the pull
        x_p = (1.0 - LAW.k1 / LAW.k2) * x_max
        assert LAW.k2 * ((R - z) ** 1.5 - x_p) == pytest.approx(-fraction * force, rel=1e-3)
    else:
        assert z > R + 1e-4 and scene.velocities[0, 2] > 0  # gone


def test_without_adhesion_any_pull_tears_it_off():
    """Dry, a pull of a tenth of the press takes the sphere off. (Only the normal dashpot
    slows it while the overlap lasts, as in LIGGGHTS without ``limitForce``: at 1 % of the
    press it creeps off at ~45 µm/s.)"""
    dry = LAW.with_(k_adh=0.0)  # the wall's law; the particle law keeps the adhesive kernel
    scene, x_max = _pressed(dry)
    assert pull_off_force(dry, x_max) == 0.0
    _pull(scene, 0.1 * PRESS)
    assert scene.positions[0, 2] > R and scene.velocities[0, 2] > 0


def _on_plate(law: ContactLaw, start_xy) -> Scene:
    """The sphere pressed onto a plate of two triangles (its seam the diagonal y = x)."""
    from shearlab.engine import plate

    walls = plate((-0.01, -0.01, 0), (0.02, 0, 0), (0, 0.02, 0), law=law, name="plate")
    walls.append(plane((0, 0, -1.0), (0, 0, 1), law=law, surface_velocity=(1e-9, 0, 0), name="far"))
    scene = Scene([R], [[start_xy[0], start_xy[1], R]], density=RHO, law=LAW, walls=walls,
                  gravity=(0, 0, -PRESS), impact_speed=0.1)
    scene.advance(int(0.02 / scene.dt))
    return scene


@pytest.mark.parametrize("seam", [True, False])
def test_a_stuck_sphere_sliding_across_a_plates_seam_keeps_its_adhesion(seam):
    """Held at 0.9 of its pull-off force, the sphere slides (frictionless wall) from one
    triangle of a plate onto the other: the contact keeps the history that holds it. Were
    the history cleared at the seam, the contact would start afresh and the pull tear it off."""
    slippery = LAW.with_(mu_s=0.0)
    scene = _on_plate(slippery, (0.0006, -0.0006) if seam else (0.004, -0.008))
    x_max_column = history_columns(True, True, False)
    x_max = float(scene.wall_hist[scene.wall_in_contact.astype(bool)][0, x_max_column])
    _pull(scene, 0.9 * pull_off_force(slippery, x_max) / MASS)
    assert scene.positions[0, 2] < R                          # held before it slides
    scene.vel[0, :2] = (-0.02, 0.02)                          # across y = x within 0.04 s
    scene.advance(int(0.08 / scene.dt))
    x, y, z = scene.positions[0]
    assert (y > x) == seam                                     # crossed the seam (or not)
    assert z < R and abs(scene.velocities[0, 2]) < 1e-5        # still held, at rest in z
    assert int(scene.wall_in_contact.sum()) == 1
