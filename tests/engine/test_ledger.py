"""Energy ledger: the contact terms against a two-body leapfrog integration of the law
kernels (the ring shear cell's books: tests/ringshear/test_energy_ledger.py)."""

from __future__ import annotations

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, plane
from shearlab.engine.laws import contact_energy, contact_response
from shearlab.engine.ledger import energy_balance
from shearlab.errors import InputError

ON = True  # a selector that switches a law on (see laws.py)


def _collide(law: ContactLaw, dt: float, *, offset=0.4e-3, spin=30.0, speed=0.5, sideways=0.1):
    """Two 1 mm spheres in an oblique, spinning impact, integrated here with leapfrog from the
    law kernels. Returns (kinetic energy lost, the ledger's dissipation by kind, the largest
    elastic energy): after separation the books must balance on kinetic energy alone."""
    r, rho = 1e-3, 2500.0
    m = 4 / 3 * np.pi * r**3 * rho
    inertia = 0.4 * m * r**2
    x = np.array([[0.0, 0.0, 0.0], [2 * r + 1e-6, offset, 0.0]])
    v = np.array([[speed, 0.0, 0.0], [-speed, sideways, 0.0]])
    w = np.array([[0.0, 0.0, spin], [0.0, 0.0, 0.0]])
    selectors = (ON if law.normal == "hertz" else None, ON if law.normal == "mepa" else None,
                 ON if law.k_adh > 0 else None, ON if law.mu_s > 0 else None, ON if law.mu_r > 0 else None)
    p = tuple(law.row())
    h = (0.0,) * 8
    ke0 = 0.5 * m * (v**2).sum() + 0.5 * inertia * (w**2).sum()
    lost = {"damping": 0.0, "friction": 0.0, "plastic": 0.0, "stiffening": 0.0}
    peak_elastic = 0.0
    touched = False
    for _ in range(200000):
        d = x[0] - x[1]
        dist = float(np.linalg.norm(d))
        delta = 2 * r - dist
        force = np.zeros(3)
        torques = np.zeros((2, 3))
        if delta > 0:
            touched = True
            n = d / dist
            args = (p, delta, *n, r / 2, m / 2, 2 / (inertia + m * r**2), r - delta / 2, r - delta / 2,
                    *(v[0] - v[1]), *w[0], *w[1], dt)
            out = contact_response(*args, h, *selectors)
            el, dm, fr, pl, st = contact_energy(*args, h, out[10], *selectors)
            lost["damping"] += dm
            lost["friction"] += fr
            lost["plastic"] += pl
            lost["stiffening"] += st
            peak_elastic = max(peak_elastic, el)
            force = np.array(out[0:3])
            torques = np.array([out[3:6], out[6:9]])
            h = out[10]
        elif touched:
            break
        else:
            h = (0.0,) * 8
        v[0] += force / m * dt
        v[1] -= force / m * dt
        w += torques / inertia * dt
        x += v * dt
    ke1 = 0.5 * m * (v**2).sum() + 0.5 * inertia * (w**2).sum()
    return ke0 - ke1, lost, peak_elastic


LAWS = {
    "linear": ContactLaw("linear", kn=1e5, restitution=0.5, mu_s=0.3, mu_r=0.1, rolling_damping=0.3),
    "hertz": ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.5, mu_s=0.3, mu_r=0.1,
                        rolling_damping=0.3),
    "mepa": ContactLaw("mepa", k1=1e6, k2=5e6, k_adh=5e5, n=1.5, restitution=0.5, mu_s=0.3, mu_r=0.1,
                       rolling_damping=0.3),
}


@pytest.mark.parametrize("name", sorted(LAWS))
def test_contact_terms_balance_an_impact_to_first_order_in_the_step(name):
    """Kinetic energy lost in the impact = damping + friction + plastic - stiffening, to 1 %
    at ~40 steps per contact, and the error halves with the step (first order: the dashpot
    and cap terms use the half-step velocities the forces used)."""
    law = LAWS[name]
    errors = []
    for dt in (2e-7, 1e-7):
        lost, parts, peak = _collide(law, dt)
        booked = parts["damping"] + parts["friction"] + parts["plastic"] - parts["stiffening"]
        assert peak > 0 and parts["damping"] > 0 and parts["friction"] > 0
        errors.append(abs(booked - lost) / lost)
    assert errors[0] < 0.01
    assert 1.6 < errors[0] / errors[1] < 2.4


def test_mepa_plastic_loss_of_a_head_on_impact_is_ludings():
    """n = 1, no damping, no adhesion: the contact returns k1/k2 of the energy (Luding 2008,
    e² = k1/k2); the ledger books the rest as plastic, to 0.2 %."""
    law = ContactLaw("mepa", k1=1e6, k2=4e6, n=1.0, restitution=1.0, mu_s=0.3, mu_r=0.1)
    lost, parts, _ = _collide(law, 1e-7, offset=0.0, spin=0.0, sideways=0.0)
    m = 4 / 3 * np.pi * 1e-9 * 2500.0
    ke0 = 2 * 0.5 * m * 0.5**2
    assert parts["damping"] == 0.0 and parts["friction"] == 0.0
    assert lost == pytest.approx((1 - 1e6 / 4e6) * ke0, rel=2e-3)
    assert parts["plastic"] == pytest.approx(lost, rel=2e-3)


def test_mepa_plastic_loss_past_the_plastic_limit_stops_growing():
    """n = 1, no damping: with Luding's plastic limit (δp <= φf 2R*, here 8e-7 m) the
    contact loads on k1 to δ* = δp*/(1 - k1/k2), then elastically on the k2 line; the
    plastic loss is k1 δ*² (1 - k1/k2)/2 whatever the impact speed (the seed's law loses
    (1 - k1/k2) of it), and the ledger books it, to 0.5 %."""
    k1, k2, phi_f = 1e6, 4e6, 8e-4
    d_star = phi_f * 1e-3 / (1 - k1 / k2)  # 2R* = r = 1 mm
    expected = 0.5 * k1 * d_star**2 * (1 - k1 / k2)
    law = ContactLaw("mepa", k1=k1, k2=k2, n=1.0, restitution=1.0, mu_s=0.3, plastic_limit=phi_f)
    for speed in (0.5, 1.0):  # δmax 2.3e-6 and 3.6e-6 m, both past δ* = 1.07e-6 m
        lost, parts, _ = _collide(law, 5e-8, offset=0.0, spin=0.0, sideways=0.0, speed=speed)
        assert lost == pytest.approx(expected, rel=5e-3)
        assert parts["plastic"] == pytest.approx(lost, rel=5e-3)


# (the next two: any law; MEPA with adhesion, friction and rolling is a kernel variant the
# cluster and stability tests compile anyway)
def test_balance_needs_a_ledger_scene():
    scene = Scene(radius=[1e-3], pos=[[0, 0, 2e-3]], density=2500.0, law=LAWS["mepa"],
                  walls=[plane((0, 0, 0), (0, 0, 1))])
    with pytest.raises(InputError, match="ledger=True"):
        energy_balance(scene.advance(10, 5))


def test_ledger_is_compiled_only_when_asked():
    scene = Scene(radius=[1e-3], pos=[[0, 0, 2e-3]], density=2500.0, law=LAWS["mepa"],
                  walls=[plane((0, 0, 0), (0, 0, 1))])
    assert scene.physics["ledger"] is False
    assert "wall_work_j" not in scene.advance(10, 5)
