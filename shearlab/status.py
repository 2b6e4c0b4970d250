"""``shearlab status``: where the runs below a folder stand, read from their files.

A run folder is one holding ``run.json`` (finished) or ``checkpoint.pkl`` (interrupted or
still running): the folders of ``shearlab run``, ``chute``, and the runs inside a study, a
calibration or a flow function. For an unfinished ring-shear run the checkpoint tells the
stages finished out of the test's plan, the stage it is inside and for how long, and the run
time so far (for a preshear or shear stage, how far it has sheared of the protocol's limit)
beside what a run of its fidelity took in the committed study of its card, where one exists;
for a chute run the samples done. The checkpoint's age says whether a process is still
saving it: a running stage saves at the end of its first chunk (a preshear window, half a
millimetre of a shear) that ends ``run.CHECKPOINT_EVERY_S`` (5 min) or more after the last
save; shear points sent to other processes save as each point finishes.

Nothing is written and no run is touched; a checkpoint that cannot be read is listed as
such, not raised.
"""

from __future__ import annotations

import json
import pickle
import time
from pathlib import Path

import pandas as pd

from shearlab.errors import InputError
from shearlab.run import CHECKPOINT
from shearlab.study import duration_text, physics_of_card_values, study_run_time

__all__ = ["run_status", "status_lines"]

COLUMNS = ["folder", "state", "stages_done", "stages", "stage", "stage_wall_s", "wall_time_s", "saved_s_ago",
           "note", "fidelity", "study_run_s", "study", "study_test"]


def run_status(*folders: str | Path, now: float | None = None) -> pd.DataFrame:
    """One row per run folder below ``folders`` (see the module docstring), sorted by path:
    ``state`` is ``finished``, ``unfinished`` or ``unreadable``; times in seconds."""
    now = time.time() if now is None else now
    rows = []
    studies: dict = {}  # the study lookup of each (fidelity, card): a study's runs share one
    for top in map(Path, folders):
        if not top.is_dir():
            raise InputError(f"{top}: not a folder: allowed a folder of runs (a run, study, calibration or "
                             f"flow-function output folder)")
        found = {p.parent for name in ("run.json", CHECKPOINT) for p in top.rglob(name)}
        rows += [_folder_row(folder, now, studies) for folder in sorted(found)]
    return pd.DataFrame(rows, columns=COLUMNS)


def _folder_row(folder: Path, now: float, studies: dict) -> dict:
    row = dict.fromkeys(COLUMNS)
    row["folder"], row["note"] = str(folder), ""
    facts_path, checkpoint = folder / "run.json", folder / CHECKPOINT
    if facts_path.exists():
        row["state"] = "finished"
        try:
            facts = json.loads(facts_path.read_text())
            row["wall_time_s"] = facts.get("wall_time_s")
            stages = facts.get("stages")
            if isinstance(stages, list):
                row["stages_done"] = row["stages"] = len(stages)
        except (OSError, ValueError):
            row["note"] = "run.json unreadable"
        return row
    row["saved_s_ago"] = now - checkpoint.stat().st_mtime
    try:
        with open(checkpoint, "rb") as handle:
            state = pickle.load(handle)
    except Exception as error:  # noqa: BLE001 - any unreadable pickle is a row, not a stop
        row["state"] = "unreadable"
        row["note"] = f"{CHECKPOINT}: {type(error).__name__}: {error}"
        return row
    row["state"] = "unfinished"
    if "plan" in state:  # a ring-shear test (shearlab.run)
        plan, done = state["plan"], {r.label for r in state["results"]}
        row["stages"], row["stages_done"] = len(plan), sum(label in done for label in plan)
        partial = state.get("partial") or (state.get("point_partial") or {}).get("loop")
        if partial:
            row["stage"], row["stage_wall_s"] = partial.get("label"), partial.get("wall_time_s")
            row["note"] = _sheared(partial, state.get("identity"))
        else:  # between stages, or its shear points out on other processes
            row["stage"] = next((f"next: {label}" for label in plan if label not in done), None)
        row["wall_time_s"] = state.get("elapsed_s")
        row.update(_study_time(state.get("identity"), studies))
    elif "sample" in state:  # a chute run (shearlab.chute)
        row["stage"] = f"sample {state['sample']}"
        row["wall_time_s"] = state.get("wall_s")
    return row


