"""Replay the preshear's steady-state test on recorded runs: where other settings would stop.

    .venv/bin/python bench/preshear_criterion.py RUN_DIR [RUN_DIR ...] [--windows 3,5] \\
        [--tolerance 0.03,0.02] [--min-mm 6,20]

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
            runs.append({"folder": folder, "stage": stage, "frames": frames,
                         "tolerance": facts["fidelity"]["steady_tolerance"],
                         "start_mm": float(pre.shear_displacement_mm.iloc[0]),
                         "flagged": bool(shear.tau_kpa.max() > points.tau_kpa.iloc[0])})
    return runs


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
    args = parser.parse_args()
    runs = recorded_runs(args.folders)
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
    print(f"top shear point above the preshear τ: {len(flagged)} of {len(good)} replayed runs")


if __name__ == "__main__":
    main()
