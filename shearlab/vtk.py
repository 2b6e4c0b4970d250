"""Particle snapshots as legacy VTK polydata, viewable in ParaView (Glyph by ``radius``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_particles_vtk(path: str | Path, scene) -> Path:
    """Write the scene's spheres: points, and point data ``radius`` (m), ``velocity`` (m/s),
    ``kinematic`` (-1 free, else the wall index of a bar sphere)."""
    path = Path(path)
    pos = scene.positions
    n = pos.shape[0]
    radius = scene.radii
    vel = scene.velocities
    kin = scene._to_caller(scene.kin_group)
    lines = ["# vtk DataFile Version 3.0", "shearlab particles", "ASCII", "DATASET POLYDATA",
             f"POINTS {n} double"]
    lines += [f"{x:.9g} {y:.9g} {z:.9g}" for x, y, z in pos]
    lines += [f"VERTICES {n} {2 * n}"] + [f"1 {i}" for i in range(n)]
    lines += [f"POINT_DATA {n}", "SCALARS radius double 1", "LOOKUP_TABLE default"]
    lines += [f"{r:.9g}" for r in radius]
    lines += ["SCALARS kinematic int 1", "LOOKUP_TABLE default"] + [str(int(k)) for k in kin]
    lines += ["VECTORS velocity double"] + [f"{a:.6g} {b:.6g} {c:.6g}" for a, b, c in vel]
    path.write_text("\n".join(lines) + "\n")
    return path


def read_particles_vtk(path: str | Path) -> dict:
    """Read back what :func:`write_particles_vtk` wrote (for tests and tools)."""
    text = Path(path).read_text().split("\n")
    i = next(k for k, line in enumerate(text) if line.startswith("POINTS"))
    n = int(text[i].split()[1])
    pos = np.array([[float(v) for v in line.split()] for line in text[i + 1:i + 1 + n]])
    j = next(k for k, line in enumerate(text) if line.startswith("SCALARS radius"))
    radius = np.array([float(v) for v in text[j + 2:j + 2 + n]])
    return {"pos": pos, "radius": radius}


def write_triangles_vtk(path: str | Path, spec) -> Path:
    """Write a chute scene's plates as triangles (legacy VTK polydata) with cell data
    ``plate`` (the plate's index in the scene file) and ``belt`` (1 for conveyors)."""
    path = Path(path)
    tris = [(k, p.is_belt, t) for k, p in enumerate(spec.plates) for t in p.triangles()]
    m = len(tris)
    lines = ["# vtk DataFile Version 3.0", "shearlab walls", "ASCII", "DATASET POLYDATA", f"POINTS {3 * m} double"]
    for _, _, t in tris:
        lines += [f"{x:.9g} {y:.9g} {z:.9g}" for x, y, z in t]
    lines += [f"POLYGONS {m} {4 * m}"] + [f"3 {3 * k} {3 * k + 1} {3 * k + 2}" for k in range(m)]
    lines += [f"CELL_DATA {m}", "SCALARS plate int 1", "LOOKUP_TABLE default"] + [str(k) for k, _, _ in tris]
    lines += ["SCALARS belt int 1", "LOOKUP_TABLE default"] + [str(int(b)) for _, b, _ in tris]
    path.write_text("\n".join(lines) + "\n")
    return path
