"""Engine benchmark: shearlab against LIGGGHTS 3.8 on the shared reference bed.

    .venv/bin/python bench/engine.py            # N = 4000 and 16000, 1 and 2 threads
    .venv/bin/python bench/engine.py --quick    # N = 4000 only, short runs (< 60 s)
    .venv/bin/python bench/engine.py --json out.json

The scene is ``../shared/peer-bench`` (README there): polydisperse copper-ore spheres,
periodic x/y, a bottom plane sliding along +x at 0.05 m/s, a fixed lid, Hertz-Mindlin with
tangential history and rolling friction (LIGGGHTS ``epsd2``: Ai et al. type C without the
dashpot), e = 0.5, μ 0.35 (particles) / 0.7 (walls), μr 0.3, dt = 1e-7 s, skin 0.5 mm.
Both codes run untimed settling steps, then the timed run. shearlab's compile time is
printed apart and kept out of the timed figure.

It also times (shearlab only) the copper-ore MEPA + rolling scene of the seed (LIGGGHTS
cannot run MEPA) and a frictional-only scene, to show what a scene's specialised kernel
costs, and measures the resident memory per particle at 100 000 particles.

Every figure is the median of ``--repeat`` runs (default 3; 1 with ``--quick``), the two
codes alternating, because a shared 2-core machine's speed drifts by tens of percent between
minutes. The last line is the ratio of the medians shearlab / LIGGGHTS at equal cores
(N = 4000, 2 cores when LIGGGHTS is available).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from peers.bed import read_lammps_bed  # noqa: E402
from peers.liggghts import PEER_BENCH_DIR, ensure_liggghts, run_liggghts_bed  # noqa: E402

from shearlab.engine import ContactLaw, Scene, plane  # noqa: E402
from shearlab.run import compile_target, processor_model  # noqa: E402

BEDS = {4000: "bed_N4000.lmp", 16000: "bed_N16000xy.lmp"}
ZLID = 0.15468
DT = 1e-7
SKIN = 5e-4
E_MOD, NU, REST, MU_PP, MU_PW, MU_R = 119e9, 0.34, 0.5, 0.35, 0.7, 0.3
TABLE1_8MC = dict(k1=4.75e8, k2=2.37e9, k_adh=5.93e8, n=1.5)


def rss_bytes() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def bed_scene(bed: dict, law: ContactLaw, threads: int, lid: float = ZLID) -> Scene:
    wall_law = law.with_(mu_s=MU_PW, k_adh=0.0) if law.normal == "mepa" else law.with_(mu_s=MU_PW)
    walls = [plane((0, 0, 0), (0, 0, 1), law=wall_law, velocity=(0.05, 0, 0), name="bottom"),
             plane((0, 0, lid), (0, 0, -1), law=wall_law, name="lid")]
    return Scene(bed["radius"], bed["pos"], density=bed["density"], law=law, walls=walls,
                 periodic=(bed["hi"][0] - bed["lo"][0], bed["hi"][1] - bed["lo"][1], 0.0),
                 dt=DT, skin=SKIN, threads=threads, max_stress=2e4)


def hertz_mindlin(rolling: bool = True) -> ContactLaw:
    return ContactLaw("hertz", youngs_modulus=E_MOD, poisson_ratio=NU, restitution=REST,
                      mu_s=MU_PP, mu_r=MU_R if rolling else 0.0)


def time_shearlab(bed: dict, law: ContactLaw, threads: int, settle: int, steps: int) -> dict:
    t0 = time.perf_counter()
    scene = bed_scene(bed, law, threads)
    scene.advance(settle)  # compiles on first use; untimed like the peer's settling run
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    samples = scene.advance(steps, sample_every=steps)
    elapsed = time.perf_counter() - t1
    n = scene.n
    pair_contacts = int(scene.in_contact[: scene.n_pairs].sum())
    return {
        "particles": n, "threads": threads, "steps": steps, "seconds": elapsed,
        "setup_and_compile_s": setup,
        "particle_steps_per_s": n * steps / elapsed,
        "contacts_per_particle": 2.0 * pair_contacts / n,
        "kinetic_energy_j": float(samples.kinetic_energy_j.iloc[-1]),
        "rebuilds": scene.rebuilds, "physics": scene.physics,
    }


def memory_per_particle(bed4000: dict) -> dict:
    """Resident memory of a 100 000-particle scene (the 4000 bed tiled 5 × 5), per particle,
    above the interpreter with compiled kernels loaded."""
    law = hertz_mindlin()
    small = bed_scene(bed4000, law, threads=numba.get_num_threads())
    small.advance(2)
    del small
    lx, ly = bed4000["hi"][0] - bed4000["lo"][0], bed4000["hi"][1] - bed4000["lo"][1]
    tiles = [(i, j) for i in range(5) for j in range(5)]
    pos = np.vstack([bed4000["pos"] + [i * lx, j * ly, 0] for i, j in tiles])
    big = {"radius": np.tile(bed4000["radius"], 25), "density": np.tile(bed4000["density"], 25),
           "pos": pos, "lo": bed4000["lo"], "hi": np.array([5 * lx, 5 * ly, bed4000["hi"][2]])}
    before = rss_bytes()
    scene = bed_scene(big, law, threads=numba.get_num_threads())
    scene.advance(20)
    after = rss_bytes()
    return {"particles": scene.n, "rss_before_mb": before / 2**20, "rss_after_mb": after / 2**20,
            "bytes_per_particle": (after - before) / scene.n}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 4000 only, short runs")
    parser.add_argument("--json", type=Path, help="write every figure to this JSON file")
    parser.add_argument("--no-peer", action="store_true", help="do not run LIGGGHTS")
    parser.add_argument("--repeat", type=int, default=None, help="runs per figure (median)")
    parser.add_argument("--install-peer", action="store_true",
                        help="apt-get install liggghts and openmpi-bin when missing (root)")
    args = parser.parse_args()

    sizes = [4000] if args.quick else [4000, 16000]
    repeat = args.repeat or (1 if args.quick else 3)
    settle = 500 if args.quick else 2000
    steps = {4000: 3000 if args.quick else 15000, 16000: 4000}
    max_threads = min(2, numba.config.NUMBA_NUM_THREADS)
    peer = not args.no_peer and ensure_liggghts(install=args.install_peer)
    results: dict = {"numba": numba.__version__, "threading_layer": None, "runs": [], "peer": [],
                     "specialisation": {}, "memory": None, "processor": processor_model(),
                     "compiled_for": compile_target()}
    print(f"shearlab engine benchmark ({'quick' if args.quick else 'full'}); LIGGGHTS "
          f"{'available' if peer else 'not run'}; up to {max_threads} threads; "
          f"{results['processor']}, compiled for {results['compiled_for']}")

    def median_run(runs: list[dict], key: str) -> dict:
        ordered = sorted(runs, key=lambda r: r[key])
        chosen = dict(ordered[len(ordered) // 2])
        chosen["all_" + key] = [r[key] for r in runs]
        return chosen

    for n in sizes:
        bed = read_lammps_bed(PEER_BENCH_DIR / BEDS[n])
        for threads in range(1, max_threads + 1):
            ours, theirs = [], []
            for _ in range(repeat):
                ours.append(time_shearlab(bed, hertz_mindlin(), threads, settle, steps[n]))
                if peer:
                    lig = run_liggghts_bed(PEER_BENCH_DIR / BEDS[n], ZLID, settle, steps[n], cores=threads)
                    lig["particles"] = n
                    theirs.append(lig)
            run = median_run(ours, "particle_steps_per_s")
            results["runs"].append(run)
            results["threading_layer"] = numba.threading_layer()
            print(f"shearlab  N={n:6d} threads={threads}: {run['particle_steps_per_s'] / 1e6:6.2f} M "
                  f"particle-steps/s  (median of {repeat}: "
                  f"{', '.join(f'{v / 1e6:.2f}' for v in run['all_particle_steps_per_s'])}; "
                  f"{run['steps']} steps; setup+compile {run['setup_and_compile_s']:.1f} s; "
                  f"contacts/particle {run['contacts_per_particle']:.2f})", flush=True)
            if peer:
                lig = median_run(theirs, "particle_steps_per_s")
                results["peer"].append(lig)
                print(f"LIGGGHTS  N={n:6d} cores={threads}:   {lig['particle_steps_per_s'] / 1e6:6.2f} M "
                      f"particle-steps/s  (median of {repeat}: "
                      f"{', '.join(f'{v / 1e6:.2f}' for v in lig['all_particle_steps_per_s'])}; "
                      f"contacts/atom {lig.get('mean_contacts_per_atom', float('nan')):.2f})", flush=True)

    # what a scene's specialised kernel costs: MEPA + rolling (the seed) vs frictional only,
    # both timed from the same settled bed over the same steps (same contacts to start with)
    bed = read_lammps_bed(PEER_BENCH_DIR / BEDS[4000])
    mepa = ContactLaw("mepa", **TABLE1_8MC, restitution=REST, mu_s=MU_PP, mu_r=MU_R)
    for label, law in (("mepa+adhesion+rolling (seed Table 1, 8 % mc)", mepa),
                       ("hertz+friction+rolling (the peer's law)", hertz_mindlin()),
                       ("hertz+friction, no rolling", hertz_mindlin(rolling=False))):
        runs = [time_shearlab(bed, law, 1, 10, 1000 if args.quick else 3000) for _ in range(repeat)]
        run = median_run(runs, "particle_steps_per_s")
        results["specialisation"][label] = run
        print(f"shearlab  N=  4000 threads=1: {run['particle_steps_per_s'] / 1e6:6.2f} M "
              f"particle-steps/s  {label} ({run['rebuilds']} list rebuilds, contacts/particle "
              f"{run['contacts_per_particle']:.2f})", flush=True)

    if not args.quick:
        mem = memory_per_particle(bed)
        results["memory"] = mem
        print(f"memory: {mem['bytes_per_particle']:.0f} bytes per particle at {mem['particles']} "
              f"particles (RSS {mem['rss_before_mb']:.0f} -> {mem['rss_after_mb']:.0f} MB)")

    ours = {(r["particles"], r["threads"]): r["particle_steps_per_s"] for r in results["runs"]}
    if max_threads >= 2:
        scaling = ours[(4000, 2)] / ours[(4000, 1)]
        results["two_thread_speedup_n4000"] = scaling
        print(f"2 threads / 1 thread (N=4000): {scaling:.2f}x")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=str))
    if peer:
        theirs = {(r["particles"], r["procs"]): r["particle_steps_per_s"] for r in results["peer"]}
        ratios = {key: ours[key] / theirs[key] for key in theirs if key in ours}
        results["ratio"] = {f"N{k[0]}_cores{k[1]}": v for k, v in ratios.items()}
        if args.json:
            args.json.write_text(json.dumps(results, indent=1, default=str))
        key = (4000, max_threads)
        print("ratios shearlab/LIGGGHTS: " + ", ".join(f"N={k[0]} cores={k[1]}: {v:.2f}"
                                                       for k, v in sorted(ratios.items())))
        print(f"shearlab/LIGGGHTS particle-steps/s at N=4000, {key[1]} cores: {ratios[key]:.2f}")
    else:
        key = (4000, max_threads)
        print(f"shearlab particle-steps/s at N=4000, {key[1]} threads: {ours[key] / 1e6:.2f} M "
              f"(no LIGGGHTS in this run: no ratio)")


if __name__ == "__main__":
    main()
