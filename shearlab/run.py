"""Running a test: stages in order, a checkpoint after each, outputs, and the evaluation.

``run_test(test, material, cell, fidelity, out=...)`` fills a cell, runs the test's stage
plan, evaluates the shear points with :mod:`shearlab.analysis` and returns a
:class:`Result`. With ``out`` it writes, as it goes:

* ``checkpoint.pkl`` after every finished stage (the whole cell state and the results so
  far; ``resume=True`` continues from it and loses nothing), and every
  ``checkpoint_every_s`` (5 min) of wall time inside a long stage (the stage continues from
  its last chunk: a standard-cell preshear takes an hour);
* ``records/<stage>.csv`` (the stage's time series) and ``snapshots/<stage>.vtk`` (particles,
  for ParaView);
* at the end ``run.json`` (card, protocol, fidelity, versions, seed, wall time per stage,
  particle count, steps), ``records.csv``, ``shear_points.csv``, ``flow_properties.csv`` and
  ``report.pdf`` (:func:`shearlab.report.write_report`).

In ``saved-preshear`` mode the shear points start from one saved presheared state and are
independent: with ``jobs > 1`` they run in parallel processes (each single-threaded), and
with ``scheduler`` on a Dask cluster (:mod:`shearlab.tasks`).
A killed run resumed with the same seed and thread count repeats the uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import pandas as pd

import shearlab
from shearlab.cell import CellModel, RingShearCell, build_cell
from shearlab.errors import InputError, SimulationError
from shearlab.fidelity import Fidelity
from shearlab.material import Material
from shearlab.protocol import Progress, StageResult, YieldLocusTest, _no_progress
from shearlab.tasks import TaskFailure, check_scheduler, run_tasks
from shearlab.vtk import write_particles_vtk

CHECKPOINT = "checkpoint.pkl"
CHECKPOINT_EVERY_S = 300.0  # wall time between checkpoints inside a long stage
SHEAR_ZONE_DIAMETERS = 10.0  # shear-band thickness for the inertial number (Schulze: ~10 d)


def _sector_text(fraction: float, bar_count: int) -> str:
    """How a report names a sector cell ('' for the whole ring)."""
    if fraction >= 1.0:
        return ""
    return (f"; a 1/{round(1 / fraction)} sector periodic in the angle ({360 * fraction:g}°, "
            f"{round(bar_count * fraction)} of the bars)")


@dataclass
class Result:
    """A finished (or partly finished) test."""

    test: YieldLocusTest
    material: Material
    fidelity: Fidelity
    stages: list[StageResult]
    evaluation: object | None
    facts: dict
    out: Path | None = None

    @property
    def records(self) -> pd.DataFrame:
        """All stage records in order (``stage`` column names the stage)."""
        return pd.concat([s.records for s in self.stages], ignore_index=True)

    @property
    def shear_points(self) -> pd.DataFrame:
        """Preshear and shear points in the ``shearlab evaluate`` format."""
        return shear_points_frame(self.stages, self.test.name)

    @property
    def locus(self):
        """The evaluated yield locus (a :class:`shearlab.analysis.LocusEvaluation`)."""
        return None if self.evaluation is None else self.evaluation.loci[0]

    def report_facts(self) -> dict:
        """The run facts an engineer reads beside the results (all of them: ``run.json``)."""
        f = self.facts
        cell = f["cell"]
        facts = {
            "fidelity": f"{self.fidelity.name} ({self.fidelity.source})",
            "error estimate": f["error_estimate"],
            "test": f"{f['test']['name']}: sigma_pre {f['test']['sigma_pre_kpa']} kPa, "
                    f"sigma_sh {', '.join(f'{v:g}' for v in f['test']['sigma_sh_kpa'])} kPa",
            "sequence": f["mode"],
            "cell": f"Ri {cell['inner_radius_mm']:g} mm, Ro {cell['outer_radius_mm']:g} mm, fill "
                    f"{cell['fill_height_mm']:g} mm, {cell['bar_count']} bars, r_m {cell['shear_radius_mm']:.2f} mm"
                    + _sector_text(cell.get("sector_fraction", 1.0), cell["bar_count"]),
            "particles": f"{f['particles']} (+ {f['bar_particles']} bar spheres)",
            "stiffness scale": f["stiffness_scale"],
            "shear velocity [mm/s]": self.fidelity.shear_velocity_mm_s,
            "inertial number": f"{f['inertial_number']:.1e}",
            "time step [s]": f"{f['dt_s']:.3e} (stable limit {f['dt_limit_s']:.3e})",
            "steps": f["steps"],
            "wall time [s]": round(f["wall_time_s"], 1),
            "seed": f["seed"],
            "versions": ", ".join(f"{k} {v}" for k, v in f["versions"].items()),
        }
        for stage in f["stages"]:
            if not stage["reached"]:
                facts[f"stage {stage['label']}"] = f"end condition not reached: {stage['note']}"
        on_plateau = [s["label"] for s in f["stages"] if s.get("failure") == "plateau"]
        if on_plateau:
            facts["shear points on a plateau"] = (f"{', '.join(on_plateau)}: τ levelled off without a peak; the "
                                                  f"point is the plateau's highest smoothed τ")
        ref = f.get("reference")
        if ref:
            facts["reference (card)"] = ", ".join(f"{k} {v}" for k, v in ref.items() if k != "source")
        return facts

    def report(self, path: str | Path, pages: bool = True) -> Path:
        """Write the report folder (PDF, CSV, figures; ``pages`` False: the CSV and JSON tables
        only); returns the PDF's path (where it would be, with ``pages`` False)."""
        from shearlab.report import write_report

        path = Path(path)
        write_report(path, self.evaluation, records=self.records, run_facts=self.report_facts(),
                     material_name=self.material.name, data_source=f"shearlab DEM ({self.fidelity.name} fidelity)",
                     pages=pages)
        return path / "report.pdf"


