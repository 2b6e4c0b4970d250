"""Stiff and extreme cases: time step, guards, degenerate scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, estimate_time_step, plane
from shearlab.errors import InputError, SimulationError

R = 3.175e-3
RHO = 2481.3
TABLE1 = dict(k1=4.75e8, k2=2.37e9, k_adh=5.93e8, n=1.5, mu_s=0.35, mu_r=0.3, restitution=0.5)


def settling_column(law, n=30, **kwargs):
    rng = np.random.default_rng(11)
    pos = np.zeros((n, 3))
    pos[:, 0] = rng.normal(0, 0.2 * R, n)
    pos[:, 1] = rng.normal(0, 0.2 * R, n)
    pos[:, 2] = 1.1 * R + 2.25 * R * np.arange(n)  # radii vary ±10 %: no initial overlap
    radius = R * (1 + 0.1 * rng.uniform(-1, 1, n))
    walls = [plane((0, 0, 0), (0, 0, 1), name="floor")]
    return Scene(radius, pos, density=RHO, law=law, walls=walls, **kwargs)


@pytest.mark.parametrize("stiffness_factor", [1.0, 1000.0])
def test_stiff_mepa_with_auto_dt_stays_bounded(stiffness_factor):
    """k2 up to 1000× Table 1 with the automatic step: a collapsing column settles."""
    law = ContactLaw("mepa", **{**TABLE1, "k1": TABLE1["k1"] * stiffness_factor,
                                "k2": TABLE1["k2"] * stiffness_factor,
                                "k_adh": TABLE1["k_adh"] * stiffness_factor})
    scene = settling_column(law)
    total = int(0.02 / scene.dt)
    samples = scene.advance(total, sample_every=total // 10)
    assert np.all(np.isfinite(scene.positions))
    assert samples.max_overlap_ratio.max() < 0.05
    # the column's energy goes down, never up by orders of magnitude
    ke = samples.kinetic_energy_j.values
    assert ke.max() < 10 * (30 * 4 / 3 * math.pi * R**3 * RHO * 9.81 * 0.2)
    assert scene.dt < 1e-6 / math.sqrt(stiffness_factor) * 2


def test_time_step_scales_with_stiffness():
    law = ContactLaw("mepa", **TABLE1)
    stiff = law.with_(k1=law.k1 * 1000, k2=law.k2 * 1000, k_adh=law.k_adh * 1000)
    r = np.full(10, R)
    m = 4 / 3 * math.pi * r**3 * RHO
    soft = estimate_time_step([law], r, m, max_stress=4e4)
    hard = estimate_time_step([stiff], r, m, max_stress=4e4)
    # MEPA n = 3/2 under a fixed force: tangent stiffness ∝ k2 k1^(-1/3)
    assert soft.dt_limit / hard.dt_limit == pytest.approx(math.sqrt(1000 * 1000 ** (-1 / 3)), rel=1e-9)



@pytest.mark.parametrize("kt_ratio, mu_s, governs", [(1.0, 0.5, "tangential"), (0.2, 0.5, "normal"),
                                                      (1.0, 0.0, "normal")])
def test_time_step_limit_takes_the_stiffest_branch(kt_ratio, mu_s, governs):
    """``dt = 0.17 sqrt(m_min/k_max)`` with ``k_max`` the larger of k_n and 3.5 k_t (a
    tangential spring coupled to rotation acts on 2/7 m*); without friction k_t plays no part.
    The smallest sphere sets m_min."""
    kn = 1e6
    law = ContactLaw("linear", kn=kn, kt=kt_ratio * kn, mu_s=mu_s)
    r = np.array([R, 2 * R, 1.5 * R])
    m = 4 / 3 * math.pi * r**3 * RHO
    k_max = 3.5 * kt_ratio * kn if governs == "tangential" else kn
    limit = estimate_time_step([law], r, m)
    assert limit.dt_limit == pytest.approx(0.17 * math.sqrt(m.min() / k_max), rel=1e-12)
    assert limit.max_stiffness == pytest.approx(k_max, rel=1e-12)


def test_time_step_limit_under_an_impact_uses_the_impact_overlap():
    """An impact at v stops at ``½ m* v² = k1 δ^(n+1)/(n+1)`` (virgin loading); MEPA's
    stiffest branch there is the unloading tangent ``n k2 δ^(n-1)``; sphere-wall contacts
    (m* = m, R* = R) reach deeper than sphere-sphere ones (m* = m/2) and set the step."""
    law = ContactLaw("mepa", **TABLE1)
    r = np.array([R])
    m = 4 / 3 * math.pi * r**3 * RHO
    speed, n = 3.0, 1.5
    delta = ((n + 1) * m[0] * speed**2 / (2 * TABLE1["k1"])) ** (1 / (n + 1))
    k_max = max(n * TABLE1["k2"] * delta ** (n - 1), 3.5 * n * TABLE1["k1"] * delta ** (n - 1))
    limit = estimate_time_step([law, law], r, m, impact_speed=speed)
    assert limit.max_overlap == pytest.approx(delta, rel=1e-12)
    assert limit.dt_limit == pytest.approx(0.17 * math.sqrt(m[0] / k_max), rel=1e-12)
    pair_only = estimate_time_step([law], r, m, impact_speed=speed)
    assert pair_only.max_overlap == pytest.approx(delta * 2 ** (-1 / (n + 1)), rel=1e-12)
    assert pair_only.dt_limit > limit.dt_limit

def test_dt_over_the_limit_is_refused_with_the_limit():
    law = ContactLaw("mepa", **TABLE1)
    probe = settling_column(law)
    limit = probe.time_step.dt_limit
    with pytest.raises(InputError, match=r"exceeds the stable limit .* allowed dt <= "):
        settling_column(law, dt=2 * limit)
    assert settling_column(law, dt=0.9 * limit).dt == 0.9 * limit


def test_user_dt_above_limit_blows_up_without_the_check():
    """The limit is real: at 3× the limit a dense bed explodes, and the guard names the
    cause and the fix instead of leaving NaNs."""
    law = ContactLaw("linear", kn=1e6, restitution=0.9)
    scene = settling_column(law, n=30)
    scene.dt = 40 * scene.time_step.dt_limit  # bypass the refusal on purpose
    with pytest.raises(SimulationError, match=r"(blew up|overlap).*Fix"):
        scene.advance(20000, sample_every=1000)


def test_deep_overlap_stops_with_the_guard_message():
    law = ContactLaw("linear", kn=1e2)  # far too soft for the weight of the column
    scene = settling_column(law, n=10, dt=1e-5)
    with pytest.raises(SimulationError, match=r"overlap of .* % of a particle radius.*deepest now: particle \d+ "
                       r"\(r .* mm at x .* mm\) against (particle \d+|wall 'floor').*Fix: raise the stiffness"):
        scene.advance(200000, sample_every=1000)


def test_deepest_contact_names_the_particle_and_what_it_presses_against():
    """Where a run stopped: the deepest pair or wall contact, by hand-placed overlaps
    (20 % between two spheres; then one sphere 30 % into the floor), in the caller's numbering."""
    law = ContactLaw("linear", kn=1e5)
    floor = [plane((0, 0, 0), (0, 0, 1), name="floor")]

    def scene_with(z_third):
        pos = np.array([[8 * R, 0.0, z_third], [0.0, 0.0, 5 * R], [1.8 * R, 0.0, 5 * R]])
        return Scene(np.full(3, R), pos, density=RHO, law=law, walls=floor)

    deepest = scene_with(2 * R).deepest_contact()
    assert deepest["ratio"] == pytest.approx(0.2, rel=1e-9)
    assert {deepest["particle"], int(deepest["against"].split()[-1])} == {1, 2}
    scene = scene_with(0.7 * R)
    deepest = scene.deepest_contact()
    assert deepest["ratio"] == pytest.approx(0.3, rel=1e-9) and deepest["against"] == "wall 'floor'"
    assert deepest["particle"] == 0 and deepest["position_m"][2] == pytest.approx(0.7 * R)
    message = scene._overlap_message(0.3)
    assert f"deepest now: particle 0 (r {1e3 * R:.3g} mm at x {8e3 * R:.1f}, y 0.0, z {0.7e3 * R:.1f} mm) " \
        "against wall 'floor', 30.0 %" in message
    apart = Scene(np.full(2, R), np.array([[0.0, 0.0, 2 * R], [3 * R, 0.0, 2 * R]]), density=RHO, law=law, walls=floor)
    assert apart.deepest_contact() is None


