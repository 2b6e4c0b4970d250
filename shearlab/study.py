"""Error against run time: one card, one test, a ladder of fidelities, replicas at each rung.

``run_study(material, test, fidelities, ...)`` runs every (rung, replica) as an independent
task (:mod:`shearlab.tasks`: local processes or a Dask cluster), each a full
:func:`shearlab.run.run_test` with its own seed and single-threaded engine, so that wall
times compare across rungs whatever ran beside them. It then tabulates, per rung: wall time,
particle-steps, where the time went (fill, consolidation, preshear, shear points) and each
output (τc, φlin, φe, σc, σ1, ffc) as the replica mean, the replica spread (sample standard
deviation) and the error against the finest rung (the last of the ladder): ``mean(rung) -
mean(finest)``, in degrees for angles and relative for stresses and ffc.

The recommendation is the cheapest rung (mean wall time) whose errors are inside the
tolerances on the outputs that decide (defaults, as the user asked: 1° on φlin and φe, 10 %
on τc and σc). σ1 and ffc are tabulated but do not decide: ffc inherits σc's error and σ1
is set by the preshear point. The finest rung always qualifies, so there is always an
answer; it is only as good as the finest rung is, which the table shows by its spread.

The rule judges the means, and a mean of a few seeds moves by about the seed scatter. So each
rung also gets a **verdict at 95 %** on every deciding output (:func:`decide`): *inside* where
the error's two-sided 95 % interval (Welch's t on the two rungs' replicas: ``error ± t·se``,
``se`` as tabulated, degrees of freedom from :func:`shearlab.analysis.replicas.welch_dof`) lies
within the tolerance, *outside* where it lies beyond it, *undecided* where it straddles it,
and *no spread* where a rung has one run. With the verdict comes the number of seeds a rung
(the same on both) that would decide an undecided output if the means and spreads stayed as
measured: the smallest ``n`` with ``1.96·sqrt((s_rung² + s_finest²)/n) < | |error| - tolerance |``
(the large-sample interval; a rung of one run borrows the other's spread), and what the
runs that both rungs lack for it would cost at their measured mean wall times. The rung's verdict
is *outside* if any deciding output is, *inside* if all are, else *undecided*; its seeds are
the fewest that would show one output outside where a mean lies outside the tolerance, else
the most that any output needs to be shown inside. The verdict qualifies the recommendation, it does not change
it: the user asked for the cheapest rung inside the tolerances, and ``study.md`` says beside
it whether its replicas show that.

Outputs in ``out``: ``<rung>/seed-<k>/`` (each task's run folder, with ``task.json`` once
finished: a restarted study never recomputes a finished task), ``study_runs.csv`` (one row
per task), ``study.csv`` (one row per rung), ``study.md`` (the table), ``study.png``
(outputs against wall time) and ``error_estimates.json``, which ``shearlab run`` reads to
state the error of its fidelity (:func:`error_estimate_for`).

A run a numerical guard stops (:class:`shearlab.errors.SimulationError`: the fidelity is too
soft or too fast for that filling) is a result of its rung, not a failure of the study: it is
kept as a finished task with its cause (``stopped`` in ``study_runs.csv``, listed in
``study.md``), the rung's statistics are those of its other runs, and a rung with a stopped
run is not recommended (the finest rung excepted: it is the reference).

``replicas`` is one count for every rung or a count per rung (``{"quick": 5, "standard": 1}``):
a fine rung costs hours a run, so it may get fewer seeds, and its spread then shows "–".
``adopt`` takes finished (or interrupted) ``shearlab run`` folders into the study as its
tasks instead of running them again: a run is adopted only when its checkpoint's identity
(card, protocol, cell, fidelity, seed; what ``--resume`` checks) is that of one of the
study's tasks. It is copied into that task's folder, so the study's own files stay in
``out``; an interrupted run is continued there. A finished run shipped without its
checkpoint (``reports/`` keeps none) is known by its ``run.json`` instead (the same
identity, from the card values, test, cell and fidelity it records) and its outputs are
re-evaluated from its ``points.csv``; its task time is 0 (nothing ran). Its wall time is the one it was run with,
possibly on other threads and beside other jobs: ``study_runs.csv`` records where each
adopted run came from and on how many threads it ran.
"""

from __future__ import annotations

import json
import math
import pickle
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from shearlab.analysis.replicas import welch_dof
from shearlab.errors import InputError, SimulationError
from shearlab.fidelity import Fidelity
from shearlab.material import Material
from shearlab.protocol import YieldLocusTest
from shearlab.tasks import check_scheduler, run_tasks

STUDY_DIR = Path(__file__).resolve().parents[1] / "reports" / "study"

# output: (label, how its error is measured, decides the recommendation)
OUTPUTS = {
    "tau_c_kpa": ("τc [kPa]", "relative", True),
    "phi_lin_deg": ("φlin [°]", "absolute", True),
    "phi_e_deg": ("φe [°]", "absolute", True),
    "sigma_c_kpa": ("σc [kPa]", "relative", True),
    "sigma_1_kpa": ("σ1 [kPa]", "relative", False),
    "ffc": ("ffc [-]", "relative", False),
}
STAGE_GROUPS = ("fill", "consolidate", "preshear", "points")
# study.md gives a stress's error in kPa, not relative, where the finest rung's value is
# within this of zero (a cohesionless material's τc and σc); the decision is unchanged
NEAR_ZERO_KPA = 1.0
CONFIDENCE = 0.95  # of the verdict's interval on an error (two-sided)
Z_LARGE_SAMPLE = 1.959964  # the normal quantile of CONFIDENCE, for the seeds that would decide
ADOPTED = "adopted.json"  # in a task folder: the run folder it was adopted from


