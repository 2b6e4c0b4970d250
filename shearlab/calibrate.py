"""Calibration: the card parameters (k_adh, μr, μs) that reproduce a laboratory yield locus.

The seed found k_adh "iteratively" until the simulated internal friction angle matched the
Jenike test. ``calibrate(material, test, target, parameters, fidelity)`` does that search:

* **Target** (:class:`CalibrationTarget`): outputs of a locus at a consolidation stress σpre:
  any of φlin, φe (degrees), τc (kPa) and the bulk density ρb (kg/m³; the one a locus
  reports, at its preshear). ρb is the output k_adh governs most: on the tests' tiny cell it
  falls smoothly from 920 to 654 kg/m³ as k_adh rises from 1e6 to 1e8 N/m^1.5 (two seeds
  within 25 kg/m³), while τc and φlin scatter without a trend; at quick fidelity the 5 %
  mc ore (k_adh 15 % of k2) is 35-50 kg/m³ denser than the 8 % mc ore (25 %) at every σpre
  while their τc are the same within the replica scatter. From a laboratory CSV in the ``shearlab evaluate``
  format (evaluated the same way as a simulated locus; the locus whose σpre is nearest the
  test's) or given as values.
* **Residuals**: ``r = (simulated - target) / tolerance`` per matched output, with the
  tolerances of ``shearlab study`` (1° on angles, 10 % of the target on τc; the same
  relative tolerance on ρb, where a laboratory's repeatability asks for ~2 %). The search stops
  as soon as every ``|r| <= 1``.
* **Search** (in a unit coordinate ``u`` per parameter: the logarithm of k_adh, linear for
  the frictions, between its bounds): one parameter and one output is a root search, a
  secant step from the card's value, then regula falsi (Illinois) once the root is bracketed,
  as a bisection would but in fewer runs on a smooth response; otherwise Nelder–Mead
  (scipy) on the sum of squared residuals. Every evaluation is a full run of the test at the
  fidelity with the *same* seed: the same particle sizes and insertion positions, which
  removes part of the replica noise from the comparison of two runs (common random numbers;
  DEM is chaotic, so the packings still part as the parameters change, and the rest of the
  noise remains: see below).
* **The calibrated value** (``final_from``, CLI ``--final``): by default where the
  least-squares line through every run of the search (:func:`line_inverse`; log10 k_adh),
  and every other seed the out folder's log holds at the search's points (a restart with
  more seeds there, or after a ``final_from='search'`` calibration's replicas), meets the
  target, when it does so inside the bounds and between the runs or at most half their
  span beyond them (``LINE_REACH``; a search that stops on one side leaves the crossing a
  little past its last point): every seed of every point counts, so a point whose mean met
  the target by chance does not decide it (at quick fidelity φe scatters by 3–5° between
  fillings, as much as the tolerance; the 8 % mc search's best point, 7.30e8, had a
  two-seed mean of 47.1° and twelve seeds 53.3 ± 4.7°). The final point then runs the search's seeds again and
  ``replicas`` more. ``final_from='search'`` keeps the search's best point (its seeds count
  as the first replicas). One parameter and one output only; otherwise the search's point.
* **Runs as tasks**: the seeds of one point and the final point's replicas are independent
  runs (:mod:`shearlab.tasks`): ``parallel_runs`` local processes or a Dask ``scheduler``,
  one engine thread each. Each run is logged as it finishes; a run's folder holds its key
  (``KEY_FILE``), so a restart resumes a killed or failed run from its own checkpoint.
* **Noise, honestly**: each evaluation of the search is the mean over ``search_replicas``
  seeds (default 1: one replica; the same seeds at every point, so the common-random-number
  pairing holds seed by seed). At the final point ``replicas`` more seeds are run; the
  calibrated outputs are reported as the mean and spread over all the final point's seeds,
  and each parameter's uncertainty is the spread of the search's mean (the single-run spread
  / √search_replicas) divided by the output's slope against the parameter (least squares
  over the evaluations nearest the optimum). Where the card's value meets the target at once,
  the search has no slope: one probe run per parameter (``slope_probe``, the step the search
  would take next, a quarter of the bounds) supplies it. A target within the replica spread but outside
  the tolerance is reported as such. A spread from few seeds is itself uncertain (from 2
  seeds, by a factor of ~10 at 95 %): quote the uncertainty from ``--replicas 3`` or more.
  Where the noise is as large as the tolerance, a one-seed search may stop at a run that met
  the target by chance (the replica mean shows it): average seeds with ``search_replicas``
  until the mean's spread is below the tolerance; the note says how many
  (:func:`seeds_for_tolerance`, from the final point's spread). Whether the final point
  holds the target is the 95 % interval of its mean (Student's t): the note says on which
  side the target lies, and how many seeds would narrow the interval to the tolerance
  (:func:`seeds_for_interval`).

Outputs in ``out``: ``evaluations.csv`` (every run: parameters, outputs, residuals, wall
time; a restarted calibration reuses finished runs and resumes an interrupted one from its
checkpoint), ``runs/<k>/`` (each run's folder and report), ``calibrated.yaml`` (the card with
the calibrated parameters and a ``calibration`` section: target, tolerances, fidelity,
residuals, uncertainty), ``calibration.json`` and ``comparison.pdf``/``.png`` (the calibrated
locus beside the target).
"""

from __future__ import annotations

import json
import math
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from shearlab.analysis.replicas import mean_interval
from shearlab.errors import InputError
from shearlab.fidelity import Fidelity
from shearlab.material import Material
from shearlab.portable import elementwise
from shearlab.protocol import YieldLocusTest
from shearlab.tasks import check_scheduler, run_tasks

# name: (Material attribute, card key, coordinate, default bounds in card units or None to
# derive them from the card's value)
PARAMETERS = {
    "k_adh": ("k_adh", "contact.k_adh_n_per_m_pow_n", "log", None),
    "mu_r": ("mu_r", "contact.rolling_friction", "linear", (0.0, 1.0)),
    "mu_s": ("mu_s", "contact.static_friction", "linear", (0.05, 1.5)),
    # Luding's plastic limit φf (not in the seed; laws.plastic_overlap), at the card's stiffness
    "phi_f": ("plastic_limit", "contact.plastic_limit_fraction", "log", (1e-4, 1e-2)),
}
K_ADH_RANGE = 10.0  # default k_adh bounds: card value / 10 … × 10
SLOPE_STEP = 0.25  # the search's first step and the slope probe's, in the unit coordinate
OUTPUTS = {"phi_lin_deg": "φlin [°]", "phi_e_deg": "φe [°]", "tau_c_kpa": "τc [kPa]", "rho_b_kg_m3": "ρb [kg/m³]"}
TARGET_RANGES = {"phi_lin_deg": (0.0, 90.0), "phi_e_deg": (0.0, 90.0), "tau_c_kpa": (0.0, 1e4),
                 "rho_b_kg_m3": (0.0, 3e4)}  # allowed target values [low, high)


