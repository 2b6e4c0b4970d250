"""Which walls each particle is tested against: a per-particle wall list, rebuilt with the pairs.

The kernel tests particle ``i`` only against ``wall_partner[wall_start[i]:wall_start[i+1]]``
(ascending wall indices) and keeps each particle-wall contact's history in the slot of that
list, so a mesh of thousands of triangles costs memory and time only where particles are
near it (a dense particles × walls history would need n·T slots).

Listed for every free particle, always: planes and cylinders (unbounded, one test each), and
triangles that move (a velocity or a servo; a list built at rest would miss where they go)
or that sit in a periodic scene. Every other triangle is listed for a particle only when it
lies within ``r_i + skin`` of the particle's centre at the rebuild. The integrator rebuilds
when a particle has moved half a skin, so a triangle left out is at least half a skin
beyond contact until then. The search bins the triangles into the cells of the particle
grid (a triangle goes into every cell whose centre lies within half the cell's diagonal plus
``r_max + skin`` of it) and tests each particle against the triangles of its own cell.
Kinematic particles (bars, roughness) get no walls: they move with theirs.
"""

from __future__ import annotations

import math

import numpy as np

from shearlab.engine.jit import kernel
from shearlab.engine.step import TRIANGLE, closest_on_triangle


@kernel
def _triangle_distance_sq(px, py, pz, w, wall_origin, wall_edges):
    rx = px - wall_origin[w, 0]
    ry = py - wall_origin[w, 1]
    rz = pz - wall_origin[w, 2]
    qx, qy, qz, _ = closest_on_triangle(rx, ry, rz, wall_edges[w, 0, 0], wall_edges[w, 0, 1], wall_edges[w, 0, 2],
                                        wall_edges[w, 1, 0], wall_edges[w, 1, 1], wall_edges[w, 1, 2])
    return (rx - qx) ** 2 + (ry - qy) ** 2 + (rz - qz) ** 2


@kernel
def bin_triangles(sparse, wall_origin, wall_edges, cutoff, lo, inv_h, n_cells):
    """Cells near each triangle of ``sparse`` (ascending wall indices), as compressed rows:
    the triangles of cell ``c`` are ``cell_tri[cell_start[c]:cell_start[c+1]]``, ascending."""
    total = n_cells[0] * n_cells[1] * n_cells[2]
    h = np.empty(3)
    for d in range(3):
        h[d] = 1.0 / inv_h[d]
    reach = 0.5 * math.sqrt(h[0] ** 2 + h[1] ** 2 + h[2] ** 2) + cutoff
    counts = np.zeros(total + 1, dtype=np.int64)
    cell_tri = np.empty(0, dtype=np.int64)
    fill = np.empty(0, dtype=np.int64)
    first = np.empty(3, dtype=np.int64)
    last = np.empty(3, dtype=np.int64)
    for sweep in range(2):
        for t in range(sparse.shape[0]):
            w = sparse[t]
            outside = False
            for d in range(3):
                a = wall_origin[w, d]
                b = a + wall_edges[w, 0, d]
                c = a + wall_edges[w, 1, d]
                low = min(a, min(b, c)) - reach
                high = max(a, max(b, c)) + reach
                i0 = int(math.floor((low - lo[d]) * inv_h[d]))
                i1 = int(math.floor((high - lo[d]) * inv_h[d]))
                if i1 < 0 or i0 >= n_cells[d]:
                    outside = True
                first[d] = max(i0, 0)
                last[d] = min(i1, n_cells[d] - 1)
            if outside:
                continue
            for iz in range(first[2], last[2] + 1):
                cz = lo[2] + (iz + 0.5) * h[2]
                for iy in range(first[1], last[1] + 1):
                    cy = lo[1] + (iy + 0.5) * h[1]
                    for ix in range(first[0], last[0] + 1):
                        cx = lo[0] + (ix + 0.5) * h[0]
                        if _triangle_distance_sq(cx, cy, cz, w, wall_origin, wall_edges) > reach * reach:
                            continue
                        cell = ix + n_cells[0] * (iy + n_cells[1] * iz)
                        if sweep == 0:
                            counts[cell + 1] += 1
                        else:
                            cell_tri[fill[cell]] = w
                            fill[cell] += 1
        if sweep == 0:
            for cell in range(total):
                counts[cell + 1] += counts[cell]
            cell_tri = np.empty(counts[total], dtype=np.int64)
            fill = counts[:-1].copy()
    return counts, cell_tri