@dataclass(frozen=True)
class Tolerances:
    """Allowed error against the finest rung: degrees on angles, a fraction on stresses."""

    angle_deg: float = 1.0
    relative: float = 0.10

    def __post_init__(self):
        if not (0.0 < self.angle_deg <= 45.0):
            raise InputError(f"--tolerance-deg = {self.angle_deg}: allowed (0, 45] degrees")
        if not (0.0 < self.relative <= 10.0):
            raise InputError(f"--tolerance-rel = {self.relative}: allowed (0, 10] (a fraction)")

    def of(self, output: str) -> float:
        return self.angle_deg if OUTPUTS[output][1] == "absolute" else self.relative


@dataclass
class StudyResult:
    runs: pd.DataFrame
    table: pd.DataFrame
    recommended: str
    finest: str
    tolerances: Tolerances
    out: Path | None = None
    facts: dict = field(default_factory=dict)

    def markdown(self) -> str:
        text = study_markdown(self.table, self.recommended, self.finest, self.tolerances)
        def marked(column):  # the runs with a text in ``column`` (absent from older task.json)
            return self.runs[self.runs[column].fillna("") != ""] if column in self.runs else self.runs.iloc[:0]

        for _, r in marked("adopted_from").iterrows():
            text += (f"\n\n{r.fidelity} seed {r.seed}: adopted from `{r.adopted_from}` (not rerun; its wall "
                     f"time as it ran there, {int(r.threads)} thread(s))")
        for _, r in marked("stopped").iterrows():
            text += f"\n\n{r.fidelity} seed {r.seed}: stopped after {r.wall_time_s:.0f} s: {r.stopped}"
        return text


def _task(payload) -> dict:
    """One (rung, replica): a full run in its own folder; returns its summary row."""
    test, material, fidelity, seed, out, report = payload
    from shearlab.run import _locus_task

    out = Path(out)
    t0 = time.perf_counter()
    try:
        # single-threaded engines: wall times compare across rungs whatever runs beside
        result = _locus_task((test, material, None, fidelity, seed, str(out), 1, report))
    except SimulationError as error:
        # a guard stopped this filling: a result of the rung (it fails that often), kept
        # like a finished task, so a restart does not repeat it (the seed fixes the run)
        row = _stopped_row(fidelity.name, seed, str(error), time.perf_counter() - t0)
        out.mkdir(parents=True, exist_ok=True)
    else:
        row = _task_row(fidelity.name, seed, result.facts, result.locus, time.perf_counter() - t0, out)
    (out / "task.json").write_text(json.dumps(row, indent=1))
    return row


def _stopped_row(rung: str, seed: int, cause: str, task_time_s: float) -> dict:
    """The row of a run a numerical guard stopped: no outputs, its cause, the time it ran."""
    row = {"fidelity": rung, "seed": seed, "wall_time_s": task_time_s, "task_time_s": task_time_s,
           "particles": float("nan"), "particle_steps": float("nan"), "steps": float("nan"),
           "inertial_number": float("nan"), "evaluated": False, "threads": 1, "adopted_from": "",
           "stopped": cause}
    row.update({f"time_{k}_s": float("nan") for k in STAGE_GROUPS})
    row.update({name: float("nan") for name in OUTPUTS})
    return row


def _task_row(rung: str, seed: int, facts: dict, locus, task_time_s: float, out: Path) -> dict:
    """A task's row of ``study_runs.csv``: its run facts (``run.json``), times and outputs."""
    adopted = json.loads((out / ADOPTED).read_text()) if (out / ADOPTED).exists() else {}
    row = {"fidelity": rung, "seed": seed, "wall_time_s": facts["wall_time_s"],
           "task_time_s": task_time_s, "particles": facts["particles"],
           "particle_steps": facts["particle_steps"], "steps": facts["steps"],
           "inertial_number": facts["inertial_number"], "evaluated": locus is not None,
           "threads": adopted.get("threads") or facts["threads"],
           "adopted_from": adopted.get("from", ""), "stopped": ""}
    times = dict.fromkeys(STAGE_GROUPS, 0.0)
    for stage in facts["stages"]:
        kind = stage["kind"] if stage["kind"] in ("fill", "consolidate", "preshear") else "points"
        times[kind] += stage["wall_time_s"] or 0.0
    row.update({f"time_{k}_s": v for k, v in times.items()})
    for name in OUTPUTS:
        value = getattr(locus, name, None) if locus is not None else None
        row[name] = float("nan") if value is None else float(value)
    return row


