"""Walls: cylinders, rotating planes (torque), servo, kinematic particle groups."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, Servo, cylinder, plane

R = 2e-3
RHO = 2500.0
MASS = 4 / 3 * math.pi * R**3 * RHO
G = 9.81


@pytest.mark.parametrize("inside", [True, False])
def test_cylinder_contact_balances_a_radial_load(inside):
    """A sphere pressed radially against a cylinder (inside or outside) by a radial 'gravity'
    comes to rest at the overlap of its weight: δ = m g / kn, and the wall carries m g."""
    kn = 1e4
    radius_c = 0.05
    x0 = radius_c - R if inside else radius_c + R
    g = (G, 0, 0) if inside else (-G, 0, 0)
    law = ContactLaw("linear", kn=kn, restitution=0.2)
    wall = cylinder((0, 0, 0), (0, 0, 1), radius_c, inside=inside, name="cyl")
    scene = Scene([R], [[x0, 0, 0]], density=RHO, law=law, walls=[wall], gravity=g)
    samples = scene.advance(int(0.2 / scene.dt), sample_every=int(0.01 / scene.dt))
    delta = MASS * G / kn
    expected_x = x0 + delta if inside else x0 - delta
    assert scene.positions[0, 0] == pytest.approx(expected_x, abs=1e-3 * delta)
    assert samples.cyl_fx_n.iloc[-1] == pytest.approx(MASS * G * (1 if inside else -1), rel=1e-3)


def test_rotating_plane_torque_from_sliding_friction():
    """A sphere at rest at radius r0 on a base rotating about z: while it slides the friction
    μ m g acts along the base's motion, and the base feels the torque -μ m g r0."""
    mu, r0, omega = 0.3, 0.04, 2.0
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.3, mu_s=mu)
    base = plane((0, 0, 0), (0, 0, 1), omega=omega, name="base")
    scene = Scene([R], [[r0, 0, R - 2e-7]], density=RHO, law=law, walls=[base])
    scene.advance(int(2e-3 / scene.dt))  # settle the normal contact (slides from the start)
    samples = scene.advance(int(2e-3 / scene.dt), sample_every=int(1e-3 / scene.dt))
    assert samples.base_torque_nm.iloc[-1] == pytest.approx(-mu * MASS * G * r0, rel=1e-2)
    # the friction on the sphere pulls it along +y (the base's surface velocity there)
    assert scene.forces[0, 1] == pytest.approx(mu * MASS * G, rel=1e-2)
    assert samples.base_angle_rad.iloc[-1] == pytest.approx(omega * samples.time_s.iloc[-1], rel=1e-12)


def test_servo_holds_the_target_force():
    """A servo lid presses a small bed at 1 N and holds it within 1 %."""
    rng = np.random.default_rng(0)
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(5), np.arange(3), indexing="ij"), -1).reshape(-1, 3)
    pos = grid * 2.2 * R + [R, R, R] + rng.normal(0, 1e-5, grid.shape)
    # any cohesive-frictional law: MEPA with adhesion and rolling in a periodic box is the
    # kernel variant the neighbour-list tests compile (one compilation fewer)
    law = ContactLaw("mepa", k1=2e6, k2=1e7, k_adh=1e6, n=1.5, restitution=0.3, mu_s=0.3, mu_r=0.1,
                     rolling_damping=0.3)
    target = 1.0
    top = pos[:, 2].max() + R + 1e-4
    lid = plane((0, 0, top), (0, 0, -1), name="lid", servo=Servo(target, gain=2e-2, max_speed=0.05))
    walls = [plane((0, 0, 0), (0, 0, 1), name="floor"), lid]
    scene = Scene(np.full(len(pos), R), pos, density=RHO, law=law, walls=walls,
                  periodic=(5 * 2.2 * R, 5 * 2.2 * R, 0), max_stress=target / (11 * R) ** 2)
    scene.advance(int(0.3 / scene.dt))  # the lattice collapses into a stable packing first
    samples = scene.advance(int(0.02 / scene.dt), sample_every=int(1e-3 / scene.dt))
    assert samples.lid_fz_n.mean() == pytest.approx(target, rel=1e-2)
    assert samples.lid_fz_n.std() < 0.01 * target
    # the floor carries the lid load plus the weight of the bed
    assert -samples.floor_fz_n.mean() == pytest.approx(target + len(pos) * MASS * G, rel=1e-2)


def test_kinematic_group_moves_rigidly_and_reports_its_forces():
    """Bar particles glued to a rotating lid follow it exactly; a particle resting on a bar
    pushes the lid with its weight."""
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.3, mu_s=0.3)
    omega = 0.5
    lid = plane((0, 0, 0), (0, 0, 1), omega=omega, name="lid")
    bars = np.array([[0.03, 0.0, R], [0.0, 0.03, R]])
    free = np.array([[0.0, 0.0, 10 * R]])
    pos = np.vstack([bars, free])
    scene = Scene(np.full(3, R), pos, density=RHO, law=law, walls=[lid], kinematic=[0, 0, -1],
                  gravity=(0, 0, 0))
    scene.advance(int(0.1 / scene.dt))
    angle = omega * scene.time
    rot = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0], [0, 0, 1]])
    np.testing.assert_allclose(scene.positions[:2], bars @ rot.T, atol=1e-12)
    np.testing.assert_allclose(scene.velocities[:2, :2], omega * (bars @ rot.T)[:, [1, 0]] * [-1, 1], atol=1e-12)
    np.testing.assert_allclose(scene.positions[2], free[0], atol=1e-15)

    # a resting particle on a static bar: the lid feels the weight through the bar
    lid = plane((0, 0, -1.0), (0, 0, 1), name="lid")
    scene = Scene([R, R], [[0, 0, 0], [0, 0, 2 * R - 1e-7]], density=RHO, law=law, walls=[lid],
                  kinematic=[0, -1])
    samples = scene.advance(int(0.1 / scene.dt), sample_every=int(0.01 / scene.dt))
    assert samples.lid_fz_n.iloc[-1] == pytest.approx(-MASS * G, rel=1e-3)