@dataclass(frozen=True)
class CalibrationTarget:
    """What the calibrated locus must reproduce: ``values`` of some of :data:`OUTPUTS` at
    ``sigma_pre_kpa``; ``points`` the laboratory locus when it came from a CSV."""

    sigma_pre_kpa: float
    values: dict
    source: str
    points: pd.DataFrame | None = field(default=None, compare=False)

    def __post_init__(self):
        if not self.values:
            raise InputError(f"{self.source}: no target outputs: allowed any of {', '.join(OUTPUTS)}")
        for name, value in self.values.items():
            if name not in OUTPUTS:
                raise InputError(f"{self.source}: target {name!r}: unknown output; allowed {', '.join(OUTPUTS)}")
            low, high = TARGET_RANGES[name]
            if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value < high):
                raise InputError(f"{self.source}: target {name} = {value!r}: allowed {low:g} … {high:g}")
        if not (self.sigma_pre_kpa > 0 and math.isfinite(self.sigma_pre_kpa)):
            raise InputError(f"{self.source}: target sigma_pre_kpa = {self.sigma_pre_kpa!r}: allowed > 0")

    @classmethod
    def parse(cls, text: str, sigma_pre_kpa: float | None, match: list[str] | None = None) -> CalibrationTarget:
        """``text``: a CSV path (``shearlab evaluate`` format) or ``name=value,...`` with
        names of :data:`OUTPUTS` (and optionally ``sigma_pre_kpa``)."""
        if "=" not in text:
            return cls.from_csv(text, sigma_pre_kpa, match)
        values: dict = {}
        for item in text.split(","):
            name, _, value = item.partition("=")
            name = name.strip()
            try:
                values[name] = float(value)
            except ValueError:
                raise InputError(f"--target {text!r}: {name} = {value.strip()!r}: allowed a number") from None
        pre = values.pop("sigma_pre_kpa", sigma_pre_kpa)
        if pre is None:
            raise InputError(f"--target {text!r}: no consolidation stress: allowed sigma_pre_kpa=… in the "
                             f"target or --sigma-pre-kpa")
        if match:
            values = {k: v for k, v in values.items() if k in match}
        return cls(float(pre), values, "--target")

    @classmethod
    def from_csv(cls, path: str | Path, sigma_pre_kpa: float | None = None,
                 match: list[str] | None = None) -> CalibrationTarget:
        """Evaluate a laboratory CSV; the locus nearest ``sigma_pre_kpa`` (or its only one)."""
        from shearlab.analysis import evaluate_test

        path = Path(path)
        if not path.exists():
            raise InputError(f"--target {path}: file not found: allowed a CSV in the shearlab evaluate "
                             f"format or name=value pairs ({', '.join(OUTPUTS)})")
        evaluation = evaluate_test(path)
        loci = evaluation.loci
        if sigma_pre_kpa is None and len(loci) > 1:
            raise InputError(f"{path}: {len(loci)} loci: allowed one, or choose with --sigma-pre-kpa")
        locus = loci[0] if sigma_pre_kpa is None else min(loci, key=lambda l: abs(l.sigma_pre_kpa - sigma_pre_kpa))
        names = match or [n for n in OUTPUTS if getattr(locus, n) is not None]  # ρb only if measured
        unknown = [n for n in names if n not in OUTPUTS]
        if unknown:
            raise InputError(f"--match {unknown[0]}: unknown output; allowed {', '.join(OUTPUTS)}")
        missing = [n for n in names if getattr(locus, n) is None]
        if missing:
            raise InputError(f"--match {missing[0]}: {path} has no {missing[0]} for locus {locus.label}: "
                             f"allowed a CSV with that column, or another output")
        values = {n: float(getattr(locus, n)) for n in names}
        data = locus.data
        points = pd.DataFrame({"kind": ["preshear"] + ["shear"] * len(data.sigma_sh_kpa),
                               "sigma_kpa": [data.sigma_pre_kpa, *data.sigma_sh_kpa],
                               "tau_kpa": [data.tau_pre_kpa, *data.tau_sh_kpa]})
        return cls(float(locus.sigma_pre_kpa), values, f"{path} (locus {locus.label})", points)

    def tolerance(self, name: str, angle_deg: float, relative: float) -> float:
        return angle_deg if name.endswith("_deg") else max(relative * abs(self.values[name]), 1e-3)