def replica_counts(replicas, fidelities: list[Fidelity]) -> dict[str, int]:
    """Seeds per rung from ``--replicas``: ``None`` (each fidelity's own count), one int for
    every rung, or a mapping (or ``"quick=5,standard=1"``) naming rungs; unnamed rungs keep
    their fidelity's count."""
    counts = {f.name: f.replicas for f in fidelities}
    if replicas is None:
        return counts
    if isinstance(replicas, str):
        text = replicas.strip()
        if "=" not in text:
            try:
                replicas = int(text)
            except ValueError:
                raise InputError(f"--replicas = {text!r}: allowed a count (3) or counts per rung "
                                 f"(quick=5,standard=1)") from None
        else:
            parsed = {}
            for part in filter(None, (p.strip() for p in text.split(","))):
                name, _, value = part.partition("=")
                try:
                    parsed[name.strip()] = int(value)
                except ValueError:
                    raise InputError(f"--replicas = {text!r}: {part!r} is not rung=count: allowed "
                                     f"counts per rung like quick=5,standard=1") from None
            replicas = parsed
    if isinstance(replicas, dict):
        for name, count in replicas.items():
            if name not in counts:
                raise InputError(f"--replicas: rung {name!r}: allowed one of {', '.join(counts)}")
            counts[name] = count
    else:
        counts = dict.fromkeys(counts, replicas)
    for name, count in counts.items():
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 100:
            raise InputError(f"--replicas = {count!r} for {name}: allowed 1 … 100")
    return counts


def _adopted_before(record: Path, folder: Path) -> bool:
    """Whether the task folder's adoption record names ``folder``: the same folder, or, in a
    checkout moved or cloned with its study, the same relative path given again (the same
    command line run from the new place)."""
    if not record.exists():
        return False
    earlier = json.loads(record.read_text())
    if earlier["resolved"] == str(folder.resolve()):
        return True
    return not Path(earlier["from"]).is_absolute() and Path(earlier["from"]) == folder


def adopt_runs(folders, material: Material, test: YieldLocusTest, fidelities: list[Fidelity],
               counts: dict[str, int], out: Path) -> list[tuple[str, int]]:
    """Copy runs made outside the study into the task folders they are (see the module
    docstring); returns the (rung, seed) of each. Everything is checked before anything is
    copied, so a refused adoption leaves ``out`` as it was."""
    from shearlab.run import CHECKPOINT, _identity, _same_identity, identity_of_finished_run

    plan = []
    for folder in map(Path, folders):
        checkpoint, facts_path = folder / CHECKPOINT, folder / "run.json"
        if checkpoint.is_file():
            try:
                with open(checkpoint, "rb") as handle:
                    state = pickle.load(handle)
                seed, identity = int(state["seed"]), state.get("identity")
            except Exception as error:  # noqa: BLE001 - any unreadable checkpoint is one message
                raise InputError(f"{checkpoint}: --adopt: not a readable shearlab checkpoint "
                                 f"({type(error).__name__}): allowed the checkpoint a run wrote") from None
            from_files = False
        elif facts_path.is_file() and (folder / "points.csv").is_file():
            # a finished run shipped without its checkpoint: known by its run.json
            try:
                facts = json.loads(facts_path.read_text())
                seed, identity = int(facts["seed"]), identity_of_finished_run(facts)
            except (ValueError, KeyError, TypeError) as error:
                raise InputError(f"{facts_path}: --adopt: not a shearlab run.json ({type(error).__name__}): "
                                 f"allowed the run.json a finished run wrote") from None
            if identity is None:
                raise InputError(f"{facts_path}: --adopt: written before run.json held the card's values "
                                 f"(card_values), so what was run cannot be checked: allowed a run with its "
                                 f"{CHECKPOINT}, or a run.json with card_values")
            from_files = True
        else:
            raise InputError(f"{folder}: --adopt: no {CHECKPOINT} there, nor a finished run's run.json and "
                             f"points.csv: allowed the folder of a shearlab run")
        match = [f for f in fidelities
                 if _same_identity(identity, _identity(test, material, f.cell, f, seed))]
        if not match:
            raise InputError(f"{folder}: --adopt: a run of another card, protocol, σpre, cell or "
                             f"fidelity than this study's ({material.name}, {test.name} at "
                             f"{test.sigma_pre_kpa:g} kPa, rungs {', '.join(counts)}): allowed a run "
                             f"made with the same card and protocol at one of the study's fidelities")
        name = match[0].name
        if seed > counts[name]:
            raise InputError(f"{folder}: --adopt: seed {seed} at {name}, but the study runs seeds "
                             f"1 … {counts[name]} there: allowed --replicas {name}={seed} or more")
        slot = out / name / f"seed-{seed}"
        if (name, seed) in [(n, s) for n, s, *_ in plan]:
            raise InputError(f"{folder}: --adopt: a second run for {name} seed {seed}: allowed one")
        again = _adopted_before(slot / ADOPTED, folder)
        if not again and slot.exists() and any(slot.iterdir()):
            raise InputError(f"{slot}: --adopt {folder}: the study already has a run there: allowed "
                             f"an empty task folder (remove it, or study into another --out)")
        plan.append((name, seed, folder, slot, again, from_files))
    adopted = []
    for name, seed, folder, slot, again, from_files in plan:
        adopted.append((name, seed))
        if again:  # adopted by an earlier invocation of the same study
            continue
        shutil.copytree(folder, slot, dirs_exist_ok=True)
        (slot / "task.json").unlink(missing_ok=True)
        facts = {}
        if (folder / "run.json").is_file():  # how it was run (the resumed copy runs on one thread)
            facts = json.loads((folder / "run.json").read_text())
        (slot / ADOPTED).write_text(json.dumps({"from": str(folder), "resolved": str(folder.resolve()),
                                                 "threads": facts.get("threads")}))
        if from_files:  # nothing to resume: the task's row is the run's files, re-evaluated
            from shearlab.run import evaluate_points

            evaluation, _ = evaluate_points(pd.read_csv(slot / "points.csv"))
            row = _task_row(name, seed, facts, None if evaluation is None else evaluation.loci[0], 0.0, slot)
            (slot / "task.json").write_text(json.dumps(row, indent=1))
    return adopted


