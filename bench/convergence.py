"""Does a quicker run give the same shear points? Time step halved, stiffness scaled.

    .venv/bin/python bench/convergence.py [--variants a,b] [--seeds 1,2] [--jobs 2] [--out reports/convergence]

The 8 % mc card in the stability bench's small cell (``bench/stability.py``: Ri 25, Ro 50 mm,
16 mm fill, 50 mm/s, short stages), as a saved-preshear locus at 38.7 kPa, for each variant
and seed (the seed draws the filling; seeds give the replica spread):

* ``reference``: stiffness × 0.1 (quick fidelity's scaling), dt safety 0.5;
* ``dt-half``: the same with dt safety 0.25 (issue 5: halving dt must move the shear points
  less than the replica spread);
* ``stiffness-1``, ``stiffness-0.01``: stiffness × 1 and × 0.01 (with k_adh scaled alike, which
  keeps the pull-off force of a contact at a given maximum force: ``shearlab.run.scaled_material``).

Per variant: the shear points' mean and spread over the seeds, and the largest difference of
each shear point's τ from the reference against the reference's spread. A run that stops (too
soft for the load) is shown with its message. The last line is the verdict for dt.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from shearlab.errors import InputError, SimulationError  # noqa: E402
from shearlab.material import Material  # noqa: E402
from shearlab.protocol import YieldLocusTest  # noqa: E402
from shearlab.tasks import run_tasks  # noqa: E402
from stability import CARD, CELL, FIDELITY, SIGMA_PRE_KPA, STAGES, _markdown  # noqa: E402

VARIANTS = {
    "reference": {},
    "dt-half": {"dt_safety": 0.25},
    "stiffness-1": {"stiffness_scale": 1.0},
    "stiffness-0.01": {"stiffness_scale": 0.01},
}
FRACTIONS = (0.3, 0.5, 0.7)


def run_one(task: tuple[str, int]) -> dict:
    variant, seed = task
    fidelity = replace(FIDELITY, name=variant, **VARIANTS[variant])
    row = {"variant": variant, "seed": seed, **VARIANTS[variant]}
    t0 = time.perf_counter()
    try:
        test = YieldLocusTest(sigma_pre_kpa=SIGMA_PRE_KPA, sigma_sh_fractions=FRACTIONS, mode="saved-preshear",
                              stage_options=STAGES, name=f"convergence {variant}")
        result = test.run(Material.from_yaml(CARD), CELL, fidelity, seed=seed)
    except (InputError, SimulationError) as error:
        row.update(outcome="stopped", message=str(error).splitlines()[0], wall_time_s=time.perf_counter() - t0)
        return row
    points = result.shear_points
    shear = points[points.kind == "shear"].reset_index(drop=True)
    pre = points[points.kind == "preshear"].iloc[0]
    row.update(outcome="locus", wall_time_s=time.perf_counter() - t0, dt_s=result.facts["dt_s"],
               steps=result.facts["steps"], tau_pre_kpa=float(pre.tau_kpa),
               **{f"tau_{k + 1}_kpa": float(t) for k, t in enumerate(shear.tau_kpa)},
               **{f"sigma_{k + 1}_kpa": float(s) for k, s in enumerate(shear.sigma_kpa)})
    if result.locus is not None:
        row.update(phi_lin_deg=result.locus.phi_lin_deg, phi_e_deg=result.locus.phi_e_deg,
                   tau_c_kpa=result.locus.tau_c_kpa)
    return row


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per variant: mean and spread (sample std over seeds) of each τ, and the largest
    |mean τ - reference mean τ| over the points, in units of the reference spread."""
    taus = ["tau_pre_kpa"] + [f"tau_{k + 1}_kpa" for k in range(len(FRACTIONS))]
    ok = runs[runs.outcome == "locus"]
    ref = ok[ok.variant == "reference"]
    ref_mean = ref[taus].mean()
    ref_spread = ref[taus].std(ddof=1)
    rows = []
    for variant in VARIANTS:
        group = ok[ok.variant == variant]
        row = {"variant": variant, "runs": int((runs.variant == variant).sum()), "loci": len(group),
               "wall_time_s": float(runs[runs.variant == variant].wall_time_s.mean())}
        if len(group):
            diff = (group[taus].mean() - ref_mean).abs()
            row.update({f"{t}": float(group[t].mean()) for t in taus})
            row.update({f"{t}_spread": float(group[t].std(ddof=1)) if len(group) > 1 else float("nan") for t in taus})
            row["max_diff_kpa"] = float(diff.max())
            row["max_diff_over_ref_spread"] = float((diff / ref_spread).max())
            for name in ("phi_lin_deg", "phi_e_deg", "tau_c_kpa"):
                if name in group:
                    row[name] = float(group[name].mean())
        else:
            row["message"] = "; ".join(sorted(set(runs[runs.variant == variant].message.dropna())))[:200]
        rows.append(row)
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "convergence")
    args = parser.parse_args()
    variants = [v for v in args.variants.split(",") if v]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"--variants: unknown {unknown}; allowed {list(VARIANTS)}")
    seeds = [int(s) for s in args.seeds.split(",")]
    runs_dir = args.out / "runs"  # one file per finished run: a rerun skips it
    runs_dir.mkdir(parents=True, exist_ok=True)
    rows, todo = [], {}
    for variant in variants:
        for seed in seeds:
            path = runs_dir / f"{variant}-seed{seed}.json"
            if path.exists():
                rows.append(json.loads(path.read_text()))
            else:
                todo[(variant, seed)] = (variant, seed)
    t0 = time.perf_counter()
    for key, row in run_tasks(run_one, todo, jobs=args.jobs):
        (runs_dir / f"{key[0]}-seed{key[1]}.json").write_text(json.dumps(row, indent=1, default=float))
        rows.append(row)
        print(f"{key[0]:15s} seed {key[1]}  {row['outcome']:7s} {row['wall_time_s']:7.1f} s  {row.get('message', '')[:100]}",
              flush=True)
    runs = pd.DataFrame(rows)
    runs.to_csv(args.out / "convergence_runs.csv", index=False)
    table = summary(runs)
    table.to_csv(args.out / "convergence.csv", index=False)
    (args.out / "convergence.md").write_text(_markdown(table))
    print(table.to_string(index=False))
    dt = table[table.variant == "dt-half"]
    if len(dt) and "max_diff_over_ref_spread" in dt and np.isfinite(dt.max_diff_over_ref_spread.iloc[0]):
        ratio = float(dt.max_diff_over_ref_spread.iloc[0])
        print(f"convergence: halving dt moves the shear points by at most {ratio:.2f} reference spreads "
              f"({'inside' if ratio < 1 else 'outside'} the replica spread); "
              f"{time.perf_counter() - t0:.0f} s in this call")


if __name__ == "__main__":
    main()
