"""What k_adh governs: the outputs of finished runs of one card at several k_adh.

    .venv/bin/python bench/k_adh_sweep.py RUN_DIR [RUN_DIR ...] --out DIR

Each RUN_DIR is a ``shearlab run`` (one locus, as ``protocols/saved-preshear.yaml`` makes);
its card (``run.json``'s ``card``) gives k_adh; folders of runs that did not finish are
named and left out. For every output (ρb, τc, φlin, φe,
σc) the script fits a line against log10 k_adh over all runs and states the slope with its
p-value, the spread between seeds at one k_adh (pooled sd), and the *authority*: the change
of the fitted line over the swept range divided by that spread. An output with authority
below ~2 cannot tell the swept k_adh apart in one run; a calibration on it needs replicas
or another output. Writes ``DIR/k_adh_sweep.csv`` (the runs), ``DIR/k_adh_authority.csv``
and ``DIR/k_adh_sweep.md``; the last line printed names the output k_adh governs most.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shearlab.analysis.replicas import collect_replicas  # noqa: E402
from shearlab.material import Material  # noqa: E402

SWEPT = {"rho_b_kg_m3": "ρb [kg/m³]", "tau_c_kpa": "τc [kPa]", "phi_lin_deg": "φlin [°]",
         "phi_e_deg": "φe [°]", "sigma_c_kpa": "σc [kPa]"}


def sweep_table(run_dirs) -> pd.DataFrame:
    """One row per run: k_adh (N/m^n, from its card), seed, wall time and the outputs."""
    table = collect_replicas(run_dirs)
    k_adh, wall = [], []
    for folder in map(Path, run_dirs):
        facts = json.loads((folder / "run.json").read_text())
        card = Path(facts["card"])
        k_adh.append(Material.from_yaml(card if card.is_absolute() else ROOT / card).k_adh)
        wall.append(facts.get("wall_time_s", math.nan))
    table.insert(1, "k_adh", k_adh)
    table.insert(2, "wall_time_s", wall)
    return table.sort_values(["k_adh", "seed"]).reset_index(drop=True)


def authority(table: pd.DataFrame) -> pd.DataFrame:
    """Per output: slope per decade of k_adh, its p-value, pooled seed sd and authority."""
    rows = []
    x = np.log10(table["k_adh"].to_numpy())
    span = x.max() - x.min()
    for output, label in SWEPT.items():
        y = table[output].to_numpy()
        ok = np.isfinite(y)
        fit = stats.linregress(x[ok], y[ok])
        groups = [g[output].dropna().to_numpy() for _, g in table.groupby("k_adh")]
        dof = sum(len(g) - 1 for g in groups)
        pooled = math.sqrt(sum(((g - g.mean()) ** 2).sum() for g in groups) / dof) if dof > 0 else math.nan
        rows.append({"output": output, "label": label, "slope_per_decade": fit.slope, "p_value": fit.pvalue,
                     "seed_sd": pooled, "change_over_range": fit.slope * span,
                     "authority": abs(fit.slope * span) / pooled if pooled > 0 else math.nan, "runs": int(ok.sum())})
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    finished = [d for d in args.runs if (d / "flow_properties.csv").is_file() and (d / "run.json").is_file()]
    for folder in sorted(set(args.runs) - set(finished)):
        print(f"{folder}: not finished (no flow_properties.csv; a stopped run says why at its end), left out")
    table = sweep_table(finished)
    power = authority(table)
    table.to_csv(args.out / "k_adh_sweep.csv", index=False)
    power.to_csv(args.out / "k_adh_authority.csv", index=False)
    lines = ["# What k_adh governs", "", "| k_adh [N/m^n] | seed | " + " | ".join(SWEPT.values()) + " | wall time [s] |",
             "|---|---|" + "---|" * len(SWEPT) + "---|"]
    for row in table.itertuples():
        lines.append(f"| {row.k_adh:.3g} | {row.seed} | " + " | ".join(f"{getattr(row, o):.2f}" for o in SWEPT)
                     + f" | {row.wall_time_s:.0f} |")
    lines += ["", "| output | slope per decade of k_adh | p | seed sd | change over the range | authority |",
              "|---|---|---|---|---|---|"]
    for row in power.itertuples():
        lines.append(f"| {row.label} | {row.slope_per_decade:+.3g} | {row.p_value:.3g} | {row.seed_sd:.3g} | "
                     f"{row.change_over_range:+.3g} | {row.authority:.2f} |")
    (args.out / "k_adh_sweep.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if power["authority"].isna().all():
        print("no k_adh has two seeds yet: the seed spread, and with it the authority, is unknown")
        return
    best = power.loc[power["authority"].idxmax()]
    print(f"k_adh governs {best.output} most: authority {best.authority:.2f} "
          f"(change {best.change_over_range:+.3g} over the range against a seed sd of {best.seed_sd:.3g})")


if __name__ == "__main__":
    main()
