"""A scene: particles, walls and laws, compiled once, advanced many steps at a time.

>>> import numpy as np
>>> from shearlab.engine import ContactLaw, Scene, plane
>>> law = ContactLaw("hertz", youngs_modulus=1e8, poisson_ratio=0.3, restitution=0.5, mu_s=0.3)
>>> scene = Scene(radius=[1e-3], pos=[[0.0, 0.0, 1.2e-3]], density=2500.0, law=law,
...               walls=[plane((0, 0, 0), (0, 0, 1), name="floor")])
>>> samples = scene.advance(20000, sample_every=1000)
>>> bool(abs(scene.positions[0, 2] - 1e-3) < 1e-5)  # it came to rest on the floor
True

The scene owns the arrays (structure of arrays, sorted by cell at every neighbour-list
rebuild); public accessors return them in the caller's particle order. ``advance`` runs the
compiled kernel, rebuilds the neighbour list when the kernel asks, stops with a
:class:`~shearlab.errors.SimulationError` naming the cause and the fix when a guard trips,
and returns the samples as a pandas DataFrame.

Which physics is compiled is decided here, from the parameters (see ``laws``): no
tangential kernel when every ``mu_s`` is 0, no rolling kernel when every ``mu_r`` is 0, no
adhesive branch when every ``k_adh`` is 0, no cylinder code without cylinder walls, no
triangle code without triangles, no conveyor term without a moving surface and no periodic
images without periodic directions. :attr:`Scene.physics` names what was compiled.
"""

from __future__ import annotations

import math
import os
from typing import Sequence

import numba
import numpy as np
import pandas as pd

from shearlab.engine import neighbours as nb
from shearlab.engine import wall_list as wl
from shearlab.engine.jit import check_threads
from shearlab.engine.laws import N_SLOTS, ContactLaw, history_columns
from shearlab.engine.step import (
    CYLINDER_INSIDE,
    CYLINDER_OUTSIDE,
    DONE,
    GUARD_OVERLAP,
    GUARD_SPEED,
    N_CHUNK_STATS,
    N_LEDGER,
    N_SCALAR_COLUMNS,
    N_WALL_COLUMNS,
    PLANE,
    REBUILD,
    TRIANGLE,
    WINDOW_REACH,
    WINDOW_ROW0,
    advance_kernel,
    advance_kernel_one_thread,
    chunk_counter_size,
    triangle_distances,
)
from shearlab.engine.timestep import DEFAULT_DT_SAFETY, estimate_time_step
from shearlab.engine.wall_list import always_listed, carry_wall_history, dense_wall_list
from shearlab.engine.walls import Wall
from shearlab.errors import InputError, SimulationError
from shearlab.portable import sphere_volume

_WALL_COLUMNS = ("fx_n", "fy_n", "fz_n", "torque_nm", "x_m", "y_m", "z_m", "angle_rad")
# chunks of work per thread when a scene runs on more than one: each thread takes its own run
# of them, then what the others left (step.take_chunk), so one slowed down (another tenant on
# a shared host, a denser part of the bed) takes fewer;
# more chunks balance finer, but each reaches past its own particles into the next (4 ran
# 3-10 % faster on two threads than 1, 2 or 8, measured on the peer bed in one process)
CHUNKS_PER_THREAD = 4
# sample columns of a ledger scene, after the four the kernel always records
LEDGER_COLUMNS = ("wall_work_j", "gravity_work_j", "elastic_energy_j", "damping_j", "friction_j",
                  "plastic_j", "stiffening_j")


def _as_vectors(values, n: int, what: str) -> np.ndarray:
    if values is None:
        return np.zeros((n, 3))
    a = np.array(values, dtype=float)
    if a.shape != (n, 3):
        raise InputError(f"{what}: shape {a.shape}: allowed ({n}, 3)")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what}: contains NaN or inf: allowed finite numbers")
    return a


def _turn_xy(array: np.ndarray, rows, angle, x: int = 0) -> None:
    """Turn the vectors in columns ``x, x + 1`` of ``array[rows]`` about z by ``angle`` (one
    per row or one for all), in place."""
    c, s = np.cos(angle), np.sin(angle)
    u, v = array[rows, x].copy(), array[rows, x + 1].copy()
    array[rows, x] = c * u - s * v
    array[rows, x + 1] = s * u + c * v


def _check_sector(angle, periodic: bool, walls: Sequence[Wall]) -> float:
    """The sector angle (rad) after the checks of ``Scene``'s ``sector``: one message per fault."""
    try:
        angle = float(angle)
    except (TypeError, ValueError):
        raise InputError(f"sector = {angle!r}: allowed an angle in rad, 0 < sector <= pi") from None
    if not (0.0 < angle <= math.pi):
        raise InputError(f"sector = {angle!r} rad: allowed 0 < sector <= pi")
    if periodic:
        raise InputError("sector: a scene with a periodic box: allowed one of the two")
    z = np.array([0.0, 0.0, 1.0])
    for w in walls:
        where = f"sector: wall {w.name!r}"
        if w.kind == TRIANGLE:
            raise InputError(f"{where}: a triangle: allowed planes normal to z and cylinders on the z axis")
        if abs(abs(float(w.normal @ z)) - 1.0) > 1e-9 or abs(abs(float(w.axis @ z)) - 1.0) > 1e-9:
            raise InputError(f"{where}: normal {tuple(w.normal)}, axis {tuple(w.axis)}: allowed along z "
                             "(the sector's axis)")
        if np.hypot(w.origin[0], w.origin[1]) > 1e-12 and (w.kind != PLANE or w.omega != 0.0):
            raise InputError(f"{where}: origin {tuple(w.origin)}: allowed on the z axis (x = y = 0)")
        if np.hypot(w.velocity[0], w.velocity[1]) > 0.0:
            raise InputError(f"{where}: velocity {tuple(w.velocity)}: allowed along z only")
    return angle