@dataclass(frozen=True)
class Parameter:
    """A searched card parameter, its bounds (SI) and its unit coordinate ``u`` in [0, 1]."""

    name: str
    low: float
    high: float

    @property
    def log(self) -> bool:
        return PARAMETERS[self.name][2] == "log"

    def value(self, u: float) -> float:
        u = min(1.0, max(0.0, u))
        if self.log:
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)

    def coordinate(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (value - self.low) / (self.high - self.low)


def parameters_for(material: Material, names: list[str], bounds: dict | None = None) -> list[Parameter]:
    """The searched parameters with their bounds (``bounds``: name → (low, high), SI)."""
    bounds = bounds or {}
    out = []
    for name in names:
        if name not in PARAMETERS:
            raise InputError(f"--parameters {name}: unknown; allowed {', '.join(PARAMETERS)}")
        attribute, key, _, default = PARAMETERS[name]
        if name in ("k_adh", "phi_f") and material.law != "mepa":
            raise InputError(f"{material.card_path}: contact.law = {material.law}: {name} is calibrated only "
                             f"for the mepa law")
        if name in bounds:
            low, high = bounds[name]
        elif default is not None:
            low, high = default
        else:
            current = getattr(material, attribute) or 0.0
            if current <= 0.0:
                raise InputError(f"{material.card_path}: {key} = {current:g}: no default search range from 0; "
                                 f"allowed: give --bounds {name}=LOW:HIGH")
            low, high = current / K_ADH_RANGE, current * K_ADH_RANGE
        if not (math.isfinite(low) and math.isfinite(high) and 0.0 <= low < high) or (
                PARAMETERS[name][2] == "log" and low <= 0.0):
            raise InputError(f"--bounds {name}={low:g}:{high:g}: allowed 0 {'<' if PARAMETERS[name][2] == 'log' else '<='} "
                             f"LOW < HIGH, finite")
        out.append(Parameter(name, float(low), float(high)))
    if len({p.name for p in out}) != len(out) or not out:
        raise InputError(f"--parameters {','.join(names)}: allowed one or more distinct of {', '.join(PARAMETERS)}")
    return out


def parse_bounds(text: str | None) -> dict:
    """``k_adh=1e8:1e9,mu_r=0:0.6`` → {name: (low, high)} (card units = SI for these)."""
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        name, _, span = item.partition("=")
        low, _, high = span.partition(":")
        try:
            out[name.strip()] = (float(low), float(high))
        except ValueError:
            raise InputError(f"--bounds {item!r}: allowed NAME=LOW:HIGH with numbers") from None
    return out


@dataclass
class CalibrationResult:
    material: Material  # the calibrated card
    parameters: dict  # name → calibrated value (SI)
    uncertainty: dict  # name → one standard deviation (SI) or None
    evaluations: pd.DataFrame
    replicas: pd.DataFrame
    target: CalibrationTarget
    converged: bool
    message: str
    facts: dict
    out: Path | None = None


def _residuals(outputs: dict, target: CalibrationTarget, angle_deg: float, relative: float) -> dict:
    return {n: (outputs[n] - v) / target.tolerance(n, angle_deg, relative) for n, v in target.values.items()}


def _key(values: dict) -> str:
    return json.dumps({k: float(f"{v:.9g}") for k, v in sorted(values.items())})


FINAL_FROM = ("line", "search")  # where the calibrated value comes from (``final_from``)
# how far past its runs the line may be followed, as a fraction of their span (in the unit
# coordinate): a search that stops on one side of the target leaves the crossing a little
# beyond its runs; farther out, the straight line is a guess and the search's point stays
LINE_REACH = 0.5
# the locus flag that marks a shear point above the preshear point (analysis.locus): the yield
# locus then crosses the steady-state Mohr circle and φe comes out high (at quick fidelity in
# about half the runs, 6–10° above the others; counted at the final point, not dropped)
TAU_ABOVE_PRESHEAR = "shear_tau_above_preshear"


def _run_flags(folder: Path) -> str:
    """The locus flag codes of a finished run (its ``evaluation.json``), ``;``-joined."""
    try:
        loci = json.loads((folder / "evaluation.json").read_text())["loci"]
    except (OSError, ValueError, KeyError):
        return ""
    return ";".join(f["code"] for locus in loci for f in locus.get("flags", []))


def _with_flags(row: dict, out: Path) -> dict:
    """A logged run with its locus flags; a log written before the flags column has none, so
    they are read from the run's folder."""
    if not isinstance(row.get("flags"), str):
        row["flags"] = _run_flags(out / str(row["folder"]))
    return row


KEY_FILE = "calibration_key.txt"  # in a run's folder: which run it is, for a restart


def _calibration_run(payload) -> dict:
    """One run of the calibration (a task: in this process, a spawned one or a Dask worker):
    its outputs, locus flags and times. Resumes the folder's checkpoint where one exists."""
    from shearlab.run import CHECKPOINT, run_test

    test, material, fidelity, folder, seed, jobs, threads, report = payload
    folder = Path(folder)
    t0 = time.perf_counter()
    result = run_test(test, material, fidelity=fidelity, out=folder, seed=seed, jobs=jobs,
                      resume=(folder / CHECKPOINT).exists(), threads=threads, report=report)
    locus = result.locus
    return {"outputs": None if locus is None else {n: float(getattr(locus, n)) for n in OUTPUTS},
            "flags": "" if locus is None else ";".join(f.code for f in getattr(locus, "flags", ())),
            "wall_time_s": result.facts["wall_time_s"], "task_time_s": time.perf_counter() - t0,
            "note": result.facts.get("note")}


def check_search_options(max_evaluations: int, replicas: int, angle_deg: float, relative: float,
                         search_replicas: int = 1, final_from: str = "line") -> None:
    if final_from not in FINAL_FROM:
        raise InputError(f"--final = {final_from!r}: allowed {' or '.join(FINAL_FROM)}")
    if not (1 <= max_evaluations <= 200):
        raise InputError(f"--max-evaluations = {max_evaluations}: allowed 1 … 200")
    if not (0 <= replicas <= 200):  # ~85 seeds narrow a quick φe (sd 4.7°) to ± 1° at 95 %
        raise InputError(f"--replicas = {replicas}: allowed 0 … 200")
    if not (1 <= search_replicas <= 10):
        raise InputError(f"--search-replicas = {search_replicas}: allowed 1 … 10")
    if not (0.0 < angle_deg <= 45.0):
        raise InputError(f"--tolerance-deg = {angle_deg}: allowed (0, 45] degrees")
    if not (0.0 < relative <= 10.0):
        raise InputError(f"--tolerance-rel = {relative}: allowed (0, 10] (a fraction)")


def calibrate(material: Material, test: YieldLocusTest, target: CalibrationTarget, parameters: list[Parameter],
              fidelity: Fidelity, *, out: str | Path, angle_deg: float = 1.0, relative: float = 0.10,
              max_evaluations: int = 10, replicas: int = 2, seed: int = 1, jobs: int = 1,
              search_replicas: int = 1, slope_probe: bool = True, final_from: str = "line",
              parallel_runs: int = 1, scheduler=None, progress=None, run_reports: bool = True) -> CalibrationResult:
    """Search ``parameters`` until the test's locus reproduces ``target`` (module docstring).
    ``jobs``: processes for the shear points of each run; ``parallel_runs``: runs of one
    point (its seeds, the final point's replicas) at once, each on its own process with one
    engine thread; ``scheduler``: those runs go to a Dask cluster instead; ``run_reports``
    False: each run's folder gets its data files but no ``report.pdf`` (6-13 s a run)."""

    if not isinstance(test, YieldLocusTest):
        raise InputError(f"{getattr(test, 'source', 'protocol')}: a flow-function protocol: allowed a yield-locus "
                         f"protocol (one consolidation stress) for calibration")
    check_search_options(max_evaluations, replicas, angle_deg, relative, search_replicas, final_from)
    if not (1 <= parallel_runs <= 64):
        raise InputError(f"--parallel-runs = {parallel_runs}: allowed 1 … 64")
    check_scheduler(scheduler)
    if abs(test.sigma_pre_kpa - target.sigma_pre_kpa) > 1e-6 * target.sigma_pre_kpa:
        test = _with_sigma_pre(test, target.sigma_pre_kpa)
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    log_path = out / "evaluations.csv"
    done = pd.read_csv(log_path) if log_path.exists() else pd.DataFrame()
    cache = {row["key"]: row for row in done.to_dict("records")} if len(done) else {}
    rows: list[dict] = []
    t_start = time.perf_counter()

    from shearlab.run import CHECKPOINT

    # runs beside each other get one engine thread each (OpenMP threads spin on busy cores)
    threads = 1 if parallel_runs > 1 or scheduler is not None else None

    def run_folder(key: str, run_seed: int) -> tuple[Path, int]:
        """The folder of the run ``key``: the one a killed invocation left for it (its
        ``KEY_FILE``; or, from a version without key files, the folder the sequential order
        gave it), else a new one numbered after every run logged or begun."""
        runs_dir = out / "runs"
        begun = [f for f in runs_dir.glob("*-seed*") if f.is_dir() and f.name.split("-")[0].isdigit()]
        for f in begun:
            if (f / KEY_FILE).exists() and (f / KEY_FILE).read_text().strip() == key:
                return f, int(f.name.split("-")[0])
        legacy = runs_dir / f"{len(cache):02d}-seed{run_seed}"
        logged = {str(r["folder"]) for r in cache.values()}
        if (legacy / CHECKPOINT).exists() and not (legacy / KEY_FILE).exists() \
                and str(legacy.relative_to(out)) not in logged:
            (legacy / KEY_FILE).write_text(key)
            return legacy, len(cache)
        index = 1 + max([int(r["index"]) for r in cache.values()] + [int(f.name.split("-")[0]) for f in begun],
                        default=-1)
        folder = runs_dir / f"{index:02d}-seed{run_seed}"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / KEY_FILE).write_text(key)
        return folder, index

    def evaluate_runs(values: dict, seeds_roles: list[tuple[int, str]]) -> list[dict]:
        """The runs at ``values`` for each (seed, role): logged ones from the log, the others
        as independent tasks (``parallel_runs`` processes, or the Dask ``scheduler``), each
        logged as it finishes so a kill or a failed task costs no finished run."""
        trial = material.with_(**{PARAMETERS[n][0]: v for n, v in values.items()})
        keyed = [(_key({**values, "seed": run_seed}), run_seed, role) for run_seed, role in seeds_roles]
        payloads, pending = {}, {}  # pending: folder name -> (key, index, seed, role) of a run to make
        for key, run_seed, role in keyed:
            if key in cache or any(key == k for k, *_ in pending.values()):
                continue
            folder, index = run_folder(key, run_seed)
            name = str(folder.relative_to(out))
            payloads[name] = (test, trial, fidelity, str(folder), run_seed, jobs, threads, run_reports)
            pending[name] = (key, index, run_seed, role)
        announced = set()
        for name, done in run_tasks(_calibration_run, payloads, jobs=parallel_runs, scheduler=scheduler):
            key, index, run_seed, role = pending[name]
            if done["outputs"] is None:
                raise InputError(f"run {out / name}: no yield locus could be evaluated ({done['note']}); "
                                 f"allowed: a protocol with at least 3 shear points")
            row = {"key": key, "index": index, "role": role, "seed": run_seed, "folder": name,
                   **values, **done["outputs"], "wall_time_s": done["wall_time_s"],
                   "task_time_s": done["task_time_s"], "flags": done["flags"]}
            row.update({f"r_{n}": r for n, r in _residuals(row, target, angle_deg, relative).items()})
            cache[key] = row
            pd.DataFrame(sorted(cache.values(), key=lambda r: int(r["index"]))).to_csv(log_path, index=False)
            if progress is not None:
                progress(row)
            announced.add(key)
        found = []
        for key, _seed, role in keyed:
            row = _with_flags(dict(cache[key], role=role), out)
            rows.append(row)
            if progress is not None and key not in announced:
                progress(row)
            found.append(row)
        return found

    def evaluate(values: dict, run_seed: int, role: str) -> dict:
        return evaluate_runs(values, [(run_seed, role)])[0]

    search_seeds = [seed + k for k in range(search_replicas)]
    points: list[dict] = []  # the search's evaluations, each the mean over its seeds

    def evaluate_point(values: dict, _seed: int, role: str) -> dict:
        runs = evaluate_runs(values, [(s, role) for s in search_seeds])
        if len(runs) == 1:
            point = runs[0]
        else:
            point = {**values, "role": role, "seed": seed, "seeds": len(runs),
                     **{n: float(np.mean([r[n] for r in runs])) for n in OUTPUTS},
                     "wall_time_s": float(sum(r["wall_time_s"] for r in runs)), "runs": runs}
            point.update({f"r_{n}": r for n, r in _residuals(point, target, angle_deg, relative).items()})
        points.append(point)
        return point

    def within(row: dict) -> bool:
        return all(abs(row[f"r_{n}"]) <= 1.0 for n in target.values)

    def cost(row: dict) -> float:
        return float(sum(row[f"r_{n}"] ** 2 for n in target.values))

    start = {}
    for p in parameters:
        current = getattr(material, PARAMETERS[p.name][0]) or p.low
        start[p.name] = min(1.0, max(0.0, p.coordinate(max(current, p.low))))
    values_of = lambda u: {p.name: p.value(x) for p, x in zip(parameters, u)}
    message = ""
    if len(parameters) == 1 and len(target.values) == 1:
        best, message = _root_search(evaluate_point, within, values_of, start[parameters[0].name], target,
                                     max_evaluations, seed)
    else:
        best, message = _simplex_search(evaluate_point, within, cost, values_of,
                                        [start[p.name] for p in parameters], max_evaluations, seed)
    converged = within(best)
    final = {p.name: best[p.name] for p in parameters}

    def unique() -> list[dict]:  # the points at distinct parameter values
        return list({_key({p.name: r[p.name] for p in parameters}): r for r in points}.values())

    search_points = len(unique())
    if slope_probe and converged and search_points < len(parameters) + 1:
        # the search stopped before it saw the response's slope (the card's value met the
        # target): one probe per parameter, the step the search's second run would take
        for k, p in enumerate(parameters):
            u = [q.coordinate(final[q.name]) for q in parameters]
            u[k] += SLOPE_STEP if u[k] <= 1.0 - SLOPE_STEP else -SLOPE_STEP
            evaluate_point(values_of(u), seed, "slope")

    def line_through(runs: list[dict]) -> dict | None:
        if len(parameters) != 1 or len(target.values) != 1:
            return None
        (name, goal), p = next(iter(target.values.items())), parameters[0]
        runs = list({r["key"]: r for r in runs}.values())  # each run once (a cached run comes back)
        return line_inverse([r[p.name] for r in runs], [r[name] for r in runs], goal, p.log)

    def point_key(run: dict) -> str:
        return _key({p.name: run[p.name] for p in parameters})

    # runs an earlier invocation logged at the search's points (replicas of a `--final search`
    # calibration, more seeds there): every seed at a searched value is evidence for the line;
    # the runs at the line's own value are not, so a restart finds the same line
    searched = {point_key(r) for r in rows}
    seen = {r["key"] for r in rows}
    earlier = sorted((_with_flags(dict(r), out) for r in cache.values()
                      if r["key"] not in seen and point_key(r) in searched), key=lambda r: r["index"])
    # the calibrated value: where the line through every run at the search's points meets the
    # target (all their seeds count, so one lucky mean does not decide), or the search's best point
    line_search = line_through(rows + earlier)
    final_source = "search"
    if final_from == "line" and line_search is not None:
        p = parameters[0]
        u_runs = [p.coordinate(r[p.name]) for r in rows]
        u_line = p.coordinate(line_search["value"])
        reach = LINE_REACH * (max(u_runs) - min(u_runs))
        if (max(0.0, min(u_runs) - reach) <= u_line <= min(1.0, max(u_runs) + reach)
                and _key({p.name: line_search["value"]}) != _key(final)):
            final = {p.name: float(line_search["value"])}
            final_source = "line"
    if final_source == "search":
        replica_rows = list(best.get("runs", [best]))
    else:  # the search's seeds again at the new value (paired as at every point), then the replicas
        replica_rows = []
    # one set of independent runs: in parallel where parallel_runs or a scheduler allow
    seeds_roles = ([] if final_source == "search" else [(s, "final") for s in search_seeds]) + [
        (seed + search_replicas - 1 + k, "replica") for k in range(1, replicas + 1)]
    replica_rows += evaluate_runs(final, seeds_roles)
    ran = {r["key"] for r in rows}
    earlier = [r for r in earlier if r["key"] not in ran]  # the final point's own runs count as such
    reps = pd.DataFrame(replica_rows)
    spread = {n: float(reps[n].std(ddof=1)) if len(reps) > 1 else float("nan") for n in OUTPUTS}
    # the search matched a mean over search_replicas seeds: its spread is the runs' / √n
    spread_of_point = {n: v / math.sqrt(search_replicas) for n, v in spread.items()}
    unique_points = unique()
    uncertainty = _parameter_uncertainty(pd.DataFrame(unique_points), parameters, final, target,
                                         spread_of_point)
    mean = {n: float(reps[n].mean()) for n in OUTPUTS}
    # does the final point hold the target beyond its noise? the 95 % interval of its mean
    interval = {n: mean_interval(reps[n]) for n in OUTPUTS}
    holds = {n: (bool(interval[n][0] <= goal <= interval[n][1]) if np.isfinite(interval[n][0]) else None)
             for n, goal in target.values.items()}
    # loci with a shear point above the preshear point: their φe is not the same quantity
    flagged = reps.get("flags", pd.Series([""] * len(reps))).fillna("").str.contains(TAU_ABOVE_PRESHEAR)
    valid = reps[~flagged.to_numpy()]
    distinct_runs = list({r["key"]: r for r in rows + earlier}.values())  # each once (a cached run comes back)
    line = line_through(distinct_runs)
    replica_residuals = _residuals(mean, target, angle_deg, relative)
    if final_source == "line":
        (name_p, value), p = next(iter(final.items())), parameters[0]
        message += (f"; calibrated {name_p} from the line through the {line_search['runs']} runs at the search's "
                    f"points: {value:.4g} (95 % {line_search['low']:.4g} … {line_search['high']:.4g}), the search's "
                    f"best point {best[name_p]:.4g}")
    if any(abs(r) > 1.0 for r in replica_residuals.values()) and (converged or final_source == "line"):
        message += ("; the final point's replica mean is outside the tolerance" +
                    (" (the search's seeds met it)" if final_source == "search" else "") +
                    ": the tolerance is below the replica noise at this fidelity")
    for n, inside in holds.items():
        if inside is not None:
            low, high = interval[n]
            half, tol = (high - low) / 2.0, target.tolerance(n, angle_deg, relative)
            message += (f"; the target {n} {target.values[n]:g} lies {'inside' if inside else 'outside'} the 95 % "
                        f"interval of the final point's mean over {len(reps)} seeds, {low:.4g} … {high:.4g} "
                        f"(± {half:.2g}: {'within' if half <= tol else 'wider than'} ± the tolerance {tol:.3g})")
    for n, needed in seeds_for_interval(spread, target, angle_deg, relative).items():
        if needed > len(reps):
            message += (f"; for that interval to be within ± the tolerance in {n} the final point needs {needed} "
                        f"seeds (--replicas {needed - len(reps) + replicas})")
    seeds_needed = seeds_for_tolerance(spread, target, angle_deg, relative)
    if seeds_needed and max(seeds_needed.values()) > search_replicas:
        name, n = max(seeds_needed.items(), key=lambda item: item[1])
        message += (f"; the final point's {len(reps)} seeds scatter by sd {spread[name]:.3g} in {name}: a search "
                    f"point's mean is within the tolerance of its noise with {n} seeds (--search-replicas {n})")
    if flagged.any():
        message += (f"; {int(flagged.sum())} of the final point's {len(reps)} loci have a shear point above their "
                    f"preshear τ ({TAU_ABOVE_PRESHEAR}), which puts φe high; without them φe "
                    + (f"{valid.phi_e_deg.mean():.1f}" if len(valid) else "has no run"))
    message = message.removeprefix("; ")
    calibrated = material.with_(**{PARAMETERS[n][0]: v for n, v in final.items()})
    facts = {
        "target": {"source": target.source, "sigma_pre_kpa": target.sigma_pre_kpa, **target.values},
        "tolerances": {"angle_deg": angle_deg, "relative": relative},
        "fidelity": fidelity.name, "fidelity_knobs": fidelity.to_dict(), "test": test.name,
        "parameters": {p.name: {"value": final[p.name], "card_key": PARAMETERS[p.name][1],
                                "uncertainty": uncertainty[p.name], "bounds": [p.low, p.high]}
                       for p in parameters},
        "converged": converged, "message": message, "search_seed": seed, "search_seeds": search_seeds,
        "evaluations": search_points, "slope_probes": len(unique_points) - search_points,
        "runs": len(distinct_runs),
        "more_seeds_at_search_points": len(earlier),  # logged there by an earlier invocation
        "search_point": {n: best[n] for n in OUTPUTS},  # one seed, or the mean of the search's seeds
        "search_point_parameters": {p.name: best[p.name] for p in parameters},
        "residuals_search": {n: best[f"r_{n}"] for n in target.values},
        "replicas": {n: {"mean": mean[n], "spread": spread[n], "low_95": interval[n][0], "high_95": interval[n][1]}
                     for n in OUTPUTS},
        "target_inside_final_interval": holds,
        "residuals_replica_mean": replica_residuals,
        "final_point_flagged": {TAU_ABOVE_PRESHEAR: int(flagged.sum()), "runs": len(reps)},
        "replicas_without_flagged": {n: {"mean": float(valid[n].mean()) if len(valid) else None,
                                         "spread": float(valid[n].std(ddof=1)) if len(valid) > 1 else None}
                                     for n in OUTPUTS},
        "final_from": final_source,
        "line_through_search_runs": line_search,
        "line_through_all_runs": line,
        "wall_time_s": float(sum(r["wall_time_s"] for r in distinct_runs)),
        "session_time_s": time.perf_counter() - t_start,
    }
    calibrated = calibrated.with_(calibration=_provenance(facts, material))
    result = CalibrationResult(calibrated, final, uncertainty, pd.DataFrame(rows + earlier), reps, target, converged,
                               message, facts, out)
    _write(result)
    return result


