"""How wrong a quicker chute run is: chute runs of one card and scene at two or more
fidelities, compared at their common end time.

``compare_chute_runs({"quick": folder, "standard": folder})`` reads each run's ``flow.csv``,
``clusters.csv`` and ``run.json`` and evaluates, at the last sample every run reached
(``t_s``, the shortest run's end):

* ``outflow_kg`` (mass removed so far) and ``in_scene_kg``;
* per plate the hold-up ``holdup_<plate>_kg``, and ``buildup_kg``, the build-up of all
  plates together;
* from the last snapshot at or before ``t_s``: ``clustered_fraction`` (the mass in
  agglomerates of two or more particles over the mass in the scene), ``largest_cluster``
  (particles) and ``clusters`` (agglomerates of two or more).

The last rung is the reference; each other rung's error is its value minus the reference's,
absolute (kg, a fraction, particles) and, where the reference is not near zero, relative.
One run per rung, one seed: the comparison has no replica spread, and says so. It writes
``error_estimates.json`` to ``out`` (the committed ones lie beside their reference runs in
``reports/chute/<run>/``), which ``shearlab chute`` quotes in every report of a compared card,
scene and fidelity (:func:`chute_error_estimate`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from shearlab.errors import InputError

CHUTE_REPORTS = Path(__file__).resolve().parents[1] / "reports" / "chute"
NEAR_ZERO_KG = 1e-3  # a mass reference below this has no relative error worth stating


def _read_run(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    for name in ("flow.csv", "run.json"):
        if not (folder / name).is_file():
            raise InputError(f"{folder}: no {name}: allowed the folder of a finished shearlab chute run")
    facts = json.loads((folder / "run.json").read_text())
    clusters = pd.read_csv(folder / "clusters.csv") if (folder / "clusters.csv").is_file() else pd.DataFrame()
    return pd.read_csv(folder / "flow.csv"), clusters, facts


def chute_outputs(records: pd.DataFrame, clusters: pd.DataFrame, t_s: float) -> dict:
    """The compared outputs of one run at time ``t_s`` (see the module docstring)."""
    at = records[records.time_s <= t_s * (1 + 1e-9)]
    if at.empty:
        raise InputError(f"t_s = {t_s}: allowed a time the runs reached (first sample at {records.time_s.min():.3g} s)")
    row = at.iloc[-1]
    out = {"outflow_kg": float(row.removed_kg), "in_scene_kg": float(row.in_scene_kg)}
    for column in records.columns:
        if column.startswith("holdup_"):
            out[column] = float(row[column])
    out["buildup_kg"] = float(sum(row[c] for c in records.columns if c.startswith("buildup_")))
    out["clustered_fraction"] = out["largest_cluster"] = out["clusters"] = float("nan")
    if len(clusters):
        times = clusters.time_s[clusters.time_s <= t_s * (1 + 1e-9)]
        if len(times):
            snap = clusters[clusters.time_s == times.max()]
            many = snap[snap.particles >= 2]
            total = float(snap.mass_kg.sum())
            out["clustered_fraction"] = float(many.mass_kg.sum()) / total if total > 0 else 0.0
            out["largest_cluster"] = float(snap.particles.max())
            out["clusters"] = float(len(many))
    return out


def compare_chute_runs(runs: dict[str, str | Path], out: str | Path | None = None) -> dict:
    """Compare runs ``{fidelity: folder}`` (reference last); returns (and writes to ``out``)
    the estimates."""
    if len(runs) < 2:
        raise InputError(f"runs: {list(runs)}: allowed two or more fidelities, the reference last")
    read = {name: _read_run(Path(folder)) for name, folder in runs.items()}
    facts = {name: f for name, (_, _, f) in read.items()}
    first = next(iter(facts.values()))
    for name, f in facts.items():
        for key in ("material", "scene"):
            if f.get(key) != first.get(key):
                raise InputError(f"{runs[name]}: {key} = {f.get(key)!r}: allowed the same {key} as "
                                 f"{runs[next(iter(runs))]} ({first.get(key)!r})")
    t_s = min(float(r.time_s.max()) for r, _, _ in read.values())
    values = {name: chute_outputs(r, c, t_s) for name, (r, c, _) in read.items()}
    names = list(runs)
    reference = values[names[-1]]
    rungs = {}
    for name in names:
        entry = {"folder": str(runs[name]), "wall_time_s": facts[name].get("wall_time_s"),
                 "particle_steps": facts[name].get("particle_steps"),
                 "stiffness_scale": facts[name].get("fidelity", {}).get("stiffness_scale"),
                 "duration_s": facts[name].get("duration_s"), "values": values[name], "errors": {}}
        if name != names[-1]:
            for key, value in values[name].items():
                ref = reference.get(key, float("nan"))
                error = {"absolute": _finite(value - ref)}
                if key.endswith("_kg"):
                    error["relative"] = _finite((value - ref) / ref) if abs(ref) > NEAR_ZERO_KG else None
                elif key in ("largest_cluster", "clusters"):
                    error["relative"] = _finite((value - ref) / ref) if ref else None
                entry["errors"][key] = error
        rungs[name] = entry
    estimates = {"material": first.get("material"), "scene": first.get("scene"), "reference": names[-1],
                 "t_s": t_s, "replicas": 1, "rungs": rungs,
                 "note": "one run (seed 1) per fidelity: no replica spread measured"}
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "error_estimates.json").write_text(json.dumps(estimates, indent=1))
    return estimates


def _finite(value):
    return float(value) if value is not None and math.isfinite(value) else None


def chute_error_estimate(fidelity: str, material: str, scene: str, search: Path | None = None) -> str:
    """What a chute report states as its fidelity's error: a committed comparison of this
    card and scene that has the fidelity (``error_estimates.json`` in ``search`` or one folder
    below it, beside its reference run), or that none exists; with the wall time of a run of
    the fidelity and of the reference where the comparison ran them."""
    search = Path(search or CHUTE_REPORTS)
    data = path = None
    for candidate in sorted([search / "error_estimates.json", *search.glob("*/error_estimates.json")]):
        try:
            found = json.loads(candidate.read_text())
        except (OSError, ValueError):
            continue
        if (found.get("material") == material and found.get("scene") == scene
                and fidelity in found.get("rungs", {})):
            data, path = found, candidate
            break
    if data is None:
        return "none measured yet for this card, scene and fidelity"
    from shearlab.study import run_time_text, shown_path

    path = shown_path(path)
    # a run's wall time where the comparison ran it: the error against its run time
    cost, reference_cost = (run_time_text(data["rungs"].get(r)) for r in (fidelity, data["reference"]))
    if fidelity == data["reference"]:
        return (f"the reference of {path} (errors of quicker fidelities are measured against it; one run, no spread"
                f"{', ' + cost if cost else ''})")
    errors = data["rungs"][fidelity]["errors"]
    parts = []
    for key, label in (("outflow_kg", "outflow"), ("buildup_kg", "build-up"), ("in_scene_kg", "hold-up in the scene"),
                       ("clustered_fraction", "mass in agglomerates")):
        e = errors.get(key) or {}
        if e.get("relative") is not None:
            parts.append(f"{label} {100 * e['relative']:+.0f} %")
        elif e.get("absolute") is not None:
            parts.append(f"{label} {e['absolute']:+.3g}" + (" kg" if key.endswith("_kg") else ""))
    return (f"against {data['reference']}{f' ({reference_cost})' if reference_cost else ''} at t = {data['t_s']:.3g} s "
            f"in {path} (one run each, no spread{', ' + cost if cost else ''}): "
            + ", ".join(parts))