def shear_points_frame(stages: list[StageResult], locus: str) -> pd.DataFrame:
    """The measured points; ``failure`` says how a shear point was found (``peak``,
    ``plateau``, ``none``: ``StageResult.failure``; empty for a preshear point)."""
    rows = []
    for s in stages:
        if s.kind in ("preshear", "shear") and s.tau_kpa is not None:
            rows.append({"locus": locus, "kind": s.kind, "sigma_kpa": s.sigma_kpa, "tau_kpa": s.tau_kpa,
                         "rho_b_kg_m3": s.rho_b_kg_m3, "stage": s.label, "reached": s.reached,
                         "failure": s.failure})
    return pd.DataFrame(rows)


def scaled_material(material: Material, fidelity: Fidelity) -> Material:
    """The card with the fidelity's stiffness scaling (k1, k2, k_adh all × scale)."""
    return material.with_stiffness_scale(fidelity.stiffness_scale)


def source_revision(package_dir: Path | None = None) -> str:
    """The git commit the package ran from, ``+local changes`` when its files differ from it,
    or ``unknown`` outside a git checkout (an installed wheel). Two runs of the same card,
    seed and fidelity repeat each other bit for bit only on the same engine source: this
    says which one a run had."""
    import subprocess

    where = Path(package_dir or Path(shearlab.__file__).parent)
    try:
        commit = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        changes = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "--", "."],
                                 capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + (" +local changes" if changes else "")


