"""A sector periodic in the angle against the whole ring it stands for.

The reference is independent of the seam code: the same particles copied round the ring
(every copy turned by the sector angle) in a scene without a sector. The ring stays
symmetric, so each of its copies must move as the sector's particles do, including the
ones that cross a seam (wrapped, with their contact history) and the pairs across it.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, cylinder, plane
from shearlab.engine import neighbours as nb
from shearlab.engine.insertion import insert_spheres
from shearlab.engine.walls import triangle
from shearlab.errors import InputError

R_IN, R_OUT, HEIGHT = 0.010, 0.020, 0.012
LAW = ContactLaw("mepa", k1=2e5, k2=1e6, k_adh=2e5, n=1.5, restitution=0.5, mu_s=0.4, mu_r=0.1)


def turn(v: np.ndarray, angle) -> np.ndarray:
    """Vectors ``v`` (N×3) turned about z by ``angle`` (scalar or per row)."""
    c, s = np.cos(angle), np.sin(angle)
    out = v.copy()
    out[:, 0] = c * v[:, 0] - s * v[:, 1]
    out[:, 1] = s * v[:, 0] + c * v[:, 1]
    return out


def sector_particles(angle: float, seed: int = 4):
    """Spheres of one sector, each at least its radius from both seams (no sphere touches
    another's image at the start), with a swirl about the axis and some noise."""
    rng = np.random.default_rng(seed)
    copies = round(2 * math.pi / angle)
    radius = rng.uniform(0.8e-3, 1.2e-3, 110 * copies)
    pos = insert_spheres(radius, "annulus", (R_IN, R_OUT, 0.0, HEIGHT), seed=seed)
    theta = np.arctan2(pos[:, 1], pos[:, 0])
    seam0 = pos[:, 1]
    seam1 = pos[:, 0] * math.sin(angle) - pos[:, 1] * math.cos(angle)
    keep = (theta >= 0) & (theta < angle) & (seam0 > radius) & (seam1 > radius)
    radius, pos = radius[keep], pos[keep]
    swirl = np.cross([0.0, 0.0, 10.0], pos)  # 10 rad/s: 0.1-0.2 m/s, many seam crossings
    vel = swirl + rng.normal(0.0, 0.02, pos.shape)
    omega = rng.normal(0.0, 5.0, pos.shape)
    return radius, pos, vel, omega


def cell_walls(base_omega: float):
    wall_law = LAW.with_(k_adh=0.0)
    return [plane((0, 0, 0), (0, 0, 1), law=wall_law, omega=base_omega, axis=(0, 0, 1), name="base"),
            plane((0, 0, HEIGHT + 2e-3), (0, 0, -1), law=wall_law, name="lid"),
            cylinder((0, 0, 0), (0, 0, 1), R_IN, inside=False, law=wall_law, name="inner"),
            cylinder((0, 0, 0), (0, 0, 1), R_OUT, inside=True, law=wall_law, name="outer")]


def in_sector(v: np.ndarray, at: np.ndarray, angle: float) -> np.ndarray:
    """Vectors ``v`` of particles at ``at`` turned as the sector wraps those particles."""
    turns = np.floor(np.arctan2(at[:, 1], at[:, 0]) / angle)
    return turn(v, -turns * angle)


@pytest.fixture(scope="module")
def sector_and_ring():
    angle = math.pi / 2
    copies = 4
    radius, pos, vel, omega = sector_particles(angle)
    n = radius.size
    kw = dict(density=2500.0, law=LAW, dt=2e-6, skin=2e-4, threads=1)
    sector = Scene(radius, pos, vel=vel, omega=omega, walls=cell_walls(8.0), sector=angle, **kw)
    ring = Scene(np.tile(radius, copies), np.vstack([turn(pos, m * angle) for m in range(copies)]),
                 vel=np.vstack([turn(vel, m * angle) for m in range(copies)]),
                 omega=np.vstack([turn(omega, m * angle) for m in range(copies)]),
                 walls=cell_walls(8.0), **kw)
    samples_sector = sector.advance(15000, sample_every=5000)
    samples_ring = ring.advance(15000, sample_every=5000)
    return dict(angle=angle, copies=copies, n=n, sector=sector, ring=ring,
                samples_sector=samples_sector, samples_ring=samples_ring)


def test_sector_moves_as_every_copy_of_the_ring(sector_and_ring):
    run = sector_and_ring
    angle, n, sector, ring = run["angle"], run["n"], run["sector"], run["ring"]
    assert sector.physics["sector"] and not ring.physics["sector"]
    pos_s, vel_s, om_s = sector.positions, sector.velocities, sector.angular_velocities
    pos_r, vel_r, om_r = ring.positions, ring.velocities, ring.angular_velocities
    # the run did what it is meant to test: particles left through the seams and came back,
    # pairs across a seam touched
    theta0 = np.arctan2(pos_r[:n, 1], pos_r[:n, 0])
    assert np.count_nonzero((theta0 < 0) | (theta0 >= angle)) > 10
    count = int(sector.start[-1])
    across = sector.in_contact[:count].astype(bool) & (sector.shift[:count, 0] != 0)
    assert across.sum() >= 3
    assert sector.contact_count() > n
    for m in range(run["copies"]):
        copy = slice(m * n, (m + 1) * n)
        at = pos_r[copy]
        np.testing.assert_allclose(in_sector(at, at, angle), pos_s, rtol=0, atol=1e-12)
        np.testing.assert_allclose(in_sector(vel_r[copy], at, angle), vel_s, rtol=0, atol=1e-9)
        np.testing.assert_allclose(in_sector(om_r[copy], at, angle), om_s, rtol=0, atol=1e-6)


def test_sector_walls_carry_their_share_of_the_ring(sector_and_ring):
    run = sector_and_ring
    s, r, copies = run["samples_sector"], run["samples_ring"], run["copies"]
    for column in ("base_fz_n", "base_torque_nm", "outer_torque_nm", "lid_fz_n"):
        np.testing.assert_allclose(copies * s[column].to_numpy(), r[column].to_numpy(),
                                   rtol=1e-6, atol=1e-9 * abs(r[column]).max())
    assert abs(r.base_torque_nm.iloc[-1]) > 0  # the base drives the bed


def test_sector_pairs_match_brute_force_over_the_images():
    rng = np.random.default_rng(7)
    angle = 2 * math.pi / 5
    n = 400
    rho = np.sqrt(rng.uniform(0.01**2, 0.03**2, n))
    theta = rng.uniform(0, angle, n)
    pos = np.column_stack([rho * np.cos(theta), rho * np.sin(theta), rng.uniform(0, 0.01, n)])
    radius = rng.uniform(0.5e-3, 1.5e-3, n)  # size ratio 3
    skin = 2e-4
    lengths = np.zeros(3)
    lo, inv_h, n_cells = nb.cell_grid(pos, 2 * radius.max() + skin, lengths)
    cells = nb.cell_index(pos, lo, inv_h, n_cells)
    order, cell_start = nb.sort_by_cell(cells, int(np.prod(n_cells)))
    pos_s, rad_s = pos[order], radius[order]
    start = np.zeros(n + 1, dtype=np.int64)
    partner = np.zeros(64 * n, dtype=np.int64)
    shift = np.zeros((partner.size, 3), dtype=np.int8)
    count = nb.build_pairs(pos_s, rad_s, np.full(n, -1), skin, lengths, lo, inv_h, n_cells,
                           cell_start, start, partner, shift, angle)
    found = set()
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            a, b, s = int(order[i]), int(order[partner[k]]), int(shift[k, 0])
            found.add((a, b, s) if a < b else (b, a, -s))  # (a, b, s): b's image R(sΘ) meets a
    assert len(found) == count
    expected = set()
    for s in (-1, 0, 1):
        image = turn(pos, s * angle)
        gap = np.linalg.norm(pos[:, None, :] - image[None, :, :], axis=2)
        a, b = np.nonzero(gap < radius[:, None] + radius[None, :] + skin)
        expected |= {(int(i), int(j), s) for i, j in zip(a, b) if i < j}
    assert any(s != 0 for _, _, s in expected)
    assert found == expected


def test_sector_refuses_what_it_cannot_stand_for():
    radius, pos, vel, omega = sector_particles(math.pi / 2)
    kw = dict(density=2500.0, law=LAW, dt=2e-6, threads=1)
    walls = cell_walls(0.0)
    with pytest.raises(InputError, match=r"sector = 4.0 rad: allowed 0 < sector <= pi"):
        Scene(radius, pos, walls=walls, sector=4.0, **kw)
    with pytest.raises(InputError, match="periodic box: allowed one of the two"):
        Scene(radius, pos, walls=walls, sector=1.0, periodic=(0.1, 0, 0), **kw)
    tilted = cylinder((0.001, 0, 0), (0, 0, 1), R_OUT, name="outer")
    with pytest.raises(InputError, match="wall 'outer': origin .* allowed on the z axis"):
        Scene(radius, pos, walls=walls[:3] + [tilted], sector=math.pi / 2, **kw)
    sliding = plane((0, 0, 0), (0, 0, 1), velocity=(0.01, 0, 0), name="base")
    with pytest.raises(InputError, match="wall 'base': velocity .* allowed along z only"):
        Scene(radius, pos, walls=[sliding] + walls[1:], sector=math.pi / 2, **kw)
    tri = triangle((0, 0, 0), (0.01, 0, 0), (0, 0.01, 0), name="tri")
    with pytest.raises(InputError, match="wall 'tri': a triangle"):
        Scene(radius, pos, walls=walls + [tri], sector=math.pi / 2, **kw)
    # a sphere near the axis would meet two images of one neighbour
    near_axis = pos.copy()
    near_axis[0] = (0.002, 0.001, 0.005)
    with pytest.raises(InputError, match=r"sector: a particle .* from the axis: allowed >="):
        Scene(radius, near_axis, sector=math.pi / 2, **kw)


@pytest.mark.two_threads
@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
def test_sector_runs_the_same_on_two_threads():
    angle = math.pi / 2
    radius, pos, vel, omega = sector_particles(angle)
    kw = dict(density=2500.0, law=LAW, dt=2e-6, skin=2e-4, walls=cell_walls(8.0), sector=angle)
    one = Scene(radius, pos, vel=vel, omega=omega, threads=1, **kw)
    two = Scene(radius, pos, vel=vel, omega=omega, threads=2, **kw)
    assert two.chunk_bounds.size - 1 == 8  # the parallel schedule, not one chunk
    one.advance(15000)
    two.advance(15000)
    assert one.contact_count() > one.n
    np.testing.assert_allclose(two.positions, one.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(two.forces, one.forces, rtol=0, atol=1e-9 * np.abs(one.forces).max())