def run_study(material: Material, test: YieldLocusTest, fidelities: list[Fidelity], *,
              replicas=None, out: str | Path | None = None, jobs: int = 1, scheduler=None,
              tolerances: Tolerances | None = None, progress=None, adopt=(), run_reports: bool = True) -> StudyResult:
    """Run the ladder (cheapest first, finest last); see the module docstring. ``run_reports``
    False: each run's folder gets its data files but no ``report.pdf`` (6-13 s a run)."""
    tolerances = tolerances or Tolerances()
    if len(fidelities) < 2:
        raise InputError(f"--fidelities = {','.join(f.name for f in fidelities)}: allowed two or more "
                         f"rungs, quickest first and finest last")
    names = [f.name for f in fidelities]
    if len(set(names)) != len(names):
        raise InputError(f"--fidelities = {','.join(names)}: a rung appears twice; allowed distinct names")
    counts = replica_counts(replicas, fidelities)
    if not (1 <= jobs <= 64):
        raise InputError(f"--jobs = {jobs}: allowed 1 … 64")
    check_scheduler(scheduler)
    out = Path(out) if out is not None else Path("runs") / f"study-{material.name}"
    adopt_runs(adopt, material, test, fidelities, counts, out)
    out.mkdir(parents=True, exist_ok=True)
    rows, payloads = [], {}
    for fidelity in fidelities:
        for k in range(counts[fidelity.name]):
            folder = out / fidelity.name / f"seed-{k + 1}"
            done = folder / "task.json"
            if done.exists():
                rows.append(json.loads(done.read_text()))
            else:
                payloads[(fidelity.name, k + 1)] = (test, material, fidelity, k + 1, str(folder), run_reports)
    for key, row in run_tasks(_task, payloads, jobs=jobs, scheduler=scheduler):
        rows.append(row)
        if progress is not None:
            progress(key, row)
    runs = pd.DataFrame(rows)
    runs["rung"] = runs.fidelity.map({n: i for i, n in enumerate(names)})
    runs = runs.sort_values(["rung", "seed"]).drop(columns="rung").reset_index(drop=True)
    table = summarise(runs, names, tolerances)
    recommended = recommend(table, tolerances)
    result = StudyResult(runs, table, recommended, names[-1], tolerances, out,
                         facts={"material": material.name, "card": material.card_path,
                                "physics": card_physics(material),
                                "test": test.to_dict(),
                                "fidelities": {f.name: f.to_dict() for f in fidelities}})
    write_study(result)
    return result


def summarise(runs: pd.DataFrame, names: list[str], tolerances: Tolerances) -> pd.DataFrame:
    """One row per rung: cost, time split, and per output mean, spread and error vs the finest."""
    finest = runs[runs.fidelity == names[-1]]
    rows = []
    for name in names:
        group = runs[runs.fidelity == name]
        stopped = int((group.stopped.fillna("") != "").sum()) if "stopped" in group else 0
        row = {"fidelity": name, "replicas": len(group), "evaluated": int(group.evaluated.sum()), "stopped": stopped,
               "wall_time_s": group.wall_time_s.mean(), "particle_steps": group.particle_steps.mean(),
               "particles": group.particles.mean(), "inertial_number": group.inertial_number.mean()}
        total = sum(group[f"time_{k}_s"].mean() for k in STAGE_GROUPS) or float("nan")
        for k in STAGE_GROUPS:
            row[f"share_{k}"] = group[f"time_{k}_s"].mean() / total
        inside = True
        for output, (_, kind, decides) in OUTPUTS.items():
            # ffc is infinite where σc <= 0: such replicas have no finite value to average
            values = group[output].replace([np.inf, -np.inf], np.nan).dropna()
            finest_values = finest[output].replace([np.inf, -np.inf], np.nan).dropna()
            reference = finest_values.mean()
            mean = values.mean() if len(values) else float("nan")
            row[output] = mean
            row[f"{output}_spread"] = values.std(ddof=1) if len(values) >= 2 else float("nan")
            error = mean - reference
            row[f"{output}_error_abs"] = error  # in the output's unit
            if kind == "relative":
                error = error / abs(reference) if reference not in (0.0,) and np.isfinite(reference) else float("nan")
            row[f"{output}_error"] = error
            row[f"{output}_error_se"] = _error_se(values, finest_values, kind, reference) if name != names[-1] \
                else float("nan")
            if decides:
                ok = bool(np.isfinite(error) and abs(error) <= tolerances.of(output))
                row[f"{output}_ok"] = ok
                inside &= ok or name == names[-1]
                verdict, seeds = ("", math.nan) if name == names[-1] else \
                    decide(values, finest_values, kind, reference, tolerances.of(output))
                row[f"{output}_verdict"], row[f"{output}_seeds_to_decide"] = verdict, seeds
        # a rung whose runs a guard stops is not one to recommend, whatever its others give
        row["within_tolerance"] = inside and (stopped == 0 or name == names[-1])
        row["verdict"], row["seeds_to_decide"] = ("", math.nan) if name == names[-1] else _rung_verdict(row)
        # what deciding it would cost: the runs both rungs lack, at their measured wall times
        # (none where the verdict is decided or unknown: seeds_to_decide NaN)
        seeds = row["seeds_to_decide"] if math.isfinite(row["seeds_to_decide"]) else 0.0
        lacking = [(max(0.0, seeds - len(g)), g.wall_time_s.mean()) for g in (group, finest)]
        row["runs_to_decide"] = sum(n for n, _ in lacking)
        row["time_to_decide_s"] = sum(n * t for n, t in lacking)
        rows.append(row)
    return pd.DataFrame(rows)


