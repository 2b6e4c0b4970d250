"""Walls: infinite planes, coaxial cylinders and triangles (plates, meshes), fixed, moving,
rotating or servo-controlled, and conveyor surfaces.

A wall is a rigid body with an origin ``o`` and an axis ``a`` through it. It translates
with ``velocity`` (or, under a servo, along its normal at the servo's speed) and rotates
about ``a`` at ``omega`` (rad/s); its surface velocity at a contact point ``p`` is
``velocity + omega a × (p - o)``. Particle-wall contacts use the scene's contact laws with
the wall as a body of infinite radius and mass (``R* = r_i``, ``m* = m_i``); each wall has
its own law parameters (friction, for instance). Kinematic particles attached to a wall
(bars, glued roughness) move rigidly with it, and their contact forces count as the wall's.

A wall may also carry a ``surface_velocity``: its surface moves (a conveyor belt) while its
geometry stays where it is. The contact sees ``velocity + surface_velocity + omega a × (p - o)``.

Triangles (:func:`triangle`, :func:`plate`, :func:`mesh`) are two-sided: the contact is with
the triangle's closest point to the sphere's centre, on its face, an edge or a vertex (the
Voronoi regions of Ericson, *Real-Time Collision Detection*, 2005, §5.1.5). Triangles of one
``group`` (a plate, a mesh) share edges and vertices, so a sphere on a face or across a shared
edge must not count one contact per triangle. Rule (choice left open by the seed; the
"face first" rule of mesh contact in LIGGGHTS and EDEM, simplified): within a group, face
contacts always count; an edge or vertex contact counts only when the sphere has no face
contact in that group, and once per point (the same edge seen from its two triangles). The
rule is exact for a flat plate made of triangles and for convex folds; at a concave fold the
two faces both count, as two planes would. A contact that passes from one triangle of a
group to the next (across a seam: one contact of the group ends and one begins in the same
step) keeps its history, so a sliding or stuck particle keeps its tangential spring and its
MEPA loading history, as on one plane; it starts afresh only where that pairing is not
unique (several contacts of a group ending or beginning at once). Triangles translate
(``velocity``, a servo) but do not rotate.

A particle is tested only against the walls of its list (``engine.wall_list``): every plane
and cylinder, and the triangles within its radius plus the skin, so a CAD mesh
(:func:`stl_mesh`) of thousands of facets costs only where particles are near it.

Measured per wall, every step: the force the particles exert on it, the torque about its
axis (through its origin), its origin and rotation angle.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shearlab.engine.laws import ContactLaw
from shearlab.engine.step import CYLINDER_INSIDE, CYLINDER_OUTSIDE, MAX_TRIANGLE_GROUPS, PLANE, TRIANGLE
from shearlab.errors import InputError


@dataclass(frozen=True)
class Servo:
    """Hold a compressive normal force on a wall by moving it along its normal.

    A PI controller: speed ``v = gain (e + ∫e dt / integral_time)`` towards the particles,
    ``e = target_force - load``, clipped at ``max_speed`` (the integral is held while the
    speed is clipped); ``load`` is the force the particles push the wall with, along
    ``-normal``, low-pass filtered over ``filter_time`` (the force on a wall is a rain of
    single contacts). ``integral_time = 0`` is a proportional servo, whose steady error is
    ``v_wall / gain`` while the bed dilates or compacts; the integral removes it. The servo
    acts on the previous step's force. Stability needs roughly ``gain * k_bed * dt < 1``
    with ``k_bed`` the stiffness of the bed under the wall.
    """

    target_force: float  # N, compressive
    gain: float  # (m/s)/N
    max_speed: float  # m/s
    integral_time: float = 0.0  # s
    filter_time: float = 0.0  # s: the force it acts on is low-pass filtered with this time

    def row(self) -> tuple:
        """The servo's row in the engine's wall table (see ``step.SERVO_*``)."""
        return (1.0, self.target_force, self.gain, self.max_speed, self.integral_time, 0.0,
                self.filter_time, self.target_force)

    def __post_init__(self) -> None:
        for name in ("target_force", "gain", "max_speed", "integral_time", "filter_time"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise InputError(f"servo: {name} = {value!r}: allowed a finite number >= 0")


def _unit(vector, what: str) -> np.ndarray:
    v = np.asarray(vector, dtype=float).reshape(3)
    norm = float(np.linalg.norm(v))
    if not np.isfinite(norm) or norm == 0.0:
        raise InputError(f"{what} = {vector!r}: allowed a non-zero finite 3-vector")
    return v / norm


@dataclass
class Wall:
    """One wall of a scene. Build it with :func:`plane` or :func:`cylinder`."""

    kind: int
    origin: np.ndarray
    normal: np.ndarray  # plane normal (towards the particles) or cylinder axis
    radius: float
    axis: np.ndarray  # rotation axis, through the origin
    velocity: np.ndarray
    omega: float
    law: ContactLaw | None
    servo: Servo | None
    name: str
    # triangles: the edge vectors b - a and c - a (the origin is the vertex a)
    edges: np.ndarray | None = None
    surface_velocity: np.ndarray | None = None
    group: int = 0  # triangles of one plate or mesh (see the module docstring)


def _vector(value, what: str) -> np.ndarray:
    v = np.asarray(value, dtype=float).reshape(3).copy()
    if not np.all(np.isfinite(v)):
        raise InputError(f"{what} = {value!r}: allowed a finite 3-vector")
    return v


def _surface(value, normal: np.ndarray, what: str) -> np.ndarray | None:
    if value is None:
        return None
    v = _vector(value, what)
    if abs(float(v @ normal)) > 1e-9 * max(1.0, float(np.linalg.norm(v))):
        raise InputError(f"{what} = {value!r}: allowed a velocity in the surface's plane "
                         f"(normal {normal.round(6).tolist()})")
    return v


def plane(point, normal, *, law: ContactLaw | None = None, velocity=(0.0, 0.0, 0.0),
          omega: float = 0.0, axis=None, servo: Servo | None = None, name: str = "plane",
          surface_velocity=None) -> Wall:
    """An infinite plane through ``point``; ``normal`` points towards the particles.

    ``omega`` rotates it about ``axis`` (default: its normal) through ``point`` — e.g. the
    rotating base of a ring shear cell. ``law`` (default: the scene's particle law) sets the
    wall's contact parameters. ``servo`` moves it along its normal to hold a force.
    ``surface_velocity`` (in the plane) makes it a conveyor: the surface moves, the plane stays.
    """
    n = _unit(normal, f"{name}: normal")
    a = n if axis is None else _unit(axis, f"{name}: axis")
    return Wall(PLANE, np.asarray(point, dtype=float).reshape(3).copy(), n, 0.0, a,
                np.asarray(velocity, dtype=float).reshape(3).copy(), float(omega), law, servo,
                name, surface_velocity=_surface(surface_velocity, n, f"{name}: surface_velocity"))


def triangle(a, b, c, *, law: ContactLaw | None = None, velocity=(0.0, 0.0, 0.0),
             surface_velocity=None, servo: Servo | None = None, group: int = 0,
             name: str = "triangle") -> Wall:
    """A triangle with vertices ``a``, ``b``, ``c`` (m); particles may touch either side.

    ``group`` joins the triangles of one plate or mesh for the contact rule of the module
    docstring (0 … 62). ``velocity`` translates it; ``surface_velocity`` (in its plane) makes
    it a conveyor; ``servo`` moves it along its normal ``(b - a) × (c - a)``.
    """
    a = _vector(a, f"{name}: vertex a")
    e1 = _vector(b, f"{name}: vertex b") - a
    e2 = _vector(c, f"{name}: vertex c") - a
    cross = np.cross(e1, e2)
    area2 = float(np.linalg.norm(cross))
    scale = max(float(np.linalg.norm(e1)), float(np.linalg.norm(e2)))
    if not (area2 > 1e-12 * scale * scale) or scale == 0.0:
        raise InputError(f"{name}: vertices {a.tolist()}, {(a + e1).tolist()}, {(a + e2).tolist()}: "
                         f"allowed three points not on one line")
    if not (isinstance(group, (int, np.integer)) and 0 <= group < MAX_TRIANGLE_GROUPS):
        raise InputError(f"{name}: group = {group!r}: allowed an integer 0 … {MAX_TRIANGLE_GROUPS - 1}")
    n = cross / area2
    return Wall(TRIANGLE, a, n, 0.0, n, _vector(velocity, f"{name}: velocity"), 0.0, law, servo, name,
                edges=np.array([e1, e2]), surface_velocity=_surface(surface_velocity, n,
                                                                     f"{name}: surface_velocity"),
                group=int(group))


def plate(corner, edge_u, edge_v, *, name: str = "plate", group: int = 0, **options) -> list[Wall]:
    """A rectangle (or parallelogram) ``corner + s edge_u + t edge_v``, 0 ≤ s, t ≤ 1, as two
    triangles of one group named ``{name}.0`` and ``{name}.1``; ``options`` as for
    :func:`triangle` (law, velocity, surface_velocity, servo)."""
    p0 = _vector(corner, f"{name}: corner")
    u = _vector(edge_u, f"{name}: edge_u")
    v = _vector(edge_v, f"{name}: edge_v")
    return [triangle(p0, p0 + u, p0 + u + v, name=f"{name}.0", group=group, **options),
            triangle(p0, p0 + u + v, p0 + v, name=f"{name}.1", group=group, **options)]


def mesh(vertices, faces, *, name: str = "mesh", group: int = 0, **options) -> list[Wall]:
    """Triangles ``vertices[faces[k]]`` (m; ``faces`` an (M, 3) index array, e.g. from an STL
    file) of one group, named ``{name}.{k}``; ``options`` as for :func:`triangle`."""
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"{name}: vertices {vertices.shape}, faces {faces.shape}: allowed (N, 3) and (M, 3)")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InputError(f"{name}: face indices {faces.min()} … {faces.max()}: allowed 0 … {len(vertices) - 1}")
    return [triangle(*vertices[f], name=f"{name}.{k}", group=group, **options) for k, f in enumerate(faces)]


def read_stl(path, *, scale: float = 1.0, offset=(0.0, 0.0, 0.0), what: str | None = None) -> np.ndarray:
    """The triangles of an STL file (ASCII or binary, read with numpy-stl) as an (M, 3, 3)
    array of vertices in metres: ``scale * v + offset`` (``scale`` 1e-3 for a file in mm).

    Facets of zero area (slivers CAD exports leave) are dropped: they have no face to touch,
    and their edges belong to the facets beside them. A missing, unreadable or empty file is
    one :class:`InputError` naming it (``what``: how the message names the file's field).
    """
    from stl import mesh as stl_mesh

    what = what or str(path)
    if not Path(path).is_file():
        raise InputError(f"{what} = {str(path)!r}: allowed an existing STL file (no such file)")
    try:
        vectors = np.asarray(stl_mesh.Mesh.from_file(str(path)).vectors, dtype=float)
    except Exception as error:  # noqa: BLE001 - numpy-stl raises several kinds; one message
        raise InputError(f"{what} = {str(path)!r}: allowed an ASCII or binary STL file "
                         f"({type(error).__name__}: {error})") from None
    vectors = scale * vectors.reshape(-1, 3, 3) + np.asarray(offset, dtype=float).reshape(1, 1, 3)
    if vectors.size and not np.all(np.isfinite(vectors)):
        raise InputError(f"{what} = {str(path)!r}: allowed finite vertex coordinates (NaN or inf in the file)")
    edge_b = vectors[:, 1] - vectors[:, 0]
    edge_c = vectors[:, 2] - vectors[:, 0]
    area = np.linalg.norm(np.cross(edge_b, edge_c), axis=1)
    longest = np.maximum((edge_b**2).sum(1), (edge_c**2).sum(1))
    vectors = vectors[area > 1e-12 * np.maximum(longest, 1e-300)]
    if not len(vectors):
        raise InputError(f"{what} = {str(path)!r}: allowed an STL file with at least one facet of "
                         f"non-zero area (none in the file)")
    return vectors


def stl_mesh(path, *, scale: float = 1.0, offset=(0.0, 0.0, 0.0), name: str = "mesh", group: int = 0,
             **options) -> list[Wall]:
    """The facets of an STL file (:func:`read_stl`) as a :func:`mesh` of one group."""
    triangles = read_stl(path, scale=scale, offset=offset)
    return mesh(triangles.reshape(-1, 3), np.arange(triangles.shape[0] * 3).reshape(-1, 3), name=name,
                group=group, **options)


def cylinder(origin, axis, radius: float, *, inside: bool = True, law: ContactLaw | None = None,
             omega: float = 0.0, velocity=(0.0, 0.0, 0.0), name: str = "cylinder") -> Wall:
    """An infinite cylinder of ``radius`` about ``axis`` through ``origin``.

    ``inside=True``: the particles are inside it (the outer wall of an annulus);
    ``inside=False``: outside it (the inner wall). ``omega`` rotates it about its axis.
    """
    if not (np.isfinite(radius) and radius > 0.0):
        raise InputError(f"{name}: radius = {radius!r}: allowed a finite number > 0")
    a = _unit(axis, f"{name}: axis")
    kind = CYLINDER_INSIDE if inside else CYLINDER_OUTSIDE
    return Wall(kind, np.asarray(origin, dtype=float).reshape(3).copy(), a, float(radius), a,
                np.asarray(velocity, dtype=float).reshape(3).copy(), float(omega), law, None,
                name)
