"""Triangle walls (face, edge and vertex contact; plates and meshes without double contacts)
and conveyor surfaces, against analytic results.

Every scene here compiles the same physics (linear law with friction and rolling, triangles
and conveyors), so the kernel is compiled once for the module."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, mesh, plane, plate, triangle
from shearlab.engine.step import ON_EDGE, ON_FACE, ON_VERTEX, closest_on_triangle, triangle_distances
from shearlab.errors import InputError

R = 1e-3
RHO = 2500.0
MASS = 4 / 3 * math.pi * R**3 * RHO
G = 9.81
KN = 1e4
# rolling on for particle pairs only: every scene compiles the same kernel; the walls'
# own law (WALL) has no rolling resistance unless a test says so
LAW = ContactLaw("linear", kn=KN, restitution=0.3, mu_s=0.4, mu_r=0.1)
WALL = LAW.with_(mu_r=0.0)
BELT = (0.0, 0.0, 0.0)


def _scene(pos, walls, vel=None, gravity=(0, 0, -G), **kw):
    # a conveyor somewhere far away keeps the conveyor term compiled in every scene
    walls = list(walls) + [plane((0, 0, -1.0), (0, 0, 1), law=WALL, surface_velocity=(1e-9, 0, 0),
                                 name="far")]
    return Scene([R] * len(pos), pos, vel=vel, density=RHO, law=LAW, walls=walls, gravity=gravity,
                 impact_speed=1.0, **kw)


def test_closest_point_matches_a_brute_force_search():
    """Ericson's regions against the nearest of 20 301 points spread over the triangle."""
    rng = np.random.default_rng(4)
    b = np.array([1.0, 0.1, 0.0])
    c = np.array([0.3, 0.8, 0.2])
    s, t = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = s + t <= 1.0
    cloud = s[keep, None] * b + t[keep, None] * c
    seen = set()
    for p in rng.uniform(-1.0, 2.0, (300, 3)):
        qx, qy, qz, where = closest_on_triangle(*p, *b, *c)
        seen.add(where)
        brute = np.min(np.linalg.norm(cloud - p, axis=1))
        assert np.linalg.norm(p - [qx, qy, qz]) == pytest.approx(brute, abs=5e-3)
        assert np.linalg.norm(p - [qx, qy, qz]) <= brute + 1e-12
    assert seen == {ON_FACE, ON_EDGE, ON_VERTEX}
    # the vectorised form (hold-up on chute plates) gives the same distances, vertex a anywhere
    points = rng.uniform(-1.0, 2.0, (50, 3))
    a = np.array([0.2, -0.1, 0.3])
    brute = [np.min(np.linalg.norm(cloud + a - q, axis=1)) for q in points]
    assert triangle_distances(points, a, a + b, a + c) == pytest.approx(brute, abs=5e-3)
    # the regions by construction: above the face, beside an edge, beyond a vertex
    assert closest_on_triangle(0.4, 0.3, 1.0, *b, *c)[3] == ON_FACE
    assert closest_on_triangle(0.5, -1.0, 0.0, *b, *c)[3] == ON_EDGE
    assert closest_on_triangle(-1.0, -1.0, 0.0, *b, *c)[3] == ON_VERTEX


def test_a_sphere_rests_on_a_face_at_the_plane_overlap():
    """On a triangle's face a sphere settles at δ = m g / kn and the triangle carries m g,
    as on an infinite plane."""
    tri = triangle((-0.01, -0.01, 0), (0.02, -0.01, 0), (-0.01, 0.02, 0), law=WALL, name="tri")
    scene = _scene([[0.0, 0.0, R]], [tri])
    samples = scene.advance(int(0.1 / scene.dt), sample_every=int(0.01 / scene.dt))
    assert scene.physics["triangles"] and scene.physics["conveyors"]
    assert scene.positions[0, 2] == pytest.approx(R - MASS * G / KN, abs=1e-3 * MASS * G / KN)
    assert samples["tri_fz_n"].iloc[-1] == pytest.approx(-MASS * G, rel=1e-3)


@pytest.mark.parametrize("where", ["edge", "vertex"])
def test_edge_and_vertex_contacts_push_along_the_line_to_the_closest_point(where):
    """A sphere flying (no gravity) at an edge, or at a vertex, from outside the triangle:
    the force acts along the line from the closest point, so the sphere comes back along its
    way in, at e times its speed (e = 0.3, the linear law's restitution)."""
    tri = triangle((0, 0, 0), (0.01, 0, 0), (0, 0.01, 0), law=WALL.with_(mu_s=0.0), name="tri")
    if where == "edge":  # beside the edge y = 0, in the triangle's plane, moving towards +y
        direction = np.array([0.0, 1.0, 0.0])
        start = np.array([0.005, -2 * R, 0.0])
    else:  # beyond the vertex (0, 0, 0), coming along (1, 1, 1)/√3
        direction = np.ones(3) / math.sqrt(3)
        start = -2 * R * direction
    speed = 0.1
    scene = _scene([start], [tri], vel=[speed * direction], gravity=(0, 0, 0))
    scene.advance(int(4 * R / speed / scene.dt))
    v = scene.velocities[0]
    # the linear law with the step of this scene gives e within 1 % (test_dynamics)
    assert v == pytest.approx(-0.3 * speed * direction, rel=1e-2, abs=1e-4 * speed)