def decide(values: pd.Series, finest_values: pd.Series, kind: str, reference: float,
           tolerance: float) -> tuple[str, float]:
    """The verdict at ``CONFIDENCE`` on one output's error ``mean(values) - mean(finest)``
    (relative to ``reference`` for a ``"relative"`` output) against ``tolerance``: "inside",
    "outside", "undecided" or "no spread" (a rung of one run), and the seeds a rung that would
    decide it (NaN where decided or unknown); see the module docstring."""
    scale = abs(reference) if kind == "relative" else 1.0  # spreads in the error's unit
    if len(values) == 0 or len(finest_values) == 0 or not (np.isfinite(scale) and scale > 0.0):
        return "", math.nan
    error = (values.mean() - finest_values.mean()) / scale
    var_rung = values.var(ddof=1) / scale**2 if len(values) >= 2 else math.nan
    var_finest = finest_values.var(ddof=1) / scale**2 if len(finest_values) >= 2 else math.nan
    margin = abs(abs(error) - tolerance)
    borrowed = (var_rung if math.isfinite(var_rung) else var_finest) + \
        (var_finest if math.isfinite(var_finest) else var_rung)
    seeds = float(math.ceil(Z_LARGE_SAMPLE**2 * borrowed / margin**2)) \
        if math.isfinite(borrowed) and margin > 0.0 else math.nan
    if not (math.isfinite(var_rung) and math.isfinite(var_finest)):
        return "no spread", seeds
    share_rung, share_finest = var_rung / len(values), var_finest / len(finest_values)
    half = 0.0
    if share_rung + share_finest > 0.0:
        dof = welch_dof(share_rung, len(values), share_finest, len(finest_values))
        half = float(stats.t.ppf(0.5 + CONFIDENCE / 2.0, dof)) * math.sqrt(share_rung + share_finest)
    if abs(error) + half <= tolerance:
        return "inside", math.nan
    if abs(error) - half > tolerance:
        return "outside", math.nan
    return "undecided", seeds


def _rung_verdict(row: dict) -> tuple[str, float]:
    """A rung's verdict from its deciding outputs' (see the module docstring), and the seeds
    a rung that would decide it: where a mean lies outside the tolerance, the fewest that
    would show one such output outside; where all lie inside, the most any output needs."""
    verdicts = {o: row.get(f"{o}_verdict", "") for o, (_, _, decides) in OUTPUTS.items() if decides}
    if "outside" in verdicts.values():
        return "outside", math.nan
    if verdicts and all(v == "inside" for v in verdicts.values()):
        return "inside", math.nan
    undecided = "no spread" if "no spread" in verdicts.values() else "undecided"
    seeds = {o: row[f"{o}_seeds_to_decide"] for o, v in verdicts.items() if v in ("undecided", "no spread")}
    out_by_mean = [n for o, n in seeds.items() if not row.get(f"{o}_ok", True) and math.isfinite(n)]
    if out_by_mean:
        return undecided, min(out_by_mean)
    known = [n for n in seeds.values() if math.isfinite(n)]
    return undecided, max(known) if known else math.nan


def _error_se(values: pd.Series, finest_values: pd.Series, kind: str, reference: float) -> float:
    """Standard error of ``mean(rung) - mean(finest)`` from the replicas: sqrt(s²/n) summed
    over both rungs (Welch's). A rung with one run has no spread and adds nothing, so with
    one finest run this is the rung's own share only: a lower bound."""
    variance = sum(v.var(ddof=1) / len(v) for v in (values, finest_values) if len(v) >= 2)
    if not any(len(v) >= 2 for v in (values, finest_values)):
        return float("nan")
    se = math.sqrt(variance)
    if kind == "relative":
        return se / abs(reference) if reference != 0.0 and np.isfinite(reference) else float("nan")
    return se


def recommend(table: pd.DataFrame, tolerances: Tolerances) -> str:
    """The cheapest rung inside the tolerances (the finest rung always is)."""
    inside = table[table.within_tolerance]
    return str(inside.sort_values("wall_time_s").iloc[0].fidelity)


