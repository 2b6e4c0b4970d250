"""The transfer-chute scene: ore fed onto a belt, thrown into a chute, laid on a second belt.

A chute scene file (``protocols/transfer-chute.yaml``; a variant may be ``based_on`` another
and name only what it changes) gives the plates (parallelograms in
mm, two triangles each; a plate with ``belt_speed_m_s`` is a conveyor moving along its
``edge_u``; or a CAD part as an STL file, ``stl: hood.stl``, one plate of many facets), the inflow box and mass rate, deletion boxes, the recording intervals and the
fidelities. The scene compiles only what it needs: triangles and conveyors, no cylinders,
no servo, no periodic images.

Laws: particle-particle from the card. The plates are the chute's, not the ring shear
cell's, so the scene file gives their friction: ``walls.plate_friction`` (liners, hood,
spoon, skirts) and ``walls.belt_friction``, and ``walls.adhesion_fraction`` (k_adh of ore on
the plates as a fraction of the card's); each defaults to the card's (wall friction, base
friction, wall adhesion fraction). The card's ``walls`` section describes the ring shear
cell, whose cylinder walls the seed makes frictionless: a chute with those would have no
friction at all.

Recorded every ``sample_interval_s``: mass inserted and removed (cumulative, kg), mass in the
scene, and per plate the hold-up (mass of particles touching it: centre within 1.05 radii)
and, on plates that are not belts, the build-up (the ore at rest on the plate: particles
slower than ``build_up_speed_m_s`` touching it, with the slow ones bonded to them; see
:func:`plate_loads`). Every ``snapshot_interval_s``: a VTK snapshot and the agglomerates
(``engine.clusters``). A checkpoint every ``checkpoint_interval_s``; ``resume`` continues.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from shearlab.errors import InputError
from shearlab.material import Material
from shearlab.yamlio import read_yaml

DEFAULT_SCENE = Path(__file__).resolve().parents[1] / "protocols" / "transfer-chute.yaml"
CONTACT_REACH = 1.05  # a particle touches a plate when its centre is within 1.05 radii


def _fail(source, where, value, allowed) -> InputError:
    shown = value if isinstance(value, str) and value.startswith("(") else repr(value)  # "(missing)"
    return InputError(f"{source}: {where} = {shown}: allowed {allowed}")


def _vector(source, where, value, size=3) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise _fail(source, where, value, f"a list of {size} numbers") from None
    if v.size != size or not np.all(np.isfinite(v)):
        raise _fail(source, where, value, f"a list of {size} finite numbers")
    return v


STL_UNITS = {"mm": 1e-3, "m": 1.0}


def _stl_plate(src, where, p: dict, parsed: list) -> "Plate":
    """A plate given as an STL file: ``stl`` (relative to the scene file), ``stl_units`` (mm,
    the default, or m) and ``offset_mm`` (added to every vertex). Not a belt: a conveyor needs
    the direction of its surface, which a parallelogram's edge_u gives."""
    from shearlab.engine.walls import read_stl

    for key in p:
        if key not in ("name", "stl", "stl_units", "offset_mm"):
            raise _fail(src, f"{where}.{key}", p[key], "one of name, stl, stl_units, offset_mm (an STL plate "
                                                       "is not a belt: give belts as parallelograms)")
    name = _plate_name(src, where, p.get("name"), parsed)
    if not isinstance(p["stl"], str) or not p["stl"]:
        raise _fail(src, f"{where}.stl", p["stl"], "the path of an STL file, relative to the scene file")
    units = p.get("stl_units", "mm")
    if units not in STL_UNITS:
        raise _fail(src, f"{where}.stl_units", units, "mm or m")
    offset = _vector(src, f"{where}.offset_mm", p.get("offset_mm", [0, 0, 0])) * 1e-3
    triangles = read_stl(p["stl"], scale=STL_UNITS[units], offset=offset, what=f"{src}: {where}.stl")
    mesh = tuple(tuple(tuple(float(x) for x in v) for v in t) for t in triangles)
    return Plate(name, None, None, None, None, stl=p["stl"], mesh_m=mesh)