class Scene:
    """Particles, walls and contact laws, ready to advance.

    Parameters
    ----------
    radius, pos, vel, omega
        Sphere radii (m, shape N), positions (m, N×3), velocities (m/s) and angular
        velocities (rad/s); velocities default to rest.
    density
        Particle density (kg/m³), scalar or per particle.
    law
        The particle-particle :class:`ContactLaw`. Walls without their own law use it.
    walls
        :func:`plane`, :func:`cylinder` and :func:`triangle` walls (:func:`plate` and
        :func:`mesh` give lists of triangles).
    kinematic
        Per particle: the index of the wall it is glued to (bars, roughness), or -1.
    periodic
        Box lengths ``(Lx, Ly, Lz)`` (m) with 0 (or None) for non-periodic directions. The
        periodic box spans ``[0, L)``.
    sector
        Angle Θ (rad, 0 < Θ ≤ π) of a sector periodic in the angle about the z axis: the
        particles between the half-planes at angles 0 and Θ stand for the whole ring, each of
        its ``2π/Θ`` copies turned by Θ (a ring shear cell at a fraction of its particles).
        Pairs across a seam meet the image turned by ±Θ; a particle that leaves through a
        seam comes back through the other one, turned with its velocity, spin and contact
        history. The walls must be symmetric about the axis: planes normal to z, cylinders on
        the z axis, motion along and about z only, no triangles; every free particle must
        stay at least ``cut-off / sin(Θ/2)`` from the axis (so that no two images of one
        particle meet another). Not with ``periodic``.
    gravity
        m/s², default ``(0, 0, -9.81)``.
    dt, dt_safety
        The time step; by default ``dt_safety × dt_limit`` (see ``timestep``). A ``dt`` above
        ``dt_limit`` is refused.
    max_stress, impact_speed
        The load the time step must withstand: the largest normal stress (Pa) and impact
        speed (m/s) the scene will see. Defaults: the weight of the particles as a solid
        column, and the larger of the initial speeds, the wall speeds and the free-fall
        speed over the particles' height.
    skin
        Verlet skin (m), default 0.1 × the largest radius.
    max_overlap_ratio
        Guard: stop when an overlap exceeds this fraction of the smaller radius (0.1).
    speed_limit
        Guard: stop when a particle exceeds this speed (m/s); default 20 × the
        characteristic speed, at least 10 m/s.
    threads
        Threads for the force loops (default: numba's current count).
    ledger
        Compile the energy ledger (see :func:`energy_balance`): each sample then also has the
        work of the walls and of gravity on the particles since the scene was built, the
        elastic energy stored in the contacts, and the energy dissipated in dashpots, at the
        friction caps and by plastic flow. For verification; off by default (it costs time).
    """

    def __init__(self, radius, pos, *, density, law: ContactLaw, walls: Sequence[Wall] = (),
                 vel=None, omega=None, kinematic=None, periodic=None, sector=None,
                 gravity=(0.0, 0.0, -9.81), dt: float | None = None,
                 dt_safety: float = DEFAULT_DT_SAFETY, max_stress: float | None = None,
                 impact_speed: float | None = None, skin: float | None = None,
                 max_overlap_ratio: float = 0.1, speed_limit: float | None = None,
                 threads: int | None = None, ledger: bool = False) -> None:
        radius = np.array(radius, dtype=float).reshape(-1)
        n = radius.size
        if n and not (np.all(np.isfinite(radius)) and radius.min() > 0.0):
            raise InputError(f"radius: min {radius.min()!r}: allowed finite numbers > 0")
        self.n = n
        pos = _as_vectors(pos, n, "pos")
        vel = _as_vectors(vel, n, "vel")
        omega = _as_vectors(omega, n, "omega")
        density = np.broadcast_to(np.asarray(density, dtype=float), (n,)).copy()
        if n and not (np.all(np.isfinite(density)) and density.min() > 0.0):
            raise InputError(f"density: min {density.min()!r}: allowed finite numbers > 0")
        mass = sphere_volume(radius) * density
        self.walls = list(walls)
        names = [w.name for w in self.walls]
        if len(set(names)) != len(names):
            raise InputError(f"walls: names {names}: allowed distinct names")
        kin = np.full(n, -1, dtype=np.int64) if kinematic is None else np.array(
            kinematic, dtype=np.int64).reshape(n)
        if kin.size and (kin.max() >= len(self.walls) or kin.min() < -1):
            raise InputError(f"kinematic: wall index {kin.max()}: allowed -1 … {len(self.walls) - 1}")
        free = kin < 0

        # ---- laws -> parameter rows; compile-time selectors ----------------------------
        self.law = law
        wall_laws = [w.law if w.law is not None else law for w in self.walls]
        for w, wl in zip(self.walls, wall_laws):
            if wl.normal != law.normal:
                raise InputError(f"wall {w.name}: normal law {wl.normal!r}: allowed "
                                 f"{law.normal!r}, the particle law (one normal law per scene)")
        self.laws = [law] + wall_laws
        self.params = np.array([lw.row() for lw in self.laws]).reshape(-1, N_SLOTS)
        used = self.laws if self.walls else [law]
        selector = True  # any non-None object turns a branch on (a bool: no reference counting)
        self._hertz = selector if law.normal == "hertz" else None
        self._mepa = selector if law.normal == "mepa" else None
        self._adhesive = selector if (law.normal == "mepa" and any(lw.k_adh > 0 for lw in used)) else None
        self._tangential = selector if any(lw.mu_s > 0 for lw in used) else None
        self._rolling = selector if any(lw.mu_r > 0 for lw in used) else None
        has_cyl = any(w.kind in (CYLINDER_INSIDE, CYLINDER_OUTSIDE) for w in self.walls)
        self._cylinders = selector if has_cyl else None
        self._triangles = selector if any(w.kind == TRIANGLE for w in self.walls) else None
        self._surfaces = selector if any(w.surface_velocity is not None for w in self.walls) else None
        if ledger and self._surfaces is not None:
            raise InputError("ledger: a scene with conveyor surfaces (surface_velocity): allowed only "
                             "without them (the ledger counts the work of moving walls, not of "
                             "moving surfaces)")
        lengths = np.zeros(3)
        if periodic is not None:
            for d, length in enumerate(periodic):
                lengths[d] = 0.0 if length is None else float(length)
            if np.any(lengths < 0.0) or not np.all(np.isfinite(lengths)):
                raise InputError(f"periodic: {periodic!r}: allowed lengths >= 0 (0 = not periodic)")
        self.periodic_length = lengths
        self._periodic = selector if np.any(lengths > 0) else None
        self.sector_angle = 0.0
        if sector is not None:
            self.sector_angle = _check_sector(sector, self._periodic is not None, self.walls)
        self.sector_cs = np.array([math.cos(self.sector_angle), math.sin(self.sector_angle)])
        self._sector = selector if self.sector_angle > 0.0 else None
        self._ledger = selector if ledger else None
        self.energy = np.zeros(N_LEDGER)
        # history columns: tangential spring, rolling spring, MEPA normal history
        self.history_width = history_columns(self._tangential is not None,
                                             self._rolling is not None, self._mepa is not None)

        # ---- particle arrays (internal order = cell order after each rebuild) -----------
        self._ids = np.arange(n, dtype=np.int64)  # original index of each internal slot
        self.pos = pos
        self.vel = vel
        self.omega = omega
        self.radius = radius
        self.mass = mass
        self.inv_mass = np.where(free, 1.0 / np.where(mass > 0, mass, 1.0), 0.0)
        self.inv_inertia = np.where(free, 1.0 / np.where(mass > 0, 0.4 * mass * radius**2, 1.0), 0.0)
        # 1 / (I + m r²) of a sphere, the rolling inertia of Ai et al. (2011) eq. 19
        self.inv_rolling = self.inv_mass / (1.4 * np.where(radius > 0, radius, 1.0) ** 2)
        self.kin_group = kin
        wall_rows = np.arange(1, len(self.walls) + 1, dtype=np.int64)
        self.row_of = np.where(free, 0, wall_rows[np.maximum(kin, 0)] if len(self.walls) else 0).astype(np.int64)
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        # kinematic particles: body-frame coordinates relative to their wall's origin
        self.body_ref = np.zeros((n, 3))
        for w_index, w in enumerate(self.walls):
            sel = kin == w_index
            self.body_ref[sel] = pos[sel] - w.origin
            self.vel[sel] = w.velocity + w.omega * np.cross(w.axis, pos[sel] - w.origin)
            self.omega[sel] = w.omega * w.axis
        # per-particle wall lists (engine.wall_list), filled by the first rebuild
        self.wall_start = np.zeros(n + 1, dtype=np.int64)
        self.wall_partner = np.zeros(0, dtype=np.int64)
        self.wall_hist = np.zeros((0, self.history_width))
        self.wall_in_contact = np.zeros(0, dtype=np.uint8)

        # ---- wall arrays --------------------------------------------------------------
        nw = len(self.walls)
        self.wall_kind = np.array([w.kind for w in self.walls], dtype=np.int64)
        self.wall_origin = np.array([w.origin for w in self.walls], dtype=float).reshape(nw, 3)
        self._wall_origin0 = self.wall_origin.copy()
        self.wall_normal = np.array([w.normal for w in self.walls], dtype=float).reshape(nw, 3)
        self.wall_radius = np.array([w.radius for w in self.walls], dtype=float)
        self.wall_vel = np.array([w.velocity for w in self.walls], dtype=float).reshape(nw, 3)
        self.wall_axis = np.array([w.axis for w in self.walls], dtype=float).reshape(nw, 3)
        self.wall_omega = np.array([w.omega for w in self.walls], dtype=float)
        self.wall_angle = np.zeros(nw)
        self.wall_row = wall_rows
        self.wall_servo = np.zeros((nw, 8))
        for w_index, w in enumerate(self.walls):
            if w.servo is not None:
                self.wall_servo[w_index] = w.servo.row()
        self.wall_measured = np.zeros((nw, 4))
        self.wall_edges = np.zeros((nw, 2, 3))
        self.wall_surface = np.zeros((nw, 3))
        self.wall_group = np.array([w.group for w in self.walls], dtype=np.int64)
        for w_index, w in enumerate(self.walls):
            if w.edges is not None:
                self.wall_edges[w_index] = w.edges
            if w.surface_velocity is not None:
                self.wall_surface[w_index] = w.surface_velocity

        # ---- time step -------------------------------------------------------------------
        free_r = radius[free]
        free_m = mass[free]
        height = float(np.ptp(pos[free, 2])) + 2 * float(free_r.max()) if free_r.size else 0.0
        if max_stress is None:
            max_stress = float(density.max()) * 9.81 * height if n else 0.0
        if impact_speed is None:
            speeds = [np.sqrt(2 * abs(gravity[2]) * height)]
            if free.any():
                speeds.append(float(np.linalg.norm(vel[free], axis=1).max()))
            for w in self.walls:
                speeds.append(float(np.linalg.norm(w.velocity)))
                if w.servo is not None:
                    speeds.append(w.servo.max_speed)
                extent = float(np.linalg.norm(pos - w.origin, axis=1).max()) if n else 0.0
                speeds.append(abs(w.omega) * extent)
            impact_speed = max(speeds)
        self.max_stress = float(max_stress)
        self.impact_speed = float(impact_speed)
        # a lone particle with nothing to touch needs no contact time step
        can_touch = free.sum() >= 2 or (free.any() and (len(self.walls) > 0 or (~free).any()))
        self.time_step = estimate_time_step(self.laws, free_r if can_touch else free_r[:0],
                                            free_m, max_stress=self.max_stress,
                                            impact_speed=self.impact_speed)
        if dt is None:
            if not (0.0 < dt_safety <= 1.0):
                raise InputError(f"dt_safety = {dt_safety!r}: allowed 0 < dt_safety <= 1")
            dt = dt_safety * self.time_step.dt_limit
            if not math.isfinite(dt):
                dt = 1e-5  # no free particles: any step integrates the walls exactly
        elif not (dt > 0.0 and math.isfinite(dt)):
            raise InputError(f"dt = {dt!r}: allowed a finite number > 0")
        elif dt > self.time_step.dt_limit:
            raise InputError(
                f"dt = {dt:.3e} s exceeds the stable limit {self.time_step.dt_limit:.3e} s "
                f"({self.time_step.describe()}): allowed dt <= {self.time_step.dt_limit:.3e} s")
        self.dt = float(dt)

        # ---- guards, threads, neighbour list --------------------------------------------
        r_max = float(radius.max()) if n else 0.0
        self.skin = 0.1 * r_max if skin is None else float(skin)
        if n and not (self.skin > 0.0):
            raise InputError(f"skin = {skin!r}: allowed a number > 0")
        self.max_overlap_ratio = float(max_overlap_ratio)
        if speed_limit is None:
            speed_limit = max(10.0, 20.0 * self.impact_speed)
        self.speed_limit = float(speed_limit)
        self.threads = check_threads(threads) if threads is not None else numba.get_num_threads()
        # threads that take the chunks (at most ``threads``; fewer only to show that the
        # result does not depend on which thread took which chunk)
        self.workers = None
        cutoff = 2 * r_max + self.skin
        for d in range(3):
            if 0.0 < lengths[d] < 2 * cutoff:
                raise InputError(f"periodic: length {lengths[d]!r} m in direction {'xyz'[d]}: "
                                 f"allowed >= {2 * cutoff:.4g} m (twice the largest cut-off)")
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        self.step_count = 0
        self.rebuilds = 0
        self._kick_first = 0.5  # start the leapfrog with a half kick: v(-dt/2) from v(0)
        self.start = np.zeros(n + 1, dtype=np.int64)
        self.partner = np.zeros(max(16, 8 * n), dtype=np.int64)
        self.shift = np.zeros((self.partner.size, 3), dtype=np.int8)
        self.hist = np.zeros((self.partner.size, self.history_width))
        self.in_contact = np.zeros(self.partner.size, dtype=np.uint8)
        self.n_pairs = 0
        self._rebuild()

    # ------------------------------------------------------------------ properties
    @property
    def physics(self) -> dict[str, bool | str]:
        """What this scene compiled: the normal law and the optional kernels."""
        return {
            "normal": self.law.normal,
            "adhesive": self._adhesive is not None,
            "tangential": self._tangential is not None,
            "rolling": self._rolling is not None,
            "cylinders": self._cylinders is not None,
            "periodic": self._periodic is not None,
            "sector": getattr(self, "_sector", None) is not None,
            "ledger": getattr(self, "_ledger", None) is not None,
            "triangles": getattr(self, "_triangles", None) is not None,
            "conveyors": getattr(self, "_surfaces", None) is not None,
        }

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self.step_count * self.dt

    def _to_caller(self, a: np.ndarray) -> np.ndarray:
        out = np.empty_like(a)
        out[self._ids] = a
        return out

    @property
    def positions(self) -> np.ndarray:
        """Positions (m), caller's order."""
        return self._to_caller(self.pos)

    @property
    def velocities(self) -> np.ndarray:
        """Velocities (m/s) at the current time, caller's order.

        The leapfrog keeps ``v(t - dt/2)``; this adds ``½ a dt`` with the last force.
        """
        a = self.force * self.inv_mass[:, None] + np.where(self.kin_group[:, None] < 0, self.gravity, 0.0)
        return self._to_caller(self.vel + 0.5 * self.dt * a * (self._kick_first == 1.0))

    @property
    def angular_velocities(self) -> np.ndarray:
        """Angular velocities (rad/s), caller's order (synchronised like ``velocities``)."""
        alpha = self.torque * self.inv_inertia[:, None]
        return self._to_caller(self.omega + 0.5 * self.dt * alpha * (self._kick_first == 1.0))

    @property
    def forces(self) -> np.ndarray:
        """Total contact force on each particle at the last step (N), caller's order."""
        return self._to_caller(self.force)

    @property
    def torques(self) -> np.ndarray:
        """Total contact torque on each particle at the last step (N m), caller's order."""
        return self._to_caller(self.torque)

    @property
    def radii(self) -> np.ndarray:
        return self._to_caller(self.radius)

    @property
    def masses(self) -> np.ndarray:
        """Particle masses (kg), caller's order."""
        return self._to_caller(self.mass)

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the free particles (J)."""
        v = self.velocities
        w = self.angular_velocities
        free = self._to_caller(self.kin_group) < 0
        m = self._to_caller(self.mass)
        r = self._to_caller(self.radius)
        return float(0.5 * np.sum(m[free] * (v[free] ** 2).sum(1))
                     + 0.5 * np.sum(0.4 * m[free] * r[free] ** 2 * (w[free] ** 2).sum(1)))

    def set_velocities(self, vel=None, omega=None) -> None:
        """Set velocities (caller's order) at the current time; restarts the leapfrog."""
        if vel is not None:
            self.vel[:] = _as_vectors(vel, self.n, "vel")[self._ids]
        if omega is not None:
            self.omega[:] = _as_vectors(omega, self.n, "omega")[self._ids]
        self._kick_first = 0.5

    def wall_index(self, name: str) -> int:
        for i, w in enumerate(self.walls):
            if w.name == name:
                return i
        raise KeyError(f"no wall named {name!r}; walls: {[w.name for w in self.walls]}")

    def set_wall_motion(self, name: str, *, velocity=None, omega: float | None = None,
                        servo=None, target_force: float | None = None) -> None:
        """Change a wall's prescribed velocity, rotation rate or servo between advances."""
        w = self.wall_index(name)
        if velocity is not None:
            self.wall_vel[w] = np.asarray(velocity, dtype=float).reshape(3)
        if omega is not None and self.wall_kind[w] == TRIANGLE and omega != 0.0:
            raise InputError(f"set_wall_motion: {name}: omega = {omega!r}: allowed 0 (triangles do not rotate)")
        if omega is not None:
            self.wall_omega[w] = float(omega)
        if servo is not None:
            active = self.wall_servo[w, 0] > 0
            state = self.wall_servo[w, [5, 7]].copy()  # integral and filtered force carry over
            self.wall_servo[w] = servo.row()
            if active:
                self.wall_servo[w, 5] = state[0] if servo.integral_time > 0 else 0.0
                self.wall_servo[w, 7] = state[1]
        elif servo is False:
            self.wall_servo[w] = 0.0
        if target_force is not None:
            self.wall_servo[w, 1] = float(target_force)
        if self.wall_kind[w] == TRIANGLE and (velocity is not None or servo is not None):
            self._rebuild()  # a moving triangle is listed for every particle (engine.wall_list)

    def move_wall(self, name: str, origin) -> None:
        """Place a wall (and the kinematic particles glued to it) at a new origin between
        advances, e.g. a lid lowered onto a settled bed. Contacts it makes start afresh."""
        w = self.wall_index(name)
        shift = np.asarray(origin, dtype=float).reshape(3) - self.wall_origin[w]
        self.wall_origin[w] += shift
        self.pos[self.kin_group == w] += shift
        self._rebuild()

    def set_law(self, law: ContactLaw, wall: str | None = None) -> None:
        """Replace the particle-particle law, or a wall's law, between advances.

        The new law must be of the same normal kind and need no physics the scene did not
        compile (friction, rolling or adhesion where the scene was built without them): e.g.
        filling with a reduced k_adh, then testing with the full one.
        """
        row = 0 if wall is None else self.wall_index(wall) + 1
        if law.normal != self.law.normal:
            raise InputError(f"set_law: normal law {law.normal!r}: allowed {self.law.normal!r}")
        missing = [name for name, needed, compiled in (
            ("friction", law.mu_s > 0, self._tangential), ("rolling", law.mu_r > 0, self._rolling),
            ("adhesion", law.normal == "mepa" and law.k_adh > 0, self._adhesive))
            if needed and compiled is None]
        if missing:
            raise InputError(f"set_law: {', '.join(missing)} not compiled in this scene: allowed "
                             f"a law without it, or build the scene with it")
        self.params[row] = law.row()
        self.laws[row] = law
        if row == 0:
            self.law = law

    # ------------------------------------------------------------------ inflow and outflow
    _PARTICLE_ARRAYS = ("pos", "vel", "omega", "radius", "mass", "inv_mass", "inv_inertia",
                        "inv_rolling", "kin_group", "row_of", "force", "torque", "body_ref", "_ids")

    @property
    def identities(self) -> np.ndarray:
        """A number per particle (caller's order) that stays with it while particles are added
        and removed: 0 … n-1 for the first ones, then counting on."""
        self._ensure_identities()
        return self._to_caller(self._uid)

    def _ensure_identities(self) -> None:
        if not hasattr(self, "_uid"):  # made on first use (and in scenes pickled before them)
            self._uid = self._ids.copy()
            self._next_uid = self.n

    def add_particles(self, radius, pos, *, density, vel=None, omega=None) -> np.ndarray:
        """Add free particles between advances (an inflow); they come last in the caller's
        order. Refused when they would need a smaller time step than the scene's (pass the
        smallest particle the scene will see, or ``dt``, when building it). Contacts of the
        particles already there keep their history. Returns the new particles' identities."""
        radius = np.array(radius, dtype=float).reshape(-1)
        m = radius.size
        self._ensure_identities()
        if m == 0:
            return np.zeros(0, dtype=np.int64)
        if not (np.all(np.isfinite(radius)) and radius.min() > 0.0):
            raise InputError(f"add_particles: radius min {radius.min()!r}: allowed finite numbers > 0")
        pos = _as_vectors(pos, m, "add_particles: pos")
        vel = _as_vectors(vel, m, "add_particles: vel")
        omega = _as_vectors(omega, m, "add_particles: omega")
        density = np.broadcast_to(np.asarray(density, dtype=float), (m,)).copy()
        if not (np.all(np.isfinite(density)) and density.min() > 0.0):
            raise InputError(f"add_particles: density min {density.min()!r}: allowed finite numbers > 0")
        mass = sphere_volume(radius) * density
        limit = estimate_time_step(self.laws, radius, mass, max_stress=self.max_stress,
                                   impact_speed=self.impact_speed).dt_limit
        if self.dt > limit:
            raise InputError(f"add_particles: the new particles (smallest radius {radius.min():.3g} m) need "
                             f"dt <= {limit:.3e} s, the scene runs at {self.dt:.3e} s: allowed particles "
                             f"the scene's time step was made for (build it with the smallest one, or a dt)")
        r_max = float(radius.max())
        if self.n and r_max > float(self.radius.max()):
            cutoff = 2 * r_max + self.skin
            for d in range(3):
                if 0.0 < self.periodic_length[d] < 2 * cutoff:
                    raise InputError(f"add_particles: radius {r_max:.3g} m: allowed <= {self.periodic_length[d] / 4:.3g} m "
                                     f"in this periodic box")
        new = {
            "pos": pos, "vel": vel, "omega": omega, "radius": radius, "mass": mass,
            "inv_mass": 1.0 / mass, "inv_inertia": 1.0 / (0.4 * mass * radius**2),
            "inv_rolling": 1.0 / (1.4 * mass * radius**2), "kin_group": np.full(m, -1, dtype=np.int64),
            "row_of": np.zeros(m, dtype=np.int64), "force": np.zeros((m, 3)), "torque": np.zeros((m, 3)),
            "body_ref": np.zeros((m, 3)), "_ids": np.arange(self.n, self.n + m, dtype=np.int64),
        }
        for name in self._PARTICLE_ARRAYS:
            setattr(self, name, np.concatenate([getattr(self, name), new[name]]))
        uids = np.arange(self._next_uid, self._next_uid + m, dtype=np.int64)
        self._uid = np.concatenate([self._uid, uids])
        self._next_uid += m
        # the old pair and wall lists, extended by empty rows for the new particles, are what
        # the rebuild carries the history from
        self.start = np.concatenate([self.start, np.full(m, self.start[-1], dtype=np.int64)])
        self.wall_start = np.concatenate([self.wall_start, np.full(m, self.wall_start[-1], dtype=np.int64)])
        self.n += m
        self.force_buffer = None
        self.scratch = None
        self._rebuild()
        return uids

    def remove_particles(self, which) -> int:
        """Remove particles between advances (an outflow, a deletion region): ``which`` is a
        boolean mask in the caller's order. The others keep their state and contact history
        and close up in the caller's order. Returns the number removed."""
        which = np.asarray(which, dtype=bool).reshape(-1)
        if which.size != self.n:
            raise InputError(f"remove_particles: mask of {which.size}: allowed one entry per particle ({self.n})")
        if not which.any():
            return 0
        self._ensure_identities()
        n = self.n
        keep = ~which[self._ids]  # per internal slot
        new_slot = np.cumsum(keep) - 1
        new_caller = np.cumsum(~which) - 1
        # the pair list, compacted: pairs whose two particles both stay, renumbered
        count = int(self.start[-1])
        owner = np.repeat(np.arange(n), np.diff(self.start))
        partner = self.partner[:count]
        kept_pair = keep[owner] & keep[partner]
        n_new = int(keep.sum())
        owners = new_slot[owner[kept_pair]]
        start = np.zeros(n_new + 1, dtype=np.int64)
        np.cumsum(np.bincount(owners, minlength=n_new), out=start[1:])
        capacity = max(16, self.partner.size)
        self.partner = np.zeros(capacity, dtype=np.int64)
        self.partner[: owners.size] = new_slot[partner[kept_pair]]
        shift = np.zeros((capacity, 3), dtype=np.int8)
        shift[: owners.size] = self.shift[:count][kept_pair]
        self.shift = shift
        hist = np.zeros((capacity, self.history_width))
        hist[: owners.size] = self.hist[:count][kept_pair]
        self.hist = hist
        in_contact = np.zeros(capacity, dtype=np.uint8)
        in_contact[: owners.size] = self.in_contact[:count][kept_pair]
        self.in_contact = in_contact
        self.start = start
        # the wall list, compacted: the rows of the particles that stay
        wall_owner = np.repeat(np.arange(n), np.diff(self.wall_start))
        kept_wall = keep[wall_owner]
        self.wall_partner = self.wall_partner[kept_wall]
        self.wall_hist = self.wall_hist[kept_wall]
        self.wall_in_contact = self.wall_in_contact[kept_wall]
        self.wall_start = np.zeros(n_new + 1, dtype=np.int64)
        np.cumsum(np.bincount(new_slot[wall_owner[kept_wall]], minlength=n_new), out=self.wall_start[1:])
        for name in self._PARTICLE_ARRAYS:
            setattr(self, name, getattr(self, name)[keep])
        self._ids = new_caller[self._ids]
        self._uid = self._uid[keep]
        self.n = n_new
        self.force_buffer = None
        self.scratch = None
        self._rebuild()
        return int(which.sum())

    def __setstate__(self, state: dict) -> None:
        """Unpickle, reading a scene saved before the per-particle wall lists: its history
        (slot ``i * n_walls + w``) is that of a list holding every wall for every particle,
        which the next rebuild prunes; one saved with the one shared chunk counter: it gets
        the per-worker counters; and one saved before the law's last slots (the plastic
        limit): they take their off value, 0."""
        self.__dict__.update(state)
        if "wall_start" not in state:
            self.wall_start, self.wall_partner = dense_wall_list(self.n, len(self.walls))
        counter = state.get("chunk_counter")
        if counter is not None and counter.size < chunk_counter_size(self.chunk_bounds.size - 1):
            # saved with the one shared chunk counter: the counters are reset every step
            self.chunk_counter = np.zeros(chunk_counter_size(self.chunk_bounds.size - 1), dtype=np.int64)
        if self.params.shape[1] < N_SLOTS:  # saved before a law slot was added: its default, 0
            self.params = np.hstack([self.params, np.zeros((self.params.shape[0], N_SLOTS - self.params.shape[1]))])

    def contact_pairs(self) -> pd.DataFrame:
        """The particle pairs in contact now (caller's order): ``i``, ``j``, ``overlap_m`` and
        ``adhesive`` (the pair's law has k_adh > 0; see ``clusters``)."""
        count = int(self.start[-1])
        owner = np.repeat(np.arange(self.n), np.diff(self.start))
        touching = self.in_contact[:count].astype(bool)
        a = owner[touching]
        b = self.partner[:count][touching]
        d = self._pair_gaps(a, b, np.flatnonzero(touching))
        overlap = self.radius[a] + self.radius[b] - np.linalg.norm(d, axis=1)
        rows = np.maximum(self.row_of[a], self.row_of[b])
        k_adh = np.array([lw.k_adh for lw in self.laws])
        adhesive = (k_adh[rows] > 0.0) & (self.law.normal == "mepa")
        return pd.DataFrame({"i": self._ids[a], "j": self._ids[b], "overlap_m": overlap, "adhesive": adhesive})

    def contact_count(self) -> int:
        """Particle-particle pairs in contact plus particle-wall contacts."""
        return int(self.in_contact[: self.n_pairs].sum()) + int(self.wall_in_contact.sum())

    # ------------------------------------------------------------------ neighbour list
    def _chunk_bounds(self) -> np.ndarray:
        """Particle ranges of the chunks, balanced on particles plus pairs.

        One chunk on one thread; ``CHUNKS_PER_THREAD`` per thread otherwise, each thread
        taking its own run first and then the others' leftovers (``step.take_chunk``), so
        that a thread slowed down takes fewer."""
        n = self.n
        chunks = self._chunk_count()
        cost = np.arange(n + 1, dtype=float) + 2.0 * self.start
        targets = np.linspace(0.0, cost[-1], chunks + 1)
        bounds = np.searchsorted(cost, targets).astype(np.int64)
        bounds[0] = 0
        bounds[-1] = n
        return np.maximum.accumulate(bounds)

    def _chunk_count(self) -> int:
        return 1 if self.threads <= 1 else CHUNKS_PER_THREAD * self.threads

    def _chunk_windows(self) -> np.ndarray:
        """Each chunk's window of the force buffer: (one past the last particle its pairs
        reach, the row of particle 0: the window's first row minus the chunk's first
        particle). A pair is visited from its lower-numbered
        particle and the list is in cell order, so a chunk's pairs reach only a little
        past its own particles: the buffer is about N rows, not one N-row buffer per
        chunk, and the per-particle pass sums only the windows that hold its particle.
        Windows are two rows (96 B) apart, so no two chunks write one cache line."""
        bounds = self.chunk_bounds
        chunks = bounds.size - 1
        window = np.zeros((chunks, 2), dtype=np.int64)
        offset = 0
        for c in range(chunks):
            lo, hi = int(bounds[c]), int(bounds[c + 1])
            first, last = int(self.start[lo]), int(self.start[hi])
            reach = max(hi, int(self.partner[first:last].max()) + 1) if last > first else hi
            window[c] = (reach, offset - lo)
            offset += reach - lo + 2
        return window

    def _wrap_sector(self) -> None:
        """Turn the particles that left the sector by a multiple of Θ back into it, with their
        velocity, spin and the contact history they hold (the pairs they come first in, their
        wall contacts; ``neighbours.transfer_history`` turns a pair's history when its order
        swaps). Kinematic particles turn their body coordinates too: their wall turns about
        the same axis. Then the distance of each free particle from the axis is checked."""
        theta = np.arctan2(self.pos[:, 1], self.pos[:, 0])
        turns = np.floor(theta / self.sector_angle).astype(np.int64)
        moved = np.flatnonzero(turns != 0)
        if moved.size:
            for name in ("pos", "vel", "omega", "body_ref"):
                _turn_xy(getattr(self, name), moved, -turns[moved] * self.sector_angle)
            n_vector = 3 * (self._tangential is not None) + 3 * (self._rolling is not None)
            for start, hist in ((self.start, self.hist), (self.wall_start, self.wall_hist)):
                count = int(start[self.n])
                owner_turns = np.repeat(turns, np.diff(start[: self.n + 1]))
                slots = np.flatnonzero(owner_turns[:count] != 0)
                for v in range(0, n_vector, 3):
                    _turn_xy(hist, slots, -owner_turns[slots] * self.sector_angle, x=v)
        free = self.kin_group < 0
        if free.any():
            r_max = float(self.radius.max())
            closest = float(np.hypot(self.pos[free, 0], self.pos[free, 1]).min())
            needed = (2.0 * r_max + self.skin) / math.sin(0.5 * self.sector_angle)
            if closest < needed:
                message = (f"sector: a particle {closest:.4g} m from the axis: allowed >= {needed:.4g} m "
                           f"(cut-off / sin(sector/2), so that two images of one particle never "
                           f"meet a third); keep the particles off the axis (an inner wall) or "
                           f"widen the sector")
                raise (InputError if self.step_count == 0 else SimulationError)(message)

    def _pair_gaps(self, owner: np.ndarray, other: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """``x_owner - x_other`` of list slots ``slots`` with their periodic image or turn."""
        image = self.pos[other]  # a copy (fancy indexing)
        if getattr(self, "_sector", None) is not None:
            _turn_xy(image, slice(None), self.shift[slots, 0] * self.sector_angle)
        gap = self.pos[owner] - image
        if self._periodic is not None:
            gap -= self.shift[slots] * self.periodic_length
        return gap

    def _rebuild(self) -> None:
        """Wrap periodic positions, sort by cell, rebuild the list, carry the history over."""
        n = self.n
        lengths = self.periodic_length
        free = self.kin_group < 0
        for d in range(3):
            if lengths[d] > 0.0:
                wrapped = np.floor(self.pos[:, d] / lengths[d]) * lengths[d]
                self.pos[free, d] -= wrapped[free]
        if getattr(self, "_sector", None) is not None:
            self._wrap_sector()
        r_max = float(self.radius.max()) if n else 1.0
        cell_min = 2.0 * r_max + self.skin
        lo, inv_h, n_cells = nb.cell_grid(self.pos, cell_min, lengths)
        cells = nb.cell_index(self.pos, lo, inv_h, n_cells)
        order, cell_start = nb.sort_by_cell(cells, int(np.prod(n_cells)))
        new_of_old = np.empty(n, dtype=np.int64)
        new_of_old[order] = np.arange(n)
        # permute particle arrays into cell order
        for name in self._PARTICLE_ARRAYS:
            setattr(self, name, getattr(self, name)[order])
        if hasattr(self, "_uid"):
            self._uid = self._uid[order]
        nw = len(self.walls)
        # the walls each particle is tested against, their history carried by (particle, wall)
        sparse = np.flatnonzero(self.wall_kind == TRIANGLE)
        always = always_listed(self.wall_kind, self.wall_vel, self.wall_servo, self._periodic is not None)
        sparse = np.setdiff1d(sparse, always).astype(np.int64)
        cell_start_t, cell_tri = wl.bin_triangles(sparse, self.wall_origin, self.wall_edges, r_max + self.skin,
                                                  lo, inv_h, n_cells)
        wall_start, wall_partner = wl.build_wall_list(self.pos, self.radius, self.kin_group, cells[order], always,
                                                      self.skin, cell_start_t, cell_tri, self.wall_origin,
                                                      self.wall_edges)
        self.wall_hist, self.wall_in_contact = carry_wall_history(
            self.wall_start, self.wall_partner, self.wall_hist, self.wall_in_contact, new_of_old,
            wall_start, wall_partner, max(nw, 1))
        self.wall_start = wall_start
        self.wall_partner = wall_partner
        # the new list is built into fresh arrays: the old ones, in the old order (mapped
        # through new_of_old inside), are what the history is carried from
        partner = np.empty_like(self.partner)
        shift = np.empty_like(self.shift)
        while True:
            start = np.zeros(n + 1, dtype=np.int64)
            count = nb.build_pairs(self.pos, self.radius, self.kin_group, self.skin, lengths, lo,
                                   inv_h, n_cells, cell_start, start, partner, shift,
                                   self.sector_angle)
            if count >= 0:
                break
            capacity = int(-count * 1.5) + 16
            partner = np.zeros(capacity, dtype=np.int64)
            shift = np.zeros((capacity, 3), dtype=np.int8)
        hist = np.zeros((partner.shape[0], self.history_width))
        in_contact = np.zeros(partner.shape[0], dtype=np.uint8)
        n_vector = 3 * (self._tangential is not None) + 3 * (self._rolling is not None)
        nb.transfer_history(self.start, self.partner, self.hist, self.in_contact, new_of_old, start,
                            partner, hist, in_contact, n_vector, shift, self.sector_angle)
        self.partner = partner
        self.shift = shift
        self.start = start
        self.hist = hist
        self.in_contact = in_contact
        self.n_pairs = int(count)
        self.pos_ref = self.pos.copy()
        self.chunk_bounds = self._chunk_bounds()
        self.chunk_window = self._chunk_windows()
        chunks = self.chunk_bounds.size - 1
        rows = int(self.chunk_window[-1, WINDOW_ROW0] + self.chunk_window[-1, WINDOW_REACH])
        # the buffer is all zeros between steps (the per-particle pass clears what it sums)
        buffer = getattr(self, "force_buffer", None)
        if buffer is None or buffer.ndim != 2 or buffer.shape[0] < rows:
            self.force_buffer = np.zeros((rows + rows // 8 + 16, 6))
        if getattr(self, "chunk_stats", None) is None or self.chunk_stats.shape[0] != chunks \
                or self.wall_acc.shape[:2] != (chunks, nw):
            self.chunk_stats = np.zeros((chunks, N_CHUNK_STATS))
            self.wall_acc = np.zeros((chunks, nw, 4))
        # each worker's two chunk counters and each chunk's "pairs done" flag, a cache line apart
        self.chunk_counter = np.zeros(chunk_counter_size(chunks), dtype=np.int64)
        most = int(np.diff(self.start).max()) if n else 0
        if getattr(self, "scratch", None) is None or self.scratch.shape[:2] != (chunks, most + 128):
            # per thread: one particle's partners; padded so threads never share a cache page
            self.scratch = np.zeros((chunks, most + 128, 4))
            self.scratch_index = np.zeros((chunks, most + 512), dtype=np.int64)
        self.rebuilds += 1

    # ------------------------------------------------------------------ time loop
    def advance(self, n_steps: int, sample_every: int | None = None) -> pd.DataFrame:
        """Run ``n_steps`` steps; return one row per ``sample_every`` steps.

        Columns: ``step``, ``time_s``, ``kinetic_energy_j``, ``max_overlap_ratio`` (largest
        overlap over the interval / smaller radius), ``contacts``, ``max_speed_m_s``, and per
        wall ``{name}_fx_n``, ``_fy_n``, ``_fz_n`` (force of the particles on the wall,
        averaged over the interval), ``{name}_torque_nm`` (about the wall's axis, averaged),
        ``{name}_x_m``, ``_y_m``, ``_z_m`` (origin) and ``{name}_angle_rad``.
        """
        n_steps = int(n_steps)
        if n_steps < 0:
            raise InputError(f"n_steps = {n_steps}: allowed >= 0")
        if sample_every is None:
            sample_every = max(1, n_steps)
        sample_every = int(sample_every)
        if sample_every < 1:
            raise InputError(f"sample_every = {sample_every}: allowed >= 1")
        n_samples = n_steps // sample_every
        nw = len(self.walls)
        sample_wall = np.zeros((n_samples, nw, N_WALL_COLUMNS))
        sample_scalar = np.zeros((n_samples, N_SCALAR_COLUMNS))
        interval_acc = np.zeros((nw + 1, 4))
        first_step = self.step_count
        if not hasattr(self, "energy"):  # a scene pickled before the ledger existed
            self._ledger = None
            self.energy = np.zeros(N_LEDGER)
            self.chunk_stats = np.zeros((self.chunk_bounds.size - 1, N_CHUNK_STATS))
        if not hasattr(self, "sector_cs"):  # a scene pickled before sectors
            self.sector_angle = 0.0
            self.sector_cs = np.array([1.0, 0.0])
            self._sector = None
        if not hasattr(self, "wall_edges"):  # a scene pickled before triangles and conveyors
            self._triangles = self._surfaces = None
            self.wall_edges = np.zeros((nw, 2, 3))
            self.wall_surface = np.zeros((nw, 3))
            self.wall_group = np.zeros(nw, dtype=np.int64)
        previous_threads = numba.get_num_threads()
        # a scene saved on a machine (or with NUMBA_NUM_THREADS) allowing more threads runs
        # on what this process has; only round-off differs
        self.threads = min(self.threads, numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(self.threads)
        kernel = advance_kernel if self.threads > 1 else advance_kernel_one_thread
        try:
            done = 0
            while done < n_steps:
                if getattr(self, "chunk_window", None) is None or self.chunk_bounds.size - 1 != self._chunk_count():
                    self._rebuild()  # a scene saved before the chunk windows, or its thread count changed
                steps, status, value = kernel(
                    self.pos, self.vel, self.omega, self.force, self.torque, self.radius,
                    self.inv_mass, self.inv_inertia, self.inv_rolling, self.row_of,
                    self.kin_group, self.body_ref, self.pos_ref,
                    self.start, self.partner, self.shift, self.hist, self.in_contact,
                    self.wall_hist, self.wall_in_contact, self.wall_start, self.wall_partner,
                    self.wall_kind, self.wall_origin, self.wall_normal, self.wall_radius,
                    self.wall_vel, self.wall_axis, self.wall_omega, self.wall_angle,
                    self.wall_row, self.wall_servo, self.wall_measured,
                    self.wall_edges, self.wall_surface, self.wall_group,
                    self.params, self.gravity, self.dt,
                    self.periodic_length, self.sector_cs, (0.5 * self.skin) ** 2, self.max_overlap_ratio,
                    self.speed_limit**2,
                    self.chunk_bounds, self.chunk_window, self.chunk_counter,
                    min(getattr(self, "workers", None) or self.threads, self.chunk_bounds.size - 1),
                    self.force_buffer,
                    self.chunk_stats, self.wall_acc,
                    self.scratch, self.scratch_index,
                    n_steps - done, sample_every, done, sample_wall, sample_scalar,
                    interval_acc, self._kick_first, self.energy,
                    self._hertz, self._mepa, self._adhesive, self._tangential, self._rolling,
                    self._cylinders, self._periodic, self._sector, self._ledger, self._triangles,
                    self._surfaces)
                done += steps
                self.step_count += steps
                self._kick_first = 1.0
                if status == REBUILD:
                    self._rebuild()
                elif status == GUARD_OVERLAP:
                    raise SimulationError(self._overlap_message(value))
                elif status == GUARD_SPEED:
                    raise SimulationError(self._speed_message(value))
                elif status != DONE:  # pragma: no cover - kernel contract
                    raise SimulationError(f"engine returned unknown status {status}")
        finally:
            numba.set_num_threads(previous_threads)
        self._check_time_step(sample_scalar)
        return self._samples_frame(first_step, sample_every, sample_wall, sample_scalar)

    def _samples_frame(self, first_step, sample_every, sample_wall, sample_scalar) -> pd.DataFrame:
        steps = first_step + sample_every * np.arange(1, sample_scalar.shape[0] + 1)
        data = {
            "step": steps,
            "time_s": steps * self.dt,
            "kinetic_energy_j": sample_scalar[:, 0],
            "max_overlap_ratio": sample_scalar[:, 1],
            "contacts": sample_scalar[:, 2].astype(np.int64),
            "max_speed_m_s": sample_scalar[:, 3],
        }
        if self._ledger is not None:
            for q, col in enumerate(LEDGER_COLUMNS):
                data[col] = sample_scalar[:, 4 + q]
        for w, wall in enumerate(self.walls):
            for q, col in enumerate(_WALL_COLUMNS):
                data[f"{wall.name}_{col}"] = sample_wall[:, w, q]
        return pd.DataFrame(data)

    # ------------------------------------------------------------------ guards
    def deepest_contact(self) -> dict | None:
        """The deepest contact now, as the overlap guard measures it (overlap over the
        smaller radius), found again in numpy from the neighbour and wall lists: ``ratio``,
        ``particle`` (index), ``position_m``, and ``against``: ``'particle j'`` (with the
        group's wall name when j moves with a wall) or ``"wall 'name'"``. None without
        contacts. Used to say where a run stopped; too slow for every step."""
        n = self.n
        if n == 0:
            return None
        pos, radius = self.pos[:n], self.radius[:n]
        best = None
        count = int(self.start[n])
        if count:
            owner = np.repeat(np.arange(n), np.diff(self.start[: n + 1]))
            other = self.partner[:count]
            gap = self._pair_gaps(owner, other, np.arange(count))
            depth = radius[owner] + radius[other] - np.linalg.norm(gap, axis=1)
            ratio = depth / np.minimum(radius[owner], radius[other])
            free = (self.kin_group[owner] < 0) | (self.kin_group[other] < 0)  # glued bar spheres overlap by design
            ratio = np.where(free, ratio, -np.inf)
            k = int(np.argmax(ratio))
            if ratio[k] > 0.0:
                i, j = int(owner[k]), int(other[k])
                if self.kin_group[i] >= 0:
                    i, j = j, i  # name the free particle first
                best = (float(ratio[k]), i, self._particle_name(j))
        for w, wall in enumerate(self.walls):
            depth = self._wall_overlaps(w, pos, radius)
            ratio = np.where(self.kin_group < 0, depth / radius, -np.inf)
            i = int(np.argmax(ratio))
            if ratio[i] > 0.0 and (best is None or ratio[i] > best[0]):
                best = (float(ratio[i]), i, f"wall {wall.name!r}")
        if best is None:
            return None
        ratio, i, against = best
        return {"ratio": ratio, "particle": int(self._ids[i]), "position_m": pos[i].copy(),
                "radius_m": float(radius[i]), "against": against}

    def _particle_name(self, j: int) -> str:
        """A particle by the caller's index (``positions`` order), with the wall it moves with."""
        g = int(self.kin_group[j])
        return f"particle {int(self._ids[j])}" + (f" (moving with wall {self.walls[g].name!r})" if g >= 0 else "")

    def _wall_overlaps(self, w: int, pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Overlap of every particle with wall ``w`` (negative: apart)."""
        kind, origin, normal = self.wall_kind[w], self.wall_origin[w], self.wall_normal[w]
        rel = pos - origin
        if kind == PLANE:
            return radius - rel @ normal
        if kind == TRIANGLE:
            a = origin
            return radius - triangle_distances(pos, a, a + self.wall_edges[w, 0], a + self.wall_edges[w, 1])
        axial = rel - np.outer(rel @ normal, normal)
        rr = np.linalg.norm(axial, axis=1)
        if kind == CYLINDER_INSIDE:
            return rr + radius - self.wall_radius[w]
        return self.wall_radius[w] + radius - rr

    def _overlap_message(self, ratio: float) -> str:
        where = ""
        deepest = self.deepest_contact()
        if deepest is not None:
            x, y, z = 1e3 * deepest["position_m"]
            where = (f"; deepest now: particle {deepest['particle']} (r {1e3 * deepest['radius_m']:.3g} mm "
                     f"at x {x:.1f}, y {y:.1f}, z {z:.1f} mm) against {deepest['against']}, "
                     f"{100 * deepest['ratio']:.1f} %")
        return (f"overlap of {100 * ratio:.1f} % of a particle radius at t = {self.time:.6g} s "
                f"(guard: {100 * self.max_overlap_ratio:.0f} %{where}): the contacts are too soft for "
                f"the load, or particles were placed overlapping. Fix: raise the stiffness "
                f"(less stiffness scaling), lower the load or the wall speed, or insert the "
                f"particles without overlap.")

    def _speed_message(self, speed: float) -> str:
        what = "NaN/inf in the particle state" if not math.isfinite(speed) else \
            f"a particle speed of {speed:.3g} m/s (guard: {self.speed_limit:.3g} m/s)"
        return (f"{what} at t = {self.time:.6g} s: the integration blew up. Fix: use a "
                f"smaller time step (dt = {self.dt:.3e} s, stable limit "
                f"{self.time_step.dt_limit:.3e} s at the estimated load) or pass the real "
                f"load (max_stress, impact_speed) so the limit is computed for it.")

    def _check_time_step(self, sample_scalar: np.ndarray) -> None:
        """Stop when contacts went deeper than the time step was computed for."""
        if sample_scalar.shape[0] == 0 or self.n == 0:
            return
        ratio = float(sample_scalar[:, 1].max())
        if ratio <= 0.0:
            return
        free = self.kin_group < 0
        if not free.any():
            return
        reached = estimate_time_step(self.laws, self.radius[free], self.mass[free],
                                     overlap_ratio=ratio)
        if self.dt > reached.dt_limit:
            raise SimulationError(
                f"contacts reached an overlap of {100 * ratio:.2f} % of the radius, where the "
                f"stable time step is {reached.dt_limit:.3e} s < dt = {self.dt:.3e} s: the "
                f"load is higher than the time step was computed for (max_stress = "
                f"{self.max_stress:.4g} Pa, impact_speed = {self.impact_speed:.3g} m/s). Fix: "
                f"pass the real max_stress/impact_speed, or dt <= {reached.dt_limit:.3e} s.")

    def __repr__(self) -> str:
        phys = ", ".join(k for k, v in self.physics.items() if v is True)
        return (f"Scene({self.n} particles, {len(self.walls)} walls, {self.law.normal} "
                f"[{phys}], dt={self.dt:.3e} s)")


def set_threading_layer() -> str:
    """Use OpenMP for the force loops unless the user chose a layer (DESIGN: 1.9× on 2
    threads with OpenMP, 1.2× with TBB on these machines)."""
    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = "omp"
    return numba.config.THREADING_LAYER
