"""Contact laws against closed forms and against Yade's Luding law (an independent code).

The MEPA choices the seed leaves open are numbered as in ``shearlab/engine/laws.py`` and
``../shared/REFERENCES.md`` §1; each has a test here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from shearlab.engine import ContactLaw, trace_contact
from shearlab.errors import InputError

REFERENCE = Path(__file__).parent / "reference"
K2 = 2.37e9  # seed Table 1 (N/m^n)
K1 = K2 / 5
K_ADH = K1


def mepa(n, k_adh=K_ADH, **extra):
    return {"k1": K1, "k2": K2, "k_adh": k_adh, "n": n, **extra}


def ramp(*points, steps=400):
    """Piecewise-linear overlap path through ``points``."""
    parts = [np.linspace(a, b, steps, endpoint=False) for a, b in zip(points[:-1], points[1:])]
    return np.concatenate(parts + [np.array([points[-1]])])


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_plastic_overlap_and_pull_off_closed_forms(n):
    """Choice 1 (δp^n = (1 - k1/k2) δmax^n) and the pull-off point of eq. (4)."""
    d_max = 3e-6
    path = ramp(0.0, d_max, 0.0, steps=20000)[1:]
    df = trace_contact("mepa", mepa(n), path)
    unload = df.iloc[np.argmax(df.delta.values) :]
    # plastic overlap: where unloading crosses f = 0
    crossing = unload.delta.values[np.argmax(unload.fn.values < 0)]
    assert crossing / d_max == pytest.approx(0.8 ** (1 / n), abs=2e-4)
    # pull-off: the minimum force and where it is reached
    i_min = np.argmin(unload.fn.values)
    d_min_expected = d_max * ((K2 - K1) / (K2 + K_ADH)) ** (1 / n)
    assert unload.delta.values[i_min] == pytest.approx(d_min_expected, rel=1e-3)
    assert unload.fn.values[i_min] == pytest.approx(-K_ADH * d_min_expected**n, rel=1e-3)
    # REFERENCES gives the numbers for n = 3/2: 0.86177
    if n == 1.5:
        assert 0.8 ** (1 / 1.5) == pytest.approx(0.86177, abs=1e-5)


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_branches_are_bounded(n):
    """Eq. (4): f3 <= f <= f1 on any path, and f = f2 of the current history inside."""
    rng = np.random.default_rng(7)
    path = np.abs(np.cumsum(rng.normal(0.0, 2e-8, 20000))) + 1e-9
    df = trace_contact("mepa", mepa(n), path)
    x = path**n
    assert np.all(df.fn.values <= K1 * x * (1 + 1e-12))
    assert np.all(df.fn.values >= -K_ADH * x * (1 + 1e-12))
    # inside the bounds the force lies on a k2 line of the recorded history
    x_p = (1 - K1 / K2) * df.x_max.values
    inside = (df.fn.values < K1 * x * (1 - 1e-9)) & (df.fn.values > -K_ADH * x * (1 - 1e-9))
    assert inside.sum() > 1000
    np.testing.assert_allclose(df.fn.values[inside], K2 * (x[inside] - x_p[inside]),
                               rtol=1e-9, atol=1e-9 * K1 * x.max())


R_EFF = 1e-3  # m: 2R* = 2 mm
PHI_F = 5e-4  # plastic limit: δp <= φf 2R* = 1e-6 m


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_plastic_limit_caps_the_plastic_overlap_and_the_pull_off(n):
    """Luding's plastic limit (``plastic_limit`` φf; not in the seed): x_p = min((1 - k1/k2)
    x_max, (φf 2R*)^n). Closed forms: virgin loading k1 x up to x* = x_p*/(1 - k1/k2), then
    the k2 line k2 (x - x_p*), continuous at x*; unloading from any δmax beyond x* crosses
    zero at δp* = φf 2R* and pulls off at x_min = k2 x_p*/(k2 + k_adh) with -k_adh x_min,
    the same for every δmax. Without the limit δp and the pull-off grow with δmax."""
    d_p_cap = PHI_F * 2 * R_EFF
    x_p_cap = d_p_cap**n
    x_star = x_p_cap / (1 - K1 / K2)
    x_min = K2 * x_p_cap / (K2 + K_ADH)
    pull_offs = {}
    for d_max in (3e-6, 6e-6):  # both past δ* (1.25e-6 at n = 1, 1.16e-6 at n = 3/2)
        path = ramp(0.0, d_max, 0.0, steps=20000)[1:]
        df = trace_contact("mepa", mepa(n, plastic_limit=PHI_F), path, r_eff=R_EFF)
        x = df.delta.values**n
        load = df.iloc[: np.argmax(df.delta.values) + 1]
        xl = load.delta.values**n
        expected = np.where(xl <= x_star, K1 * xl, K2 * (xl - x_p_cap))
        np.testing.assert_allclose(load.fn.values, expected, rtol=1e-9, atol=1e-12 * K2 * x.max())
        unload = df.iloc[np.argmax(df.delta.values):]
        crossing = unload.delta.values[np.argmax(unload.fn.values < 0)]
        assert crossing == pytest.approx(d_p_cap, rel=1e-3)
        i_min = np.argmin(unload.fn.values)
        assert unload.delta.values[i_min] ** n == pytest.approx(x_min, rel=2e-3)
        pull_offs[d_max] = unload.fn.values[i_min]
        assert pull_offs[d_max] == pytest.approx(-K_ADH * x_min, rel=2e-3)
        # the seed's law on the same path: δp = (1 - k1/k2)^(1/n) δmax, far past the cap
        free = trace_contact("mepa", mepa(n), path, r_eff=R_EFF)
        crossing_free = free.delta.values[np.argmax(free.delta.values)
                                          + np.argmax(free.fn.values[np.argmax(free.delta.values):] < 0)]
        assert crossing_free == pytest.approx(0.8 ** (1 / n) * d_max, rel=1e-3)
    assert pull_offs[3e-6] == pytest.approx(pull_offs[6e-6], rel=2e-3)


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_plastic_limit_keeps_its_force_under_stiffness_scaling(n):
    """The fidelity rule scales k1, k2, k_adh by s; a plastic limit φf × s^(-1/n) keeps the
    capped pull-off force (``Material.with_stiffness_scale``'s rule): traced on the same
    forces, the pull-offs of the law and of the law at s = 0.1 agree."""
    s = 0.1
    pull = []
    for scale in (1.0, s):
        law = ContactLaw("mepa", k1=K1 * scale, k2=K2 * scale, k_adh=K_ADH * scale, n=n,
                         plastic_limit=PHI_F * scale ** (-1.0 / n))
        d_max = 4e-6 * scale ** (-1.0 / n)  # the same peak force on the virgin line
        path = ramp(0.0, d_max, 0.0, steps=20000)[1:]
        pull.append(trace_contact(law, overlaps=path, r_eff=R_EFF).fn.min())
    assert pull[1] == pytest.approx(pull[0], rel=3e-3)
    assert pull[0] == pytest.approx(-K_ADH * K2 * (PHI_F * 2 * R_EFF) ** n / (K2 + K_ADH), rel=3e-3)


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_adhesive_branch_history_follows_the_point(n):
    """Choice 3: on the adhesive branch x_max = x (k2 + k_adh)/(k2 - k1); a reload from
    there follows the new k2 line, which passes through the current point."""
    d_max = 3e-6
    d_low = 0.5 * d_max  # below the pull-off point: on the adhesive branch
    down = ramp(0.0, d_max, d_low, steps=5000)[1:]
    path = np.concatenate([down, ramp(d_low, 0.6 * d_max, steps=5000)[1:]])  # below the new δmax
    df = trace_contact("mepa", mepa(n), path)
    at_low = down.size - 1
    x_low = d_low**n
    assert df.x_max.values[at_low] == pytest.approx(x_low * (K2 + K_ADH) / (K2 - K1), rel=1e-9)
    assert df.fn.values[at_low] == pytest.approx(-K_ADH * x_low, rel=1e-9)
    reload = df.iloc[at_low + 1 :]
    x_max_new = x_low * (K2 + K_ADH) / (K2 - K1)
    expected = K2 * (reload.delta.values**n - (1 - K1 / K2) * x_max_new)
    np.testing.assert_allclose(reload.fn.values, expected, rtol=1e-9, atol=1e-9 * K1 * d_max**n)


def test_mepa_recontact_starts_virgin():
    """Choice 4: at δ <= 0 the contact ends and its history is cleared."""
    path = np.concatenate([ramp(0.0, 3e-6, 0.0, steps=500)[1:], [0.0], ramp(0.0, 1e-6, steps=500)[1:]])
    df = trace_contact("mepa", mepa(1.5), path)
    tail = df.iloc[-500:]
    np.testing.assert_allclose(tail.fn.values, K1 * tail.delta.values**1.5, rtol=1e-12)
    assert df.fn.values[1000] == 0.0


def test_mepa_reduces_to_elastic_power_law_when_k1_equals_k2():
    """The seed: 'If k1 is set equal to k2, the model is reduced to the linear or Hertzian'."""
    path = ramp(0.0, 2e-6, 0.5e-6, 1.5e-6)
    df = trace_contact("mepa", {"k1": K2, "k2": K2, "k_adh": 0.0, "n": 1.5}, path)
    np.testing.assert_allclose(df.fn.values, K2 * path**1.5, rtol=1e-12)


def test_mepa_n1_against_yade_luding_law():
    """MEPA n = 1 is Luding's law: compare a loading-unloading-tension-reloading cycle with
    Yade 2023.02 (``reference/make_yade_luding.py``; constant k2, see README-yade.md)."""
    meta = json.loads((REFERENCE / "yade_luding_cycle.json").read_text())
    yade = pd.read_csv(REFERENCE / "yade_luding_cycle.csv")
    # the contact ends between Yade's two contacts: drive it through zero overlap there
    overlaps = []
    for contact, rows in yade.groupby("contact", sort=True):
        if overlaps:
            overlaps.append(0.0)
        overlaps.extend(rows.delta.tolist())
    df = trace_contact("mepa", {"k1": meta["k1"], "k2": meta["k2"], "k_adh": meta["k_adh"], "n": 1.0},
                       overlaps)
    ours = df[df.delta > 0].fn.values
    scale = np.abs(yade.fn.values).max()
    assert ours.size == len(yade)
    np.testing.assert_allclose(ours, yade.fn.values, rtol=0, atol=1e-9 * scale)
    assert yade.fn.min() < -0.3 * scale  # the cycle does reach tension


def test_mepa_hysteresis_restitution_closed_form_via_trace():
    """Energy returned on unloading over energy stored on loading (γ = 0, k_adh = 0):
    e² = (k2/k1)[1 - λ^((n+1)/n) - (n+1) λ (1 - λ^(1/n))], λ = 1 - k1/k2 (REFERENCES §1)."""
    for n, expected in ((1.0, 0.4472), (1.5, 0.4131)):
        lam = 1 - K1 / K2
        e2 = (K2 / K1) * (1 - lam ** ((n + 1) / n) - (n + 1) * lam * (1 - lam ** (1 / n)))
        assert math.sqrt(e2) == pytest.approx(expected, abs=1e-4)
        path = ramp(0.0, 2e-6, 0.0, steps=100000)
        df = trace_contact("mepa", mepa(n, k_adh=0.0), path)
        work = np.diff(df.delta.values) * 0.5 * (df.fn.values[1:] + df.fn.values[:-1])
        stored = work[work > 0].sum()
        returned = -work[work < 0].sum()
        assert math.sqrt(returned / stored) == pytest.approx(math.sqrt(e2), rel=1e-3)


def test_tangential_spring_stick_slip_linear():
    """Coulomb-limited spring: F = kt s in stick, μ N in slip, elastic unloading from the cap."""
    kn, kt, mu = 1e6, 4e5, 0.3
    delta = 1e-5  # N = 10 N, cap 3 N, slip at s = 7.5 µm
    s = np.concatenate([np.linspace(0, 15e-6, 301), np.linspace(15e-6, 5e-6, 201)[1:]])
    df = trace_contact("linear", {"kn": kn, "kt": kt, "mu_s": mu}, np.full(s.size, delta), tangential=s)
    cap = mu * kn * delta
    stick = s[:301] < cap / kt
    np.testing.assert_allclose(df.ft.values[:301][stick], kt * s[:301][stick], rtol=1e-9)
    np.testing.assert_allclose(df.ft.values[:301][~stick], cap, rtol=1e-9)
    # reversal: the spring unloads elastically from the cap, then slips the other way
    back = df.ft.values[301:]
    np.testing.assert_allclose(back, np.maximum(cap - kt * (15e-6 - s[301:]), -cap), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(df.fn.values, kn * delta)


def _turn_the_normal(history, angle_step, steps):
    """A stuck spring (no relative motion, ``v_t = 0``) while the contact normal turns about z
    by ``angle_step`` a step, as two spheres rolling round each other do."""
    from shearlab.engine.laws import MU_S, N_SLOTS, tangential_force

    p = np.zeros(N_SLOTS)
    p[MU_S] = 1e9  # never slips: only the rotation of the history acts
    sx, sy, sz = history
    for k in range(1, steps + 1):
        nx, ny = math.cos(k * angle_step), math.sin(k * angle_step)
        *_, sx, sy, sz = tangential_force(p, 1.0, 1.0, 0.0, nx, ny, 0.0, 0.0, 0.0, 0.0, 1e-7, sx, sy, sz)
    return np.array([sx, sy, sz]), np.array([nx, ny, 0.0])


def test_a_stuck_spring_turns_with_its_contact_plane_and_keeps_its_length():
    """The history is projected into the new tangent plane and rescaled to its old length
    (as LIGGGHTS ``tangential_model_history.h``). A spring in the plane the normal turns in
    follows the normal exactly: after a quarter turn in 1571 steps ξ = |ξ| e_θ, still normal
    to n, its length kept to the rescale's remainder: each step multiplies it by
    cos dθ (1 + sin²dθ / 2) = 1 - 3 dθ⁴/8 + …, 5.9e-10 in all here (without the rescale,
    cos(dθ)^N: 7.9e-4)."""
    d_theta, steps = 1e-3, 1571
    xi, n = _turn_the_normal((0.0, 2e-6, 0.0), d_theta, steps)
    theta = steps * d_theta
    length = np.linalg.norm(xi)
    np.testing.assert_allclose(xi / length, [-math.sin(theta), math.cos(theta), 0.0], rtol=0, atol=1e-12)
    assert abs(xi @ n) < 1e-18
    per_step = math.cos(d_theta) * (1.0 + 0.5 * math.sin(d_theta) ** 2)
    assert length / 2e-6 - 1.0 == pytest.approx(per_step ** steps - 1.0, rel=1e-3)


@pytest.mark.parametrize("d_theta", [1e-3, 1e-4])
def test_a_stuck_springs_axial_part_drifts_at_first_order_in_the_turn_per_step(d_theta):
    """The projection does not turn the history rigidly: the part along the turning axis is
    never projected away, so the in-plane part's share shrinks each step by cos(dθ) before the
    rescale. In closed form tan ψ_N = tan ψ_0 cos(dθ)^N (ψ from the axis), a drift of
    θ dθ / 2 in log tan ψ after a turn θ; it vanishes as dθ → 0 (1e-4 rad a step is a sphere
    rolling a radius in 10⁴ steps). A rigid turn would keep ψ."""
    theta = math.pi / 2
    steps = round(theta / d_theta)
    xi, n = _turn_the_normal((0.0, 3e-6, 4e-6), d_theta, steps)   # tan ψ_0 = 3/4, |ξ| = 5 µm
    in_plane = math.hypot(xi[0], xi[1])
    assert in_plane / xi[2] == pytest.approx(0.75 * math.cos(d_theta) ** steps, rel=1e-8)
    assert np.linalg.norm(xi) == pytest.approx(5e-6, rel=1e-8) and abs(xi @ n) < 1e-17
    assert math.log(0.75 * xi[2] / in_plane) == pytest.approx(theta * d_theta / 2, rel=1e-3)


def test_coulomb_limit_under_tension_uses_adhesive_load():
    """Choice 5: the cap is μ_s max(0, f_hys + k_adh δ^n), so a contact in tension still has
    friction until the pull-off point, where N = 0."""
    n = 1.0
    d_max = 3e-6
    delta_p = 0.8 * d_max  # f_hys = 0 here: N = k_adh δp
    path = ramp(0.0, d_max, delta_p, steps=1000)
    s = np.concatenate([np.zeros(path.size), np.linspace(0, 1e-3, 200)[1:]])
    path = np.concatenate([path, np.full(199, delta_p)])
    df = trace_contact("mepa", mepa(n, mu_s=0.35), path, tangential=s)
    assert df.fn.values[-1] == pytest.approx(0.0, abs=1e-9 * K1 * d_max)
    assert df.ft.values[-1] == pytest.approx(0.35 * K_ADH * delta_p, rel=1e-9)
    # at the pull-off point the load, hence the friction, vanishes
    d_min = d_max * (K2 - K1) / (K2 + K_ADH)
    path2 = np.concatenate([ramp(0.0, d_max, d_min, steps=1000), np.full(199, d_min)])
    df2 = trace_contact("mepa", mepa(n, mu_s=0.35), path2, tangential=s)
    assert abs(df2.ft.values[-1]) < 1e-6 * 0.35 * K_ADH * d_min


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_coulomb_limit_hysteretic_load_is_the_seeds_eq_6(n):
    """``friction_load='hysteretic'``: the seed's eq. (6), f_t <= μs f_hys. On virgin loading
    the cap is μ k1 δ^n (the elastic load would add k_adh δ^n); at δp, where f_hys = 0, and in
    tension the contact slides freely."""
    mu = 0.35
    d_max = 3e-6
    slide = np.linspace(0, 1e-3, 200)[1:]  # far past any cap

    def slid(path):  # then held and slid far past any cap
        return (np.concatenate([path, np.full(slide.size, path[-1])]),
                np.concatenate([np.zeros(path.size), slide]))

    virgin, s = slid(ramp(0.0, d_max, steps=1000))
    hyst = trace_contact("mepa", mepa(n, mu_s=mu, friction_load="hysteretic"), virgin, tangential=s)
    elastic = trace_contact("mepa", mepa(n, mu_s=mu), virgin, tangential=s)
    x = d_max**n
    assert hyst.ft.values[-1] == pytest.approx(mu * K1 * x, rel=1e-9)
    assert elastic.ft.values[-1] == pytest.approx(mu * (K1 + K_ADH) * x, rel=1e-9)
    # unloaded to δp (f_hys = 0) and into tension halfway to the pull-off point
    delta_p = d_max * (1 - K1 / K2) ** (1 / n)
    d_min = d_max * ((K2 - K1) / (K2 + K_ADH)) ** (1 / n)
    for end in (delta_p, 0.5 * (delta_p + d_min)):
        path, s_path = slid(ramp(0.0, d_max, end, steps=1000))
        df = trace_contact("mepa", mepa(n, mu_s=mu, friction_load="hysteretic"), path, tangential=s_path)
        assert df.fn.values[-1] <= 1e-9 * K1 * x
        assert abs(df.ft.values[-1]) < 1e-9 * mu * K1 * x
    # without adhesion the two loads are one
    plain = trace_contact("mepa", mepa(n, k_adh=0.0, mu_s=mu, friction_load="hysteretic"), virgin, tangential=s)
    plain_elastic = trace_contact("mepa", mepa(n, k_adh=0.0, mu_s=mu), virgin, tangential=s)
    np.testing.assert_array_equal(plain.ft.values, plain_elastic.ft.values)

@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_tangential_stiffness(n):
    """Choice 6: k_t = κ n k1 δmax^(n-1) (κ = 1 at n = 1 is the seed's k_t = k1)."""
    d_max = 4e-6
    loading = ramp(0.0, d_max, 0.9 * d_max, steps=1000)
    path = np.concatenate([loading, np.full(10, 0.9 * d_max)])
    s = np.concatenate([np.zeros(loading.size), np.linspace(0, 1e-9, 11)[1:]])
    df = trace_contact("mepa", mepa(n, mu_s=0.35, kappa_t=0.7), path, tangential=s)
    kt = df.ft.values[-1] / s[-1]
    assert kt == pytest.approx(0.7 * n * K1 * d_max ** (n - 1), rel=1e-9)


def test_hertz_material_and_coefficient_forms():
    """F = 4/3 E* sqrt(R*) δ^1.5 with 1/E* = 2(1 - ν²)/E; Mindlin k_t = 8 G* sqrt(R* δ)."""
    e_mod, nu, r_eff = 119e9, 0.34, 1.5875e-3
    path = np.linspace(1e-7, 5e-6, 50)
    df = trace_contact("hertz", {"youngs_modulus": e_mod, "poisson_ratio": nu}, path, r_eff=r_eff)
    e_star = e_mod / (2 * (1 - nu**2))
    np.testing.assert_allclose(df.fn.values, 4 / 3 * e_star * math.sqrt(r_eff) * path**1.5, rtol=1e-12)
    df2 = trace_contact("hertz", {"k_hertz": 2.37e9}, path)
    np.testing.assert_allclose(df2.fn.values, 2.37e9 * path**1.5, rtol=1e-12)
    # Mindlin stiffness from a tiny tangential step at fixed overlap
    g_star = 1 / (2 * 2 * (2 - nu) * (1 + nu) / e_mod)
    d = 3e-6
    df3 = trace_contact("hertz", {"youngs_modulus": e_mod, "poisson_ratio": nu, "mu_s": 0.5},
                        [d, d], tangential=[0.0, 1e-10], r_eff=r_eff)
    assert df3.ft.values[-1] / 1e-10 == pytest.approx(8 * g_star * math.sqrt(r_eff * d), rel=1e-9)


def test_linear_law_and_damping_at_speed():
    """Damping enters as γ v_approach: check the sign and the Tsuji coefficient."""
    from shearlab.engine import damping_factor

    m_eff, kn, e = 1e-4, 1e6, 0.5
    dt = 1e-7
    path = np.array([1e-7, 2e-7])  # approaching at 1 m/s
    df = trace_contact("linear", {"kn": kn, "restitution": e}, path, dt=dt, m_eff=m_eff)
    gamma = damping_factor(e, 1.0) * math.sqrt(m_eff * kn)
    assert gamma == pytest.approx(2 * math.sqrt(m_eff * kn) * -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2))
    assert df.fn.values[1] == pytest.approx(kn * 2e-7 + gamma * 1.0, rel=1e-9)


@pytest.mark.parametrize(
    "law, params, field",
    [
        ("mepa", {"k1": 5e8, "k2": 1e8, "n": 1.5}, "k2"),
        ("mepa", {"k1": 5e8, "k2": 1e9, "n": 0.5}, "n"),
        ("mepa", {"k1": -1.0, "k2": 1e9, "n": 1.5}, "k1"),
        ("mepa", {"k1": 5e8, "k2": 1e9, "n": 1.5, "plastic_limit": 1.0}, "plastic_limit"),
        ("mepa", {"k1": 5e8, "k2": 1e9, "n": 1.5, "plastic_limit": -0.01}, "plastic_limit"),
        ("linear", {"kn": 1e6, "restitution": 0.0}, "restitution"),
        ("hertz", {"youngs_modulus": 1e9, "poisson_ratio": 0.7}, "poisson_ratio"),
        ("spring", {}, "normal"),
    ],
)
def test_bad_law_parameters_name_the_field(law, params, field):
    with pytest.raises(InputError, match=field):
        ContactLaw(law, **params)


def test_a_scene_saved_before_the_plastic_limit_slot_runs_as_the_seeds_law():
    """A checkpoint's scene pickled when a law row had 18 slots (before ``PLASTIC_LIMIT``)
    unpickles with the slot at 0 (no limit) and steps as the same scene built now."""
    import pickle

    from shearlab.engine import Scene, plane
    from shearlab.engine.laws import N_SLOTS, PLASTIC_LIMIT

    # with rolling: the kernel variant of the cluster tests (one compilation fewer)
    law = ContactLaw("mepa", k1=K1 * 1e-3, k2=K2 * 1e-3, k_adh=K_ADH * 1e-3, n=1.5, restitution=0.5, mu_s=0.3,
                     mu_r=0.1)
    pos = [[0.0, 0.0, 1.0e-3], [0.0, 0.0, 2.99e-3], [0.5e-3, 0.0, 5.0e-3]]

    def scene():
        return Scene(radius=[1e-3] * 3, pos=pos, density=2500.0, law=law, walls=[plane((0, 0, 0), (0, 0, 1))])

    now = scene()
    old = scene()
    old.params = old.params[:, :PLASTIC_LIMIT].copy()  # what a scene of the 18-slot code held
    restored = pickle.loads(pickle.dumps(old))
    assert restored.params.shape[1] == N_SLOTS and np.all(restored.params[:, PLASTIC_LIMIT] == 0.0)
    now.advance(500)
    restored.advance(500)
    np.testing.assert_array_equal(restored.pos, now.pos)


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_damping_uses_the_stiffness_of_the_branch_in_use(n):
    """Choice 7: the dashpot is ``α sqrt(m* k_b δ^(n-1)) v`` with k_b = k1 on virgin loading
    and k2 on the unloading and adhesive branches, and it is not clamped: a fast pull leaves
    the total force below the adhesive limit ``-k_adh δ^n``."""
    from shearlab.engine import damping_factor

    e, m_eff, dt, d_max = 0.5, 2e-4, 1e-7, 4e-6
    path = ramp(0.0, d_max, 0.05 * d_max, steps=2000)  # load, then unload onto the adhesive branch
    damped = trace_contact("mepa", mepa(n, restitution=e), path, dt=dt, m_eff=m_eff)
    elastic = trace_contact("mepa", mepa(n), path, dt=dt, m_eff=m_eff)
    v_approach = np.diff(np.concatenate([[0.0], path])) / dt
    virgin = path >= np.maximum.accumulate(path)
    k_branch = np.where(virgin, K1, K2)
    expected = damping_factor(e, n) * np.sqrt(m_eff * k_branch * path ** (n - 1)) * v_approach
    live = path > 0
    np.testing.assert_allclose((damped.fn - elastic.fn).values[live], expected[live], rtol=1e-9, atol=1e-12)
    adhesive = live & np.isclose(elastic.fn.values, -K_ADH * path**n, rtol=1e-12)
    assert adhesive.sum() > 100 and (~virgin & ~adhesive & live).sum() > 100  # both k2 branches seen
    assert np.all(damped.fn.values[adhesive] < -K_ADH * path[adhesive] ** n)  # unclamped tension


@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mepa_rolling_stiffness_is_the_elastic_stiffness_at_the_history(n):
    """Choice 8: the rolling spring's ``k_n`` is ``n k2 δmax^(n-1)`` on every branch (virgin,
    unloading, reloading), so it does not jump between k1 and k2 when a contact near δmax
    switches branch."""
    from shearlab.engine.laws import normal_force, param_tuple

    law = ContactLaw("mepa", k1=K1, k2=K2, k_adh=K_ADH, n=n, mu_r=0.3)
    p = param_tuple(law.row()[None, :], 0)
    d_max = 4e-6
    x_max = d_max**n
    for delta, history in ((d_max, (0.0, 0.0)), (0.8 * d_max, (x_max, d_max)), (0.999 * d_max, (x_max, d_max))):
        out = normal_force(p, delta, 1e-3, 1e-4, 0.0, history[0], history[1], None, True, True)
        assert out[2] == pytest.approx(n * K2 * d_max ** (n - 1), rel=1e-12)
    # the normal force's own tangent on virgin loading is n k1 δ^(n-1): not what rolling takes
    virgin = normal_force(p, d_max, 1e-3, 1e-4, 0.0, 0.0, 0.0, None, True, True)
    assert virgin[0] == pytest.approx(K1 * d_max**n, rel=1e-12)


def test_rolling_spring_dashpot_oscillates_and_decays_as_ai_type_c():
    """Below the cap, Ai et al. (2011) type C is a damped torsional oscillator:
    ``I_r θ'' = -k_r θ - C_r θ'`` with ``k_r = 2.25 k_n μr² R*²`` and ``C_r = η_r 2 sqrt(I_r k_r)``,
    so it swings at ``ω_d = sqrt(k_r/I_r) sqrt(1 - η_r²)`` and each swing shrinks by
    ``exp(-π η_r / sqrt(1 - η_r²))``. The kernel drives a body of rolling inertia I_r against a
    fixed one (integrated here with the engine's update order: torque, then spin)."""
    from shearlab.engine.laws import param_tuple, rolling_torque

    mu_r, eta, kn, r_eff, inertia = 0.3, 0.1, 1e6, 1e-3, 1e-9
    p = param_tuple(ContactLaw("linear", kn=kn, mu_r=mu_r, rolling_damping=eta).row()[None, :], 0)
    k_r = 2.25 * kn * mu_r**2 * r_eff**2
    omega_0 = math.sqrt(k_r / inertia)
    omega_d = omega_0 * math.sqrt(1 - eta**2)
    dt = 2 * math.pi / omega_0 / 2000
    spin, spring = 1e-3, (0.0, 0.0, 0.0)
    spins = []
    for _ in range(8000):  # four periods
        mx, my, mz, *spring = rolling_torque(p, 1e9, kn, r_eff, 1.0 / inertia, 0.0, 0.0, 1.0,
                                             spin, 0.0, 0.0, dt, *spring)
        assert my == mz == 0.0
        spin += mx / inertia * dt
        spins.append(spin)
    spins = np.array(spins)
    crossings = np.flatnonzero(np.diff(np.sign(spins)) != 0)
    half_period = np.diff(crossings).mean() * dt
    assert half_period == pytest.approx(math.pi / omega_d, rel=2e-3)
    extremes = [np.abs(spins[a:b]).max() for a, b in zip(crossings[:-1], crossings[1:])]
    ratios = np.array(extremes[1:]) / np.array(extremes[:-1])
    np.testing.assert_allclose(ratios, math.exp(-math.pi * eta / math.sqrt(1 - eta**2)), rtol=5e-3)


def test_hertz_moduli_against_a_wall_of_another_material():
    """``1/E* = (1-ν1²)/E1 + (1-ν2²)/E2`` and ``1/G* = 2(2-ν1)(1+ν1)/E1 + 2(2-ν2)(1+ν2)/E2``
    (LIGGGHTS/EDEM) for ore (119 GPa, 0.34) on steel (200 GPa, 0.3), and the traced force
    ``4/3 E* sqrt(R*) δ^1.5`` with them."""
    e1, nu1, e2, nu2 = 119e9, 0.34, 200e9, 0.3
    law = ContactLaw("hertz", youngs_modulus=e1, poisson_ratio=nu1, wall_youngs_modulus=e2, wall_poisson_ratio=nu2)
    e_star = 1 / ((1 - nu1**2) / e1 + (1 - nu2**2) / e2)
    g_star = 1 / (2 * (2 - nu1) * (1 + nu1) / e1 + 2 * (2 - nu2) * (1 + nu2) / e2)
    assert law.effective_moduli() == pytest.approx((e_star, g_star), rel=1e-12)
    path = np.linspace(1e-7, 4e-6, 20)
    df = trace_contact(law, overlaps=path, r_eff=3e-3)
    np.testing.assert_allclose(df.fn.values, 4 / 3 * e_star * math.sqrt(3e-3) * path**1.5, rtol=1e-12)
    # limits: a rigid wall leaves the particle's plane-strain modulus E/(1-ν²), the same
    # material half of it (Johnson, Contact Mechanics, eq. 4.22)
    rigid = law.with_(wall_youngs_modulus=1e30).effective_moduli()[0]
    assert rigid == pytest.approx(e1 / (1 - nu1**2), rel=1e-12)
    same = law.with_(wall_youngs_modulus=None, wall_poisson_ratio=None).effective_moduli()[0]
    assert same == pytest.approx(e1 / (2 * (1 - nu1**2)), rel=1e-12)
