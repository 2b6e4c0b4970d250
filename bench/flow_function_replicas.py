"""Replicated flow functions: are τc and φ smooth in σpre, and is one card weaker than another?

    .venv/bin/python bench/flow_function_replicas.py reports/flow-function/copper-ore-8mc \\
        reports/flow-function/copper-ore-5mc --out reports/flow-function

Each argument is a card's folder of replicas: ``seed-*/`` run folders of one flow-function
protocol (a run with a failed locus contributes its finished loci, and the report names the
one that did not finish) (``shearlab run CARD --protocol protocols/flow-function.yaml --seed K --out
FOLDER/seed-K``). For each card and output (τc, φlin, φe, σc, σ1, ffc, ρb) it writes the
per-level means and sample standard deviations and the lack-of-fit F test of a straight line
in σpre (and of a quadratic, for a bent curve) against the filling scatter, seeds as blocks (the loci of one flow function share
their filling; ``shearlab.analysis.replicas``); with two cards, Welch's
t per shared level (the second card minus the first). Outputs in ``--out``:
``replicas.csv`` (every locus of every replica), ``levels.csv``, ``smoothness.csv``,
``comparison.csv``, ``flow_function_replicas.md`` and ``.png``. The last line printed is the
smoothness verdict of τc and φlin per card.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shearlab.analysis.replicas import OUTPUTS, collect_replicas, compare_levels, lack_of_fit, level_summary  # noqa: E402

ALPHA = 0.05


def card_replicas(folder: Path) -> tuple[pd.DataFrame, list[str]]:
    """The card's replica table and a line per locus that did not finish. A flow function
    with a failed locus writes no table of its own; its finished loci keep theirs
    (``locus-*/flow_properties.csv``), and those are taken."""
    tables, missing = [], []
    for run in sorted(folder.glob("seed-*")):
        if (run / "flow_properties.csv").is_file():
            tables.append(collect_replicas([run]))
            facts = json.loads((run / "run.json").read_text()) if (run / "run.json").is_file() else {}
            missing += [f"{run.name}: locus at {locus['sigma_pre_kpa']:g} kPa did not finish: "
                        f"{locus['error'][:160]}" for locus in facts.get("failed_loci", [])]
            continue
        loci = sorted(p for p in run.glob("locus-*") if (p / "flow_properties.csv").is_file())
        unfinished = sorted(p.name for p in run.glob("locus-*") if not (p / "flow_properties.csv").is_file())
        missing += [f"{run.name}/{name}: did not finish (its run stopped; see the folder)" for name in unfinished]
        if loci:
            part = collect_replicas(loci)
            part["replica"] = run.name
            tables.append(part)
    if not tables:
        raise SystemExit(f"{folder}: no finished seed-*/ run folder (flow_properties.csv) there")
    table = pd.concat(tables, ignore_index=True)
    table.insert(0, "card", folder.name)
    return table, missing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cards", nargs="+", type=Path, help="a card's folder of seed-*/ runs")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    found = {folder.name: card_replicas(folder) for folder in args.cards}
    tables = {name: table for name, (table, _) in found.items()}
    missing = {name: lines for name, (_, lines) in found.items()}
    everything = pd.concat(tables.values(), ignore_index=True)
    everything.to_csv(args.out / "replicas.csv", index=False)

    levels, tests = [], []
    for card, table in tables.items():
        # the loci of one flow function share their filling: one offset per seed
        blocks = "seed" if table["seed"].notna().all() and table["seed"].nunique() > 1 else None
        for output in OUTPUTS:
            summary = level_summary(table, output)
            summary.insert(0, "output", output)
            summary.insert(0, "card", card)
            levels.append(summary)
            try:
                result = lack_of_fit(table, output, blocks=blocks)
            except Exception as error:  # noqa: BLE001 - too few replicas: said in the table
                tests.append({"card": card, "output": output, "note": str(error)})
                continue
            tests.append({"card": card, "output": output, "levels": result.levels,
                          "values": result.values, "slope_per_kpa": result.coefficients[0],
                          "intercept": result.coefficients[1], "f": result.f,
                          "dof": f"{result.dof_lack_of_fit}, {result.dof_pure_error}",
                          "p_value": result.p_value, "pure_error_sd": result.pure_error_sd,
                          "worst_level_kpa": result.worst_level_kpa,
                          "worst_residual_se": result.worst_residual_se,
                          "smooth": result.smooth(ALPHA), "blocks": result.blocks or "", "note": ""})
            try:  # a bent curve is smooth too: the quadratic's lack of fit beside the line's
                tests[-1]["p_value_quadratic"] = lack_of_fit(table, output, degree=2, blocks=blocks).p_value
            except Exception:  # noqa: BLE001 - too few levels for a quadratic
                tests[-1]["p_value_quadratic"] = float("nan")
    levels = pd.concat(levels, ignore_index=True)
    tests = pd.DataFrame(tests)
    levels.to_csv(args.out / "levels.csv", index=False)
    tests.to_csv(args.out / "smoothness.csv", index=False)
    comparisons = pd.DataFrame()
    names = list(tables)
    if len(names) >= 2:
        parts = []
        for output in ("tau_c_kpa", "phi_lin_deg", "phi_e_deg", "sigma_c_kpa", "rho_b_kg_m3"):
            part = compare_levels(tables[names[0]], tables[names[1]], output)
            part.insert(0, "output", output)
            parts.append(part)
        comparisons = pd.concat(parts, ignore_index=True)
        comparisons.insert(0, "pair", f"{names[1]} - {names[0]}")
        comparisons.to_csv(args.out / "comparison.csv", index=False)
    (args.out / "flow_function_replicas.md").write_text(markdown(tables, levels, tests, comparisons, missing))
    plot(tables, tests, args.out / "flow_function_replicas.png")
    print((args.out / "flow_function_replicas.md").read_text())
    verdicts = [f"{row.card} {row.output}: {'smooth' if row.smooth else 'NOT smooth'} (p {row.p_value:.3f}; "
                f"quadratic p {row.p_value_quadratic:.3f})"
                for row in tests.itertuples() if row.output in ("tau_c_kpa", "phi_lin_deg") and row.note == ""]
    print("smoothness in σpre (lack of fit of a line, α 0.05): " + "; ".join(verdicts))


def markdown(tables, levels, tests, comparisons, missing) -> str:
    lines = ["# Replicated flow functions", ""]
    for card, table in tables.items():
        seeds = sorted(table["seed"].dropna().astype(int).unique())
        lines += [f"## {card}: seeds {', '.join(map(str, seeds))}", ""]
        lines += [f"- {line}" for line in missing.get(card, [])] + ([""] if missing.get(card) else [])
        lines += [
                  "| σpre (kPa) | n | " + " | ".join(f"{OUTPUTS[o]} mean ± sd" for o in
                                                       ("tau_c_kpa", "phi_lin_deg", "phi_e_deg", "sigma_c_kpa", "ffc")) + " |",
                  "|---|---|" + "---|" * 5]
        mine = levels[levels["card"] == card]
        for level in sorted(mine["sigma_pre_nominal_kpa"].unique()):
            cells = []
            n_loci = int((table["sigma_pre_nominal_kpa"] == level).sum())
            for output in ("tau_c_kpa", "phi_lin_deg", "phi_e_deg", "sigma_c_kpa", "ffc"):
                rows = mine[(mine["output"] == output) & (mine["sigma_pre_nominal_kpa"] == level)]
                if rows.empty:
                    cells.append("–")
                    continue
                row = rows.iloc[0]
                n = int(row["n"])
                cell = f"{row['mean']:.2f} ± {row['sd']:.2f}" if n > 1 else f"{row['mean']:.2f}"
                cells.append(cell + (f" (n {n})" if n != n_loci else ""))
            lines.append(f"| {level:g} | {n_loci} | " + " | ".join(cells) + " |")
        lines += ["", "n: loci at the level; (n k): k of them give that output (no σ1, φe, ffc where the "
                  "consolidation circle reaches tension). The test: lack of fit of a straight line in σpre, "
                  "seeds as blocks.", "", "| output | line (per kPa) | F (dof) | p | pure-error sd | worst level (residual / se) | smooth at α 0.05 | p, quadratic |",
                  "|---|---|---|---|---|---|---|---|"]
        for row in tests[tests["card"] == card].itertuples():
            if row.note:
                lines.append(f"| {OUTPUTS[row.output]} | {row.note} | | | | | | |")
                continue
            lines.append(f"| {OUTPUTS[row.output]} | {row.intercept:.3g} + {row.slope_per_kpa:.3g} σpre | "
                         f"{row.f:.2f} ({row.dof}) | {row.p_value:.3f} | {row.pure_error_sd:.3g} | "
                         f"{row.worst_level_kpa:g} kPa ({row.worst_residual_se:+.2f}) | {'yes' if row.smooth else 'no'} | "
                         f"{row.p_value_quadratic:.3f} |")
        lines.append("")
    if not comparisons.empty:
        lines += [f"## {comparisons['pair'].iloc[0]}", "",
                  "| output | σpre (kPa) | n | means | difference | t (dof) | p | variance |", "|---|---|---|---|---|---|---|---|"]
        for row in comparisons.itertuples():
            t = f"{row.t:.2f} ({row.dof:.1f})" if pd.notna(row.t) else "–"
            p = f"{row.p_value:.3f}" if pd.notna(row.p_value) else "–"
            lines.append(f"| {OUTPUTS[row.output]} | {row.sigma_pre_nominal_kpa:g} | {row.n_first}, {row.n_second} | "
                         f"{row.mean_first:.2f}, {row.mean_second:.2f} | {row.difference:+.2f} | {t} | {p} | {row.variance} |")
        lines.append("")
    return "\n".join(lines)


def plot(tables, tests, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    outputs = ("tau_c_kpa", "phi_lin_deg", "phi_e_deg", "rho_b_kg_m3")
    fig, axes = plt.subplots(1, len(outputs), figsize=(4.2 * len(outputs), 3.6), constrained_layout=True)
    for colour, (card, table) in zip(("C0", "C3", "C2", "C1"), tables.items()):
        for ax, output in zip(axes, outputs):
            ax.plot(table["sigma_pre_nominal_kpa"], table[output], "o", color=colour, alpha=0.4, ms=4)
            summary = level_summary(table, output)
            ax.errorbar(summary["sigma_pre_nominal_kpa"], summary["mean"], yerr=summary["sd"].fillna(0.0),
                        fmt="s", color=colour, capsize=3, label=card)
            row = tests[(tests["card"] == card) & (tests["output"] == output)]
            if not row.empty and not row["note"].iloc[0]:
                xs = np.linspace(summary["sigma_pre_nominal_kpa"].min(), summary["sigma_pre_nominal_kpa"].max(), 20)
                ax.plot(xs, row["intercept"].iloc[0] + row["slope_per_kpa"].iloc[0] * xs, "--", color=colour, lw=1)
            ax.set_xlabel("σpre [kPa]")
            ax.set_ylabel(OUTPUTS[output])
    axes[0].legend(fontsize=8)
    fig.suptitle("flow functions over replicas: each seed (dots), mean ± sd (squares), fitted line", fontsize=9)
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()
