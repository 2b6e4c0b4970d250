"""Per-particle wall lists: a particle is tested only against the walls near it, and the
result is the same as testing every wall (brute force, a plane, an old dense checkpoint).

The scenes compile the physics of test_triangles.py (linear law with friction and rolling,
triangles, conveyors), so they reuse its compiled kernel."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, mesh, plane, triangle
from shearlab.engine import wall_list as wl
from shearlab.engine.step import TRIANGLE, triangle_distances

R = 1e-3
RHO = 2500.0
LAW = ContactLaw("linear", kn=1e4, restitution=0.3, mu_s=0.4, mu_r=0.1)
WALL = LAW.with_(mu_r=0.0)


def _scene(pos, walls, **kw):
    walls = list(walls) + [plane((0, 0, -1.0), (0, 0, 1), law=WALL, surface_velocity=(1e-9, 0, 0), name="far")]
    kw.setdefault("gravity", (0, 0, -9.81))
    return Scene([R] * len(pos), pos, density=RHO, law=LAW, walls=walls, impact_speed=1.0, **kw)


def _grid_mesh(n_side: int, size: float, z: float = 0.0, name: str = "floor"):
    """A square ``size`` wide at height z as 2 n_side² triangles of one mesh."""
    x = np.linspace(-size / 2, size / 2, n_side + 1)
    vx, vy = np.meshgrid(x, x, indexing="ij")
    vertices = np.column_stack([vx.ravel(), vy.ravel(), np.full(vx.size, z)])
    faces = []
    for i in range(n_side):
        for j in range(n_side):
            a, b, c, d = i * (n_side + 1) + j, (i + 1) * (n_side + 1) + j, (i + 1) * (n_side + 1) + j + 1, i * (n_side + 1) + j + 1
            faces += [(a, b, c), (a, c, d)]
    return mesh(vertices, np.array(faces), law=WALL, name=name)


def _listed(scene) -> list[set[int]]:
    """Each particle's listed walls, in the caller's order."""
    rows = [set(scene.wall_partner[scene.wall_start[i]:scene.wall_start[i + 1]].tolist()) for i in range(scene.n)]
    return [rows[slot] for slot in np.argsort(scene._ids)]


def test_each_particle_lists_exactly_the_triangles_within_its_radius_and_skin():
    """Against a brute-force distance to every triangle, for a cloud around a random mesh."""
    rng = np.random.default_rng(7)
    vertices = rng.uniform(-0.02, 0.02, (60, 3))
    faces = rng.integers(0, 60, (150, 3))
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    tris = mesh(vertices, faces, law=WALL)
    # particles spread around the mesh, none overlapping (a coarse lattice, jittered)
    g = np.arange(-0.022, 0.0221, 0.0044)
    lattice = np.array(np.meshgrid(g, g, g)).reshape(3, -1).T + rng.uniform(-5e-4, 5e-4, (g.size**3, 3))
    scene = _scene(lattice, tris, skin=2e-3)
    listed = _listed(scene)
    far = len(tris)  # the far plane: always listed
    expected_total = 0
    for w, t in enumerate(tris):
        a, b, c = t.origin, t.origin + t.edges[0], t.origin + t.edges[1]
        near = triangle_distances(lattice, a, b, c) < R + scene.skin
        for i in range(len(lattice)):
            assert (w in listed[i]) == bool(near[i]), (i, w)
        expected_total += int(near.sum())
    assert all(far in row for row in listed)
    assert scene.wall_partner.size == expected_total + len(lattice)
    assert 0 < expected_total < 0.2 * len(tris) * len(lattice)   # sparse: a fraction of n × T


def test_a_fine_mesh_floor_carries_particles_as_a_plane_does():
    """Spheres dropped with a sideways push onto a floor of 3200 triangles end where the same
    spheres on one plane end (face contacts; shared edges counted once), and the history
    slots number a few per particle, not 3200."""
    start = np.array([[0.3 * R, 0.4 * R, 1.2 * R], [4.3 * R, 1.1 * R, 1.5 * R], [-3.1 * R, -5.2 * R, 1.1 * R]])
    vel = np.array([[0.02, 0.0, 0.0], [0.0, -0.015, 0.0], [0.01, 0.01, 0.0]])
    meshed = _scene(start, _grid_mesh(40, 0.04), vel=vel)
    flat = _scene(start, [plane((0, 0, 0), (0, 0, 1), law=WALL, name="floor")], vel=vel)
    for s in (meshed, flat):
        s.advance(40000)
    assert meshed.rebuilds > 3                                # the lists were rebuilt on the way
    assert meshed.wall_partner.size <= 3 * 12                 # a few triangles per particle
    np.testing.assert_allclose(meshed.positions, flat.positions, rtol=0, atol=1e-9 * R)
    np.testing.assert_allclose(meshed.positions[:, 2], R - RHO * 4 / 3 * math.pi * R**3 * 9.81 / 1e4,
                               rtol=1e-6)


def test_a_moving_triangle_reaches_a_particle_that_never_moved():
    """No particle moves, so nothing triggers a rebuild: the triangle must be listed anyway."""
    tri = triangle((0.0, -0.01, -0.01), (0.0, 0.01, -0.01), (0.0, 0.0, 0.01), law=WALL, name="pusher",
                   velocity=(0.0, 0.0, 0.0))
    scene = _scene([[10 * R, 0.0, 0.0]], [tri], gravity=(0, 0, 0))
    assert scene.wall_partner.size == 1                       # at rest, far: only the far plane
    scene.set_wall_motion("pusher", velocity=(0.5, 0.0, 0.0))
    assert TRIANGLE in scene.wall_kind[scene.wall_partner]
    scene.advance(int(0.04 / scene.dt))
    assert scene.velocities[0, 0] > 0.4                     # pushed along at the wall's speed


def test_a_checkpoint_from_before_the_lists_runs_on_unchanged():
    """A scene pickled with the dense particles × walls history (slot i n_walls + w) is read
    into lists holding every wall and continues exactly as the scene it was saved from."""
    rng = np.random.default_rng(3)
    gx, gy = np.meshgrid(np.arange(4) * 2.5 * R - 4 * R, np.arange(3) * 2.5 * R - 2.5 * R)
    pos = np.column_stack([gx.ravel(), gy.ravel(), rng.uniform(1.1, 3.0, 12) * R])
    walls = _grid_mesh(4, 0.012) + [plane((0, 0, 0), (0, 0, 1), law=WALL, name="ground",
                                          surface_velocity=(0.01, 0, 0))]
    scene = _scene(pos, walls)
    scene.advance(20000)
    state = pickle.loads(pickle.dumps(scene)).__dict__
    nw = len(scene.walls)
    dense = np.zeros((scene.n * nw, scene.history_width))
    dense_contact = np.zeros(scene.n * nw, dtype=np.uint8)
    owner = np.repeat(np.arange(scene.n), np.diff(scene.wall_start))
    dense[owner * nw + scene.wall_partner] = scene.wall_hist
    dense_contact[owner * nw + scene.wall_partner] = scene.wall_in_contact
    assert dense_contact.sum() >= 6 and np.abs(dense).max() > 0.0   # contacts with history to carry
    for key in ("wall_start", "wall_partner"):
        del state[key]
    state["wall_hist"], state["wall_in_contact"] = dense, dense_contact
    old = Scene.__new__(Scene)
    old.__setstate__(state)
    assert old.wall_partner.size == scene.n * nw
    for s in (scene, old):
        s.advance(20000)
    np.testing.assert_array_equal(old.positions, scene.positions)
    np.testing.assert_array_equal(old.velocities, scene.velocities)


def test_the_history_follows_particles_through_adding_and_removing():
    """Wall contacts keep their history when particles are added and removed around them."""
    walls = [plane((0, 0, 0), (0, 0, 1), law=WALL, name="ground")]
    pos = np.array([[0, 0, R], [3 * R, 0, R], [6 * R, 0, R]], dtype=float)
    scene = _scene(pos, walls, vel=[[0.01, 0, 0]] * 3)
    scene.advance(3000)
    def spring(s, caller):
        slot = int(np.flatnonzero(s._ids == caller)[0])
        rows = range(s.wall_start[slot], s.wall_start[slot + 1])
        ground = [k for k in rows if s.wall_partner[k] == 0]
        return s.wall_hist[ground[0], :3].copy()
    before = spring(scene, 2)
    assert np.linalg.norm(before) > 0.0
    scene.add_particles([R], [[-20 * R, 0, 3 * R]], density=RHO)
    np.testing.assert_array_equal(spring(scene, 2), before)
    mask = np.zeros(scene.n, dtype=bool)
    mask[0] = True
    scene.remove_particles(mask)
    np.testing.assert_array_equal(spring(scene, 1), before)   # particle 2 is now caller index 1
    assert wl.dense_wall_list(2, 3)[1].tolist() == [0, 1, 2, 0, 1, 2]


def test_a_floor_read_from_an_stl_file_carries_a_sphere_at_the_plane_overlap(tmp_path):
    """A binary STL floor in mm (20 × 20 squares, 800 facets, plus one zero-area sliver that
    is dropped): a sphere rests on it at R - m g / k, as on a plane."""
    from stl import mesh as stl_mesh

    from shearlab.engine import read_stl, stl_mesh as floor_from_stl

    x = np.linspace(-20.0, 20.0, 21)
    facets = []
    for i in range(20):
        for j in range(20):
            a, b, c, d = ((x[i], x[j], 0), (x[i + 1], x[j], 0), (x[i + 1], x[j + 1], 0), (x[i], x[j + 1], 0))
            facets += [(a, b, c), (a, c, d)]
    facets.append(((0, 0, 0), (1, 1, 0), (2, 2, 0)))  # a sliver: three points on a line
    data = np.zeros(len(facets), dtype=stl_mesh.Mesh.dtype)
    data["vectors"] = np.array(facets, dtype=float)
    stl_mesh.Mesh(data).save(str(tmp_path / "floor.stl"))
    assert read_stl(tmp_path / "floor.stl", scale=1e-3).shape == (800, 3, 3)
    floor = floor_from_stl(tmp_path / "floor.stl", scale=1e-3, law=WALL, name="floor")
    scene = _scene([[0.37 * R, 0.21 * R, 1.3 * R]], floor)
    scene.advance(30000)
    weight = RHO * 4 / 3 * math.pi * R**3 * 9.81
    assert scene.positions[0, 2] == pytest.approx(R - weight / 1e4, rel=1e-6)
    assert scene.wall_partner.size <= 8                         # its facets nearby and the far plane