def test_nan_stops_with_a_message():
    law = ContactLaw("linear", kn=1e5)
    scene = settling_column(law, n=5)
    scene.vel[0, 0] = np.nan
    with pytest.raises(SimulationError, match="NaN/inf"):
        scene.advance(10)


def test_overlap_beyond_the_load_estimate_stops_the_run():
    """Contacts deeper than the time step was computed for: stop and say what to pass."""
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.5)
    walls = [plane((0, 0, 0), (0, 0, 1), name="floor")]
    # estimate for a tiny load, then hit the floor hard
    scene = Scene([R], [[0, 0, 1.01 * R]], vel=[[0, 0, -5.0]], density=RHO, law=law, walls=walls,
                  impact_speed=1e-4, max_stress=0.0, gravity=(0, 0, 0), dt_safety=1.0,
                  max_overlap_ratio=0.5)
    with pytest.raises(SimulationError, match=r"pass the real max_stress/impact_speed"):
        scene.advance(2000, sample_every=100)


@pytest.mark.parametrize("n", [0, 1])
def test_zero_and_one_particle(n):
    law = ContactLaw("linear", kn=1e5, mu_s=0.3)
    pos = np.array([[0.0, 0.0, 0.05]])[:n]
    scene = Scene(np.full(n, R), pos, density=RHO, law=law, walls=[plane((0, 0, 0), (0, 0, 1))])
    samples = scene.advance(100, sample_every=10)
    assert len(samples) == 10
    assert scene.contact_count() == 0
    if n:
        assert scene.positions[0, 2] < 0.05


def test_touching_at_a_distance_exerts_no_force():
    """Two spheres exactly touching, and two inside the skin, feel nothing."""
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, mu_s=0.3)
    pos = [[0, 0, 0], [2 * R, 0, 0], [0, 3 * R, 0], [2 * R + 1e-5, 3 * R, 0]]
    scene = Scene(np.full(4, R), pos, density=RHO, law=law, gravity=(0, 0, 0), skin=1e-4)
    assert scene.n_pairs == 2
    scene.advance(10)
    np.testing.assert_array_equal(scene.forces, 0.0)
    assert scene.contact_count() == 0
