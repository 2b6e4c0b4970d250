"""Write ``curved-spoon.stl``: the transfer chute's spoon as a circular arc (a CAD-like part).

    .venv/bin/python protocols/parts/make_curved_spoon.py

The flat spoon of ``transfer-chute.yaml`` runs from (350, 250) to (50, 40) mm in x-z, a
chord 35 deg below the horizontal. This one joins the same two edges along a circular arc
that leaves the hood 20 deg steeper (55 deg) and meets the receiving belt 20 deg flatter
(15 deg), so the ore is turned towards the belt's direction gradually. 400 mm wide
(y -200 ... 200), 16 segments along the arc, 2 facets each: 32 facets, ASCII STL in mm.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from stl import mesh as stl_mesh

START = np.array([350.0, 250.0])  # x, z (mm): the hood's foot
END = np.array([50.0, 40.0])  # above the receiving belt
TURN_DEG = 20.0  # start tangent this much steeper than the chord, end this much flatter
SEGMENTS = 16
Y0, Y1 = -200.0, 200.0


def arc_points() -> np.ndarray:
    chord = END - START
    length = float(np.linalg.norm(chord))
    half_angle = math.radians(TURN_DEG)  # the arc turns by 2 * TURN_DEG between its ends
    radius = length / (2 * math.sin(half_angle))
    # centre: above the chord (the spoon is concave up), on its perpendicular bisector
    middle = START + 0.5 * chord
    normal = np.array([-chord[1], chord[0]]) / length  # the chord turned +90 deg
    if normal[1] < 0:
        normal = -normal
    centre = middle + normal * radius * math.cos(half_angle)
    a0 = math.atan2(*(START - centre)[::-1])
    a1 = math.atan2(*(END - centre)[::-1])
    angles = np.linspace(a0, a1, SEGMENTS + 1)
    return np.column_stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)])


def main() -> None:
    xz = arc_points()
    facets = []
    for (xa, za), (xb, zb) in zip(xz[:-1], xz[1:]):
        p = [(xa, Y0, za), (xb, Y0, zb), (xb, Y1, zb), (xa, Y1, za)]
        facets += [(p[0], p[1], p[2]), (p[0], p[2], p[3])]
    data = np.zeros(len(facets), dtype=stl_mesh.Mesh.dtype)
    data["vectors"] = np.array(facets)
    part = stl_mesh.Mesh(data)
    path = Path(__file__).with_name("curved-spoon.stl")
    part.save(str(path), mode=1)  # ASCII: readable and diffable
    slopes = np.degrees(np.arctan2(-np.diff(xz[:, 1]), -np.diff(xz[:, 0])))
    print(f"{path}: {len(facets)} facets; slope {slopes[0]:.1f} deg at the hood, {slopes[-1]:.1f} deg at the belt")


if __name__ == "__main__":
    main()