def seeds_for_tolerance(spread: dict, target: CalibrationTarget, angle_deg: float, relative: float) -> dict:
    """Per matched output, the seeds a search point must average for the sd of its mean (the
    single-run spread / √n) to be at most the tolerance: ⌈(spread / tolerance)²⌉. Empty
    where the spread is unknown (one seed)."""
    out = {}
    for name in target.values:
        sd = spread.get(name)
        if sd is not None and math.isfinite(sd) and sd > 0.0:
            out[name] = max(1, math.ceil((sd / target.tolerance(name, angle_deg, relative)) ** 2 - 1e-9))
    return out


def seeds_for_interval(spread: dict, target: CalibrationTarget, angle_deg: float, relative: float,
                       level: float = 0.95) -> dict:
    """Per matched output, the fewest seeds n whose ``level`` interval of the mean, t(n − 1) ×
    spread / √n, is at most the tolerance on either side: the final point that can show the
    target met to within the tolerance (not just not missed). Empty where the spread is
    unknown; capped at 10 000."""
    from scipy import stats

    out = {}
    for name in target.values:
        sd = spread.get(name)
        if sd is None or not math.isfinite(sd) or sd <= 0.0:
            continue
        tol = target.tolerance(name, angle_deg, relative)
        n = 2
        while n < 10_000 and stats.t.ppf(0.5 + level / 2.0, n - 1) * sd / math.sqrt(n) > tol:
            n += 1
        out[name] = n
    return out


