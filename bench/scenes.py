"""Scene benchmark: particle-steps per second of the transfer chute beside the ring shear cell.

    NUMBA_NUM_THREADS=1 .venv/bin/python bench/scenes.py [--card materials/copper-ore-8mc.yaml]
        [--shear-mm 1.0] [--chute-s 0.05] [--threads 1] [--mesh-cells 20]

Both scenes at quick fidelity, with the same card and one engine thread (by default), in
the same process one after the other:

* ring shear: the quick cell (stiffness × 0.1) filled and consolidated at the card's σpre by
  the protocol's stages (untimed), then ``--shear-mm`` of shear at the fidelity's velocity,
  timed. MEPA with adhesion, friction, rolling, cylinders, servo lid, bars.
* chute: ``protocols/transfer-chute.yaml`` at its quick fidelity (stiffness × 0.01), fed for
  0.4 s (untimed) so the stream reaches the hood, then ``--chute-s`` of flow with the inflow
  and deletions, timed. MEPA with adhesion, friction, rolling, 16 triangles, conveyors; no
  cylinders, no servo.

The figure is what a scene's specialised kernel and its walls cost per particle and step: a
particle is tested against the triangles near it (its wall list) and against every plane and
cylinder. Compilation is kept out of the timed figures.
With ``--mesh-cells N`` it also times the chute with every plate but the belts written as an
STL mesh of N × N parallelograms (2 N² facets a plate): the per-particle wall lists make the
cost of a wall scale with the facets near the particles, not with all of them. The last
line is the ratio chute / ring shear.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shearlab.chute import ChuteScene, build_scene  # noqa: E402
from shearlab.fidelity import Fidelity  # noqa: E402
from shearlab.material import Material  # noqa: E402
from shearlab.protocol import Consolidate, Fill  # noqa: E402
from shearlab.cell import build_cell  # noqa: E402
from shearlab.run import scaled_material  # noqa: E402


def ring_shear_rate(card: Material, shear_mm: float, threads: int) -> tuple[float, int, int, float]:
    fidelity = Fidelity.load("quick")
    material = scaled_material(card, fidelity)
    sigma = card.default_load_pa()
    model = build_cell(fidelity.cell, material, seed=1, dt_safety=fidelity.dt_safety, max_stress_pa=1.5 * sigma,
                       max_speed_m_s=fidelity.servo_speed_mm_s / 1e3, threads=threads)
    Fill(max_time_s=0.3).run(model, fidelity)
    Consolidate(sigma_kpa=sigma / 1e3, max_time_s=0.1).run(model, fidelity)
    scene = model.scene
    model.set_shear_velocity(fidelity.shear_velocity_mm_s / 1e3)
    scene.advance(200)  # compiled already; settle the new wall speeds
    steps = int(round(shear_mm / fidelity.shear_velocity_mm_s / scene.dt))
    t0 = time.perf_counter()
    scene.advance(steps)
    wall = time.perf_counter() - t0
    return scene.n * steps / wall, scene.n, steps, wall


def chute_rate(card: Material, seconds: float, threads: int, scene_file: Path | None = None
               ) -> tuple[float, float, int, float]:
    spec = ChuteScene.from_yaml(scene_file or ROOT / "protocols" / "transfer-chute.yaml")
    scene, inflow, deletions = build_scene(spec, card, spec.fidelity("quick"), seed=1, threads=threads)
    interval = spec.sample_interval_s
    steps = max(1, int(round(interval / scene.dt)))
    for _ in range(int(round(0.4 / interval))):  # untimed: fill the belt and the chute
        inflow.feed(scene, steps * scene.dt)
        scene.advance(steps)
        for d in deletions:
            d.apply(scene)
    particle_steps = 0.0
    total = 0
    t0 = time.perf_counter()
    for _ in range(max(1, int(round(seconds / interval)))):
        inflow.feed(scene, steps * scene.dt)
        particle_steps += scene.n * steps
        scene.advance(steps)
        total += steps
        for d in deletions:
            d.apply(scene)
    wall = time.perf_counter() - t0
    return particle_steps / wall, particle_steps / total, total, wall


def refined_scene(spec_path: Path, cells: int, folder: Path) -> Path:
    """The chute scene with every plate that is not a belt written as an STL mesh of
    ``cells`` × ``cells`` parallelograms (2 cells² facets each), in ``folder``."""
    import numpy as np
    import yaml
    from stl import mesh as stl_mesh

    from shearlab.yamlio import read_yaml

    data = read_yaml(spec_path, "a chute scene file")
    plates = []
    for p in data["plates"]:
        if "belt_speed_m_s" in p:
            plates.append(p)
            continue
        corner, u, v = (np.array(p[k], dtype=float) for k in ("corner_mm", "edge_u_mm", "edge_v_mm"))
        facets = []
        for a in range(cells):
            for b in range(cells):
                q = [corner + (a + da) / cells * u + (b + db) / cells * v for da, db in ((0, 0), (1, 0), (1, 1), (0, 1))]
                facets += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
        mesh = np.zeros(len(facets), dtype=stl_mesh.Mesh.dtype)
        mesh["vectors"] = np.array(facets)
        stl_mesh.Mesh(mesh).save(str(folder / f"{p['name']}.stl"))
        plates.append({"name": p["name"], "stl": f"{p['name']}.stl"})
    data["plates"] = plates
    path = folder / "refined.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--card", type=Path, default=ROOT / "materials" / "copper-ore-8mc.yaml")
    parser.add_argument("--shear-mm", type=float, default=1.0)
    parser.add_argument("--chute-s", type=float, default=0.05)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--mesh-cells", type=int, default=0,
                        help="also time the chute with its plates as STL meshes of N x N cells each")
    args = parser.parse_args()
    card = Material.from_yaml(args.card)
    ring, n_ring, steps_ring, wall_ring = ring_shear_rate(card, args.shear_mm, args.threads)
    print(f"ring shear (quick cell, {n_ring} spheres incl. bars, {steps_ring} steps in {wall_ring:.1f} s): "
          f"{ring / 1e6:.2f} M particle-steps/s", flush=True)
    chute, n_chute, steps_chute, wall_chute = chute_rate(card, args.chute_s, args.threads)
    print(f"transfer chute (quick, {n_chute:.0f} spheres on average, {steps_chute} steps in {wall_chute:.1f} s): "
          f"{chute / 1e6:.2f} M particle-steps/s", flush=True)
    if args.mesh_cells:
        import tempfile

        with tempfile.TemporaryDirectory() as folder:
            refined = refined_scene(ROOT / "protocols" / "transfer-chute.yaml", args.mesh_cells, Path(folder))
            spec = ChuteScene.from_yaml(refined)
            facets = sum(len(p.triangles()) for p in spec.plates)
            meshed, n_meshed, steps_meshed, wall_meshed = chute_rate(card, args.chute_s, args.threads, refined)
        print(f"transfer chute, plates as STL meshes ({facets} triangles; {n_meshed:.0f} spheres on average, "
              f"{steps_meshed} steps in {wall_meshed:.1f} s): {meshed / 1e6:.2f} M particle-steps/s", flush=True)
        print(f"chute with {facets} triangles / with 16, particle-steps per second: {meshed / chute:.2f}")
    print(f"chute / ring shear particle-steps per second, {args.threads} thread(s): {chute / ring:.2f}")


if __name__ == "__main__":
    main()