@pytest.mark.parametrize("mu_wall", [0.6, 0.1])
def test_a_kinematic_sphere_contacts_with_its_walls_law(mu_wall):
    """A contact between a free sphere and a sphere glued to a wall takes the wall's law
    (the ring shear cell's bars take the base and lid friction, ``shearlab/cell.py``). A
    sphere resting on a glued sphere whose wall spins it about a horizontal axis through its
    centre (the support stays put, its top slides at 0.2 m/s) is dragged at ``μ_wall g``
    while it slips, not at the particles' μ (0.3)."""
    law = ContactLaw("linear", kn=1e4, restitution=0.3, mu_s=0.3)
    wall = plane((0, 0, 0), (0, 0, 1), axis=(1, 0, 0), name="lid", law=law.with_(mu_s=mu_wall))
    overlap = MASS * G / 1e4  # resting
    scene = Scene([R, R], [[0, 0, 0], [0, 0, 2 * R - overlap]], density=RHO, law=law, walls=[wall],
                  kinematic=[0, -1], dt=2e-6)
    scene.advance(500)
    scene.set_wall_motion("lid", omega=0.2 / R)
    scene.advance(100)
    v0, t0 = scene.velocities[1, 1], scene.time
    samples = scene.advance(500, sample_every=100)
    accel = (scene.velocities[1, 1] - v0) / (scene.time - t0)
    assert samples.contacts.min() == 1
    np.testing.assert_allclose(scene.angular_velocities[0], [0.2 / R, 0, 0], rtol=1e-12)
    assert -accel == pytest.approx(mu_wall * G, rel=5e-3)  # the top of the support moves along -y


def servo_on_one_sphere(integral_time, floor_speed=0.0, max_speed=0.05, gap=0.0):
    """A servo lid pressing one sphere (linear contacts, no gravity) onto a floor that moves
    away at ``floor_speed`` (a bed compacting under the lid at a constant rate)."""
    law = ContactLaw("linear", kn=1e5, restitution=0.3)
    floor = plane((0, 0, 0), (0, 0, 1), velocity=(0, 0, -floor_speed), name="floor")
    lid = plane((0, 0, 2 * R + gap), (0, 0, -1), name="lid",
                servo=Servo(1.0, 0.01, max_speed, integral_time, 5e-4))
    return Scene([R], [[0, 0, R]], density=RHO, law=law, walls=[floor, lid], gravity=(0, 0, 0), dt=2e-6)


@pytest.mark.parametrize("floor_speed", [0.0, 1e-3])
def test_servo_proportional_error_and_integral_action(floor_speed):
    """A proportional servo following a bed that gives way at speed u settles at
    ``F* - u/gain`` (here 10 % low at u = 1 mm/s); the PI servo's integral takes that error
    out (to 2e-4 of F* after 30 ms, six integral times), holding ``∫e = u T_i/gain``."""
    steps = 15000  # 30 ms
    proportional = servo_on_one_sphere(0.0, floor_speed)
    p_force = proportional.advance(steps, sample_every=500).lid_fz_n.iloc[-1]
    assert p_force == pytest.approx(1.0 - floor_speed / 0.01, rel=1e-6)
    pi = servo_on_one_sphere(5e-3, floor_speed)
    pi_force = pi.advance(steps, sample_every=500).lid_fz_n.iloc[-1]
    assert pi_force == pytest.approx(1.0, rel=2e-4)
    integral = pi.wall_servo[pi.wall_index("lid"), 5]
    assert integral == pytest.approx(floor_speed * 5e-3 / 0.01, abs=2e-6)


def test_servo_integral_is_held_while_the_speed_is_clipped():
    """Anti-windup: a lid closing a 50 µm gap at its speed limit (2 mm/s; the unclipped
    speed would be 10 mm/s) does not integrate the error meanwhile. The integral stops at
    what the first 0.1 ms gathered, while the filtered load fell from its start (the target)
    below the clipping point: ``∫(1 - e^(-t/T_f)) dt`` up to ``e = 1 - v_max/(gain F*)``."""
    scene = servo_on_one_sphere(5e-3, max_speed=2e-3, gap=5e-5)
    lid = scene.wall_index("lid")
    scene.advance(2500)  # 5 ms
    held = scene.wall_servo[lid, 5]
    scene.advance(2500)  # 10 ms: still closing, never touched
    assert scene.wall_servo[lid, 5] == held
    assert scene.wall_vel[lid, 2] == pytest.approx(-2e-3, rel=1e-12)
    t_clip = -5e-4 * math.log(1 - 0.2)  # filtered error reaches v_max/gain = 0.2 N
    gathered = t_clip - 5e-4 * (1 - math.exp(-t_clip / 5e-4))
    assert held == pytest.approx(gathered, rel=0.05)  # unheld it would be ~1e-2 by now
