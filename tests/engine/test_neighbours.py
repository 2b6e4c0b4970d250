"""Neighbour list against brute force; contact history survives rebuilds and reordering."""

from __future__ import annotations

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, plane
from shearlab.engine import neighbours as nb


def random_packing(n, size_ratio, box, seed):
    rng = np.random.default_rng(seed)
    r_min = 1e-3
    radius = r_min * (1 + (size_ratio - 1) * rng.random(n))
    pos = rng.random((n, 3)) * box
    return radius, pos


def list_pairs(pos, radius, skin, periodic):
    lengths = np.zeros(3) if periodic is None else np.asarray(periodic, dtype=float)
    cell_min = 2 * radius.max() + skin
    lo, inv_h, n_cells = nb.cell_grid(pos, cell_min, lengths)
    cells = nb.cell_index(pos, lo, inv_h, n_cells)
    order, cell_start = nb.sort_by_cell(cells, int(np.prod(n_cells)))
    pos_s, rad_s = pos[order], radius[order]
    start = np.zeros(pos.shape[0] + 1, dtype=np.int64)
    partner = np.zeros(64 * pos.shape[0], dtype=np.int64)
    shift = np.zeros((partner.size, 3), dtype=np.int8)
    count = nb.build_pairs(pos_s, rad_s, np.full(pos.shape[0], -1), skin, lengths, lo, inv_h,
                           n_cells, cell_start, start, partner, shift)
    assert count >= 0
    pairs = set()
    for i in range(pos.shape[0]):
        for k in range(start[i], start[i + 1]):
            a, b = order[i], order[partner[k]]
            pairs.add((min(a, b), max(a, b)))
    assert len(pairs) == count  # no duplicates
    return pairs


@pytest.mark.parametrize("size_ratio", [1.0, 3.0])
@pytest.mark.parametrize("periodic", [None, (0.03, 0.02, 0.0), (0.02, 0.02, 0.02)])
def test_list_matches_brute_force(size_ratio, periodic):
    radius, pos = random_packing(600, size_ratio, np.array([0.03, 0.02, 0.02]), seed=3)
    if periodic is not None:
        pos = np.mod(pos, np.where(np.asarray(periodic) > 0, periodic, np.inf))
    skin = 2e-4
    lengths = None if periodic is None else np.asarray(periodic, dtype=float)
    assert list_pairs(pos, radius, skin, periodic) == nb.brute_force_pairs(pos, radius, skin, lengths)


def test_small_periodic_box_has_no_duplicate_images():
    """With 1 or 2 cells across a periodic direction the stencil must not repeat cells."""
    radius, pos = random_packing(60, 1.5, np.array([0.0065, 0.0065, 0.02]), seed=5)
    periodic = (0.0065, 0.0065, 0.0)
    assert list_pairs(pos, radius, 1e-4, periodic) == nb.brute_force_pairs(
        pos, radius, 1e-4, np.array(periodic))


def test_overflow_reports_the_size_needed():
    radius, pos = random_packing(200, 1.0, np.array([0.01, 0.01, 0.01]), seed=1)
    lengths = np.zeros(3)
    lo, inv_h, n_cells = nb.cell_grid(pos, 2 * radius.max() + 1e-3, lengths)
    cells = nb.cell_index(pos, lo, inv_h, n_cells)
    order, cell_start = nb.sort_by_cell(cells, int(np.prod(n_cells)))
    start = np.zeros(201, dtype=np.int64)
    partner = np.zeros(5, dtype=np.int64)
    count = nb.build_pairs(pos[order], radius[order], np.full(200, -1), 1e-3, lengths, lo, inv_h,
                           n_cells, cell_start, start, partner, np.zeros((5, 3), dtype=np.int8))
    expected = len(nb.brute_force_pairs(pos, radius, 1e-3))
    assert count == -expected


def test_pair_history_survives_rebuild_exactly():
    """Rebuilding (and re-sorting the particles) in the middle of contacts changes nothing:
    the tangential and rolling springs are carried to their new slots."""
    law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.5, mu_s=0.3, mu_r=0.1)
    r = 1e-3
    rng = np.random.default_rng(2)
    pos = rng.random((40, 3)) * [0.01, 0.01, 0.01]
    pos = pos[np.argsort(pos[:, 2])]
    pos[:, 2] = r + np.arange(40) * 2.1 * r  # a loose column that collapses onto the floor
    vel = rng.normal(0, 0.05, (40, 3))
    runs = []
    for extra_rebuilds in (False, True):
        scene = Scene(np.full(40, r), pos, vel=vel, density=2500.0, law=law,
                      walls=[plane((0, 0, 0), (0, 0, 1))], dt=2e-7, skin=5e-4)
        for _ in range(20):
            scene.advance(250)
            if extra_rebuilds:
                scene._rebuild()
        runs.append(scene.positions)
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12)


def _oriented_histories(scene) -> dict:
    """Contact histories keyed by the particles' original indices ``(a, b)``, a < b, with the
    spring vectors as seen from a (they change sign when the pair is stored as (b, a))."""
    n_vector = 3 * scene.physics["tangential"] + 3 * scene.physics["rolling"]
    out = {}
    for i in range(scene.n):
        for k in range(scene.start[i], scene.start[i + 1]):
            if not scene.in_contact[k]:
                continue
            a, b = int(scene._ids[i]), int(scene._ids[scene.partner[k]])
            row = scene.hist[k].copy()
            if a > b:
                a, b = b, a
                row[:n_vector] *= -1.0
            out[(a, b)] = row
    return out


def test_rebuild_carries_every_contact_history_to_its_new_slot():
    """A rebuild that re-sorts the particles keeps each contact's history, its springs turned
    to the pair's new orientation. (The list was once built into the array the history was
    read from: every re-sort scrambled the MEPA history and the springs.)"""
    law = ContactLaw("mepa", k1=2e6, k2=1e7, k_adh=1e6, n=1.5, restitution=0.5, mu_s=0.4, mu_r=0.1,
                     rolling_damping=0.3)
    r = 1e-3
    side = 6
    grid = np.array([(x, y, z) for x in range(side) for y in range(side) for z in range(side)], dtype=float)
    pos = (grid + 0.5) * 1.96 * r  # overlapping: every particle starts in contact
    box = side * 1.96 * r
    rng = np.random.default_rng(4)
    scene = Scene(np.full(len(pos), r), pos, vel=rng.normal(0, 0.05, pos.shape), density=2500.0, law=law,
                  periodic=(box, box, box), gravity=(0, 0, 0), skin=2e-4, max_stress=1e5, impact_speed=0.2)
    for shift in (0.5, 0.25, 0.3):
        scene.advance(300)
        before = _oriented_histories(scene)
        ids_before = scene._ids.copy()
        # a translation of the periodic box changes no distance, only every particle's cell,
        # so the rebuild re-sorts everything and must carry every history over
        scene.pos[scene.kin_group < 0] += shift * box
        scene._rebuild()
        assert np.mean(scene._ids != ids_before) > 0.5
        after = _oriented_histories(scene)
        assert before.keys() == after.keys() and len(before) > 300
        assert sum(np.any(row[:6] != 0) for row in before.values()) > 300  # springs loaded
        for key, row in before.items():
            np.testing.assert_array_equal(after[key], row)