def _with_sigma_pre(test: YieldLocusTest, sigma_pre_kpa: float) -> YieldLocusTest:
    from dataclasses import replace

    return replace(test, sigma_pre_kpa=sigma_pre_kpa, sigma_sh_kpa=None)


def _root_search(evaluate, within, values_of, u0: float, target: CalibrationTarget, max_evaluations: int,
                 seed: int) -> tuple[dict, str]:
    """One parameter, one output: secant steps from the start (clipped to the bounds), regula
    falsi with the Illinois weighting once the root is bracketed; at most ``max_evaluations``
    runs. Returns the best run and a note."""
    name = next(iter(target.values))
    residual = lambda row: row[f"r_{name}"]
    first = evaluate(values_of([u0]), seed, "search")
    history = [first]
    if within(first) or max_evaluations < 2:
        return first, "the card's value meets the target" if within(first) else "one run only (--max-evaluations)"
    ua, fa = u0, residual(first)
    ub = ua + (SLOPE_STEP if ua <= 1.0 - SLOPE_STEP else -SLOPE_STEP)  # towards the side with room
    second = evaluate(values_of([ub]), seed, "search")
    history.append(second)
    fb = residual(second)
    while not within(history[-1]) and len(history) < max_evaluations:
        if fb == fa:
            break
        bracketed = fa * fb < 0.0
        u_new = ub - fb * (ub - ua) / (fb - fa)
        if not bracketed:
            u_new = min(1.0, max(0.0, u_new))
            if u_new in (ua, ub):
                best = min(history, key=lambda row: abs(residual(row)))
                return best, (f"the target {name} = {target.values[name]:g} is out of reach within the "
                              f"bounds (the run nearest to it is at a bound; widen --bounds)")
        run = evaluate(values_of([u_new]), seed, "search")
        history.append(run)
        fc = residual(run)
        if bracketed:
            if fc * fb < 0.0:
                ua, fa = ub, fb
            else:
                fa *= 0.5  # Illinois: the end that stays loses half its weight
            ub, fb = u_new, fc
        else:
            ua, fa, ub, fb = ub, fb, u_new, fc
    best = min(history, key=lambda row: abs(residual(row)))
    if within(best):
        return best, ""
    if fb == fa:
        return best, f"{name} does not change with the parameter between the last two runs"
    return best, f"not within tolerance after {len(history)} runs (--max-evaluations)"


