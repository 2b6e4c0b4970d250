"""Agglomerate labelling: connected components of the bonded-contact graph."""

from __future__ import annotations

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene
from shearlab.engine.clusters import cluster_labels, cluster_table, scene_clusters

R = 1e-3
RHO = 2500.0


def test_labels_of_a_hand_built_graph():
    # 0-1-2 a chain, 3-4 a pair, 5 alone, 6-7-8-6 a ring (a cycle is one cluster)
    labels = cluster_labels(9, [0, 1, 3, 6, 7, 8], [1, 2, 4, 7, 8, 6])
    groups = {frozenset(np.flatnonzero(labels == c)) for c in np.unique(labels)}
    assert groups == {frozenset({0, 1, 2}), frozenset({3, 4}), frozenset({5}), frozenset({6, 7, 8})}
    mass = np.array([1, 1, 1, 2, 2, 7, 1, 1, 1], dtype=float)
    table = cluster_table(labels, mass, density=1000.0)
    assert list(table.particles) == [1, 2, 3, 3]  # largest mass first: 7, 4, 3, 3 kg
    assert list(table.mass_kg) == [7.0, 4.0, 3.0, 3.0]
    assert table.equivalent_radius_mm.iloc[0] == pytest.approx((3 * 7.0 / (4 * np.pi * 1000.0)) ** (1 / 3) * 1e3)
    assert cluster_labels(0, [], []).size == 0


def test_touching_adhesive_particles_cluster_and_dry_ones_do_not():
    # the law of test_dynamics' cohesive cluster: the same compiled kernel
    law = ContactLaw("mepa", k1=1e6, k2=5e6, k_adh=2e6, n=1.5, mu_s=0.3, mu_r=0.2, restitution=0.5,
                     rolling_damping=0.3)
    x = [0.0, 1.99 * R, 10 * R, 20 * R, 21.99 * R]
    scene = Scene(np.full(5, R), [[v, 0.0, 0.0] for v in x], density=RHO, law=law, gravity=(0, 0, 0),
                  impact_speed=1.0)
    scene.advance(1)
    pairs = scene.contact_pairs()
    assert sorted(map(tuple, np.sort(pairs[["i", "j"]].to_numpy(), axis=1))) == [(0, 1), (3, 4)]
    x_now = scene.positions[:, 0]  # the pairs have pushed apart a little in the step
    expected = [2 * R - abs(x_now[b] - x_now[a]) for a, b in pairs[["i", "j"]].to_numpy()]
    assert pairs.overlap_m.to_numpy() == pytest.approx(expected, rel=1e-9)
    assert np.all(pairs.overlap_m > 0.009 * R) and pairs.adhesive.all()
    labels = scene_clusters(scene)
    assert labels[0] == labels[1] and labels[3] == labels[4] and len(set(labels)) == 3
    scene.set_law(law.with_(k_adh=0.0))  # dry: touching is not holding
    assert len(set(scene_clusters(scene))) == 5