def _plate_name(src, where, name, parsed: list) -> str:
    if not isinstance(name, str) or not name or any(c in name for c in " ,\t"):
        raise _fail(src, f"{where}.name", name, "a name without spaces or commas")
    if name in (q.name for q in parsed):
        raise _fail(src, f"{where}.name", name, "a name no other plate has")
    return name


def _number(source, where, value, low, high) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (low <= value <= high):
        raise _fail(source, where, value, f"a number in [{low:g}, {high:g}]")
    return float(value)


def _scene_fields(path: Path, seen: tuple = ()) -> tuple[dict, str]:
    """The fields of a scene file and the name its messages give it.

    ``based_on: other.yaml`` (relative to the file) takes the other file's fields and lays
    this file's over them: mappings merge key by key, anything else (a list of plates, a
    number) is replaced whole. A variant then names only what it changes.
    """
    src = str(path)
    data = read_yaml(path, "a chute scene file")
    if not isinstance(data, dict):
        raise _fail(src, "(file)", type(data).__name__, "a mapping of scene fields")
    for plate in data.get("plates") or []:  # an STL file is named relative to its scene file
        if isinstance(plate, dict) and isinstance(plate.get("stl"), str) and plate["stl"]:
            plate["stl"] = os.path.normpath(path.parent / plate["stl"])
    if "based_on" not in data:
        return data, src
    base_name = data.pop("based_on")
    if not isinstance(base_name, str) or not base_name:
        raise _fail(src, "based_on", base_name, "the path of another scene file, relative to this one")
    base_path = Path(os.path.normpath(path.parent / base_name))  # as the user wrote it, for messages
    if base_path.resolve() in seen or base_path.resolve() == path.resolve():
        raise _fail(src, "based_on", base_name, "a scene file that is not based on this one")
    if not base_path.is_file():
        raise _fail(src, "based_on", base_name, f"an existing scene file (no {base_path})")
    base, base_src = _scene_fields(base_path, seen + (path.resolve(),))
    return _merged(base, data), f"{src} (based on {base_src})"


def _merged(base: dict, over: dict) -> dict:
    merged = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            merged[key] = _merged(base[key], value)
        else:
            merged[key] = value
    return merged