def _simplex_search(evaluate, within, cost, values_of, u0: list[float], max_evaluations: int,
                    seed: int) -> tuple[dict, str]:
    """Several outputs or parameters: Nelder–Mead on the sum of squared residuals in the
    unit coordinates, stopped at the first run within tolerance or after ``max_evaluations``."""
    from scipy.optimize import minimize

    history: list[dict] = []

    class Reached(Exception):
        pass

    def objective(u):
        if len(history) >= max_evaluations:
            raise Reached
        row = evaluate(values_of(list(np.clip(u, 0.0, 1.0))), seed, "search")
        history.append(row)
        if within(row):
            raise Reached
        return cost(row)

    step = [0.2 if x <= 0.8 else -0.2 for x in u0]
    simplex = np.array([u0] + [np.array(u0) + np.eye(len(u0))[k] * step[k] for k in range(len(u0))])
    try:
        minimize(objective, np.array(u0), method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(u0),
                 options={"initial_simplex": simplex, "maxfev": max_evaluations, "xatol": 1e-3, "fatol": 1e-3})
    except Reached:
        pass
    best = min(history, key=cost)
    return best, "" if within(best) else f"not within tolerance after {len(history)} runs (--max-evaluations)"


def _parameter_uncertainty(search: pd.DataFrame, parameters: list[Parameter], final: dict,
                           target: CalibrationTarget, spread: dict) -> dict:
    """One standard deviation per parameter: the replica spread of the matched outputs
    propagated through their slopes against the parameters (a weighted least-squares fit of
    the search's runs nearest the optimum). None where the runs cannot tell (too few, or a
    flat response: no output moves by more than its replica spread across the bounds)."""
    names = list(target.values)
    d = len(parameters)
    if len(search) < d + 1 or not all(np.isfinite(spread[n]) and spread[n] > 0 for n in names):
        return {p.name: None for p in parameters}
    u = np.column_stack([[p.coordinate(v) for v in search[p.name]] for p in parameters])
    u_best = np.array([p.coordinate(final[p.name]) for p in parameters])
    near = np.argsort(np.linalg.norm(u - u_best, axis=1))[: max(d + 2, 3)]
    design = np.column_stack([np.ones(len(near)), u[near] - u_best])
    jacobian = []
    for n in names:
        coef, *_ = np.linalg.lstsq(design, search[n].to_numpy()[near], rcond=None)
        jacobian.append(coef[1:] / spread[n])
    jacobian = np.array(jacobian)  # output change over the whole bound range, in replica spreads
    if np.any(np.abs(jacobian).max(axis=0) < 1.0):
        # across all its bounds the parameter moves no output by more than the noise
        return {p.name: None for p in parameters}
    information = jacobian.T @ jacobian
    if np.linalg.cond(information) > 1e12:
        return {p.name: None for p in parameters}
    cov_u = np.linalg.inv(information)
    out = {}
    for k, p in enumerate(parameters):
        su = math.sqrt(max(cov_u[k, k], 0.0))
        v = final[p.name]
        # the spread in parameter units at the optimum: d value / d u times σ_u
        dv_du = v * (math.log(p.high) - math.log(p.low)) if p.log else (p.high - p.low)
        out[p.name] = su * dv_du
    return out