def _error_text(output: str, error, se, finest=None, difference=None) -> str | None:
    """An error as the study writes it: degrees or percent, ± its standard error where known;
    a stress whose ``finest`` value is ≈ 0 (``NEAR_ZERO_KPA``) as its ``difference`` in kPa.
    ``None`` where there is no error."""
    label, kind, _ = OUTPUTS[output]
    if "kPa" in label and _finite(finest) is not None and _finite(difference) is not None \
            and abs(finest) < NEAR_ZERO_KPA:
        return f"{difference:+.2f} kPa against ≈ 0"  # a ratio to a cohesionless reference is round-off
    if _finite(error) is None:
        return None
    text = f"{error:+.1f}°" if kind == "absolute" else f"{100 * error:+.0f} %"
    if _finite(se) is not None:
        text += f" ± {se:.1f}°" if kind == "absolute" else f" ± {100 * se:.0f} %"
    return text


def verdict_text(row) -> str:
    """A rung's verdict as ``study.md`` and a run's report state it: the word, the outputs it
    rests on and, where undecided, the seeds a rung that would decide it."""
    verdict = row.get("verdict", "")
    if not isinstance(verdict, str) or not verdict:
        return "reference"
    if verdict == "inside":
        return "inside"
    deciding = [o for o, (_, _, decides) in OUTPUTS.items() if decides]
    label = {o: OUTPUTS[o][0].split(" ")[0] for o in deciding}
    if verdict == "outside":
        return "outside on " + ", ".join(label[o] for o in deciding if row.get(f"{o}_verdict") == "outside")
    open_ = [o for o in deciding if row.get(f"{o}_verdict") in ("undecided", "no spread")]
    out_by_mean = [o for o in open_ if not row.get(f"{o}_ok", True)]
    text = f"{verdict}: " + (f"outside by its mean on {', '.join(label[o] for o in out_by_mean)}" if out_by_mean
                             else "inside by its means")
    seeds = _finite(row.get("seeds_to_decide"))
    if seeds is not None:
        text += f"; ≈{seeds:.0f} seeds a rung would show it" if seeds <= 1000 else "; > 1000 seeds a rung would show it"
        more, cost = _finite(row.get("runs_to_decide")), _finite(row.get("time_to_decide_s"))
        if seeds <= 1000 and more and cost is not None:
            text += f" ({more:.0f} more runs, ≈{duration_text(cost)} at their wall times)"
    return text


def duration_text(seconds: float) -> str:
    """A wall time as a reader takes it in: seconds below a minute, minutes below an hour,
    hours (to a tenth below ten) above; each unit only while its rounded figure stays below
    the next unit (59.7 s reads 1 min, not 60 s)."""
    if round(seconds) < 60:
        return f"{seconds:.0f} s"
    if round(seconds / 60.0) < 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h" if round(seconds / 3600.0, 1) < 10.0 else f"{seconds / 3600:.0f} h"


def run_time_text(rung: dict | None) -> str:
    """``"8 min a run"`` from a rung's mean ``wall_time_s`` (a study's or a chute
    comparison's), or "" when it has none."""
    wall = _finite((rung or {}).get("wall_time_s"))
    return f"{duration_text(wall)} a run" if wall else ""


def _cell(value, digits=2) -> str:
    return "–" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.{digits}f}"


def study_markdown(table: pd.DataFrame, recommended: str, finest: str, tolerances: Tolerances) -> str:
    lines = ["| fidelity | replicas | wall time [s] | particle-steps | " +
             " | ".join(OUTPUTS[o][0] + " mean ± spread (error)" for o in OUTPUTS) +
             f" | time: fill / consol. / preshear / points | at {100 * CONFIDENCE:.0f} % |",
             "|" + "---|" * (6 + len(OUTPUTS))]
    reference = table[table.fidelity == finest].iloc[0]
    for _, r in table.iterrows():
        cells = []
        for o in OUTPUTS:
            err = _error_text(o, r[f"{o}_error"], r.get(f"{o}_error_se"),
                              None if r.fidelity == finest else reference[o], r.get(f"{o}_error_abs")) or "–"
            cells.append(f"{_cell(r[o])} ± {_cell(r[f'{o}_spread'])} ({err})")
        share = " / ".join(f"{100 * r[f'share_{k}']:.0f} %" for k in STAGE_GROUPS)
        name = f"**{r.fidelity}**" if r.fidelity == recommended else r.fidelity
        runs = f"{r.replicas} ({int(r.stopped)} stopped)" if r.get("stopped", 0) else f"{r.replicas}"
        lines.append(f"| {name} | {runs} | {r.wall_time_s:.0f} | {r.particle_steps:.3g} | "
                     + " | ".join(cells) + f" | {share} | {verdict_text(r)} |")
    lines.append("")
    lines.append(f"Errors against `{finest}` (the finest rung); tolerances {tolerances.angle_deg:g}° on φlin "
                 f"and φe, {100 * tolerances.relative:g} % on τc and σc. Recommended (cheapest inside them): "
                 f"**{recommended}**. Spread = sample standard deviation over the replicas (seeds); "
                 f"the error's ± is its standard error from the spreads (s²/n of both rungs; "
                 f"a rung of one run adds nothing, so with one {finest} run it is a lower bound). A run a "
                 f"numerical guard stopped has no outputs; its rung's statistics are those of the others, "
                 f"its wall time (until the stop) is in the rung's mean, and a rung with a stopped run "
                 f"is not recommended.")
    lines.append("")
    lines.append(f"The recommendation judges the means. The last column judges them against their noise: "
                 f"*inside* (or *outside*) where the error's {100 * CONFIDENCE:.0f} % interval (Welch's t "
                 f"on both rungs' replicas) lies within (beyond) the tolerance on every deciding output (on "
                 f"one), *undecided* where it straddles it, *no spread* where a rung has one run; and the "
                 f"seeds a rung (the same on both) that would decide it if the means and spreads stayed "
                 f"as measured.")
    row = table[table.fidelity == recommended].iloc[0]
    if recommended != finest and row.verdict != "inside":
        lines.append("")
        lines.append(f"**{recommended}** is inside the tolerances by its mean, not yet by its noise: "
                     f"{verdict_text(row)}.")
    return "\n".join(lines)