def test_a_plate_of_two_triangles_counts_one_contact_on_its_diagonal():
    """A sphere resting exactly over the shared diagonal of a plate, and one sliding across
    it: one contact each, the overlap of one plane, no bump at the seam."""
    square = plate((-0.01, -0.01, 0), (0.02, 0, 0), (0, 0.02, 0), law=WALL, name="sq")
    # the diagonal runs from (-0.01, -0.01) to (0.01, 0.01): (0, 0) is on it
    scene = _scene([[0.0, 0.0, R], [-0.004, 0.004, R]], square)
    samples = scene.advance(int(0.1 / scene.dt), sample_every=int(0.01 / scene.dt))
    total = samples["sq.0_fz_n"].iloc[-1] + samples["sq.1_fz_n"].iloc[-1]
    assert total == pytest.approx(-2 * MASS * G, rel=1e-3)
    assert scene.positions[:, 2] == pytest.approx(R - MASS * G / KN, abs=1e-3 * MASS * G / KN)
    # slide one across the seam with friction off: its height does not jump
    smooth = plate((-0.01, -0.01, 0), (0.02, 0, 0), (0, 0.02, 0), law=WALL.with_(mu_s=0.0), name="sq")
    z0 = R - MASS * G / KN
    scene = _scene([[0.004, -0.004, z0]], smooth, vel=[[-0.2, 0.2, 0.0]])
    heights = []
    for _ in range(40):
        scene.advance(int(1e-3 / scene.dt))
        heights.append(scene.positions[0, 2])
    assert scene.positions[0, 0] < -0.003  # it crossed the diagonal
    assert np.ptp(heights) < 0.05 * MASS * G / KN


def test_a_mesh_corner_keeps_both_faces_and_separate_plates_both_count():
    """In a concave corner of one mesh (floor and wall) a sphere pressed into it by a tilted
    gravity feels both faces, as it would two planes; a sphere on plate A touching the free
    edge of plate B (another group) feels both."""
    verts = np.array([[-0.01, -0.01, 0], [0.01, -0.01, 0], [0.01, 0.01, 0], [-0.01, 0.01, 0],
                      [0.01, -0.01, 0.02], [0.01, 0.01, 0.02]])
    faces = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]  # floor z = 0, wall x = 0.01
    corner = mesh(verts, faces, law=WALL, name="m")
    g = np.array([G, 0.0, -G])
    scene = _scene([[0.01 - R, 0.0, R]], corner, gravity=g)
    samples = scene.advance(int(0.1 / scene.dt), sample_every=int(0.01 / scene.dt))
    fx = sum(samples[f"m.{k}_fx_n"].iloc[-1] for k in range(4))
    fz = sum(samples[f"m.{k}_fz_n"].iloc[-1] for k in range(4))
    assert (fx, fz) == pytest.approx((MASS * G, -MASS * G), rel=1e-3)
    # a vertical plate B (group 1) whose lower edge hangs just above plate A (group 0)
    floor = plate((-0.01, -0.01, 0), (0.02, 0, 0), (0, 0.02, 0), law=WALL, name="a", group=0)
    fence = plate((-0.01, 0.0, R), (0.02, 0, 0), (0, 0, 0.01), law=WALL, name="b", group=1)
    centre = np.array([0.0, -0.97 * R, 0.99 * R])  # on A's face, below B's lower edge
    scene = _scene([centre], floor + fence, gravity=(0, 0, 0))
    scene.advance(1)
    gap = centre - [0.0, 0.0, R]  # from the closest point of B's edge
    dist = float(np.linalg.norm(gap))
    expected = KN * (R - dist) * gap / dist + [0.0, 0.0, KN * 0.01 * R]  # edge of B + face of A
    assert scene.forces[0] == pytest.approx(expected, rel=1e-6)


def test_a_belt_carries_a_resting_sphere():
    """A sphere dropped at rest on a belt (Coulomb friction, no rolling resistance) slides
    until its contact point moves with the belt, then rolls at 2/7 of the belt speed:
    v = μ g t, ω R = 5/2 μ g t, sliding ends when v + ω R = v_belt. With rolling resistance
    (type C) the rolling dies out and the sphere rides at the belt speed."""
    v_belt = 0.5
    belt = plate((-1.0, -0.05, 0), (2.0, 0, 0), (0, 0.1, 0), law=WALL, surface_velocity=(v_belt, 0, 0),
                 name="belt")
    z0 = R - MASS * G / KN
    scene = _scene([[0.0, 0.0, z0]], belt)
    t_slide = 2 * v_belt / (7 * 0.4 * G)
    scene.advance(int(3 * t_slide / scene.dt))
    assert scene.velocities[0, 0] == pytest.approx(2 / 7 * v_belt, rel=0.02)
    rolling = plate((-1.0, -0.05, 0), (2.0, 0, 0), (0, 0.1, 0), law=LAW.with_(mu_r=0.3),
                    surface_velocity=(v_belt, 0, 0), name="belt")
    scene = _scene([[0.0, 0.0, z0]], rolling)
    scene.advance(int(1.0 / scene.dt))
    assert scene.velocities[0, 0] == pytest.approx(v_belt, rel=0.01)
    # the belt does not move: its origin stays
    assert scene.wall_origin[scene.wall_index("belt.0")] == pytest.approx([-1.0, -0.05, 0.0])


def test_bad_triangles_and_conveyors_are_refused():
    with pytest.raises(InputError, match="three points not on one line"):
        triangle((0, 0, 0), (1, 0, 0), (2, 0, 0), name="t")
    with pytest.raises(InputError, match="group = 70: allowed an integer 0 … 62"):
        triangle((0, 0, 0), (1, 0, 0), (0, 1, 0), group=70)
    with pytest.raises(InputError, match="allowed a velocity in the surface's plane"):
        plane((0, 0, 0), (0, 0, 1), surface_velocity=(0, 0, 1.0), name="belt")
    with pytest.raises(InputError, match="face indices"):
        mesh(np.zeros((3, 3)), [[0, 1, 3]])
    with pytest.raises(InputError, match="ledger: a scene with conveyor surfaces"):
        _scene([[0.0, 0.0, R]], [], ledger=True)