def _study_time(identity, studies: dict) -> dict:
    """The run's fidelity and what a run of it took in the committed study of its card
    (``study.study_run_time``), from the checkpoint's identity; empty when unknown.
    ``studies`` keeps each (fidelity, card) lookup for the other runs of one listing."""
    try:
        _, card, _, fidelity, _ = json.loads(identity)
        name = fidelity["name"]
    except (TypeError, ValueError, KeyError):
        return {}
    key = (name, json.dumps(card, sort_keys=True))
    if key not in studies:
        studies[key] = study_run_time(name, card.get("name"), physics_of_card_values(card))
    found = studies[key]
    return {"fidelity": name, **({"study_run_s": found[0], "study": found[1], "study_test": found[2]} if found else {})}


def _sheared(partial: dict, identity) -> str:
    """How far a shearing stage has moved the base (of at most the protocol's limit), or ""."""
    frames = [f for f in partial.get("frames") or [] if "shear_displacement_mm" in getattr(f, "columns", ())]
    if not frames:
        return ""
    start = partial.get("start", frames[0].shear_displacement_mm.iloc[0])
    moved = float(frames[-1].shear_displacement_mm.iloc[-1] - start)
    if moved <= 0.0:  # a consolidation or unload: the base stands still
        return ""
    kind = str(partial.get("label", "")).split("-")[0]
    try:  # the test's stage options, as the checkpoint's identity holds them
        limit = json.loads(identity)[0]["stage_options"][kind]["max_displacement_mm"]
    except (TypeError, ValueError, KeyError, IndexError):
        limit = None
    return f"sheared {moved:.1f} mm" + (f" of at most {limit:g}" if limit is not None else "")


def status_lines(table: pd.DataFrame) -> list[str]:
    """The table as the command prints it: a line per run, then the counts."""
    lines = []
    for r in table.itertuples():
        if r.state == "finished":
            took = f", {r.wall_time_s:.0f} s" if pd.notna(r.wall_time_s) else ""
            lines.append(f"{r.folder}: finished{took}" + (f" ({r.note})" if r.note else ""))
            continue
        saved = f"checkpoint saved {duration_text(r.saved_s_ago)} ago"
        if r.state == "unreadable":
            lines.append(f"{r.folder}: {r.note}; {saved}")
            continue
        where = ""
        if pd.notna(r.stages):
            where = f" stages {r.stages_done:.0f} of {r.stages:.0f} done"
        if isinstance(r.stage, str):
            into = f", {r.stage_wall_s:.0f} s into it" if pd.notna(r.stage_wall_s) else ""
            into += f", {r.note}" if r.note else ""
            where += f"{',' if where else ''} {'' if r.stage.startswith('next:') else 'in '}{r.stage}{into}"
        so_far = f", {r.wall_time_s:.0f} s of run time so far" if pd.notna(r.wall_time_s) else ""
        if pd.notna(r.study_run_s):  # beside what a run of its fidelity took where its study ran it
            of = f" of {r.study_test}" if isinstance(r.study_test, str) and r.study_test else ""
            so_far += f" (a {r.fidelity} run{of} took {duration_text(r.study_run_s)} in {r.study})"
        lines.append(f"{r.folder}: unfinished:{where}{so_far}; {saved}")
    counts = table.state.value_counts()
    lines.append(", ".join(f"{counts.get(s, 0)} {s}" for s in ("finished", "unfinished", "unreadable")
                           if counts.get(s, 0) or s != "unreadable") + f" of {len(table)} run{'' if len(table) == 1 else 's'}")
    return lines

