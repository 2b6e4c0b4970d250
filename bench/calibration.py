"""Does ``shearlab calibrate`` recover a k_adh it knows? A synthetic target at quick fidelity.

    NUMBA_NUM_THREADS=1 .venv/bin/python bench/calibration.py [--card materials/copper-ore-8mc.yaml]
        [--factor 3] [--output tau_c_kpa] [--search-replicas 3] [--replicas 2] [--jobs 2]
        [--out reports/calibration/synthetic]

1. The target: the card as it is, through the shipped saved-preshear protocol at its
   consolidation stress, quick fidelity, the mean of ``--output`` (τc by default) over seeds
   1 … ``--search-replicas``.
2. The search: the same card with k_adh divided by ``--factor``, bounds card/10 … card×10,
   each point the mean over the same seeds, 10 % tolerance on τc (1° on an angle),
   ``--replicas`` more seeds at the end.
3. The figure: the recovered k_adh against the known one, in units of the stated uncertainty,
   and the wall time. The tiny test cell of the suite cannot do this (its τc is noise:
   ``tests/ringshear/test_calibrate.py``); the quick cell's replica spread of τc is ~5 %
   (``reports/convergence/``).

Every run is kept in ``--out`` (a rerun reuses finished runs).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shearlab.calibrate import CalibrationTarget, calibrate, parameters_for  # noqa: E402
from shearlab.fidelity import Fidelity  # noqa: E402
from shearlab.material import Material  # noqa: E402
from shearlab.protocol import load_protocol  # noqa: E402
from shearlab.run import run_test  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--card", type=Path, default=ROOT / "materials" / "copper-ore-8mc.yaml")
    parser.add_argument("--factor", type=float, default=3.0, help="start at k_adh / factor")
    parser.add_argument("--output", default="tau_c_kpa", choices=("tau_c_kpa", "phi_lin_deg", "phi_e_deg"))
    parser.add_argument("--replicas", type=int, default=2)
    parser.add_argument("--search-replicas", type=int, default=3, help="seeds averaged per point")
    parser.add_argument("--max-evaluations", type=int, default=8)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "calibration" / "synthetic")
    args = parser.parse_args()
    t0 = time.perf_counter()
    card = Material.from_yaml(args.card)
    fidelity = Fidelity.load("quick")
    test = load_protocol(ROOT / "protocols" / "saved-preshear.yaml", card)
    values = []
    for seed in range(1, args.search_replicas + 1):
        target_dir = args.out / f"target-seed{seed}"
        resume = (target_dir / "checkpoint.pkl").exists()
        made = run_test(test, card, fidelity=fidelity, out=target_dir, seed=seed, jobs=args.jobs, resume=resume)
        values.append(float(getattr(made.locus, args.output)))
        print(f"  target run, seed {seed}: {args.output} {values[-1]:.3f}", flush=True)
    value = sum(values) / len(values)
    target = CalibrationTarget(test.sigma_pre_kpa, {args.output: value},
                               f"shearlab itself ({args.card.name}, mean of seeds 1-{args.search_replicas})")
    start = card.with_(k_adh=card.k_adh / args.factor)
    params = parameters_for(start, ["k_adh"], {"k_adh": (card.k_adh / 10.0, card.k_adh * 10.0)})
    result = calibrate(start, test, target, params, fidelity, out=args.out / "search",
                       max_evaluations=args.max_evaluations, replicas=args.replicas, seed=1, jobs=args.jobs,
                       search_replicas=args.search_replicas,
                       progress=lambda row: print(f"  run {row['index']} ({row['role']}, seed {row['seed']}): "
                                                  f"k_adh {row['k_adh']:.3e} → {args.output} "
                                                  f"{row[args.output]:.3f}", flush=True))
    k, true_k, sigma = result.parameters["k_adh"], card.k_adh, result.uncertainty["k_adh"]
    print(f"target {args.output} = {value:.3f} (k_adh {true_k:.3e}); {result.message or 'converged'}")
    print(f"replicas: {result.facts['replicas'][args.output]}")
    off = f"{(k - true_k) / sigma:+.2f} σ" if sigma else "no uncertainty"
    print(f"calibration: recovered k_adh {k:.3e} against {true_k:.3e} ({math.log(k / true_k):+.3f} in ln, {off}); "
          f"{result.facts['evaluations']} points × {args.search_replicas} seeds + {args.replicas} replicas, "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