def processor_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The processor's model name (Linux ``/proc/cpuinfo``; elsewhere what ``platform``
    knows, or ``unknown``)."""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


# instruction-set extensions that can change what the compiler emits for the engine's
# arithmetic: fused multiply-add (measured to change the bits) and the vector widths
RESULT_EXTENSIONS = ("avx512f", "avx2", "fma", "neon", "sve")


def compile_target() -> str:
    """What the engine's kernels are compiled for: the processor name LLVM targets and the
    extensions of ``RESULT_EXTENSIONS`` it may use (Numba's defaults: the host's, unless
    ``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES`` say otherwise), e.g.
    ``znver2 (avx2, fma)``.

    The kernels are compiled with fastmath (``engine.jit``: contraction into fused
    multiply-adds, reassociation), so the bits of a run depend on what the target allows.
    Measured on one host (the peer bed's forces and positions after 3 300 steps): the same
    bits with ``NUMBA_CPU_NAME`` znver2, znver3, haswell and x86-64-v3, all with FMA;
    other bits without FMA (baseline x86-64, or haswell with ``-fma``, which agree with
    each other: AVX2 against SSE2 did not change them); on an AVX-512 host the code for
    znver1 and for znver5 wrote the same demo records. A DEM run amplifies round-off into
    another filling's result: the demo's φe was 61.1° on AVX2 hosts and 80.8° on AVX-512
    ones from one source, not through the kernels but through NumPy's AVX-512 loops in the
    masses and radii (``shearlab/portable.py``, which now computes them). A report
    names its target and NumPy's loops (:func:`numpy_simd`) so that two reports can be told
    apart."""
    from llvmlite import binding

    name = numba.config.CPU_NAME or binding.get_host_cpu_name()
    if numba.config.CPU_FEATURES == "":
        return f"{name} (the extensions of {name})"
    if numba.config.CPU_FEATURES is not None:
        flags = {f[1:] for f in numba.config.CPU_FEATURES.split(",") if f.startswith("+")}
    else:
        flags = {f for f, on in binding.get_host_cpu_features().items() if on}
    used = [f for f in RESULT_EXTENSIONS if f in flags]
    return f"{name} ({', '.join(used) if used else 'no ' + ', '.join(RESULT_EXTENSIONS[:3])})"


def numpy_simd() -> str:
    """The SIMD levels numpy dispatches its loops to on this host (``np.show_runtime``'s
    "found" list, e.g. ``X86_V3``; AVX-512 hosts add ``X86_V4`` …), or ``unknown``."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return "unknown"
    found = [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]
    return " ".join(found) if found else "baseline"


def inertial_number(velocity_m_s: float, sigma_pa: float, diameter_m: float, density: float) -> float:
    """``I = γ̇ d / sqrt(σ/ρp)`` with ``γ̇ = v / (10 d)``: the shear rate of a band about ten
    diameters thick (annular shear zones are a few to about ten diameters wide, GDR MiDi,
    Eur. Phys. J. E 14:341, 2004; an assumption, not measured per run). I below 1e-3 is
    quasi-static there."""
    rate = velocity_m_s / (SHEAR_ZONE_DIAMETERS * diameter_m)
    return rate * diameter_m / math.sqrt(sigma_pa / density)


def _run_knobs(fidelity_dict: dict) -> dict:
    """The fidelity knobs that change a run: not where the fidelity file lies, nor its
    replica count (a study's knob), nor the engine threads (round-off only: a run killed on
    two threads may resume on one, e.g. beside other runs)."""
    return {k: v for k, v in fidelity_dict.items() if k not in ("replicas", "source", "threads")}


def _identity(test, material, cell, fidelity, seed) -> str:
    """What a checkpoint must match to be resumed: the test, card, cell, fidelity and seed."""
    return _identity_of(test.to_dict(), material.to_dict(), cell.describe(), fidelity.to_dict(), seed)


def _identity_of(test: dict, card: dict, cell: dict, fidelity: dict, seed) -> str:
    return json.dumps([test, card, cell, _run_knobs(fidelity), seed], sort_keys=True, default=str)


def _elapsed(state: dict) -> float:
    """Wall time of the run over all its invocations (a resumed run adds to the killed one's)."""
    started, before = state["clock"]
    return before + time.perf_counter() - started


def identity_of_finished_run(facts: dict) -> str | None:
    """A finished run's identity from its ``run.json`` (what ``_identity`` gave its
    checkpoint): a run folder shipped without its checkpoint is still known by it. ``None``
    for a ``run.json`` written before it held the card's values (``card_values``)."""
    if "card_values" not in facts:
        return None
    return _identity_of(facts["test"], facts["card_values"], facts["cell"], facts["fidelity"], facts["seed"])


def evaluate_points(points: pd.DataFrame):
    """The evaluation of a run's measured points (``points.csv``) and why there is none."""
    from shearlab.analysis import evaluate_test

    if (points.kind == "shear").sum() >= 2 and (points.kind == "preshear").any():
        return evaluate_test(points[["locus", "kind", "sigma_kpa", "tau_kpa", "rho_b_kg_m3"]]), ""
    return None, "too few shear points to evaluate"


def _same_identity(stored: str | None, current: str) -> bool:
    """Checkpoints written before the fidelity's file path and replica count left the
    identity still match."""
    if stored is None:
        return False
    try:
        old = json.loads(stored)
        old[3] = _run_knobs(old[3])
    except (ValueError, TypeError, IndexError, AttributeError):
        return False
    return old == json.loads(current)


def _save(out: Path | None, state: dict) -> None:
    state["elapsed_s"] = _elapsed(state)
    if out is None:
        return
    tmp = out / (CHECKPOINT + ".tmp")
    with open(tmp, "wb") as handle:
        pickle.dump(state, handle, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, out / CHECKPOINT)


def _write_stage_files(out: Path | None, model: CellModel, result: StageResult) -> None:
    if out is None:
        return
    (out / "records").mkdir(exist_ok=True)
    result.records.to_csv(out / "records" / f"{result.label}.csv", index=False)
    (out / "snapshots").mkdir(exist_ok=True)
    write_particles_vtk(out / "snapshots" / f"{result.label}.vtk", model.scene)


def _timed_stage(model: CellModel, label: str, stage, fidelity: Fidelity,
                 progress: Progress = _no_progress, partial: dict | None = None,
                 save_partial=None) -> StageResult:
    """Run one stage and note its wall time and steps in its result.

    ``partial`` is the stage's loop state from a checkpoint inside it (it continues from
    there, counting the time and steps it had); ``save_partial(loop)`` is called after every
    chunk with that state plus the label, time and steps so far."""
    t0 = time.perf_counter()
    steps0 = model.scene.step_count
    wall_before = partial["wall_time_s"] if partial else 0.0
    steps_before = partial["steps"] if partial else 0

    def checkpoint(loop: dict) -> None:
        if save_partial is not None:
            save_partial({**loop, "label": label, "wall_time_s": wall_before + time.perf_counter() - t0,
                          "steps": steps_before + model.scene.step_count - steps0})

    loop = {k: v for k, v in partial.items() if k not in ("label", "wall_time_s", "steps")} if partial else None
    result = stage.run(model, fidelity, progress, label=label, resume=loop, checkpoint=checkpoint)
    result.wall_time_s = wall_before + time.perf_counter() - t0
    result.steps = steps_before + model.scene.step_count - steps0
    return result


def _run_point(payload) -> bytes:
    """Task: unload and shear one point from the pickled presheared model (single-threaded
    when it runs beside other points)."""
    saved_preshear, stages, fidelity, threads = payload
    model = pickle.loads(saved_preshear)
    model.scene.threads = threads
    results = [_timed_stage(model, label, stage, fidelity) for label, stage in stages]
    return pickle.dumps((results, model))


def run_test(test: YieldLocusTest, material: Material, *, cell: RingShearCell | None = None,
             fidelity: Fidelity | str = "quick", out: str | Path | None = None, seed: int = 1,
             jobs: int = 1, resume: bool = False, progress: Progress | None = None,
             scheduler=None, threads: int | None = None,
             checkpoint_every_s: float = CHECKPOINT_EVERY_S, report: bool = True) -> Result:
    """Run ``test`` on ``material``; see the module docstring. ``scheduler`` (a Dask address
    or ``distributed.Client``) sends the independent shear points to a Dask cluster.
    ``threads`` overrides the fidelity's engine threads (a run beside others uses one).
    ``report`` False: ``out`` gets the run's data files (run.json, records, points and the
    report's tables: flow_properties.csv, shear_points.csv, evaluation.json) but not
    ``report.pdf`` and its figures, 6-13 s a run (batches of many runs;
    ``result.report(path)`` writes them later).
    A stage running in this process is also checkpointed inside, at most every
    ``checkpoint_every_s`` of wall time, so a kill loses no more than that."""
    progress = progress or _no_progress
    fidelity = Fidelity.load(fidelity) if isinstance(fidelity, (str, Path)) else fidelity
    cell = cell or fidelity.cell
    out = Path(out) if out is not None else None
    if not (1 <= jobs <= 64):
        raise InputError(f"--jobs = {jobs}: allowed 1 … 64")
    check_scheduler(scheduler)
    cell.check_fits(material)
    plan = test.plan()
    t_start = time.perf_counter()
    state = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if resume and (out / CHECKPOINT).exists():
            with open(out / CHECKPOINT, "rb") as handle:
                state = pickle.load(handle)
            if not _same_identity(state.get("identity"), _identity(test, material, cell, fidelity, seed)):
                raise InputError(f"{out / CHECKPOINT}: checkpoint of another test (card, protocol, "
                                 f"cell, fidelity or seed differ): allowed --resume only with the "
                                 f"same card, protocol, fidelity and seed")
        elif resume:
            raise InputError(f"{out}: --resume: no {CHECKPOINT} there: allowed a folder of an "
                             f"interrupted run")
    sim_material = scaled_material(material, fidelity)
    if state is None:
        top_stress = 1.5 * test.sigma_pre_kpa * 1e3
        speed = max(fidelity.shear_velocity_mm_s, fidelity.servo_speed_mm_s) / 1e3
        model = build_cell(cell, sim_material, seed=seed, dt_safety=fidelity.dt_safety,
                           max_stress_pa=top_stress, max_speed_m_s=speed, threads=threads or fidelity.threads)
        state = {"plan": [label for label, _ in plan], "seed": seed, "model": model, "results": [],
                 "identity": _identity(test, material, cell, fidelity, seed),
                 "saved_preshear": None}
    state["clock"] = (t_start, state.get("elapsed_s", 0.0))
    model: CellModel = state["model"]
    if threads:
        model.scene.threads = threads
    done = {r.label for r in state["results"]}
    pending_points = []
    last_save = [time.perf_counter()]

    def save_partial(loop: dict | None = None) -> None:
        """Checkpoint inside a stage, at most every ``checkpoint_every_s``; a stage of the
        main sequence passes its loop state, a point keeps its own in ``point_partial``."""
        if out is not None and time.perf_counter() - last_save[0] >= checkpoint_every_s:
            if loop is not None:
                state["partial"] = loop
            _save(out, state)
            last_save[0] = time.perf_counter()

    for label, stage in plan:
        if label in done:
            continue
        kind = label.split("-")[0]
        if test.mode == "saved-preshear" and kind in ("unload", "shear") and state["saved_preshear"]:
            pending_points.append((label, stage))
            continue
        partial = state.get("partial")
        partial = partial if partial and partial["label"] == label else None
        result = _timed_stage(model, label, stage, fidelity, progress, partial, save_partial)
        state["partial"] = None
        state["results"].append(result)
        if test.mode == "saved-preshear" and label == "preshear-0":
            state["saved_preshear"] = pickle.dumps(model)
        _write_stage_files(out, model, result)
        _save(out, state)
    if pending_points:
        _run_points(state, pending_points, fidelity, jobs, out, progress, scheduler, save_partial)
    return _finish(test, material, sim_material, cell, fidelity, state, seed, jobs, _elapsed(state), out,
                   report)


def _run_points(state, pending, fidelity, jobs, out, progress, scheduler=None, save_partial=None) -> None:
    """Shear points from the saved presheared state: in this process (``jobs`` 1), in ``jobs``
    local processes, or on a Dask cluster (``scheduler``). Each finished point is checkpointed
    as it arrives, so a failed or killed point never costs a finished one; a point run in this
    process also shows its progress and is checkpointed inside its stages (``save_partial``)."""
    groups: dict[str, list] = {}
    for label, stage in pending:
        groups.setdefault(label.split("-")[1], []).append((label, stage))
    done_labels = {r.label for r in state["results"]}
    todo = {key: g for key, g in sorted(groups.items()) if not all(lbl in done_labels for lbl, _ in g)}
    parallel = scheduler is not None or (jobs > 1 and len(todo) > 1)
    if not parallel:
        failures = {}
        for key, group in todo.items():
            try:
                _run_point_here(state, key, group, fidelity, out, progress, save_partial)
            except SimulationError as error:  # the other points still run, as on workers
                state["point_partial"] = None
                failures[key] = error
        if failures:
            raise TaskFailure(failures)
        return
    threads = 1
    payloads = {key: (state["saved_preshear"], group, fidelity, threads) for key, group in todo.items()}
    for _key, blob in run_tasks(_run_point, payloads, jobs=jobs, scheduler=scheduler):
        results, model = pickle.loads(blob)
        for r in results:
            state["results"].append(r)
            _write_stage_files(out, model, r)
            progress(r.label, 1.0, f"τ {r.tau_kpa or 0:.2f} kPa")
        _save(out, state)


def _run_point_here(state, key, group, fidelity, out, progress, save_partial) -> None:
    """One point (its unload and shear stages) in this process, from the saved presheared
    state or from the point's own checkpoint (``state['point_partial']``: the point's model,
    its finished stages and the running stage's loop state, saved with the run's checkpoint)."""
    held = state.get("point_partial")
    held = held if held is not None and held["key"] == key else None  # this point's own checkpoint
    if held is not None:
        model, results = held["model"], list(held["results"])
    else:
        model, results = pickle.loads(state["saved_preshear"]), []
    model.scene.threads = state["model"].scene.threads

    def hold(loop: dict | None) -> None:
        state["point_partial"] = {"key": key, "model": model, "results": list(results), "loop": loop}

    def save_point(loop: dict | None) -> None:
        hold(loop)
        if save_partial is not None:
            save_partial()

    for label, stage in group:
        if label in {r.label for r in results}:
            continue
        loop = held["loop"] if held is not None else None
        partial = loop if loop and loop.get("label") == label else None
        results.append(_timed_stage(model, label, stage, fidelity, progress, partial, save_point))
        if len(results) < len(group):  # a finished unload is kept even if the shear is killed
            hold(None)
            _save(out, state)
    state["point_partial"] = None
    for r in results:
        state["results"].append(r)
        _write_stage_files(out, model, r)
    _save(out, state)


def _finish(test, material, sim_material, cell, fidelity, state, seed, jobs, wall, out, report=True) -> Result:
    from shearlab.study import error_estimate_for

    order = {label: i for i, label in enumerate(state["plan"])}
    stages = sorted(state["results"], key=lambda r: order[r.label])
    points = shear_points_frame(stages, test.name)
    evaluation, note = evaluate_points(points)
    model: CellModel = state["model"]
    scene = model.scene
    d_mean = 2 * material.size_distribution.mean_radius()
    facts = {
        "material": material.name,
        "card": material.card_path,
        # the card as run (card units): calibrate and the API run changed copies of a card
        "card_values": material.to_dict(),
        "test": test.to_dict(),
        "mode": {"astm": "ASTM D6773: re-preshear before every shear point",
                 "saved-preshear": "every shear point sheared from one saved presheared state "
                                   "(faster variant; not the standard's sequence)"}[test.mode],
        "fidelity": fidelity.to_dict(),
        "cell": cell.describe(),
        "particles": model.n_free,
        "bar_particles": scene.n - model.n_free,
        "dt_s": scene.dt,
        "dt_limit_s": scene.time_step.dt_limit,
        "stiffness_scale": fidelity.stiffness_scale,
        "inertial_number": inertial_number(fidelity.shear_velocity_mm_s / 1e3, test.sigma_pre_kpa * 1e3,
                                           d_mean, material.density),
        "seed": seed,
        "jobs": jobs,
        "threads": scene.threads,
        "wall_time_s": wall,
        "stages": [s.summary() for s in stages],
        "steps": int(sum(s.steps for s in stages)),
        "particle_steps": int(sum(s.steps for s in stages) * scene.n),
        "physics": scene.physics,
        "versions": {"shearlab": shearlab.__version__, "source": source_revision(),
                     "numba": numba.__version__, "numpy": np.__version__,
                     "python": platform.python_version(), "processor": processor_model(),
                     "compiled for": compile_target(), "numpy simd": numpy_simd()},
        "error_estimate": error_estimate_for(fidelity, material),
        "note": note,
    }
    ref = material.reference
    if ref is not None:
        values = {"consolidation_stress_kpa": None if ref.consolidation_stress_pa is None
                  else ref.consolidation_stress_pa / 1e3,
                  "jenike_internal_friction_deg": ref.jenike_internal_friction_deg,
                  "dem_internal_friction_deg": ref.dem_internal_friction_deg,
                  "bulk_density_min_kg_m3": ref.bulk_density_min,
                  "bulk_density_max_kg_m3": ref.bulk_density_max,
                  "moisture_content_percent": ref.moisture_content_percent}
        facts["reference"] = {k: v for k, v in values.items() if v is not None}
    result = Result(test, material, fidelity, stages, evaluation, facts, out)
    if out is not None:
        (out / "run.json").write_text(json.dumps(facts, indent=1, default=_json_default))
        result.records.to_csv(out / "records.csv", index=False)
        points.to_csv(out / "points.csv", index=False)
        if evaluation is not None:
            result.report(out, pages=report)
    return result


@dataclass
class FlowFunctionResult:
    """A finished flow-function test: one :class:`Result` per locus and their joint evaluation."""

    test: object
    material: Material
    fidelity: Fidelity
    loci: list[Result]
    evaluation: object | None
    facts: dict
    out: Path | None = None

    @property
    def shear_points(self) -> pd.DataFrame:
        return pd.concat([r.shear_points for r in self.loci], ignore_index=True)

    @property
    def flow_function(self):
        """σc(σ1) fits (:class:`shearlab.analysis.FlowFunction`)."""
        return None if self.evaluation is None else self.evaluation.flow_function

    def report_facts(self) -> dict:
        f = self.facts
        facts = {"fidelity": f"{self.fidelity.name} ({self.fidelity.source})",
                 "error estimate": f["error_estimate"], "test": f"{self.test.name}: {len(self.loci)} loci",
                 "sequence": f["mode"], "seed": f["seed"], "wall time [s]": round(f["wall_time_s"], 1)}
        for locus in f["loci"]:
            facts[f"locus at {locus['sigma_pre_kpa']:g} kPa"] = (
                f"{locus['particles']} particles, {locus['steps']} steps, {locus['wall_time_s']:.0f} s, "
                f"folder {locus['folder']}")
        for locus in f.get("failed_loci", []):
            facts[f"locus at {locus['sigma_pre_kpa']:g} kPa"] = f"did not finish: {locus['error']}"
        return facts

    def report(self, path: str | Path) -> Path:
        from shearlab.report import write_report

        path = Path(path)
        write_report(path, self.evaluation, run_facts=self.report_facts(), material_name=self.material.name,
                     data_source=f"shearlab DEM ({self.fidelity.name} fidelity), {len(self.loci)} loci")
        return path / "report.pdf"


def _locus_task(payload) -> Result:
    test, material, cell, fidelity, seed, out, threads, report = payload
    out = Path(out) if out is not None else None
    resume = out is not None and (out / CHECKPOINT).exists()
    return run_test(test, material, cell=cell, fidelity=fidelity, out=out, seed=seed, resume=resume,
                    threads=threads, report=report)


def run_flow_function(test, material: Material, *, cell: RingShearCell | None = None,
                      fidelity: Fidelity | str = "quick", out: str | Path | None = None, seed: int = 1,
                      jobs: int = 1, resume: bool = False, progress: Progress | None = None,
                      scheduler=None) -> FlowFunctionResult:
    """Every locus of a :class:`shearlab.protocol.FlowFunctionTest` as an independent task
    (folder ``locus-<σ>kpa`` each, checkpointed; ``resume`` continues the unfinished ones and
    reads the finished), then the joint evaluation and report in ``out``.

    A locus that fails (a :class:`SimulationError` in its task) costs the others nothing:
    with two or more finished, they are evaluated and reported as the flow function
    (``run.json`` lists the failed ones under ``failed_loci``, the report names them), and
    then a :class:`TaskFailure` naming the failed loci by σpre stops the run."""
    from shearlab.analysis import evaluate_test
    from shearlab.study import error_estimate_for

    fidelity = Fidelity.load(fidelity) if isinstance(fidelity, (str, Path)) else fidelity
    cell = cell or fidelity.cell
    if not (1 <= jobs <= 64):
        raise InputError(f"--jobs = {jobs}: allowed 1 … 64")
    check_scheduler(scheduler)
    cell.check_fits(material)
    for locus in test.loci:
        locus.plan()
    out = Path(out) if out is not None else None
    if out is not None:
        if resume and not out.exists():
            raise InputError(f"{out}: --resume: no such folder: allowed a folder of an interrupted run")
        out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    parallel = scheduler is not None or jobs > 1
    payloads = {}
    for k, locus in enumerate(test.loci):
        folder = None if out is None else out / f"locus-{locus.sigma_pre_kpa:g}kpa"
        if folder is not None and not resume and (folder / CHECKPOINT).exists():
            raise InputError(f"{folder}: a run is already there: allowed --resume to continue it, or "
                             f"another --out")
        payloads[k] = (locus, material, cell, fidelity, seed, None if folder is None else str(folder),
                       1 if parallel else None, True)
    results: dict[int, Result] = {}
    failed: dict = {}

    def stop_naming_failed_loci() -> TaskFailure:
        return TaskFailure({f"locus {test.loci[k].sigma_pre_kpa:g} kPa": e for k, e in sorted(failed.items())})

    try:
        for k, result in run_tasks(_locus_task, payloads, jobs=jobs, scheduler=scheduler):
            results[k] = result
            if progress is not None and result.locus is not None:
                progress(f"locus {test.loci[k].sigma_pre_kpa:g} kPa", 1.0,
                         f"φe {result.locus.phi_e_deg:.1f}°, σc {result.locus.sigma_c_kpa:.2f} kPa")
    except TaskFailure as failure:
        # the loci that finished are reported as a flow function of their own; the failed
        # ones are named in run.json and the report, and the run still stops with them
        failed = dict(failure.failures)
        if len(results) < 2:
            raise stop_naming_failed_loci() from None
    finished = sorted(results)
    loci = [results[k] for k in finished]
    points = pd.concat([r.shear_points for r in loci], ignore_index=True)
    evaluable = points.locus.isin([r.test.name for r in loci if r.locus is not None])
    evaluation = None
    if evaluable.any():
        evaluation = evaluate_test(points[evaluable][["locus", "kind", "sigma_kpa", "tau_kpa", "rho_b_kg_m3"]])
    facts = {
        "material": material.name, "card": material.card_path, "card_values": material.to_dict(),
        "test": test.to_dict(), "mode": loci[0].facts["mode"], "fidelity": fidelity.to_dict(), "cell": cell.describe(),
        "seed": seed, "jobs": jobs, "wall_time_s": time.perf_counter() - t0,
        "loci_wall_time_sum_s": sum(r.facts["wall_time_s"] for r in loci),
        "loci": [{"sigma_pre_kpa": test.loci[k].sigma_pre_kpa, "wall_time_s": results[k].facts["wall_time_s"],
                  "particles": results[k].facts["particles"], "steps": results[k].facts["steps"],
                  "folder": "" if results[k].out is None else str(results[k].out),
                  "evaluated": results[k].locus is not None} for k in finished],
        "failed_loci": [{"sigma_pre_kpa": test.loci[k].sigma_pre_kpa, "error": f"{type(e).__name__}: {e}",
                         "folder": payloads[k][5] or ""} for k, e in sorted(failed.items())],
        "error_estimate": error_estimate_for(fidelity, material),
        "versions": loci[0].facts["versions"],
    }
    result = FlowFunctionResult(test, material, fidelity, loci, evaluation, facts, out)
    if out is not None:
        (out / "run.json").write_text(json.dumps(facts, indent=1, default=_json_default))
        points.to_csv(out / "points.csv", index=False)
        if evaluation is not None:
            result.report(out)
    if failed:
        raise stop_naming_failed_loci()
    return result


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, Path):
        return str(value)
    return str(value)
