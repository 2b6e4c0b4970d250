"""Agglomerates: clusters of particles held together by adhesive contacts.

A cluster is a connected component of the graph whose nodes are the particles and whose
edges are the bonded contacts (scipy's ``connected_components``). Bonded (the choice, named
here and tested): a pair in contact under an adhesive law (``k_adh > 0``). Under MEPA every
contact that has been loaded can pull (its unloading branch reaches the adhesive branch), so
touching is holding; without adhesion (dry material) no contact bonds and every particle is
its own cluster, however densely the particles lie.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from shearlab.portable import power


def cluster_labels(n: int, i, j) -> np.ndarray:
    """A cluster number per particle (0 … clusters-1) from the bonded pairs ``(i[k], j[k])``."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    graph = coo_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64)


def cluster_table(labels, mass, density: float) -> pd.DataFrame:
    """One row per cluster, largest mass first: ``particles``, ``mass_kg`` and
    ``equivalent_radius_mm`` (the radius of a sphere of the cluster's solid volume)."""
    labels = np.asarray(labels)
    mass = np.asarray(mass, dtype=float)
    if labels.size == 0:
        return pd.DataFrame({"particles": [], "mass_kg": [], "equivalent_radius_mm": []})
    count = np.bincount(labels)
    total = np.bincount(labels, weights=mass)
    radius = power(3.0 * total / (4.0 * np.pi * density), 1.0 / 3.0) * 1e3
    table = pd.DataFrame({"particles": count, "mass_kg": total, "equivalent_radius_mm": radius})
    return table.sort_values(["mass_kg", "particles"], ascending=False).reset_index(drop=True)


def scene_clusters(scene) -> np.ndarray:
    """Cluster labels of a scene's free particles (caller's order) from its bonded contacts."""
    pairs = scene.contact_pairs()
    bonded = pairs[pairs.adhesive]
    return cluster_labels(scene.n, bonded.i.to_numpy(), bonded.j.to_numpy())
