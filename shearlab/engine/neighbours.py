"""Neighbour search: linked cells, a half Verlet list with a skin, and history transfer.

The list holds every pair ``i < j`` whose gap is below the skin,
``|x_i - x_j| < r_i + r_j + skin``, in compressed rows: the partners of ``i`` are
``partner[start[i]:start[i+1]]``. Pairs of two kinematic particles are left out (their
relative motion is prescribed). In a periodic direction the minimum image is found at build
time and stored as an integer shift per pair, so the force loop needs no rounding. In a
sector periodic in the angle about z the shift is the number of sector turns of the partner's
image (``build_pairs``).

A rebuild sorts the particles by cell (locality), builds the new list and carries the
contact history of every pair that was in contact over to its new slot, whatever the new
particle order. Rebuilds are triggered by the integrator when any particle has moved more
than half the skin since the last one.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from shearlab.engine.jit import kernel


@kernel
def cell_grid(pos, cell_min, periodic_length):
    """Cell geometry for particles at ``pos``: ``(lo, inv_h, n_cells)`` per direction.

    Cells are at least ``cell_min`` wide (the largest cut-off distance). In a periodic
    direction (``periodic_length[d] > 0``) the box ``[0, L)`` is split into
    ``max(1, floor(L / cell_min))`` cells; elsewhere the cells cover the particles' extent.
    """
    lo = np.zeros(3)
    inv_h = np.zeros(3)
    n_cells = np.ones(3, dtype=np.int64)
    extent = np.zeros(3)
    n = pos.shape[0]
    for d in range(3):
        if periodic_length[d] > 0.0 or n == 0:
            continue
        mn = pos[0, d]
        mx = pos[0, d]
        for i in range(1, n):
            v = pos[i, d]
            if v < mn:
                mn = v
            if v > mx:
                mx = v
        lo[d] = mn
        extent[d] = mx - mn
    # cell width: at least cell_min, wider when the grid would have far more cells than
    # particles (a sparse cloud, or a stray particle before a guard stops the run)
    width = cell_min
    max_cells = 8 * n + 1000
    while True:
        total = 1
        for d in range(3):
            if periodic_length[d] > 0.0:
                total *= max(1, int(periodic_length[d] / width))
            else:
                total *= int(extent[d] / width) + 1
        if total <= max_cells:
            break
        width *= 1.5
    for d in range(3):
        length = periodic_length[d]
        if length > 0.0:
            nc = max(1, int(length / width))
            inv_h[d] = nc / length
        else:
            nc = int(extent[d] / width) + 1
            inv_h[d] = 1.0 / width
        n_cells[d] = nc
    return lo, inv_h, n_cells


@kernel
def cell_index(pos, lo, inv_h, n_cells):
    """Linear cell index of every particle (clamped to the grid)."""
    n = pos.shape[0]
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = 0
        stride = 1
        for d in range(3):
            ic = int((pos[i, d] - lo[d]) * inv_h[d])
            if ic < 0:
                ic = 0
            elif ic >= n_cells[d]:
                ic = n_cells[d] - 1
            c += ic * stride
            stride *= n_cells[d]
        out[i] = c
    return out


@kernel
def sort_by_cell(cells, n_total_cells):
    """Counting sort: ``(order, cell_start)``; ``order[new] = old`` and the particles of cell
    ``c`` are ``order[cell_start[c]:cell_start[c+1]]`` (stable)."""
    counts = np.zeros(n_total_cells + 1, dtype=np.int64)
    for c in cells:
        counts[c + 1] += 1
    for c in range(n_total_cells):
        counts[c + 1] += counts[c]
    cell_start = counts.copy()
    fill = counts[:-1].copy()
    order = np.empty(cells.shape[0], dtype=np.int64)
    for i in range(cells.shape[0]):
        c = cells[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, cell_start


@kernel
def _neighbour_offsets(n_cells, periodic_length):
    """Distinct neighbour-cell offsets per direction (fewer when a periodic grid is small)."""
    offsets = np.zeros((3, 3), dtype=np.int64)
    counts = np.zeros(3, dtype=np.int64)
    for d in range(3):
        if periodic_length[d] > 0.0 and n_cells[d] < 3:
            if n_cells[d] == 1:
                offsets[d, 0] = 0
                counts[d] = 1
            else:
                offsets[d, 0] = 0
                offsets[d, 1] = 1
                counts[d] = 2
        else:
            offsets[d, 0] = -1
            offsets[d, 1] = 0
            offsets[d, 2] = 1
            counts[d] = 3
    return offsets, counts


@kernel
def rotate_about_z(x, y, c, s):
    """``(x, y)`` rotated about the z axis by the angle with cosine ``c`` and sine ``s``."""
    return c * x - s * y, s * x + c * y


@kernel(parallel=True)
def build_pairs(pos, radius, kin_group, skin, periodic_length, lo, inv_h, n_cells, cell_start,
                start, partner, shift, sector_angle=0.0):
    """Fill the half Verlet list for particles already sorted by cell.

    ``start`` (N+1), ``partner`` and ``shift`` (capacity × 3, int8) are written in place.
    Returns the number of pairs, or ``-needed`` when ``partner`` is too small (the caller
    reallocates and calls again: an overflow flag, never a silent truncation).

    With ``sector_angle`` Θ > 0 the particles are one sector of a ring periodic in the angle
    about the z axis (no periodic box then): besides the direct pairs, a particle within a
    cut-off of a seam pairs with the images of the particles by the other seam, rotated by
    ±Θ; ``shift[k, 0]`` holds that rotation count s (j's image is ``R(s Θ) x_j``) and the
    other two columns are 0.
    """
    n = pos.shape[0]
    offsets, n_off = _neighbour_offsets(n_cells, periodic_length)
    counts = np.zeros(n + 1, dtype=np.int64)
    cos_t = np.cos(sector_angle)
    sin_t = np.sin(sector_angle)
    r_max = 0.0
    for i in range(n):
        if radius[i] > r_max:
            r_max = radius[i]
    seam_reach = 2.0 * r_max + skin  # a pair across a seam has both spheres within it
    n_images = 3 if sector_angle > 0.0 else 1
    for sweep in range(2):
        for i in prange(n):
            ri = radius[i]
            ci = np.empty(3, dtype=np.int64)
            m = 0
            base = start[i] if sweep == 1 else 0
            for image in range(n_images):
                # image 0: direct pairs; 1: i by the seam at 0 meets the images R(-Θ) x_j of
                # the particles by the seam at Θ (s = -1); 2: i by the seam at Θ meets R(Θ) x_j
                xi = pos[i, 0]
                yi = pos[i, 1]
                zi = pos[i, 2]
                s_rot = 0
                qx = xi
                qy = yi
                if image == 1:
                    if yi > seam_reach:
                        continue
                    s_rot = -1
                    qx, qy = rotate_about_z(xi, yi, cos_t, sin_t)  # where those x_j are
                elif image == 2:
                    if xi * sin_t - yi * cos_t > seam_reach:
                        continue
                    s_rot = 1
                    qx, qy = rotate_about_z(xi, yi, cos_t, -sin_t)
                for d in range(3):
                    q = qx if d == 0 else (qy if d == 1 else zi)
                    ic = int((q - lo[d]) * inv_h[d])
                    if ic < 0:
                        ic = 0
                    elif ic >= n_cells[d]:
                        ic = n_cells[d] - 1
                    ci[d] = ic
                for a in range(n_off[0]):
                    cx = ci[0] + offsets[0, a]
                    if periodic_length[0] > 0.0:
                        cx = cx % n_cells[0]
                    elif cx < 0 or cx >= n_cells[0]:
                        continue
                    for b in range(n_off[1]):
                        cy = ci[1] + offsets[1, b]
                        if periodic_length[1] > 0.0:
                            cy = cy % n_cells[1]
                        elif cy < 0 or cy >= n_cells[1]:
                            continue
                        for c in range(n_off[2]):
                            cz = ci[2] + offsets[2, c]
                            if periodic_length[2] > 0.0:
                                cz = cz % n_cells[2]
                            elif cz < 0 or cz >= n_cells[2]:
                                continue
                            cell = cx + n_cells[0] * (cy + n_cells[1] * cz)
                            for j in range(max(cell_start[cell], i + 1), cell_start[cell + 1]):
                                if kin_group[i] >= 0 and kin_group[j] >= 0:
                                    continue
                                xj = pos[j, 0]
                                yj = pos[j, 1]
                                if s_rot != 0:
                                    xj, yj = rotate_about_z(xj, yj, cos_t, s_rot * sin_t)
                                dx = xi - xj
                                dy = yi - yj
                                dz = zi - pos[j, 2]
                                sx = s_rot
                                sy = 0
                                sz = 0
                                if periodic_length[0] > 0.0:
                                    sx = int(np.rint(dx / periodic_length[0]))
                                    dx -= sx * periodic_length[0]
                                if periodic_length[1] > 0.0:
                                    sy = int(np.rint(dy / periodic_length[1]))
                                    dy -= sy * periodic_length[1]
                                if periodic_length[2] > 0.0:
                                    sz = int(np.rint(dz / periodic_length[2]))
                                    dz -= sz * periodic_length[2]
                                cut = ri + radius[j] + skin
                                if dx * dx + dy * dy + dz * dz < cut * cut:
                                    if sweep == 1:
                                        slot = base + m
                                        partner[slot] = j
                                        shift[slot, 0] = sx
                                        shift[slot, 1] = sy
                                        shift[slot, 2] = sz
                                    m += 1
            if sweep == 0:
                counts[i + 1] = m
        if sweep == 0:
            start[0] = 0
            for i in range(n):
                start[i + 1] = start[i] + counts[i + 1]
            if start[n] > partner.shape[0]:
                return -start[n]
    return start[n]


@kernel
def transfer_history(old_start, old_partner, old_hist, old_in_contact, new_of_old,
                     start, partner, hist, in_contact, n_vector, shift, sector_angle=0.0):
    """Carry the history of pairs in contact from the old list to the new one.

    ``new_of_old[i_old]`` is a particle's new index. Pairs of the new list that were not in
    contact start with zero history. A pair is stored from its smaller index, so a re-sort
    can swap its two particles: the first ``n_vector`` history columns (the tangential and
    rolling springs, vectors of i relative to j) then change sign; the rest (MEPA's scalar
    history) are copied. ``old_*`` must be the old list's own arrays (not overwritten by the
    new build). Returns the number of contacts carried over.

    In a sector (``sector_angle`` > 0, see :func:`build_pairs`) the vectors are held in the
    frame of the pair's first particle; ``old_hist`` must already be in that particle's frame
    after this rebuild's wrap. When the two swap, the vectors also turn into the new first
    particle's frame: by the new pair's rotation ``R(s Θ)``, ``s = shift[k, 0]``.
    """
    n = start.shape[0] - 1
    # old contacts, keyed by the smaller new index: compressed rows of (other, old slot)
    counts = np.zeros(n + 1, dtype=np.int64)
    for i_old in range(n):
        for k in range(old_start[i_old], old_start[i_old + 1]):
            if old_in_contact[k]:
                a = new_of_old[i_old]
                b = new_of_old[old_partner[k]]
                counts[min(a, b) + 1] += 1
    for i in range(n):
        counts[i + 1] += counts[i]
    key_other = np.empty(counts[n], dtype=np.int64)
    key_slot = np.empty(counts[n], dtype=np.int64)
    key_sign = np.empty(counts[n], dtype=np.float64)
    fill = counts[:-1].copy()
    for i_old in range(n):
        for k in range(old_start[i_old], old_start[i_old + 1]):
            if old_in_contact[k]:
                a = new_of_old[i_old]
                b = new_of_old[old_partner[k]]
                lo_ = min(a, b)
                key_other[fill[lo_]] = max(a, b)
                key_slot[fill[lo_]] = k
                key_sign[fill[lo_]] = 1.0 if a < b else -1.0
                fill[lo_] += 1
    carried = 0
    width = hist.shape[1]
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = partner[k]
            in_contact[k] = 0
            for h in range(width):
                hist[k, h] = 0.0
            for e in range(counts[i], counts[i + 1]):
                if key_other[e] == j:
                    old_k = key_slot[e]
                    sign = key_sign[e]
                    for h in range(width):
                        hist[k, h] = sign * old_hist[old_k, h] if h < n_vector else old_hist[old_k, h]
                    if sector_angle > 0.0 and sign < 0.0 and shift[k, 0] != 0:
                        s_rot = shift[k, 0]
                        c_r = np.cos(s_rot * sector_angle)
                        s_r = np.sin(s_rot * sector_angle)
                        for v in range(0, n_vector, 3):
                            hist[k, v], hist[k, v + 1] = rotate_about_z(hist[k, v], hist[k, v + 1], c_r, s_r)
                    in_contact[k] = 1
                    carried += 1
                    break
    return carried


def brute_force_pairs(pos: np.ndarray, radius: np.ndarray, skin: float,
                      periodic_length: np.ndarray | None = None) -> set[tuple[int, int]]:
    """All pairs ``i < j`` with gap below ``skin`` by brute force (the test oracle)."""
    d = pos[:, None, :] - pos[None, :, :]
    if periodic_length is not None:
        for k in range(3):
            if periodic_length[k] > 0.0:
                d[..., k] -= periodic_length[k] * np.rint(d[..., k] / periodic_length[k])
    dist = np.sqrt((d**2).sum(-1))
    cut = radius[:, None] + radius[None, :] + skin
    i, j = np.nonzero(np.triu(dist < cut, k=1))
    return set(zip(i.tolist(), j.tolist()))
