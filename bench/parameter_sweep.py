"""What one card parameter governs: the outputs of finished runs of a card at several values.

    .venv/bin/python bench/parameter_sweep.py RUN_DIR [RUN_DIR ...] --parameter k_adh|mu_r|mu_s --out DIR

Each RUN_DIR is a ``shearlab run`` (one locus, as ``protocols/saved-preshear.yaml`` makes);
its card (``run.json``'s ``card``) gives the parameter's value; folders of runs that did not
finish are named and left out. The parameters and their axes are ``shearlab calibrate``'s
(``calibrate.PARAMETERS``): k_adh on a log10 axis (slopes per decade), the frictions on a
linear one (slopes per unit). For every output (ρb, τc, φlin, φe, σc) the script fits a line
against that axis over all runs and states the slope with its p-value, the spread between
seeds at one value (pooled sd), and the *authority*: the change of the fitted line over the
swept range divided by that spread. An output with authority below ~2 cannot tell the swept
values apart in one run; a calibration on it needs replicas or another output. Writes
``DIR/<parameter>_sweep.csv`` (the runs), ``DIR/<parameter>_authority.csv`` and
``DIR/<parameter>_sweep.md``; the last line printed names the output the parameter governs
most.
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
from shearlab.calibrate import PARAMETERS, line_inverse  # noqa: E402
from shearlab.material import Material  # noqa: E402

SWEPT = {"rho_b_kg_m3": "ρb [kg/m³]", "tau_c_kpa": "τc [kPa]", "phi_lin_deg": "φlin [°]",
         "phi_e_deg": "φe [°]", "sigma_c_kpa": "σc [kPa]"}
UNIT = {"k_adh": " [N/m^n]"}  # the frictions are dimensionless


def parameter_value(folder: Path, facts: dict, parameter: str) -> float:
    """The parameter as the run used it: its card as run (``run.json``'s ``card_values``); for
    a run of ``shearlab calibrate`` written before runs kept that, its calibration's
    ``evaluations.csv``; else the card file the run names."""
    attribute = PARAMETERS[parameter][0]
    if "card_values" in facts:
        return getattr(Material.from_dict(facts["card_values"], source=f"{folder}/run.json"), attribute)
    log = folder.parent.parent / "evaluations.csv"
    if log.exists():
        rows = pd.read_csv(log)
        row = rows[rows.folder == f"{folder.parent.name}/{folder.name}"]
        if len(row) == 1:
            return float(row[parameter].iloc[0])
    card = Path(facts["card"])
    return getattr(Material.from_yaml(card if card.is_absolute() else ROOT / card), attribute)


def sweep_table(run_dirs, parameter: str) -> pd.DataFrame:
    """One row per run: the parameter's value (card units, as the run used it:
    :func:`parameter_value`), seed, wall time and the outputs."""
    table = collect_replicas(run_dirs)
    values, wall = [], []
    for folder in map(Path, run_dirs):
        facts = json.loads((folder / "run.json").read_text())
        values.append(parameter_value(folder, facts, parameter))
        wall.append(facts.get("wall_time_s", math.nan))
    table.insert(1, parameter, values)
    table.insert(2, "wall_time_s", wall)
    return table.sort_values([parameter, "seed"]).reset_index(drop=True)


def authority(table: pd.DataFrame, parameter: str) -> pd.DataFrame:
    """Per output: slope per decade (log axis) or per unit (linear axis) of the parameter, its
    p-value, pooled seed sd and authority (|change over the range| / seed sd)."""
    rows = []
    values = table[parameter].to_numpy(dtype=float)
    x = np.log10(values) if PARAMETERS[parameter][2] == "log" else values
    span = x.max() - x.min()
    for output, label in SWEPT.items():
        y = table[output].to_numpy()
        ok = np.isfinite(y)
        fit = stats.linregress(x[ok], y[ok])
        groups = [g[output].dropna().to_numpy() for _, g in table.groupby(parameter)]
        dof = sum(len(g) - 1 for g in groups)
        pooled = math.sqrt(sum(((g - g.mean()) ** 2).sum() for g in groups) / dof) if dof > 0 else math.nan
        rows.append({"output": output, "label": label, "slope": fit.slope, "p_value": fit.pvalue,
                     "seed_sd": pooled, "change_over_range": fit.slope * span,
                     "authority": abs(fit.slope * span) / pooled if pooled > 0 else math.nan, "runs": int(ok.sum())})
    return pd.DataFrame(rows)


def inverse(table: pd.DataFrame, parameter: str, output: str, target: float) -> dict:
    """Where the fitted line of ``output`` meets ``target`` (``calibrate.line_inverse``: the
    parameter value in card units with a 95 % interval). A surrogate for the calibration's
    first guess, not a calibration: it assumes the line holds between the swept values and
    says so by flagging a value outside them."""
    est = line_inverse(table[parameter], table[output], target, PARAMETERS[parameter][2] == "log")
    return {"output": output, "target": target, "value": est["value"], "low": est["low"], "high": est["high"],
            "inside_sweep": est["inside_runs"], "runs": est["runs"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--parameter", choices=sorted(PARAMETERS), required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--target", default=None, help="OUTPUT=VALUE, e.g. phi_lin_deg=46.7: the parameter "
                                                       "value where the fitted line meets it (printed last)")
    args = parser.parse_args()
    name = args.parameter
    per = "per decade of" if PARAMETERS[name][2] == "log" else "per unit of"
    args.out.mkdir(parents=True, exist_ok=True)
    finished = [d for d in args.runs if (d / "flow_properties.csv").is_file() and (d / "run.json").is_file()]
    for folder in sorted(set(args.runs) - set(finished)):
        print(f"{folder}: not finished (no flow_properties.csv; a stopped run says why at its end), left out")
    table = sweep_table(finished, name)
    power = authority(table, name)
    table.to_csv(args.out / f"{name}_sweep.csv", index=False)
    power.to_csv(args.out / f"{name}_authority.csv", index=False)
    lines = [f"# What {name} governs", "", f"| {name}{UNIT.get(name, '')} | seed | " + " | ".join(SWEPT.values()) + " | wall time [s] |",
             "|---|---|" + "---|" * len(SWEPT) + "---|"]
    for row in table.itertuples():
        lines.append(f"| {getattr(row, name):.3g} | {row.seed} | " + " | ".join(f"{getattr(row, o):.2f}" for o in SWEPT)
                     + f" | {row.wall_time_s:.0f} |")
    lines += ["", f"| output | slope {per} {name} | p | seed sd | change over the range | authority |",
              "|---|---|---|---|---|---|"]
    for row in power.itertuples():
        lines.append(f"| {row.label} | {row.slope:+.3g} | {row.p_value:.3g} | {row.seed_sd:.3g} | "
                     f"{row.change_over_range:+.3g} | {row.authority:.2f} |")
    (args.out / f"{name}_sweep.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if power["authority"].isna().all():
        print(f"no {name} value has two seeds yet: the seed spread, and with it the authority, is unknown")
        return
    best = power.loc[power["authority"].idxmax()]
    print(f"{name} governs {best.output} most: authority {best.authority:.2f} "
          f"(change {best.change_over_range:+.3g} over the range against a seed sd of {best.seed_sd:.3g})")
    if args.target:
        output, _, value = args.target.partition("=")
        if output not in SWEPT or not value:
            parser.error(f"--target {args.target}: allowed OUTPUT=VALUE with OUTPUT one of {', '.join(SWEPT)}")
        est = inverse(table, name, output, float(value))
        (args.out / f"{name}_for_{output}.json").write_text(json.dumps(est, indent=1) + "\n")
        where = "inside" if est["inside_sweep"] else "OUTSIDE (an extrapolation)"
        print(f"{output} = {est['target']:g} at {name} = {est['value']:.3g} [95 %: {est['low']:.3g}, "
              f"{est['high']:.3g}], {where} the swept range, from {est['runs']} runs")


if __name__ == "__main__":
    main()
