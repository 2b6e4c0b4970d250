"""Replay the preshear's steady-state test on recorded runs: where other settings would stop.

    .venv/bin/python bench/preshear_criterion.py RUN_DIR [RUN_DIR ...] [--windows 3,5] \\
        [--tolerance 0.03,0.02] [--min-mm 6,20] [--final-point]

Every run folder (searched recursively for ``run.json`` beside ``records.csv`` and
``points.csv``) holds its preshear's records, one frame per window as the run took them.
``protocol.Preshear.steady`` (the run's own test, not a copy) is replayed on them: first with
the run's settings, which must stop at the run's own window (checked: a replay that does not
is reported and left out; runs of shearlab before the window count fix went one window
further), then with each combination of ``--windows``, ``--tolerance`` and
``--min-mm``. Printed per setting: how many runs it stops before their recording ends (a
later stop cannot be replayed: the preshear was not recorded past the run's own stop), the
displacement and τ where it stops, and, of the runs whose top shear point lies above their
preshear τ (the ``shear_tau_above_preshear`` flag), how many it stops later than the run did
(a longer preshear, which the flagged runs lacked: their median was 20 mm against 26 mm).

Then whether the preshear is steady where the run's own test stopped it (τ's trend over its
last windows) and whether τc and φe depend on where it stopped (a line on the stop
displacement over the runs with an ``evaluation.json``: meaningful over replicas of one card
and σpre, such as a calibration's final point, ``--final-point`` on its folder).

The last line is the share of the recorded runs whose top shear point is above their preshear τ.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shearlab.protocol import Preshear  # noqa: E402


def recorded_runs(folders: list[Path]) -> list[dict]:
    """The runs with a recorded first preshear: its windows and the run's settings."""
    runs = []
    for top in folders:
        for facts_path in sorted(top.rglob("run.json")):
            folder = facts_path.parent
            if not (folder / "records.csv").exists() or not (folder / "points.csv").exists():
                continue
            facts = json.loads(facts_path.read_text())
            records = pd.read_csv(folder / "records.csv")
            pre = records[records.stage == "preshear-0"].reset_index(drop=True)
            if pre.empty:
                continue
            options = dict(facts["test"]["stage_options"].get("preshear", {}))
            stage = Preshear(sigma_kpa=facts["test"]["sigma_pre_kpa"], **options)
            per_window = max(2, int(round(stage.window_mm / facts["fidelity"]["sample_displacement_mm"])))
            frames = [pre.iloc[i:i + per_window] for i in range(0, len(pre), per_window)]
            points = pd.read_csv(folder / "points.csv")
            shear = points[points.kind == "shear"]
            locus = {}
            if (folder / "evaluation.json").exists():
                locus = json.loads((folder / "evaluation.json").read_text())["loci"][0]
            runs.append({"folder": folder, "stage": stage, "frames": frames,
                         "tolerance": facts["fidelity"]["steady_tolerance"],
                         "tau_c_kpa": locus.get("tau_c_kpa"), "phi_e_deg": locus.get("phi_e_deg"),
                         "start_mm": float(pre.shear_displacement_mm.iloc[0]),
                         "flagged": bool(shear.tau_kpa.max() > points.tau_kpa.iloc[0])})
    return runs


def run_parameters(key: str) -> dict:
    """The parameter values of a ``shearlab calibrate`` run from its ``evaluations.csv`` key
    (the key without the seed)."""
    return {k: v for k, v in json.loads(key).items() if k != "seed"}


def final_point_runs(folder: Path) -> list[Path]:
    """The run folders of a ``shearlab calibrate`` output at its last evaluation's parameters
    (the calibrated point's search runs and replicas)."""
    log = pd.read_csv(folder / "evaluations.csv")
    final = run_parameters(log.key.iloc[-1])
    return [folder / row.folder for row in log.itertuples() if run_parameters(row.key) == final]


