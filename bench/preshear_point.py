"""Does a longer average for the preshear point steady φe between fillings? Replayed on recorded runs.

    .venv/bin/python bench/preshear_point.py FOLDER [FOLDER ...] [--windows 1,2,3,5] [--min-seeds 6]

The preshear point P of a run is the mean (σ, τ) of its preshear's last window
(``protocol.Preshear``). At quick fidelity φe scatters by 4–5° between seeds at one card,
and φe moves by −1.4° per +1 kPa of τpre, so an estimate of the steady τ over more windows
might steady φe. Here P is recomputed from each run's recorded preshear (``records.csv``,
stage ``preshear-0``) as the mean over its last n windows, and the locus is evaluated again
(``analysis.evaluate_locus``, the shear points as the run measured them); per group of
replicas and per n: φe mean and sd, and how many loci have a shear point above their P.

A FOLDER with an ``evaluations.csv`` (a ``shearlab calibrate`` output) gives one group per
parameter value; any other FOLDER is one group of all the runs under it.
``fit_sd_deg`` is the part of a run's φe uncertainty that comes from fitting its few shear
points: the jackknife over them (each point left out in turn), as a standard deviation
averaged over the group. Where it is small beside ``phi_e_sd_deg`` the scatter is between
fillings, and more shear points per locus would not steady φe; more seeds would.
Last line: φe's sd pooled over the groups, with the run's own point (n = 1) and each n, and
beside each the pooled fit part.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shearlab.analysis.data import LocusData  # noqa: E402
from shearlab.analysis.locus import evaluate_locus  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from preshear_criterion import recorded_runs, run_parameters  # noqa: E402  (the preshear windows as the run took them)


def groups_of(folder: Path) -> dict[str, list[Path]]:
    """Replica groups: run folders with the same parameters (a calibration) or all of them."""
    log = folder / "evaluations.csv"
    if log.exists():
        out: dict[str, list[Path]] = {}
        for row in pd.read_csv(log).to_dict("records"):
            values = run_parameters(row["key"])
            out.setdefault(f"{folder.name} {values}", []).append(folder / row["folder"])
        return out
    return {folder.name: sorted(p.parent for p in folder.rglob("run.json"))}


def phi_e_with_point_over(run: dict, windows: int) -> tuple[float, bool, float]:
    """φe of a recorded run's locus (``preshear_criterion.recorded_runs``: its preshear
    windows) with P the mean over the last ``windows`` of them, whether a shear point lies
    above that P, and the jackknife variance of that φe over the shear points (each point
    left out in turn: how much of φe's scatter the fit of so few points makes)."""
    last = pd.concat(run["frames"][-windows:])
    points = pd.read_csv(run["folder"] / "points.csv")
    shear = points[points.kind == "shear"]
    sigma_pre, tau_pre = float(last.sigma_kpa.mean()), float(last.tau_kpa.mean())

    def phi_e(kept: pd.DataFrame) -> float:
        return float(evaluate_locus(LocusData(run["folder"].name, sigma_pre, tau_pre, tuple(kept.sigma_kpa),
                                              tuple(kept.tau_kpa))).phi_e_deg)

    left_out = np.array([phi_e(shear.drop(index)) for index in shear.index])
    n = left_out.size
    jackknife_var = (n - 1) / n * float(((left_out - left_out.mean()) ** 2).sum())
    return phi_e(shear), bool(shear.tau_kpa.max() > tau_pre), jackknife_var


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--windows", default="1,2,3,5", help="preshear windows averaged for P (comma separated)")
    parser.add_argument("--min-seeds", type=int, default=6, help="smallest replica group shown")
    args = parser.parse_args()
    counts = [int(v) for v in args.windows.split(",")]
    rows = []
    for folder in args.folders:
        for name, runs in groups_of(folder).items():
            runs = [r for folder_ in runs for r in recorded_runs([folder_])]
            if len(runs) < args.min_seeds:
                continue
            for n in counts:
                values = [phi_e_with_point_over(r, n) for r in runs]
                phi = np.array([v[0] for v in values])
                rows.append({"group": name, "seeds": len(runs), "windows": n, "phi_e_mean_deg": phi.mean(),
                             "phi_e_sd_deg": phi.std(ddof=1), "fit_sd_deg": np.sqrt(np.mean([v[2] for v in values])),
                             "flagged": sum(v[1] for v in values)})
    table = pd.DataFrame(rows)
    if table.empty:
        sys.exit("no replica group with recorded runs (--min-seeds)")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    pooled = {n: (float(np.sqrt(np.average(t.phi_e_sd_deg ** 2, weights=t.seeds - 1))),
                  float(np.sqrt(np.average(t.fit_sd_deg ** 2, weights=t.seeds))))
              for n, t in table.groupby("windows")}
    print("φe sd pooled over the groups (of it, the fit of the shear points by jackknife), P over n windows: "
          + ", ".join(f"n {n}: {sd:.2f}° ({fit:.2f}°)" for n, (sd, fit) in pooled.items()))


if __name__ == "__main__":
    main()