def line_inverse(values, outputs, target: float, log: bool) -> dict | None:
    """Where the least-squares line of ``outputs`` against ``values`` (their log10 where
    ``log``) meets ``target``: the value with a 95 % interval from the line's own uncertainty
    (delta method on its intercept and slope, t quantile with n − 2 degrees of freedom).
    Every run counts, so the replica noise that one run's match hides shows in the interval;
    it assumes the response is straight between the runs and flags a value outside them.
    None with fewer than three finite runs or fewer than two distinct values."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    y = np.asarray(outputs, dtype=float)
    ok = np.isfinite(y) & np.isfinite(x)
    x, y = x[ok], y[ok]
    if log:
        x = elementwise(math.log10, x)  # portable.py: the same line on every host
    if len(x) < 3 or np.unique(x).size < 2:
        return None
    (slope, intercept), cov = np.polyfit(x, y, 1, cov=True)
    if slope == 0.0:
        return None
    at = (target - intercept) / slope
    # d at / d slope = -at / slope, d at / d intercept = -1 / slope
    grad = np.array([-at / slope, -1.0 / slope])
    half = float(stats.t.ppf(0.975, len(x) - 2) * math.sqrt(max(float(grad @ cov @ grad), 0.0)))
    back = (lambda u: 10.0 ** u) if log else (lambda u: u)
    return {"value": back(at), "low": back(at - half), "high": back(at + half), "slope": float(slope),
            "inside_runs": bool(x.min() <= at <= x.max()), "runs": int(len(x))}


def _rounded(line: dict | None) -> dict | None:
    """A line's figures to four digits, for the card's provenance."""
    return None if line is None else {k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in line.items()}


def _provenance(facts: dict, material: Material) -> dict:
    return {
        "by": "shearlab calibrate",
        "from_card": material.card_path,
        "target": facts["target"],
        "tolerances": facts["tolerances"],
        "fidelity": facts["fidelity"],
        "converged": facts["converged"],
        "residuals_search": {k: round(v, 4) for k, v in facts["residuals_search"].items()},
        "residuals_replica_mean": {k: round(v, 4) for k, v in facts["residuals_replica_mean"].items()},
        "final_point_mean_95": {n: [float(f"{facts['replicas'][n][b]:.4g}") for b in ("low_95", "high_95")]
                                for n in facts["target"] if n in facts["replicas"]},
        "target_inside_final_interval": facts["target_inside_final_interval"],
        "parameters": {n: {"value": float(f"{p['value']:.6g}"),
                           "uncertainty": None if p["uncertainty"] is None else float(f"{p['uncertainty']:.3g}"),
                           "card_key": p["card_key"]} for n, p in facts["parameters"].items()},
        "evaluations": facts["evaluations"],
        "final_from": facts["final_from"],
        **{name: _rounded(facts[name]) for name in ("line_through_search_runs", "line_through_all_runs")},
        "search_seeds": facts["search_seeds"],
        "wall_time_s": round(facts["wall_time_s"], 1),
        "note": facts["message"],
    }


def _write(result: CalibrationResult) -> None:
    import yaml

    out = result.out
    (out / "calibration.json").write_text(json.dumps(result.facts, indent=1, default=float))
    card = result.material.to_dict()
    card["name"] = f"{card['name']}-calibrated"
    header = (f"# Calibrated by shearlab calibrate from {result.material.card_path} against "
              f"{result.target.source} at {result.facts['fidelity']} fidelity.\n"
              f"# The calibration section is provenance; the simulation does not read it.\n")
    text = yaml.safe_dump(card, sort_keys=False, allow_unicode=True)
    (out / "calibrated.yaml").write_text(header + text)
    _plot(result, out)


def _plot(result: CalibrationResult, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    from shearlab.analysis import evaluate_test

    best = result.replicas.iloc[0]
    points = pd.read_csv(out / best["folder"] / "points.csv")
    locus = evaluate_test(points[["locus", "kind", "sigma_kpa", "tau_kpa", "rho_b_kg_m3"]]).loci[0]
    fig, (ax, tab) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.3, 1]})
    sigma = np.linspace(0, 1.1 * result.target.sigma_pre_kpa, 50)
    shear = points[points.kind == "shear"]
    pre = points[points.kind == "preshear"]
    ax.plot(shear.sigma_kpa, shear.tau_kpa, "o", color="C0", label="calibrated: shear points")
    ax.plot(pre.sigma_kpa, pre.tau_kpa, "s", color="C0", mfc="none", label="calibrated: preshear")
    ax.plot(sigma, locus.tau_c_kpa + locus.slope * sigma, "-", color="C0")
    t = result.target
    if t.points is not None:
        tp = t.points
        ax.plot(tp[tp.kind == "shear"].sigma_kpa, tp[tp.kind == "shear"].tau_kpa, "^", color="C3",
                label="target: shear points")
        ax.plot(tp[tp.kind == "preshear"].sigma_kpa, tp[tp.kind == "preshear"].tau_kpa, "D", color="C3",
                mfc="none", label="target: preshear")
    if "phi_lin_deg" in t.values:
        c = t.values.get("tau_c_kpa", locus.tau_c_kpa)
        ax.plot(sigma, c + math.tan(math.radians(t.values["phi_lin_deg"])) * sigma, "--", color="C3",
                label=f"target φlin {t.values['phi_lin_deg']:g}°" + ("" if "tau_c_kpa" in t.values
                                                                   else " (through the calibrated τc)"))
    if "phi_e_deg" in t.values or "tau_c_kpa" in t.values:
        # what φe is: the line through the origin tangent to the preshear's Mohr circle
        centre, radius = (locus.sigma_1_kpa + locus.sigma_2_kpa) / 2, (locus.sigma_1_kpa - locus.sigma_2_kpa) / 2
        angle = np.linspace(0.0, math.pi, 181)
        ax.plot(centre + radius * np.cos(angle), radius * np.sin(angle), "-", color="C0", lw=0.8,
                label="calibrated: preshear Mohr circle")
        reach = np.linspace(0, centre, 50)  # to above the tangency, not across the page
        ax.plot(reach, math.tan(math.radians(locus.phi_e_deg)) * reach, ":", color="C0",
                label=f"calibrated: effective yield locus, φe {locus.phi_e_deg:.1f}° (this run)")
        if "phi_e_deg" in t.values:
            ax.plot(reach, math.tan(math.radians(t.values["phi_e_deg"])) * reach, "--", color="C3",
                    label=f"target φe {t.values['phi_e_deg']:g}°")
    if "tau_c_kpa" in t.values and t.points is None:
        ax.plot([0.0], [t.values["tau_c_kpa"]], "^", color="C3", label=f"target τc {t.values['tau_c_kpa']:g} kPa")
    ax.set_xlabel("normal stress σ [kPa]")
    ax.set_ylabel("shear stress τ [kPa]")
    ax.set_xlim(0, None)
    ax.set_ylim(0, None)
    if "phi_e_deg" in t.values:
        top = max(1.25 * (locus.sigma_1_kpa - locus.sigma_2_kpa) / 2, 1.15 * float(points.tau_kpa.max()))
        ax.set_xlim(0, 1.05 * locus.sigma_1_kpa)
        ax.set_ylim(0, top)
        ax.set_aspect("equal", adjustable="box")  # the tangency is seen only at equal scales
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)  # below: off the data
    ax.set_title(f"{result.material.name} at σpre {t.sigma_pre_kpa:g} kPa")
    n_search = len(result.facts["search_seeds"])
    rows = [["output", "target", "search seed" if n_search == 1 else f"search\n({n_search} seeds)",
             "final point: mean ± sd\n[95 % of the mean]"]]
    for n, label in OUTPUTS.items():
        rep = result.facts["replicas"][n]
        rows.append([label, f"{t.values[n]:.4g}" if n in t.values else "–", f"{result.facts['search_point'][n]:.2f}",
                     (f"{rep['mean']:.2f} ± {rep['spread']:.2f}" if np.isfinite(rep["spread"]) else f"{rep['mean']:.2f}")
                     + (f" [{rep['low_95']:.3g}, {rep['high_95']:.3g}]"
                        if n in t.values and np.isfinite(rep.get("low_95", np.nan)) else "")])
    searched = result.facts.get("search_point_parameters", result.parameters)
    from_line = result.facts.get("final_from") == "line"
    for n, v in result.parameters.items():
        u = result.uncertainty[n]
        rows.append([n, "–", f"{searched[n]:.4g}", (f"{v:.4g} (line)" if from_line else f"{v:.4g}")
                     + ("" if u is None else f" ± {u:.2g}")])
    line = result.facts.get("line_through_all_runs")
    if line is not None:
        rows.append([f"line, {line['runs']} runs", "–", f"{line['value']:.3g}",
                     f"95 %: {line['low']:.2g} … {line['high']:.2g}"])
    at_final = (f"{len(result.replicas)} final" if from_line
                else f"{len(result.replicas) - n_search} replicas")
    more = result.facts.get("more_seeds_at_search_points", 0)
    probes = result.facts.get("slope_probes", 0)
    # search points × seeds, probes, seeds logged earlier at the search's points, the final point
    rows.append(["runs / wall time", "", f"{result.facts['wall_time_s']:.0f} s",
                 f"{result.facts['evaluations']}×{n_search}" + (f" + {probes}×{n_search} probe" if probes else "")
                 + (f" + {more} earlier" if more else "") + f" + {at_final}"])
    tab.axis("off")
    table = tab.table(cellText=rows[1:], colLabels=rows[0], loc="center", cellLoc="left",
                      colWidths=[0.27, 0.09, 0.19, 0.45])
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    table.scale(1, 1.4)
    for column in range(len(rows[0])):  # two-line headers
        header = table[0, column]
        header.set_height(1.8 * header.get_height())
    status = "converged" if result.converged else "NOT converged"
    note = textwrap.fill(result.message, 70) if result.message else ""
    tab.set_title(f"{status}, fidelity {result.facts['fidelity']}" + (f"\n{note}" if note else ""), fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "comparison.png", dpi=120, bbox_inches="tight")  # the legend below the axes included
    with PdfPages(out / "comparison.pdf") as pdf:
        pdf.savefig(fig, bbox_inches="tight")
    plt.close(fig)