def stop_window(stage: Preshear, frames: list[pd.DataFrame], tolerance: float) -> int | None:
    """The window count at which ``stage`` stops on ``frames`` (None: not within them)."""
    min_windows = max(1, int(np.ceil(stage.min_displacement_mm / stage.window_mm - 1e-6)))
    max_windows = max(1, int(np.ceil(stage.max_displacement_mm / stage.window_mm - 1e-6)))
    for k in range(1, len(frames) + 1):
        if k >= min_windows and stage.steady(frames[:k], tolerance):
            return k
        if k >= max_windows:
            return k
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--windows", default="3,5", help="windows of the trend test (comma separated)")
    parser.add_argument("--tolerance", default="0.03,0.02", help="steady tolerances (fractions)")
    parser.add_argument("--min-mm", default="6,20", help="least preshear displacements [mm]")
    parser.add_argument("--final-point", action="store_true",
                        help="of a shearlab calibrate folder (evaluations.csv), only the runs at its final parameters")
    args = parser.parse_args()
    folders = args.folders
    if args.final_point:
        folders = [folder for top in args.folders for folder in final_point_runs(top)]
    runs = recorded_runs(folders)
    good = []
    for run in runs:
        k = stop_window(run["stage"], run["frames"], run["tolerance"])
        if k == len(run["frames"]):
            good.append(run)
        else:
            print(f"replay differs from the run (stops at window {k} of {len(run['frames'])}): {run['folder']}")
    print(f"{len(good)} runs replayed to their own stop ({len(runs)} recorded)")
    flagged = [r for r in good if r["flagged"]]
    rows = []
    for windows, tolerance, min_mm in itertools.product(
            [int(v) for v in args.windows.split(",")], [float(v) for v in args.tolerance.split(",")],
            [float(v) for v in args.min_mm.split(",")]):
        stops, later_flagged = [], 0
        for run in good:
            stage = Preshear(**{**run["stage"].__dict__, "windows": windows, "min_displacement_mm": min_mm})
            k = stop_window(stage, run["frames"], tolerance)
            if k is None:  # past the recording: it would have sheared longer than the run did
                later_flagged += run["flagged"]
                continue
            frame = run["frames"][k - 1]
            stops.append((float(frame.shear_displacement_mm.iloc[-1]) - run["start_mm"], float(frame.tau_kpa.mean())))
        mm = np.array([s[0] for s in stops]) if stops else np.array([np.nan])
        rows.append({"windows": windows, "tolerance": tolerance, "min_mm": min_mm,
                     "stops_within_record": f"{len(stops)}/{len(good)}",
                     "stop_mm_median": round(float(np.nanmedian(mm)), 1),
                     "stop_mm_quartiles": np.nanpercentile(mm, [25, 75]).round(1),
                     "flagged_sheared_longer": f"{later_flagged}/{len(flagged)}"})
    print(pd.DataFrame(rows).to_string(index=False))
    creep_and_outputs(good)
    print(f"top shear point above the preshear τ: {len(flagged)} of {len(good)} replayed runs")


def creep_and_outputs(runs: list[dict]) -> None:
    """Is the preshear steady where the test stops it, and does where it stops move the
    locus? Printed: τ's trend over the last ``windows`` windows at the run's own stop, per
    window and relative to their mean τ (median and quartiles), and the least-squares line of
    τc and of φe on the stop displacement over the runs, with r² and p (scipy.stats)."""
    from scipy import stats

    creep, stop_mm, outputs = [], [], {"tau_c_kpa": [], "phi_e_deg": []}
    for run in runs:
        recent = pd.concat(run["frames"][-run["stage"].windows:])
        slope = np.polyfit(recent.shear_displacement_mm, recent.tau_kpa, 1)[0]
        creep.append(100.0 * slope * run["stage"].window_mm / float(recent.tau_kpa.mean()))
        if run["tau_c_kpa"] is not None:
            stop_mm.append(float(run["frames"][-1].shear_displacement_mm.iloc[-1]) - run["start_mm"])
            for name in outputs:
                outputs[name].append(run[name])
    q = np.percentile(creep, [25, 50, 75])
    print(f"τ's trend at the runs' own stops: median {q[1]:+.2f} % per window (quartiles {q[0]:+.2f}, {q[2]:+.2f} %)")
    if len(stop_mm) >= 3:
        print(f"stop displacement over {len(stop_mm)} runs: {np.min(stop_mm):.0f}–{np.max(stop_mm):.0f} mm, "
              f"sd {np.std(stop_mm, ddof=1):.1f} mm")
        for name, values in outputs.items():
            line = stats.linregress(stop_mm, values)
            print(f"  {name} against the stop displacement: {line.slope:+.3f} per mm, r² {line.rvalue ** 2:.2f}, "
                  f"p {line.pvalue:.2g} (sd {np.std(values, ddof=1):.2f})")


if __name__ == "__main__":
    main()
