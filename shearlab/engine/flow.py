"""Open systems: particles entering through an inflow box at a mass rate, and leaving
through deletion boxes. Both act between advances (:meth:`Scene.add_particles`,
:meth:`Scene.remove_particles`); call them every short interval (a few hundred steps).

Inflow: at each call the mass owed since the last one (``mass_rate × duration`` plus what
the last call could not place) is drawn as radii from a sampler, the spheres are placed at
random non-overlapping positions inside the box (random sequential addition, as the fill of
``insertion``) away from the particles already there, and given the inflow velocity. What
does not fit stays owed: the mean rate is the set rate as long as the box clears between
calls (the particles leave it at the inflow speed); :attr:`Inflow.owed_kg` shows when it does
not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shearlab.errors import InputError
from shearlab.portable import sphere_volume


def _box(bounds, what: str) -> np.ndarray:
    b = np.asarray(bounds, dtype=float).reshape(-1)
    if b.size != 6 or not np.all(np.isfinite(b)) or not np.all(b[1::2] > b[0::2]):
        raise InputError(f"{what}: {list(np.round(b, 6)) if b.size else bounds!r}: allowed "
                         f"(x0, x1, y0, y1, z0, z1) in m with x0 < x1, y0 < y1, z0 < z1")
    return b


def _inside(pos: np.ndarray, box: np.ndarray) -> np.ndarray:
    return np.all((pos >= box[0::2]) & (pos <= box[1::2]), axis=1)


@dataclass
class Inflow:
    """Particles entering through ``box`` (m) at ``mass_rate`` (kg/s).

    ``radii(count, rng)`` draws radii (e.g. ``Material.sample_radii``); ``density`` (kg/m³);
    ``velocity`` (m/s) is given to every new particle; ``seed`` makes the inflow repeatable.
    """

    box: tuple
    mass_rate: float
    radii: object
    density: float
    velocity: tuple = (0.0, 0.0, 0.0)
    seed: int = 0
    owed_kg: float = 0.0
    inserted_kg: float = 0.0
    inserted: int = 0
    _rng: np.random.Generator | None = field(default=None, repr=False)
    _pending: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.box = tuple(_box(self.box, "inflow: box"))
        if not (np.isfinite(self.mass_rate) and self.mass_rate >= 0.0):
            raise InputError(f"inflow: mass_rate = {self.mass_rate!r}: allowed a finite number >= 0 kg/s")
        if not (np.isfinite(self.density) and self.density > 0.0):
            raise InputError(f"inflow: density = {self.density!r}: allowed a finite number > 0 kg/m³")
        self.velocity = tuple(float(v) for v in np.asarray(self.velocity, dtype=float).reshape(3))

    def _mass(self, radii: np.ndarray) -> np.ndarray:
        return sphere_volume(radii) * self.density

    def feed(self, scene, duration: float) -> float:
        """Insert what ``duration`` seconds of inflow owe; returns the mass inserted (kg)."""
        from scipy.spatial import cKDTree

        from shearlab.engine.insertion import place_in_box

        if self._rng is None:
            self._rng = np.random.default_rng(self.seed)
        self.owed_kg += self.mass_rate * float(duration)
        # the radii owed: those drawn before and not placed, then new ones until the mass is met
        radii = self._pending if self._pending is not None else np.zeros(0)
        while self._mass(radii).sum() < self.owed_kg:
            batch = self.radii(64, self._rng)
            radii = np.concatenate([radii, batch])
        cumulative = np.cumsum(self._mass(radii))
        due = int(np.searchsorted(cumulative, self.owed_kg, side="right"))  # whole particles only
        radii_due, rest = radii[:due], radii[due:]
        if due == 0:
            self._pending = rest
            return 0.0
        box = np.array(self.box)
        pos, ok = place_in_box(radii_due, box, int(self._rng.integers(2**31)))
        if scene.n and ok.any():  # keep clear of the particles already in the box
            existing = scene.positions
            r_exist = scene.radii
            tree = cKDTree(existing)
            reach = float(r_exist.max()) + float(radii_due.max())
            for k in np.flatnonzero(ok):
                near = tree.query_ball_point(pos[k], reach)
                if near and np.any(np.linalg.norm(existing[near] - pos[k], axis=1) < radii_due[k] + r_exist[near]):
                    ok[k] = False
        if ok.any():
            vel = np.broadcast_to(self.velocity, (int(ok.sum()), 3))
            scene.add_particles(radii_due[ok], pos[ok], density=self.density, vel=vel)
        mass = float(self._mass(radii_due[ok]).sum())
        self.owed_kg -= mass
        self.inserted_kg += mass
        self.inserted += int(ok.sum())
        self._pending = np.concatenate([radii_due[~ok], rest])
        return mass


@dataclass
class Deletion:
    """Particles whose centres are inside ``box`` (m) leave the scene; :attr:`removed_kg`
    counts their mass."""

    box: tuple
    removed_kg: float = 0.0
    removed: int = 0

    def __post_init__(self) -> None:
        self.box = tuple(_box(self.box, "deletion: box"))

    def apply(self, scene) -> float:
        """Remove the particles inside the box; returns their mass (kg)."""
        if scene.n == 0:
            return 0.0
        gone = _inside(scene.positions, np.array(self.box)) & (scene._to_caller(scene.kin_group) < 0)
        if not gone.any():
            return 0.0
        mass = float(scene.masses[gone].sum())
        scene.remove_particles(gone)
        self.removed_kg += mass
        self.removed += int(gone.sum())
        return mass