def write_study(result: StudyResult) -> None:
    out = result.out
    result.runs.to_csv(out / "study_runs.csv", index=False)
    result.table.to_csv(out / "study.csv", index=False)
    (out / "study.md").write_text(result.markdown() + "\n")
    estimates = {"material": result.facts["material"], "physics": result.facts.get("physics"),
                 "test": result.facts["test"],
                 "finest": result.finest, "recommended": result.recommended,
                 "tolerances": {"angle_deg": result.tolerances.angle_deg, "relative": result.tolerances.relative},
                 "rungs": {}}
    finest_row = result.table[result.table.fidelity == result.finest].iloc[0]
    for _, r in result.table.iterrows():
        estimates["rungs"][r.fidelity] = {
            "replicas": int(r.replicas), "stopped": int(r.stopped), "wall_time_s": float(r.wall_time_s),
            **{f"{o}_error": _finite(r[f"{o}_error"]) for o in OUTPUTS},
            **{f"{o}_error_se": _finite(r[f"{o}_error_se"]) for o in OUTPUTS},
            **{f"{o}_error_abs": _finite(r[f"{o}_error_abs"]) for o in OUTPUTS},
            **{f"{o}_finest": _finite(finest_row[o]) for o in OUTPUTS},
            **{f"{o}_spread": _finite(r[f"{o}_spread"]) for o in OUTPUTS},
            "verdict": r.get("verdict", ""), "verdict_text": verdict_text(r),
            "seeds_to_decide": _finite(r.get("seeds_to_decide", math.nan)),
            "runs_to_decide": _finite(r.get("runs_to_decide", math.nan)),
            "time_to_decide_s": _finite(r.get("time_to_decide_s", math.nan)),
            **{f"{o}_verdict": r.get(f"{o}_verdict", "") for o, (_, _, d) in OUTPUTS.items() if d}}
    (out / "error_estimates.json").write_text(json.dumps(estimates, indent=1))
    _plot(result, out / "study.png")


def _finite(value) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _plot(result: StudyResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(11, 6.5), constrained_layout=True)
    table, runs = result.table, result.runs
    finest = table[table.fidelity == result.finest].iloc[0]
    for ax, (output, (label, kind, decides)) in zip(axes.flat, OUTPUTS.items()):
        for _, r in table.iterrows():
            group = runs[runs.fidelity == r.fidelity]
            ax.plot(group.wall_time_s, group[output], "o", alpha=0.35, color="0.4")
            ax.errorbar([r.wall_time_s], [r[output]], yerr=[0 if not math.isfinite(r[f"{output}_spread"])
                                                           else r[f"{output}_spread"]],
                        fmt="s", capsize=4, label=r.fidelity)
            ax.annotate(r.fidelity, (r.wall_time_s, r[output]), textcoords="offset points", xytext=(5, 5),
                        fontsize=8)
        ref = finest[output]
        if decides and math.isfinite(ref):
            tol = result.tolerances.of(output)
            band = tol if kind == "absolute" else tol * abs(ref)
            ax.axhspan(ref - band, ref + band, color="tab:green", alpha=0.12, lw=0)
        ax.set_xscale("log")
        ax.set_xlabel("wall time per run [s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{result.facts['material']}: outputs against run time (band: tolerance around "
                 f"{result.finest}; recommended {result.recommended})")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def card_physics(material: Material) -> dict:
    """A card's values without its labels (name, description, source, laboratory
    reference), as JSON gives them back: two cards with the same physics are the same DEM
    material."""
    return physics_of_card_values(material.to_dict())


def physics_of_card_values(values: dict) -> dict:
    """:func:`card_physics` of a card's values as a dict (``Material.to_dict``, or as a
    checkpoint's identity holds them)."""
    values = {k: v for k, v in values.items() if k not in ("name", "description", "source", "reference")}
    return json.loads(json.dumps(values, default=str))


