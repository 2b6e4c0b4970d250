"""Scene-level dynamics against analytic results: impacts, energy, free fall, friction, rolling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, plane

R = 3e-3
RHO = 2500.0
MASS = 4 / 3 * math.pi * R**3 * RHO


def binary_impact(law, speed, dt=None):
    """Two equal spheres head-on at relative speed ``speed``; returns (e, contact time)."""
    gap = 1e-9
    pos = [[-R - gap, 0, 0], [R + gap, 0, 0]]
    vel = [[speed / 2, 0, 0], [-speed / 2, 0, 0]]
    scene = Scene([R, R], pos, vel=vel, density=RHO, law=law, gravity=(0, 0, 0), dt=dt,
                  impact_speed=speed)
    touched = 0
    for _ in range(100000):
        s = scene.advance(20, sample_every=1)
        touched += int((s.contacts > 0).sum())
        if touched and s.contacts.iloc[-1] == 0:
            break
    v = scene.velocities
    return (v[1, 0] - v[0, 0]) / speed, touched * scene.dt


@pytest.mark.parametrize("e", [0.5, 0.9])
def test_linear_restitution(e):
    kn = 1e6
    t_c = math.pi * math.sqrt(MASS / 2 / kn)
    measured, _ = binary_impact(ContactLaw("linear", kn=kn, restitution=e), 1.0, dt=t_c / 200)
    assert measured == pytest.approx(e, rel=5e-3)


@pytest.mark.parametrize("e", [0.5, 0.9])
@pytest.mark.parametrize("speed", [0.1, 3.0])
def test_hertz_restitution_independent_of_speed(e, speed):
    """The Tsuji form gives the set e at any impact speed for n = 3/2."""
    law = ContactLaw("hertz", youngs_modulus=1e9, poisson_ratio=0.3, restitution=e)
    measured, _ = binary_impact(law, speed, dt=2e-8)
    assert measured == pytest.approx(e, rel=2e-3)


def test_hertz_contact_time():
    """t_c = 2.868 (m*² / (R* E*² v))^(1/5) for an elastic Hertz impact."""
    e_mod, nu, speed = 1e9, 0.3, 1.0
    law = ContactLaw("hertz", youngs_modulus=e_mod, poisson_ratio=nu)
    e_star = e_mod / (2 * (1 - nu**2))
    t_c = 2.868 * ((MASS / 2) ** 2 / (R / 2 * e_star**2 * speed)) ** 0.2
    measured, duration = binary_impact(law, speed, dt=t_c / 400)
    assert measured == pytest.approx(1.0, abs=1e-4)
    assert duration == pytest.approx(t_c, rel=1e-2)


def test_free_fall_is_exact():
    law = ContactLaw("linear", kn=1e6)
    x0 = np.array([0.1, -0.2, 0.5])
    v0 = np.array([0.3, 0.0, 1.2])
    g = np.array([0.0, 0.0, -9.81])
    scene = Scene([R], [x0], vel=[v0], density=RHO, law=law, gravity=g, dt=1e-4)
    scene.advance(1000)
    t = scene.time
    np.testing.assert_allclose(scene.positions[0], x0 + v0 * t + 0.5 * g * t**2, rtol=1e-12)
    np.testing.assert_allclose(scene.velocities[0], v0 + g * t, rtol=1e-12)


def test_undamped_energy_does_not_drift():
    """A ball bouncing elastically on a floor for 1e5 steps: energy in flight stays put."""
    kn = 1e5
    law = ContactLaw("linear", kn=kn)
    scene = Scene([R], [[0, 0, 4 * R]], density=RHO, law=law, walls=[plane((0, 0, 0), (0, 0, 1))],
                  dt=math.pi * math.sqrt(MASS / kn) / 50)
    energies = []
    for _ in range(100):
        s = scene.advance(1000, sample_every=1000)
        if s.contacts.iloc[-1] == 0 and scene.forces[0, 2] == 0.0:
            v = scene.velocities[0]
            energies.append(0.5 * MASS * v @ v + MASS * 9.81 * scene.positions[0, 2])
    energies = np.array(energies)
    assert energies.size > 30
    assert np.abs(energies / energies[0] - 1).max() < 1e-4
    assert scene.step_count == 100000


def test_sliding_sphere_starts_rolling_at_five_sevenths():
    """A sphere launched without spin slides (deceleration μ g), then rolls at 5/7 v0."""
    mu, v0 = 0.3, 0.5
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.3, mu_s=mu)
    scene = Scene([R], [[0, 0, R - 1e-7]], vel=[[v0, 0, 0]], density=RHO, law=law,
                  walls=[plane((0, 0, 0), (0, 0, 1), name="floor")])
    scene.advance(int(0.01 / scene.dt))
    t_roll = 2 * v0 / (7 * mu * 9.81)
    samples = scene.advance(int(1.5 * t_roll / scene.dt))
    v = scene.velocities[0, 0]
    w = scene.angular_velocities[0, 1]
    assert v == pytest.approx(5 / 7 * v0, rel=1e-2)
    assert w * R == pytest.approx(v, rel=1e-3)  # rolling without slip
    assert samples.floor_fz_n.iloc[-1] == pytest.approx(-MASS * 9.81, rel=1e-3)


@pytest.mark.parametrize("slope_factor, slips", [(0.8, False), (1.2, True)])
def test_incline_coulomb_threshold(slope_factor, slips):
    """On an incline a sphere rolls without slip when tan θ < 7/2 μ (acceleration
    5/7 g sin θ) and slips above it (acceleration g (sin θ - μ cos θ))."""
    mu = 0.2
    theta = math.atan(slope_factor * 3.5 * mu)
    g = 9.81 * np.array([math.sin(theta), 0.0, -math.cos(theta)])
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.3, mu_s=mu)
    scene = Scene([R], [[0, 0, R - 1e-7]], density=RHO, law=law, gravity=g,
                  walls=[plane((0, 0, 0), (0, 0, 1))])
    scene.advance(int(0.005 / scene.dt))
    v1 = scene.velocities[0, 0]
    t1 = scene.time
    scene.advance(int(0.05 / scene.dt))
    accel = (scene.velocities[0, 0] - v1) / (scene.time - t1)
    slip = scene.velocities[0, 0] - scene.angular_velocities[0, 1] * R
    if slips:
        assert accel == pytest.approx(9.81 * (math.sin(theta) - mu * math.cos(theta)), rel=1e-2)
        assert slip > 1e-3
    else:
        assert accel == pytest.approx(5 / 7 * 9.81 * math.sin(theta), rel=1e-2)
        assert abs(slip) < 1e-4


def test_rolling_resistance_decelerates_at_five_sevenths_mu_r_g():
    """Type C rolling resistance at full mobilisation: M = μr R N gives a = -(5/7) μr g."""
    mu_r, v0 = 0.1, 0.2
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.3, mu_s=0.5,
                     mu_r=mu_r)
    scene = Scene([R], [[0, 0, R - 1e-7]], vel=[[v0, 0, 0]], omega=[[0, v0 / R, 0]], density=RHO,
                  law=law, walls=[plane((0, 0, 0), (0, 0, 1))])
    scene.advance(int(0.005 / scene.dt))
    v1, t1 = scene.velocities[0, 0], scene.time
    scene.advance(int(0.05 / scene.dt))
    accel = (scene.velocities[0, 0] - v1) / (scene.time - t1)
    assert accel == pytest.approx(-5 / 7 * mu_r * 9.81, rel=2e-2)
    # and it comes to rest instead of creeping on
    scene.advance(int(0.3 / scene.dt))
    assert abs(scene.velocities[0, 0]) < 1e-3


def test_momentum_is_conserved_in_a_cohesive_cluster():
    """Newton's third law in every kernel: no walls, no gravity, adhesive MEPA with friction
    and rolling; the total linear and angular momentum (orbital + spin) of a colliding,
    sticking cluster stay at their initial values to round-off."""
    rng = np.random.default_rng(3)
    n = 200
    grid = np.stack(np.meshgrid(*[np.arange(k) for k in (8, 5, 5)], indexing="ij"), -1).reshape(-1, 3)
    pos = (grid + 0.5) * 2.2 * R + rng.normal(0, 0.05 * R, grid.shape)
    vel = rng.normal(0, 0.02, (n, 3))
    omega = rng.normal(0, 5, (n, 3))
    law = ContactLaw("mepa", k1=1e6, k2=5e6, k_adh=2e6, n=1.5, mu_s=0.3, mu_r=0.2, restitution=0.5,
                     rolling_damping=0.3)
    scene = Scene(np.full(n, R), pos, vel=vel, omega=omega, density=RHO, law=law, gravity=(0, 0, 0),
                  impact_speed=1.0)
    m = MASS

    def momenta():
        v, w, x = scene.velocities, scene.angular_velocities, scene.positions
        spin = 0.4 * m * R**2 * w.sum(0)
        orbital = m * np.cross(x, v).sum(0)
        return m * v.sum(0), orbital + spin

    p0, lx0 = momenta()
    scene.advance(20000)
    p1, lx1 = momenta()
    assert scene.contact_count() > 100
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * np.abs(m * vel).sum())
    np.testing.assert_allclose(lx1, lx0, rtol=0, atol=1e-9 * np.abs(lx0).max())



def impact_step(k, n, m_eff, speed):
    """A step resolving an impact on ``f = k δ^n`` at ``speed``: the time to cross the peak
    overlap ``((n+1) m* v²/(2k))^(1/(n+1))`` at the impact speed, over 150 (the contact lasts
    about 3 of those: π for n = 1, 3.2 for n = 3/2)."""
    return ((n + 1) * m_eff * speed**2 / (2 * k)) ** (1 / (n + 1)) / speed / 150


@pytest.mark.parametrize("n", [1.0, 1.5, 2.0])
@pytest.mark.parametrize("speed", [0.1, 2.0])
def test_mepa_without_plasticity_restitution_is_the_set_value(n, speed):
    """MEPA with k1 = k2 and no adhesion is the elastic power law ``k δ^n``; with choice 7's
    dashpot (k_b = k1 = k2) the damping factor ``α(e, n)`` gives the set e at any speed for
    any n (REFERENCES §1.7; n = 2 is neither the linear nor the Hertz case)."""
    e, k = 0.6, {1.0: 1e6, 1.5: 1e8, 2.0: 1e10}[n]
    law = ContactLaw("mepa", k1=k, k2=k, n=n, restitution=e)
    measured, _ = binary_impact(law, speed, dt=impact_step(k, n, MASS / 2, speed))
    assert measured == pytest.approx(e, rel=3e-3)


def impacts_in_a_row(scene, count):
    """Let a two-body contact close and open ``count`` times, sending the bodies back at each
    other within a few steps of parting (their pair stays in the neighbour list); the
    restitution of each impact from the relative speed along x (to a wall: particle 0's)."""
    def relative_x():
        v = scene.velocities
        return v[1, 0] - v[0, 0] if len(v) > 1 else -v[0, 0]

    out = []
    for _ in range(count):
        before = relative_x()
        touched = False
        for _ in range(20000):
            contacts = scene.advance(5, sample_every=1).contacts.to_numpy()
            touched |= bool(contacts.any())
            if touched and contacts[-1] == 0:
                break
        out.append(-relative_x() / before)
        scene.set_velocities(-scene.velocities)
    return out


@pytest.mark.parametrize("against", ["sphere", "plane"])
def test_mepa_history_is_cleared_when_the_contact_ends(against):
    """Choice 4 in the engine: once the overlap reaches zero the contact forgets δmax, so the
    next impact, at the slower rebound speed, loads on k1 again and loses the same fraction of
    its energy (the hysteresis restitution is speed independent for k_adh = 0). A contact
    that kept δmax would reload on the k2 line below it and come back elastically (e = 1)."""
    n, k2, speed = 1.5, 1e8, 0.5
    law = ContactLaw("mepa", k1=k2 / 5, k2=k2, n=n)
    lam = 0.8
    e_hysteresis = math.sqrt(5 * (1 - lam ** ((n + 1) / n) - (n + 1) * lam * (1 - lam ** (1 / n))))
    m_eff = MASS / 2 if against == "sphere" else MASS
    dt = impact_step(k2 / 5, n, m_eff, speed) / 2
    if against == "sphere":
        scene = Scene([R, R], [[-R - 1e-9, 0, 0], [R + 1e-9, 0, 0]], vel=[[speed / 2, 0, 0], [-speed / 2, 0, 0]],
                      density=RHO, law=law, gravity=(0, 0, 0), dt=dt, impact_speed=speed)
    else:
        scene = Scene([R], [[R + 1e-9, 0, 0]], vel=[[-speed, 0, 0]], density=RHO, law=law,
                      walls=[plane((0, 0, 0), (1, 0, 0))], gravity=(0, 0, 0), dt=dt, impact_speed=speed)
    restitutions = impacts_in_a_row(scene, 3)
    np.testing.assert_allclose(restitutions, e_hysteresis, rtol=3e-3)
