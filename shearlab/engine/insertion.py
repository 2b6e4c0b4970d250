"""Random insertion of non-overlapping spheres into a box or an annular (cylindrical shell) region.

Random sequential addition: spheres are placed largest first at uniformly random positions
inside the region (each centre at least its radius from the region's bounds) and kept when
they overlap nobody already placed; a linked-cell grid makes each test local. The loose
packing it gives (solid fraction up to about 0.35) is then settled under gravity by the
caller. Deterministic for a given seed.
"""

from __future__ import annotations

import math

import numpy as np

from shearlab.engine.jit import kernel
from shearlab.errors import InputError

BOX = 0
ANNULUS = 1


@kernel
def _insert(radii, kind, bounds, seed, max_attempts, gap):
    """Place ``radii`` (sorted, largest first). ``bounds``: box ``(x0, x1, y0, y1, z0, z1)``
    or annulus ``(r_in, r_out, angle, -, z0, z1)`` about the z axis, between the angles 0 and
    ``angle`` (2π: the whole annulus). Returns ``(pos, placed)``."""
    np.random.seed(seed)
    n = radii.shape[0]
    pos = np.zeros((n, 3))
    if n == 0:
        return pos, 0
    r_max = radii.max()
    h = 2.0 * r_max + gap
    if kind == BOX:
        lo = np.array([bounds[0], bounds[2], bounds[4]])
        hi = np.array([bounds[1], bounds[3], bounds[5]])
    else:
        lo = np.array([-bounds[1], -bounds[1], bounds[4]])
        hi = np.array([bounds[1], bounds[1], bounds[5]])
    nc = np.empty(3, dtype=np.int64)
    for d in range(3):
        nc[d] = max(1, int((hi[d] - lo[d]) / h))
    head = -np.ones(nc[0] * nc[1] * nc[2], dtype=np.int64)
    nxt = -np.ones(n, dtype=np.int64)
    placed = 0
    for i in range(n):
        r = radii[i]
        for attempt in range(max_attempts):
            if kind == BOX:
                x = bounds[0] + r + (bounds[1] - bounds[0] - 2 * r) * np.random.random()
                y = bounds[2] + r + (bounds[3] - bounds[2] - 2 * r) * np.random.random()
            else:
                # uniform in the annulus r_in + r <= rho <= r_out - r
                a = bounds[0] + r
                b = bounds[1] - r
                rho = math.sqrt(a * a + (b * b - a * a) * np.random.random())
                phi = bounds[2] * np.random.random()
                x = rho * math.cos(phi)
                y = rho * math.sin(phi)
                # in a sector, a centre at least its radius from both seams: no sphere
                # overlaps another's image across a seam
                if bounds[2] < 2.0 * math.pi and (y < r or x * math.sin(bounds[2]) - y * math.cos(bounds[2]) < r):
                    continue
            z = bounds[4] + r + (bounds[5] - bounds[4] - 2 * r) * np.random.random()
            cx = min(nc[0] - 1, max(0, int((x - lo[0]) / (hi[0] - lo[0]) * nc[0])))
            cy = min(nc[1] - 1, max(0, int((y - lo[1]) / (hi[1] - lo[1]) * nc[1])))
            cz = min(nc[2] - 1, max(0, int((z - lo[2]) / (hi[2] - lo[2]) * nc[2])))
            ok = True
            for ax in range(max(0, cx - 1), min(nc[0], cx + 2)):
                for ay in range(max(0, cy - 1), min(nc[1], cy + 2)):
                    for az in range(max(0, cz - 1), min(nc[2], cz + 2)):
                        j = head[ax + nc[0] * (ay + nc[1] * az)]
                        while j >= 0:
                            dx = x - pos[j, 0]
                            dy = y - pos[j, 1]
                            dz = z - pos[j, 2]
                            cut = r + radii[j] + gap
                            if dx * dx + dy * dy + dz * dz < cut * cut:
                                ok = False
                                break
                            j = nxt[j]
                        if not ok:
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                pos[i, 0] = x
                pos[i, 1] = y
                pos[i, 2] = z
                cell = cx + nc[0] * (cy + nc[1] * cz)
                nxt[i] = head[cell]
                head[cell] = i
                placed += 1
                break
        if placed < i + 1:
            return pos, placed
    return pos, placed


def insert_spheres(radii, region: str, bounds, *, seed: int = 0, max_attempts: int = 2000,
                   gap: float = 0.0) -> np.ndarray:
    """Non-overlapping centres for ``radii`` in a region, in the order of ``radii``.

    ``region='box'``: ``bounds = (x0, x1, y0, y1, z0, z1)``; ``region='annulus'``:
    ``bounds = (r_inner, r_outer, z0, z1)`` about the z axis, or ``(r_inner, r_outer, z0, z1,
    angle)`` for the sector between the angles 0 and ``angle`` (rad; each centre at least its
    radius from both seams, for an engine sector periodic in the angle). ``gap`` is a clearance kept
    between spheres. Raises :class:`~shearlab.errors.InputError` when the region is too
    small (the message says how many fitted).
    """
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if region == "box":
        b = np.asarray(bounds, dtype=float).reshape(6)
        kind = BOX
    elif region == "annulus":
        values = [float(v) for v in bounds]
        r_in, r_out, z0, z1 = values[:4]
        angle = values[4] if len(values) > 4 else 2.0 * math.pi
        if not (0.0 <= r_in < r_out):
            raise InputError(f"annulus: radii {r_in!r}, {r_out!r}: allowed 0 <= inner < outer")
        if not (0.0 < angle <= 2.0 * math.pi):
            raise InputError(f"annulus: angle {angle!r} rad: allowed 0 < angle <= 2 pi")
        b = np.array([r_in, r_out, angle, 0.0, z0, z1])
        kind = ANNULUS
    else:
        raise InputError(f"region = {region!r}: allowed 'box' or 'annulus'")
    order = np.argsort(-radii, kind="stable")
    pos, placed = _insert(radii[order], kind, b, int(seed), int(max_attempts), float(gap))
    if placed < radii.size:
        raise InputError(f"insertion: only {placed} of {radii.size} spheres fitted into the "
                         f"{region} {tuple(round(float(v), 6) for v in b)} m: allowed a larger region or "
                         f"fewer spheres")
    out = np.empty_like(pos)
    out[order] = pos
    return out


def place_in_box(radii, box, seed: int, max_attempts: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """As many of ``radii`` as fit (largest first) at non-overlapping positions in the box
    ``(x0, x1, y0, y1, z0, z1)``: returns the positions (in the order of ``radii``) and a mask
    of those placed. For an inflow, where a full box is not an error."""
    radii = np.asarray(radii, dtype=float).reshape(-1)
    order = np.argsort(-radii, kind="stable")
    pos, placed = _insert(radii[order], BOX, np.asarray(box, dtype=float).reshape(6), int(seed),
                          int(max_attempts), 0.0)
    out = np.empty_like(pos)
    out[order] = pos
    mask = np.zeros(radii.size, dtype=bool)
    mask[order[:placed]] = True
    return out, mask