@kernel
def build_wall_list(pos, radius, kin_group, cells, always, skin, cell_start, cell_tri, wall_origin,
                    wall_edges):
    """``(wall_start, wall_partner)``: each free particle's ``always`` walls merged with the
    binned triangles of its cell (``cells[i]``, the grid's ``neighbours.cell_index``) that lie
    within ``r_i + skin``, ascending."""
    n = pos.shape[0]
    wall_start = np.zeros(n + 1, dtype=np.int64)
    wall_partner = np.empty(0, dtype=np.int64)
    for sweep in range(2):
        for i in range(n):
            if kin_group[i] >= 0:
                continue
            cell = cells[i]
            cut = radius[i] + skin
            cut_sq = cut * cut
            a = 0
            b = cell_start[cell]
            end = cell_start[cell + 1]
            m = 0
            slot = wall_start[i]
            while a < always.shape[0] or b < end:
                # merge the two ascending lists
                if b >= end or (a < always.shape[0] and always[a] < cell_tri[b]):
                    w = always[a]
                    a += 1
                else:
                    w = cell_tri[b]
                    b += 1
                    if _triangle_distance_sq(pos[i, 0], pos[i, 1], pos[i, 2], w, wall_origin, wall_edges) >= cut_sq:
                        continue
                if sweep == 1:
                    wall_partner[slot + m] = w
                m += 1
            if sweep == 0:
                wall_start[i + 1] = m
        if sweep == 0:
            for i in range(n):
                wall_start[i + 1] += wall_start[i]
            wall_partner = np.empty(wall_start[n], dtype=np.int64)
    return wall_start, wall_partner


def always_listed(wall_kind: np.ndarray, wall_vel: np.ndarray, wall_servo: np.ndarray,
                  periodic: bool) -> np.ndarray:
    """The walls every free particle is tested against (see the module docstring)."""
    triangle = wall_kind == TRIANGLE
    moving = np.any(wall_vel != 0.0, axis=1) | (wall_servo[:, 0] > 0.0)
    return np.flatnonzero(~triangle | moving | periodic).astype(np.int64)


def carry_wall_history(old_start, old_partner, old_hist, old_in_contact, new_of_old, start, partner,
                       n_walls: int):
    """The new list's history and contact flags, carried from the old list by (particle,
    wall); ``new_of_old[i_old]`` is a particle's new index. A contact is always in the new
    list (it is within a radius), so nothing in contact is lost."""
    hist = np.zeros((partner.size, old_hist.shape[1]))
    in_contact = np.zeros(partner.size, dtype=np.uint8)
    touching = np.flatnonzero(old_in_contact[: old_partner.size])
    if touching.size and partner.size:
        old_owner = np.repeat(np.arange(old_start.size - 1), np.diff(old_start))[touching]
        keys_old = new_of_old[old_owner] * n_walls + old_partner[touching]
        keys_new = np.repeat(np.arange(start.size - 1), np.diff(start)) * n_walls + partner
        at = np.minimum(np.searchsorted(keys_new, keys_old), keys_new.size - 1)
        found = keys_new[at] == keys_old
        hist[at[found]] = old_hist[touching[found]]
        in_contact[at[found]] = 1
    return hist, in_contact


def dense_wall_list(n: int, n_walls: int) -> tuple[np.ndarray, np.ndarray]:
    """Every wall for every particle, in the layout of scenes saved before the lists existed
    (history slot ``i * n_walls + w``): what an old checkpoint's history is read into."""
    return (np.arange(n + 1, dtype=np.int64) * n_walls,
            np.tile(np.arange(n_walls, dtype=np.int64), n))
