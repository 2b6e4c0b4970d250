"""What a second thread buys on this host: the engine's 2/1-thread speed-up next to the host's.

    .venv/bin/python bench/host_threads.py [--sizes 4000,16000]

1. The host: three Numba kernels at 1 and 2 threads, each thread on its own half of the
   work: a compute-bound loop (registers only), a stream over 2 MB per thread (beyond the
   512 KiB L2 of a core here, inside the shared L3) and a stream over 16 MB per thread
   (memory). Their 2/1 speed-ups bound what any code gets from the second core for work of
   that kind.
2. The engine: the peer bed (``../shared/peer-bench``, Hertz–Mindlin + rolling, as in
   ``bench/engine.py``) as two scenes, one at 1 thread and one at 2, advanced in alternating
   blocks in one process (100 steps at N = 4000, 30 at 16000), so that the host's drift
   (tens of percent between minutes on this shared machine) falls on both alike; the
   speed-up is the ratio of their summed times, printed with the quartiles of the
   per-block ratios.

Both run on the engine's threading layer (OpenMP; ``shearlab.engine`` is imported first: the
layer is fixed by the first parallel kernel of a process, and Numba's default workqueue
layer costs a two-thread N = 4000 step most of its gain). The last line is the engine's
speed-up per size.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

# first: the engine chooses Numba's threading layer (OpenMP) on import, and the layer is fixed
# by the first parallel kernel that runs; the host kernels below must run on the same one
import shearlab.engine  # noqa: E402,F401


@njit(parallel=True)
def _compute(iterations):
    out = np.zeros(2)
    for half in prange(2):
        x = 1.0 + half
        for _ in range(iterations):
            x = x * 0.999999 + 1.0 / (x + 1.0)
        out[half] = x
    return out


@njit(parallel=True)
def _stream(a, b, sweeps):
    half = a.size // 2
    for _ in range(sweeps):
        for part in prange(2):
            for i in range(part * half, (part + 1) * half):
                b[i] = a[i] * 1.0001 + b[i]


def host_speedups() -> dict:
    """2/1-thread speed-ups of the three host kernels (median of three timings each)."""
    small = np.ones(2 * 131072)  # 1 MB per thread and array: 2 MB per thread
    big = np.ones(2 * 1048576)  # 8 MB per thread and array: 16 MB per thread
    small_b, big_b = np.zeros_like(small), np.zeros_like(big)
    _compute(10)
    _stream(small, small_b, 1)
    cases = {"compute": lambda: _compute(20_000_000),
             "stream 2 MB per thread (L3)": lambda: _stream(small, small_b, 400),
             "stream 16 MB per thread (memory)": lambda: _stream(big, big_b, 40)}
    times = {}
    for threads in (1, 2):
        numba.set_num_threads(threads)
        for name, run in cases.items():
            runs = []
            for _ in range(3):
                t0 = time.perf_counter()
                run()
                runs.append(time.perf_counter() - t0)
            times[name, threads] = float(np.median(runs))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return {name: times[name, 1] / times[name, 2] for name in cases}


def engine_speedup(size: int, steps: int, blocks: int) -> tuple[float, float, float, float, float]:
    """(1-thread rate, 2-thread rate in M particle-steps/s, speed-up of the summed times, and
    the quartiles of the per-block speed-ups) on the peer bed."""
    import engine as engine_bench
    from peers.bed import read_lammps_bed
    from peers.liggghts import PEER_BENCH_DIR

    bed = read_lammps_bed(PEER_BENCH_DIR / engine_bench.BEDS[size])
    scenes = {t: engine_bench.bed_scene(bed, engine_bench.hertz_mindlin(True), t) for t in (1, 2)}
    for scene in scenes.values():
        scene.advance(200)  # compiles; untimed
    spent = {1: [], 2: []}
    for block in range(blocks):
        for threads in ((1, 2) if block % 2 == 0 else (2, 1)):
            t0 = time.perf_counter()
            scenes[threads].advance(steps)
            spent[threads].append(time.perf_counter() - t0)
    one, two = np.array(spent[1]), np.array(spent[2])
    per_block = one / two
    rate = {t: size * steps * blocks / float(np.sum(spent[t])) / 1e6 for t in spent}
    return (rate[1], rate[2], float(one.sum() / two.sum()), float(np.percentile(per_block, 25)),
            float(np.percentile(per_block, 75)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="4000,16000")
    parser.add_argument("--blocks", type=int, default=40)
    args = parser.parse_args()
    if numba.config.NUMBA_NUM_THREADS < 2:
        raise SystemExit("needs 2 threads: unset NUMBA_NUM_THREADS or set it to 2 or more")
    for name, speedup in host_speedups().items():
        print(f"host  {name:34s} 2/1 threads {speedup:.2f}x")
    results = []
    for size in (int(s) for s in args.sizes.split(",")):
        one, two, speedup, low, high = engine_speedup(size, 100 if size <= 4000 else 30, args.blocks)
        print(f"engine N={size:6d}: 1 thread {one:.2f}, 2 threads {two:.2f} M particle-steps/s; "
              f"per block 2/1 quartiles {low:.2f}-{high:.2f}")
        results.append(f"N={size} {speedup:.2f}x")
    print("engine 2/1 threads, alternating in one process: " + ", ".join(results))


if __name__ == "__main__":
    main()