def error_estimate_for(fidelity: Fidelity, material: Material | str | None = None,
                       search: Path | None = None) -> str:
    """What ``shearlab run`` states as its fidelity's error: the committed studies that have
    this rung, those of a card with the same physics (``card_physics``: a card shipped under
    another name is still that material) before those of the same name, before any other; or
    that none exists.

    Studies against the same finest rung measure the same error: of them the one with the
    most runs of that reference is quoted, then the one that measured the most rungs against
    it (a ladder before a pair that shares its reference runs), then the first by path.
    Studies against different references measure different errors (a sector against the
    whole cell, and its speed and time step against a finer sector), so each is quoted, the
    costliest reference first. A rung that is the reference of a study is said to be so only
    where no study measured it. Each clause gives the mean wall time of a run of the rung and
    of its reference as the study measured them (on the study's host and threads): the error
    against its run time."""
    name = material if isinstance(material, str) or material is None else material.name
    physics = None if isinstance(material, str) or material is None else card_physics(material)
    quoted = _quoted_studies(fidelity.name, name, physics, search)
    if not quoted:
        return "none measured yet for this fidelity (shearlab study has not been run)"
    return "; ".join(_study_clause(fidelity, path, data) for path, data in quoted)


def study_run_time(fidelity_name: str, material_name: str | None, physics: dict | None = None,
                   search: Path | None = None) -> tuple[float, str, str] | None:
    """``(wall time of a run of the rung, the study's path, its test)`` from the first study
    :func:`error_estimate_for` quotes for this rung and card (``physics``: see
    :func:`card_physics`), or None: what ``shearlab status`` sets an unfinished run's time
    beside. The test is the study's (``name at σpre X kPa``; "" when not recorded): a run of
    another protocol takes another time."""
    for path, data in _quoted_studies(fidelity_name, material_name, physics, search):
        wall = _finite(data["rungs"][fidelity_name].get("wall_time_s"))
        if wall:
            return wall, shown_path(path), _test_text(data)
    return None


def _test_text(data: dict) -> str:
    """A study's test as its quotes name it (``name at σpre X kPa``), or "" when not recorded."""
    test = data.get("test") or {}
    return f"{test['name']} at σpre {test['sigma_pre_kpa']:g} kPa" if "name" in test and "sigma_pre_kpa" in test else ""


def _quoted_studies(fidelity_name: str, name: str | None, physics: dict | None,
                    search: Path | None = None) -> list[tuple[str, dict]]:
    """The studies :func:`error_estimate_for` quotes for this rung and card, in its order."""
    search = search or STUDY_DIR
    found = []
    for path in sorted(Path(search).glob("*/error_estimates.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if fidelity_name in data.get("rungs", {}):
            same_physics = physics is not None and data.get("physics") == physics
            found.append(((not same_physics, data.get("material") != name), str(path), data))
    if not found:
        return []
    match = min(f[0] for f in found)
    by_reference: dict[str, tuple] = {}
    for _, path, data in (f for f in found if f[0] == match):
        finest = data["rungs"].get(data["finest"], {})
        support = (finest.get("replicas") or 0, len(data["rungs"]))
        best = by_reference.get(data["finest"])
        if best is None or support > best[0]:  # paths come sorted: ties keep the first
            by_reference[data["finest"]] = (support, finest.get("wall_time_s") or 0.0, path, data)
    quoted = sorted(by_reference.values(), key=lambda b: -b[1])  # the costliest reference first
    measured = [q for q in quoted if q[3]["finest"] != fidelity_name]
    quoted = measured or quoted[:1]  # "the reference of X" only where no study measured it
    return [(path, data) for _, _, path, data in quoted]


def _study_clause(fidelity: Fidelity, path: str, data: dict) -> str:
    """One study's measure of ``fidelity``'s error (or that the rung is its reference)."""
    path = shown_path(path)
    rung = data["rungs"][fidelity.name]
    # what a run of the rung cost where the study ran it (its host, its threads): the error
    # comes with its run time
    cost = run_time_text(rung)
    cost = f", {cost}" if cost else ""
    if fidelity.name == data["finest"]:
        return (f"the finest rung of {path} (errors are measured against it{cost}); replica spread φe "
                f"{_fmt(rung.get('phi_e_deg_spread'), '°')}, τc {_fmt(rung.get('tau_c_kpa_spread'), ' kPa')}")
    parts = []
    for output, (label, _, _) in OUTPUTS.items():
        # error_estimates.json from before the standard error and finest values have none
        text = _error_text(output, rung.get(f"{output}_error"), rung.get(f"{output}_error_se"),
                           rung.get(f"{output}_finest"), rung.get(f"{output}_error_abs"))
        if text is not None:
            parts.append(f"{label.split(' ')[0]} {text}")
    of = _test_text(data)
    of = f", {of}" if of else ""
    stopped = f", {rung['stopped']} stopped by a guard" if rung.get("stopped") else ""
    # error_estimates.json from before the verdict has none
    verdict = f"; at {100 * CONFIDENCE:.0f} %: {rung['verdict_text']}" if rung.get("verdict_text") else ""
    finest = run_time_text(data["rungs"].get(data["finest"]))
    finest_cost = f" ({finest})" if finest else ""
    return (f"against {data['finest']}{finest_cost} in {path} ({data['material']}{of}, {rung['replicas']} replicas{stopped}{cost}): "
            + ", ".join(parts) + verdict)


def shown_path(path) -> str:
    """A file of the project as a report names it: relative to the project's root (the same
    on every machine), or as it is when it lies elsewhere."""
    path = Path(path).resolve()
    try:
        return str(path.relative_to(STUDY_DIR.parents[1]))
    except ValueError:
        return str(path)


def _fmt(value, unit: str) -> str:
    return "–" if value is None else f"{value:.2f}{unit}"