@dataclass(frozen=True)
class Plate:
    """A parallelogram (``corner + s edge_u + t edge_v``) or the facets of an STL file
    (``stl``, ``mesh_m``: the triangles in metres); either is one group of triangles."""

    name: str
    corner_m: tuple | None
    edge_u_m: tuple | None
    edge_v_m: tuple | None
    belt_speed_m_s: float | None = None
    stl: str | None = None
    mesh_m: tuple | None = None

    @property
    def is_belt(self) -> bool:
        return self.belt_speed_m_s is not None

    def triangles(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        if self.mesh_m is not None:
            return [tuple(np.array(v) for v in t) for t in self.mesh_m]
        p0, u, v = (np.array(x) for x in (self.corner_m, self.edge_u_m, self.edge_v_m))
        return [(p0, p0 + u, p0 + u + v), (p0, p0 + u + v, p0 + v)]


@dataclass(frozen=True)
class ChuteFidelity:
    name: str
    stiffness_scale: float = 1.0
    dt_safety: float = 0.5
    duration_s: float | None = None  # default: the scene's


@dataclass(frozen=True)
class ChuteScene:
    """A chute scene file, validated (SI inside)."""

    name: str
    source: str
    duration_s: float
    sample_interval_s: float
    snapshot_interval_s: float
    checkpoint_interval_s: float
    build_up_speed_m_s: float
    inflow_box_m: tuple
    mass_rate_kg_s: float
    inflow_velocity_m_s: tuple
    plates: tuple
    deletion_boxes_m: tuple
    fidelities: dict = field(default_factory=dict)
    plate_friction: float | None = None  # None: the card's
    belt_friction: float | None = None
    adhesion_fraction: float | None = None

    @classmethod
    def from_yaml(cls, path: str | Path) -> ChuteScene:
        path = Path(path)
        data, src = _scene_fields(path)
        known = {"name", "scene", "duration_s", "sample_interval_s", "snapshot_interval_s",
                 "checkpoint_interval_s", "build_up_speed_m_s", "inflow", "plates", "deletion_boxes_mm",
                 "fidelities", "walls"}
        for key in data:
            if key not in known:
                raise _fail(src, key, data[key], "one of the fields " + ", ".join(sorted(known)))
        if data.get("scene") != "chute":
            raise _fail(src, "scene", data.get("scene"), "'chute'")
        for key in ("duration_s", "inflow", "plates"):
            if key not in data:
                raise _fail(src, key, "(missing)", "a value (see protocols/transfer-chute.yaml)")
        duration = _number(src, "duration_s", data["duration_s"], 1e-4, 100.0)
        sample = _number(src, "sample_interval_s", data.get("sample_interval_s", 0.01), 1e-5, duration)
        snapshot = _number(src, "snapshot_interval_s", data.get("snapshot_interval_s", 0.1), sample, 100.0)
        checkpoint = _number(src, "checkpoint_interval_s", data.get("checkpoint_interval_s", 0.05), sample, 100.0)
        build_up = _number(src, "build_up_speed_m_s", data.get("build_up_speed_m_s", 0.05), 0.0, 10.0)
        inflow = data["inflow"]
        if not isinstance(inflow, dict):
            raise _fail(src, "inflow", inflow, "a mapping with box_mm, mass_rate_kg_s, velocity_m_s")
        for key in inflow:
            if key not in ("box_mm", "mass_rate_kg_s", "velocity_m_s"):
                raise _fail(src, f"inflow.{key}", inflow[key], "one of box_mm, mass_rate_kg_s, velocity_m_s")
        box = _vector(src, "inflow.box_mm", inflow.get("box_mm"), 6) * 1e-3
        if not np.all(box[1::2] > box[0::2]):
            raise _fail(src, "inflow.box_mm", inflow.get("box_mm"), "[x0, x1, y0, y1, z0, z1] with x0 < x1, y0 < y1, z0 < z1")
        rate = _number(src, "inflow.mass_rate_kg_s", inflow.get("mass_rate_kg_s"), 0.0, 1e4)
        velocity = _vector(src, "inflow.velocity_m_s", inflow.get("velocity_m_s", [0, 0, 0]))
        plates = data["plates"]
        if not isinstance(plates, list) or not plates:
            raise _fail(src, "plates", plates, "a list of plates (name, corner_mm, edge_u_mm, edge_v_mm)")
        from shearlab.engine.step import MAX_TRIANGLE_GROUPS

        if len(plates) > MAX_TRIANGLE_GROUPS:
            raise _fail(src, "plates", f"{len(plates)} plates", f"at most {MAX_TRIANGLE_GROUPS}")
        parsed = []
        for k, p in enumerate(plates):
            where = f"plates[{k}]"
            if not isinstance(p, dict):
                raise _fail(src, where, p, "a mapping (name, corner_mm, edge_u_mm, edge_v_mm[, belt_speed_m_s]) "
                                           "or (name, stl[, stl_units, offset_mm])")
            if "stl" in p:
                parsed.append(_stl_plate(src, where, p, parsed))
                continue
            for key in p:
                if key not in ("name", "corner_mm", "edge_u_mm", "edge_v_mm", "belt_speed_m_s"):
                    raise _fail(src, f"{where}.{key}", p[key], "one of name, corner_mm, edge_u_mm, edge_v_mm, belt_speed_m_s")
            name = _plate_name(src, where, p.get("name"), parsed)
            corner = _vector(src, f"{where}.corner_mm", p.get("corner_mm")) * 1e-3
            u = _vector(src, f"{where}.edge_u_mm", p.get("edge_u_mm")) * 1e-3
            v = _vector(src, f"{where}.edge_v_mm", p.get("edge_v_mm")) * 1e-3
            area = float(np.linalg.norm(np.cross(u, v)))
            if not area > 1e-12 * max(float(u @ u), float(v @ v), 1e-300):
                raise _fail(src, f"{where}.edge_v_mm", p.get("edge_v_mm"), "an edge not parallel to edge_u_mm (a plate, not a line)")
            speed = p.get("belt_speed_m_s")
            if speed is not None:
                speed = _number(src, f"{where}.belt_speed_m_s", speed, -50.0, 50.0)
            parsed.append(Plate(name, tuple(corner), tuple(u), tuple(v), speed))
        boxes = []
        for k, b in enumerate(data.get("deletion_boxes_mm", [])):
            bb = _vector(src, f"deletion_boxes_mm[{k}]", b, 6) * 1e-3
            if not np.all(bb[1::2] > bb[0::2]):
                raise _fail(src, f"deletion_boxes_mm[{k}]", b, "[x0, x1, y0, y1, z0, z1] with x0 < x1, y0 < y1, z0 < z1")
            boxes.append(tuple(bb))
        walls = data.get("walls") or {}
        if not isinstance(walls, dict):
            raise _fail(src, "walls", walls, "a mapping of plate_friction, belt_friction, adhesion_fraction")
        for key in walls:
            if key not in ("plate_friction", "belt_friction", "adhesion_fraction"):
                raise _fail(src, f"walls.{key}", walls[key], "one of plate_friction, belt_friction, adhesion_fraction")
        wall_values = {key: None if walls.get(key) is None else _number(src, f"walls.{key}", walls[key], 0.0, high)
                       for key, high in (("plate_friction", 5.0), ("belt_friction", 5.0), ("adhesion_fraction", 10.0))}
        fids = {}
        for fname, knobs in (data.get("fidelities") or {}).items():
            where = f"fidelities.{fname}"
            if not isinstance(knobs, dict):
                raise _fail(src, where, knobs, "a mapping of stiffness_scale, dt_safety, duration_s")
            for key in knobs:
                if key not in ("stiffness_scale", "dt_safety", "duration_s"):
                    raise _fail(src, f"{where}.{key}", knobs[key], "one of stiffness_scale, dt_safety, duration_s")
            fids[fname] = ChuteFidelity(
                fname, _number(src, f"{where}.stiffness_scale", knobs.get("stiffness_scale", 1.0), 1e-6, 10.0),
                _number(src, f"{where}.dt_safety", knobs.get("dt_safety", 0.5), 1e-3, 1.0),
                None if knobs.get("duration_s") is None else _number(src, f"{where}.duration_s", knobs["duration_s"], 1e-4, 100.0))
        return cls(str(data.get("name", path.stem)), src, duration, sample, snapshot, checkpoint, build_up,
                   tuple(box), rate, tuple(velocity), tuple(parsed), tuple(boxes), fids, **wall_values)

    def fidelity(self, name: str) -> ChuteFidelity:
        if name not in self.fidelities:
            raise InputError(f"{self.source}: fidelity = {name!r}: allowed one of the scene file's "
                             f"fidelities: {', '.join(self.fidelities) or '(none defined)'}")
        return self.fidelities[name]


# ---- building ----------------------------------------------------------------------------------
def build_scene(spec: ChuteScene, material: Material, fidelity: ChuteFidelity, seed: int = 1,
                threads: int | None = None):
    """The engine scene (no particles yet), the inflow and the deletion boxes."""
    from shearlab.engine import Scene, estimate_time_step, triangle
    from shearlab.engine.flow import Deletion, Inflow
    sim = material.with_stiffness_scale(fidelity.stiffness_scale)
    law = sim.contact_law()
    walls = []
    plate_laws = {}
    for kind, friction in (("base", spec.belt_friction), ("wall", spec.plate_friction)):
        wl = sim.wall_law(kind)
        if friction is not None:
            wl = wl.with_(mu_s=friction)
        if spec.adhesion_fraction is not None and sim.law == "mepa":
            wl = wl.with_(k_adh=sim.k_adh * spec.adhesion_fraction)
        plate_laws[kind] = wl.with_(source=f"{spec.source}: {'belts' if kind == 'base' else 'plates'}")
    for group, plate in enumerate(spec.plates):
        wall_law = plate_laws["base" if plate.is_belt else "wall"]
        surface = None
        if plate.is_belt:
            u = np.array(plate.edge_u_m)
            surface = plate.belt_speed_m_s * u / np.linalg.norm(u)
        for k, (a, b, c) in enumerate(plate.triangles()):
            walls.append(triangle(a, b, c, law=wall_law, surface_velocity=surface, group=group,
                                  name=f"{plate.name}.{k}"))
    # the time step: the smallest particle at the fastest impact the scene can give (the
    # inflow speed, the belts, a free fall over the scene's height) and a loose heap's load
    lo, hi = material.size_distribution.bounds
    corners = np.array([c for p in spec.plates for t in p.triangles() for c in t] + [
        [spec.inflow_box_m[0], spec.inflow_box_m[2], spec.inflow_box_m[5]]])
    height = float(np.ptp(corners[:, 2]))
    speeds = [float(np.linalg.norm(spec.inflow_velocity_m_s)), math.sqrt(2 * 9.81 * height)]
    speeds += [abs(p.belt_speed_m_s) for p in spec.plates if p.is_belt]
    impact = math.sqrt(sum(s * s for s in speeds[:2])) + max(speeds[2:], default=0.0)
    heap = material.density * 9.81 * 0.2  # 0.2 m of ore at rest
    r_min = np.array([lo])
    m_min = 4.0 / 3.0 * math.pi * r_min**3 * material.density
    laws = [law] + [w.law for w in walls]
    limit = estimate_time_step(laws, r_min, m_min, max_stress=heap, impact_speed=impact).dt_limit
    scene = Scene([], np.zeros((0, 3)), density=material.density, law=law, walls=walls,
                  dt=fidelity.dt_safety * limit, skin=0.2 * hi, impact_speed=impact, max_stress=heap,
                  threads=threads)
    inflow = Inflow(spec.inflow_box_m, spec.mass_rate_kg_s, material.sample_radii, material.density,
                    velocity=spec.inflow_velocity_m_s, seed=seed)
    deletions = [Deletion(b) for b in spec.deletion_boxes_m]
    return scene, inflow, deletions


# ---- measuring ---------------------------------------------------------------------------------
def plate_loads(scene, spec: ChuteScene) -> dict:
    """Per plate: hold-up and, for plates that are not belts, build-up (kg).

    Hold-up: the particles touching the plate (centre within ``CONTACT_REACH`` radii).
    Build-up: the ore at rest on the plate, i.e. the particles slower than
    ``build_up_speed_m_s`` that touch it, together with the slow particles bonded to those
    (adhesive contacts, as in ``engine.clusters``) through slow particles: an agglomerate
    stuck to a liner counts whole, not only its layer on the steel. Dry ore has no bonds, and
    its build-up is the slow particles touching the plate.
    """
    from shearlab.engine.clusters import cluster_labels
    from shearlab.engine.step import triangle_distances

    out = {}
    if scene.n == 0:
        for p in spec.plates:
            out[f"holdup_{p.name}_kg"] = 0.0
            if not p.is_belt:
                out[f"buildup_{p.name}_kg"] = 0.0
        return out
    pos = np.ascontiguousarray(scene.positions)
    r = scene.radii
    mass = scene.masses
    slow = np.linalg.norm(scene.velocities, axis=1) < spec.build_up_speed_m_s
    pairs = scene.contact_pairs()
    i, j = pairs.i.to_numpy()[pairs.adhesive.to_numpy()], pairs.j.to_numpy()[pairs.adhesive.to_numpy()]
    at_rest = slow[i] & slow[j]
    resting = cluster_labels(scene.n, i[at_rest], j[at_rest])  # agglomerates of slow particles
    for p in spec.plates:
        touching = np.zeros(scene.n, dtype=bool)
        for a, b, c in p.triangles():
            touching |= triangle_distances(pos, a, b, c) < CONTACT_REACH * r
        out[f"holdup_{p.name}_kg"] = float(mass[touching].sum())
        if not p.is_belt:
            stuck = np.isin(resting, resting[touching & slow]) & slow
            out[f"buildup_{p.name}_kg"] = float(mass[stuck].sum())
    return out


def cluster_summary(scene, density: float) -> pd.DataFrame:
    from shearlab.engine.clusters import cluster_table, scene_clusters

    if scene.n == 0:
        return cluster_table([], [], density)
    labels = scene_clusters(scene)
    return cluster_table(labels, scene.masses, density)


# ---- running -----------------------------------------------------------------------------------
@dataclass
class ChuteResult:
    records: pd.DataFrame
    clusters: pd.DataFrame  # per snapshot time: clusters of the scene
    facts: dict
    out: Path | None = None
    final: pd.DataFrame | None = None  # the particles at the end: x, y, z (m), speed (m/s)

    def report(self, path: str | Path) -> Path:
        from shearlab.report.chute import write_chute_report

        return write_chute_report(self, Path(path))


def _outlines(plate: Plate) -> list:
    """Closed polylines to draw a plate with: its parallelogram, or each facet of its mesh."""
    if plate.mesh_m is not None:
        return [[list(t[0]), list(t[1]), list(t[2]), list(t[0])] for t in plate.mesh_m]
    p0, u, v = (np.array(x) for x in (plate.corner_m, plate.edge_u_m, plate.edge_v_m))
    return [[list(map(float, q)) for q in (p0, p0 + u, p0 + u + v, p0 + v, p0)]]


def _save(path: Path, state: dict) -> None:
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as fh:
        pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)


