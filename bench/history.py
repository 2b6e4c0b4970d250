"""Every committed full run of ``bench/engine.py``, as one table.

    .venv/bin/python bench/history.py [--markdown]

Reads ``reports/bench/engine*.txt`` (each a saved ``bench/engine.py`` output; a file may hold
two runs, A/B, each closed by its ``ratios`` line, the ``# ...`` lines above a run saying what
it ran) and prints, per run, shearlab's and LIGGGHTS' particle-steps/s at N = 4000 and 16000
on one and two cores and their ratios; then, per column, the range, the median and how many
runs meet the issue's 1.5×. A quick run (``--quick``) is not a full run and is left out. The
figures are the files' own: nothing is measured here.
"""

from __future__ import annotations

import argparse
import re
import statistics
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURE = re.compile(r"^(shearlab|LIGGGHTS)\s+N=\s*(\d+) (?:threads|cores)=(\d): +([\d.]+) M particle-steps/s  \(median")
RATIO = re.compile(r"N=(\d+) cores=(\d): ([\d.]+)")
CASES = [(4000, 1), (4000, 2), (16000, 1), (16000, 2)]
TARGET = 1.5


def read_runs(folder: Path = ROOT / "reports" / "bench") -> list[dict]:
    """The full runs in ``folder``'s engine*.txt files, in file-name order."""
    runs = []
    for path in sorted(folder.glob("engine*.txt")):
        figures, notes, full = {}, [], False
        for line in path.read_text().splitlines():
            if line.startswith("#"):
                notes.append(line.lstrip("# ").strip())
            elif line.startswith("shearlab engine benchmark"):
                full = "(full)" in line
            elif match := FIGURE.match(line):
                code, n, cores, rate = match.groups()
                figures[(code, int(n), int(cores))] = float(rate)
            elif line.startswith("ratios shearlab/LIGGGHTS:"):
                ratios = {(int(n), int(c)): float(r) for n, c, r in RATIO.findall(line)}
                if full and len(ratios) == len(CASES):
                    runs.append({"file": path.name, "note": notes[-1] if notes else "", "figures": figures,
                                 "ratios": ratios})
                figures, notes, full = {}, [], False
    return runs


def table(runs: list[dict]) -> str:
    head = ("| file | shearlab 1 / 2 threads, N = 4000 | LIGGGHTS 1 / 2 | shearlab, N = 16000 | LIGGGHTS | "
            "ratios (4000: 1, 2; 16000: 1, 2) | ≥ 1.5× |")
    lines = [head, "|" + "---|" * 7]
    for run in runs:
        f, r = run["figures"], run["ratios"]

        def pair(code: str, n: int) -> str:  # one and two cores
            return f"{f.get((code, n, 1), float('nan')):.2f} / {f.get((code, n, 2), float('nan')):.2f}"

        met = sum(r[c] >= TARGET for c in CASES)
        label = re.search(r"\(([^()]*)\)\s*$", run["note"])
        name = run["file"] + (f" ({label.group(1)})" if label else "")
        lines.append(f"| {name} | {pair('shearlab', 4000)} | {pair('LIGGGHTS', 4000)} | "
                     f"{pair('shearlab', 16000)} | {pair('LIGGGHTS', 16000)} | "
                     f"{' / '.join(f'{r[c]:.2f}' for c in CASES)} | {met} of 4 |")
    return "\n".join(lines)


def column_summary(runs: list[dict]) -> list[str]:
    out = []
    for case in CASES:
        values = [run["ratios"][case] for run in runs]
        met = sum(v >= TARGET for v in values)
        out.append(f"N = {case[0]}, {case[1]} core{'s' if case[1] > 1 else ''}: {min(values):.2f}–{max(values):.2f}, "
                   f"median {statistics.median(values):.2f}, ≥ 1.5× in {met} of {len(values)} runs")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, default=ROOT / "reports" / "bench")
    args = parser.parse_args()
    runs = read_runs(args.folder)
    if not runs:
        raise SystemExit(f"{args.folder}: no full bench/engine.py run in engine*.txt")
    print(table(runs))
    print()
    for line in column_summary(runs):
        print(line)
    figures = [run["ratios"][c] for run in runs for c in CASES]
    print(f"all runs: shearlab/LIGGGHTS ≥ 1.5× in {sum(v >= TARGET for v in figures)} of {len(figures)} figures "
          f"over {len(runs)} full runs")


if __name__ == "__main__":
    main()
