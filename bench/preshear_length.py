"""Does preshearing longer move the locus? Paired runs: the same fillings, two preshear lengths.

    .venv/bin/python bench/preshear_length.py CALIBRATION_DIR TRIAL_DIR [--slope-kpa-per-mm 0.087]

CALIBRATION_DIR is a ``shearlab calibrate`` output: its final point's runs (as
``preshear_criterion.py --final-point`` takes them) stopped their preshear at the protocol's
steady test, between 10 and 40 mm at quick fidelity. TRIAL_DIR holds ``shearlab run`` folders
of the calibrated card with the same fidelity and seeds but another protocol (such as
``protocols/saved-preshear-40mm.yaml``, a fixed 40 mm). A seed fills the cell the same way in
both (to round-off), so a pair's difference is free of the part of the between-filling
scatter the packing fixes; the rest (the chaotic divergence of the runs once they part) stays.

Printed per seed: the stop displacement of each preshear, the preshear τ and bulk density,
τc, φe, φlin, whether the top shear point lies above the preshear τ; how closely the trial
repeats the calibration run's filling and in which stage the two part (``where_parted``:
a pair shares its filling, and after it only what the filling fixes); then the paired mean
differences with their standard errors, a paired t-test (scipy.stats) and the correlation
between the pair over seeds (how much of the between-filling scatter pairing removes), and
τc's difference against the one the between-seed line predicts (``--slope-kpa-per-mm`` times
the extra displacement; the figure of ``reports/bench/preshear_creep.txt``).

The last line is τc's mean paired difference.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from preshear_criterion import final_point_runs, recorded_runs  # noqa: E402

OUTPUTS = ("tau_c_kpa", "phi_e_deg", "phi_lin_deg", "sigma_1_kpa", "tau_pre_kpa", "rho_b_kg_m3")


def describe(run: dict) -> dict:
    """One run's seed, preshear stop and locus outputs."""
    folder = run["folder"]
    facts = json.loads((folder / "run.json").read_text())
    locus = json.loads((folder / "evaluation.json").read_text())["loci"][0]
    row = {"seed": int(facts["seed"]), "folder": folder,
           "stop_mm": float(run["frames"][-1].shear_displacement_mm.iloc[-1]) - run["start_mm"],
           "steady": bool(next(s for s in facts["stages"] if s["kind"] == "preshear")["reached"]),
           "above": run["flagged"], "wall_time_s": float(facts["wall_time_s"])}
    row.update({name: float(locus[name]) for name in OUTPUTS})
    return row


def where_parted(base: Path, trial: Path) -> tuple[float, str]:
    """How closely the trial repeats the base run: the largest relative difference of the
    kinetic energy over the filling (the shared part of the pair), and the first stage whose
    lid height differs by more than 1e-6 relative ('none' if the trial repeats the base run
    up to its preshear stop). DEM is chaotic: a difference in the last digits (another Numba
    or LLVM build, say) grows to the scatter between fillings within a stage."""
    a, b = (pd.read_csv(f / "records.csv") for f in (base, trial))
    fill = [r[r.stage == "fill"].kinetic_energy_j.to_numpy() for r in (a, b)]
    n = min(map(len, fill))
    fill_diff = float(np.max(np.abs(fill[0][:n] - fill[1][:n]) / np.maximum(np.abs(fill[0][:n]), 1e-300)))
    for stage in ("fill", "consolidate", "preshear-0"):
        h = [r[r.stage == stage].lid_height_mm.to_numpy() for r in (a, b)]
        n = min(map(len, h))
        if n and np.max(np.abs(h[0][:n] - h[1][:n]) / np.abs(h[0][:n])) > 1e-6:
            return fill_diff, stage
    return fill_diff, "none"


def main() -> None:
    from scipy import stats

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("calibration", type=Path)
    parser.add_argument("trial", type=Path)
    parser.add_argument("--slope-kpa-per-mm", type=float, default=0.087,
                        help="τc's line on the stop displacement between seeds (preshear_creep.txt)")
    args = parser.parse_args()
    base = {r["seed"]: r for r in map(describe, recorded_runs(final_point_runs(args.calibration)))}
    trial = {r["seed"]: r for r in map(describe, recorded_runs([args.trial]))}
    seeds = sorted(set(base) & set(trial))
    if not seeds:
        sys.exit(f"no seed in both {args.calibration} and {args.trial}")
    rows = []
    for s in seeds:
        b, t = base[s], trial[s]
        fill_differs, parted_in = where_parted(b["folder"], t["folder"])
        row = {"seed": s, "stop_mm": round(b["stop_mm"], 1), "trial_stop_mm": round(t["stop_mm"], 1),
               "trial_steady": t["steady"], "fill_differs": f"{fill_differs:.0e}", "parted_in": parted_in,
               "above": f"{b['above']:d}->{t['above']:d}"}
        for name in OUTPUTS:
            row[name] = f"{b[name]:.2f}->{t[name]:.2f}"
        rows.append(row)
    print(pd.DataFrame(rows).to_string(index=False))
    print(f"wall time per run: {np.mean([base[s]['wall_time_s'] for s in seeds]):.0f} s -> "
          f"{np.mean([trial[s]['wall_time_s'] for s in seeds]):.0f} s (means over {len(seeds)} seeds)")
    for name in OUTPUTS:
        d = np.array([trial[s][name] - base[s][name] for s in seeds])
        b = np.array([base[s][name] for s in seeds])
        t = np.array([trial[s][name] for s in seeds])
        p = stats.ttest_rel(t, b).pvalue if len(seeds) > 1 else float("nan")
        r = float(np.corrcoef(b, t)[0, 1]) if len(seeds) > 2 else float("nan")
        print(f"{name}: paired difference {d.mean():+.3f} ± {d.std(ddof=1) / np.sqrt(len(d)):.3f} (se), p {p:.2g}; "
              f"sd over seeds {b.std(ddof=1):.3f} -> {t.std(ddof=1):.3f}; r between the pair {r:+.2f}")
    extra = np.array([trial[s]["stop_mm"] - base[s]["stop_mm"] for s in seeds])
    d_tau = np.array([trial[s]["tau_c_kpa"] - base[s]["tau_c_kpa"] for s in seeds])
    print(f"top shear point above the preshear τ: {sum(base[s]['above'] for s in seeds)} -> "
          f"{sum(trial[s]['above'] for s in seeds)} of {len(seeds)}")
    print(f"extra preshear: {extra.mean():.1f} mm on average; τc predicted by the between-seed line "
          f"{args.slope_kpa_per_mm * extra.mean():+.2f} kPa")
    if len(seeds) > 2 and np.ptp(extra) > 0:
        line = stats.linregress(extra, d_tau)
        print(f"τc's paired difference against the extra displacement: {line.slope:+.3f} kPa per mm "
              f"(r² {line.rvalue ** 2:.2f}, p {line.pvalue:.2g})")
    print(f"τc paired difference: {d_tau.mean():+.2f} ± {d_tau.std(ddof=1) / np.sqrt(len(d_tau)):.2f} kPa "
          f"over {len(seeds)} seeds")


if __name__ == "__main__":
    main()