def run_chute(material: Material, spec: ChuteScene, fidelity: str = "quick", *, out: str | Path | None = None,
              seed: int = 1, resume: bool = False, threads: int | None = None, progress=None) -> ChuteResult:
    """Run the chute scene; every ``checkpoint_interval_s`` a checkpoint in ``out`` (with
    ``resume=True`` a killed run continues from the last one and gives the same records)."""
    from shearlab import __version__
    from shearlab.chute_fidelity import chute_error_estimate
    from shearlab.vtk import write_particles_vtk, write_triangles_vtk

    fid = spec.fidelity(fidelity)
    duration = fid.duration_s or spec.duration_s
    out = Path(out) if out is not None else None
    checkpoint = out / "checkpoint.pkl" if out is not None else None
    scene_fields = asdict(spec)
    for plate in scene_fields["plates"]:  # a parallelogram's identity as before STL plates existed
        for key in ("stl", "mesh_m"):
            if plate[key] is None:
                del plate[key]
    identity = json.dumps({"card": material.to_dict(), "scene": scene_fields, "fidelity": fid.__dict__, "seed": seed},
                          sort_keys=True, default=str)
    state = None
    if resume and checkpoint is not None and checkpoint.exists():
        with open(checkpoint, "rb") as fh:
            state = pickle.load(fh)
        if state.get("identity") != identity:
            raise InputError(f"{checkpoint}: a checkpoint of another card, scene, fidelity or seed: allowed "
                             f"the same command as the run that wrote it (or a new --out)")
    if state is None:
        scene, inflow, deletions = build_scene(spec, material, fid, seed=seed, threads=threads)
        state = {"identity": identity, "scene": scene, "inflow": inflow, "deletions": deletions, "rows": [],
                 "clusters": [], "sample": 0, "wall_s": 0.0, "particle_steps": 0.0}
        if out is not None:
            (out / "snapshots").mkdir(parents=True, exist_ok=True)
            write_triangles_vtk(out / "snapshots" / "walls.vtk", spec)
    scene = state["scene"]
    if threads is not None:
        scene.threads = threads
    inflow, deletions = state["inflow"], state["deletions"]
    steps = max(1, int(round(spec.sample_interval_s / scene.dt)))
    interval = steps * scene.dt
    n_samples = int(round(duration / interval))
    per_snapshot = max(1, int(round(spec.snapshot_interval_s / interval)))
    per_checkpoint = max(1, int(round(spec.checkpoint_interval_s / interval)))
    t0 = time.perf_counter() - state["wall_s"]
    while state["sample"] < n_samples:
        k = state["sample"] + 1
        inflow.feed(scene, interval)
        n_before = scene.n
        scene.advance(steps)
        state["particle_steps"] += n_before * steps
        removed = sum(d.apply(scene) for d in deletions)
        row = {"time_s": scene.time, "particles": scene.n, "inserted_kg": inflow.inserted_kg,
               "removed_kg": sum(d.removed_kg for d in deletions), "removed_now_kg": removed,
               "in_scene_kg": float(scene.masses.sum()) if scene.n else 0.0,
               "owed_kg": inflow.owed_kg, **plate_loads(scene, spec)}
        state["rows"].append(row)
        if k % per_snapshot == 0 or k == n_samples:
            table = cluster_summary(scene, material.density).assign(time_s=scene.time)
            state["clusters"].append(table)
            if out is not None:
                write_particles_vtk(out / "snapshots" / f"particles_{k:05d}.vtk", scene)
        state["sample"] = k
        state["wall_s"] = time.perf_counter() - t0
        if progress is not None:
            progress(k / n_samples, row)
        if checkpoint is not None and (k % per_checkpoint == 0 or k == n_samples):
            _save(checkpoint, state)
    records = pd.DataFrame(state["rows"])
    clusters = pd.concat(state["clusters"], ignore_index=True) if state["clusters"] else pd.DataFrame()
    physics = scene.physics
    facts = {
        "shearlab_version": __version__, "card": material.card_path, "material": material.name,
        "scene": spec.name, "scene_file": spec.source, "fidelity": fid.__dict__, "seed": seed,
        "duration_s": duration, "dt_s": scene.dt, "steps": int(scene.step_count), "particle_steps": state["particle_steps"],
        "wall_time_s": state["wall_s"], "particles_inserted": inflow.inserted, "physics": physics,
        "mass_rate_set_kg_s": spec.mass_rate_kg_s,
        "wall_laws": {name: {"mu_s": w.law.mu_s, "mu_r": w.law.mu_r, "k_adh": w.law.k_adh}
                      for name, w in ((w.name.rsplit(".", 1)[0], w) for w in scene.walls)},
        "plates_m": [line for p in spec.plates for line in _outlines(p)],
        "error_estimate": chute_error_estimate(fid.name, material.name, spec.name),
    }
    final = None
    if scene.n:
        xyz = scene.positions
        final = pd.DataFrame({"x_m": xyz[:, 0], "y_m": xyz[:, 1], "z_m": xyz[:, 2],
                              "speed_m_s": np.linalg.norm(scene.velocities, axis=1)})
    result = ChuteResult(records, clusters, facts, out, final)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        records.to_csv(out / "flow.csv", index=False)
        clusters.to_csv(out / "clusters.csv", index=False)
        (out / "run.json").write_text(json.dumps(facts, indent=2, default=str))
        result.report(out / "report.pdf")
    return result
