"""ASTM D6773 test procedures as stages with end conditions, and tests composed of them.

Stages (each a small frozen dataclass with a ``run(model, fidelity, progress)`` method that
advances the cell until its end condition and returns a :class:`StageResult`):

* :class:`Fill` — settle the inserted particles under gravity (lid lifted);
* :class:`Consolidate` — lower the servo lid to a normal stress and hold it;
* :class:`Preshear` — shear at a normal stress until steady state: the mean τ of the last
  window of shear displacement differs from that of the window before by less than the
  tolerance (and a minimum displacement is reached);
* :class:`Unload` — stop, reverse the bottom ring until the shear stress has dropped to
  a small fraction of the preshear value (as the RST-01 does), and set the lid to the shear
  normal stress;
* :class:`ShearToFailure` — shear at the reduced normal stress until the peak of τ is passed
  (τ has fallen below the peak by the drop fraction, or stopped rising over a window).

Tests: :class:`YieldLocusTest` (ASTM D6773: preshear, then shear points at stepped σ_sh,
re-preshear before each point; or, ``mode='saved-preshear'``, every point sheared from one
saved presheared state — faster, parallel, and said so in the report) and
:class:`FlowFunctionTest` (several loci at different σ_pre).

Runs, checkpoints and outputs: :mod:`shearlab.run`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from shearlab.cell import CellModel
from shearlab.errors import InputError
from shearlab.fidelity import Fidelity
from shearlab.yamlio import read_yaml

Progress = Callable[[str, float, str], None]  # (stage label, fraction done, status text)
# A stage calls ``checkpoint(loop)`` after every chunk with what its loop needs to continue
# (``frames`` so far and a few scalars); ``run(..., resume=loop)`` continues from there with
# the model as it was at that call, skipping the stage's set-up (the servo keeps its state).
Checkpoint = Callable[[dict], None]


def _no_checkpoint(loop: dict) -> None:
    return None


def _no_progress(label: str, fraction: float, status: str) -> None:
    return None


@dataclass
class StageResult:
    """What a stage measured: its records and, for shear stages, its point."""

    label: str
    kind: str
    records: pd.DataFrame
    sigma_kpa: float | None = None
    tau_kpa: float | None = None
    rho_b_kg_m3: float | None = None
    reached: bool = True  # the end condition was met (False: stopped at the stage's limit)
    note: str = ""
    # a shear stage: how its point was found, "peak" (τ fell peak_drop below its maximum),
    # "plateau" (τ stopped rising without falling: the plateau's highest smoothed τ) or "none"
    # (the displacement limit came first); "" for other stages and for runs before 2026-12-21
    failure: str = ""
    wall_time_s: float = 0.0
    steps: int = 0

    def summary(self) -> dict:
        return {"label": self.label, "kind": self.kind, "sigma_kpa": self.sigma_kpa,
                "tau_kpa": self.tau_kpa, "rho_b_kg_m3": self.rho_b_kg_m3, "reached": self.reached,
                "note": self.note, "failure": self.failure, "wall_time_s": self.wall_time_s, "steps": self.steps}


def _advance(model: CellModel, steps: int, samples: int, label: str) -> pd.DataFrame:
    every = max(1, steps // max(1, samples))
    frame = model.scene.advance(every * max(1, samples), sample_every=every)
    return model.records(frame, label)


def _steps_for_time(model: CellModel, seconds: float) -> int:
    return max(1, int(round(seconds / model.scene.dt)))


def _steps_for_displacement(model: CellModel, mm: float, velocity_mm_s: float) -> int:
    return _steps_for_time(model, mm / velocity_mm_s)


def _start_shearing(model: CellModel, fidelity: Fidelity, sigma_kpa: float) -> float:
    """Servo the lid to ``sigma_kpa`` and turn the bottom ring; returns the speed (mm/s)."""
    v = fidelity.shear_velocity_mm_s
    model.set_normal_stress(sigma_kpa * 1e3, fidelity.servo_speed_mm_s / 1e3)
    model.set_shear_velocity(v / 1e3)
    return v


# ---- stages -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Fill:
    """Settle under gravity (lid lifted) until the bed is at rest: the kinetic energy per
    particle is below that of ``settle_speed_mm_s``, or the mean particle height has changed
    by less than ``settle_height_mm`` over the last ``check_every_s`` (an adhesive bed keeps
    a little rattling energy long after it has stopped settling), or ``max_time_s``.

    The adhesion during filling is the card's ``filling_adhesion_fraction``; the full k_adh
    is switched on at the end, and the lid is lowered to just above the bed.
    """

    settle_speed_mm_s: float = 5.0
    settle_height_mm: float = 0.02
    max_time_s: float = 1.0
    check_every_s: float = 0.02
    min_time_s: float = 0.05

    def run(self, model: CellModel, fidelity: Fidelity, progress: Progress = _no_progress,
            label: str = "fill", resume: dict | None = None,
            checkpoint: Checkpoint = _no_checkpoint) -> StageResult:
        frames = [] if resume is None else list(resume["frames"])
        threshold = 0.5 * model.free_mass_kg * (self.settle_speed_mm_s / 1e3) ** 2
        chunk = _steps_for_time(model, self.check_every_s)
        reached = False
        height = model.mean_height_m()
        while model.scene.time < self.max_time_s:
            rec = _advance(model, chunk, 10, label)
            frames.append(rec)
            ke = float(rec.kinetic_energy_j.iloc[-1])
            new_height = model.mean_height_m()
            moved_mm = 1e3 * abs(new_height - height)
            height = new_height
            progress(label, min(1.0, model.scene.time / self.max_time_s),
                     f"KE {ke:.2e} J, bed settling {moved_mm:.3f} mm")
            if model.scene.time >= self.min_time_s and (ke < threshold or moved_mm < self.settle_height_mm):
                reached = True
                break
            checkpoint({"frames": frames})
        model.scene.set_law(model.material.contact_law())  # full adhesion from here on
        model.lower_lid_onto_bed()
        records = pd.concat(frames, ignore_index=True)
        return StageResult(label, "fill", records, reached=reached,
                           note="" if reached else f"still settling at {self.max_time_s} s")


@dataclass(frozen=True)
class Consolidate:
    """Lower the lid under servo to ``sigma_kpa`` and hold until σ is within ``tolerance``
    and the lid has moved less than ``settle_mm`` over the last ``check_every_s``.

    The time limit ``max_time_s`` counts from the moment the bed carries the load
    (σ ≥ 80 % of the target, where the servo leaves its speed limit). Before that the lid
    descends at the servo's full speed while a loose cohesive bed compacts (by ~15 % of its
    height in the standard cell), which no fixed time can bound for every cell and speed;
    that approach is bounded by the lid's height above the base over the servo speed. A
    fixed 0.5 s cap stopped the standard-cell consolidation of the 5 % mc ore at 1 % of
    its target (shearlab 0.1, session 2).
    """

    sigma_kpa: float
    tolerance: float = 0.02
    settle_mm: float = 0.01
    check_every_s: float = 0.005
    max_time_s: float = 0.5

    LOADED_FRACTION = 0.8  # σ/σ_target at which the servo leaves its speed limit (cell.set_normal_stress)

    def run(self, model: CellModel, fidelity: Fidelity, progress: Progress = _no_progress,
            label: str = "consolidate", resume: dict | None = None,
            checkpoint: Checkpoint = _no_checkpoint) -> StageResult:
        if resume is None:
            model.set_shear_velocity(0.0)
            model.set_normal_stress(self.sigma_kpa * 1e3, fidelity.servo_speed_mm_s / 1e3)
            frames, t0 = [], model.scene.time
            approach = self.approach_limit_s(model, fidelity)
        else:  # the limit of the stage's start, not of the lid's height now
            frames, t0 = list(resume["frames"]), resume["t0"]
            approach = resume.get("approach", self.approach_limit_s(model, fidelity))
        chunk = _steps_for_time(model, self.check_every_s)
        loaded_at = self._loaded_at(pd.concat(frames, ignore_index=True)) if frames else None
        reached = False
        while True:
            limit = (loaded_at - t0 if loaded_at is not None else approach) + self.max_time_s
            if model.scene.time - t0 >= limit:
                break
            rec = _advance(model, chunk, 10, label)
            frames.append(rec)
            sigma = float(rec.sigma_kpa.iloc[-1])
            if loaded_at is None:
                loaded_at = self._loaded_at(rec)
            moved = abs(float(rec.lid_height_mm.iloc[-1] - rec.lid_height_mm.iloc[0]))
            progress(label, min(1.0, (model.scene.time - t0) / limit),
                     f"σ {sigma:.2f}/{self.sigma_kpa:.2f} kPa")
            if abs(sigma / self.sigma_kpa - 1.0) < self.tolerance and moved < self.settle_mm:
                reached = True
                break
            checkpoint({"frames": frames, "t0": t0, "approach": approach})
        records = pd.concat(frames, ignore_index=True)
        note = ""
        if not reached:
            note = (f"σ {float(records.sigma_kpa.iloc[-1]):.2f} of {self.sigma_kpa:.2f} kPa "
                    + (f"{self.max_time_s} s after loading" if loaded_at is not None
                       else "when the lid's descent limit was spent"))
        return StageResult(label, "consolidate", records, sigma_kpa=float(records.sigma_kpa.iloc[-1]),
                           rho_b_kg_m3=float(records.rho_b_kg_m3.iloc[-1]), reached=reached, note=note)

    def _loaded_at(self, records: pd.DataFrame) -> float | None:
        """Time of the first sample at which the bed carries the load, or None."""
        hit = records.time_s[records.sigma_kpa >= self.LOADED_FRACTION * self.sigma_kpa]
        return float(hit.iloc[0]) if len(hit) else None

    def approach_limit_s(self, model: CellModel, fidelity: Fidelity) -> float:
        """Longest descent at full servo speed: the lid's height above the base / speed."""
        return model.lid_height_m() / (fidelity.servo_speed_mm_s / 1e3)


@dataclass(frozen=True)
class Preshear:
    """Shear at ``sigma_kpa`` until steady state.

    Steady: over the last ``windows`` windows of ``window_mm`` each, the least-squares trend
    of τ changes it by less than the fidelity's ``steady_tolerance`` (relative to the mean)
    per window, and the last two window means differ by less than that too, after at least
    ``min_displacement_mm``; the preshear point is the last window's mean (σ, τ). Not
    steady: it stops after ``max_displacement_mm`` (both limits rounded up to whole windows). A trend
    over several windows is not fooled by the fluctuations of a small cell the way a
    comparison of two windows is.
    """

    sigma_kpa: float
    window_mm: float = 2.0
    windows: int = 3
    min_displacement_mm: float = 6.0
    max_displacement_mm: float = 40.0

    def run(self, model: CellModel, fidelity: Fidelity, progress: Progress = _no_progress,
            label: str = "preshear", resume: dict | None = None,
            checkpoint: Checkpoint = _no_checkpoint) -> StageResult:
        if resume is None:
            v = _start_shearing(model, fidelity, self.sigma_kpa)
            frames = []
            start = model.scene.wall_angle[model.scene.wall_index("base")] * model.cell.shear_radius_m * 1e3
        else:
            v = fidelity.shear_velocity_mm_s
            frames, start = list(resume["frames"]), resume["start"]
        window_samples = max(2, int(round(self.window_mm / fidelity.sample_displacement_mm)))
        chunk = _steps_for_displacement(model, self.window_mm, v)
        # the displacements as counts of windows: a window of whole time steps falls a hair
        # short of window_mm, and comparing the summed mm with the limit added a window
        max_windows, min_windows = (max(1, math.ceil(mm / self.window_mm - 1e-6))
                                    for mm in (self.max_displacement_mm, self.min_displacement_mm))
        reached = False
        while True:
            frames.append(_advance(model, chunk, window_samples, label))
            rec = pd.concat(frames, ignore_index=True)
            moved = float(rec.shear_displacement_mm.iloc[-1] - start)
            status = f"τ {rec.tau_kpa.iloc[-window_samples:].mean():.2f} kPa at {moved:.1f} mm"
            progress(label, min(1.0, len(frames) / max_windows), status)
            if len(frames) >= min_windows and self.steady(frames, fidelity.steady_tolerance):
                reached = True
                break
            if len(frames) >= max_windows:
                break
            checkpoint({"frames": frames, "start": start})
        model.set_shear_velocity(0.0)
        last = frames[-1]
        return StageResult(label, "preshear", rec, sigma_kpa=float(last.sigma_kpa.mean()),
                           tau_kpa=float(last.tau_kpa.mean()), rho_b_kg_m3=float(last.rho_b_kg_m3.mean()),
                           reached=reached, note="" if reached else
                           f"no steady state within {self.max_displacement_mm} mm")

    def steady(self, frames: list[pd.DataFrame], tolerance: float) -> bool:
        """The steady-state test on the windows so far (each a frame with
        ``shear_displacement_mm`` and ``tau_kpa``): over the last ``windows`` windows the
        least-squares trend of τ changes it by at most ``tolerance`` × their mean τ per window,
        and the last two window means differ by at most that too. (Also replayed on recorded
        preshears by ``bench/preshear_criterion.py``.)"""
        if len(frames) < max(2, self.windows):
            return False
        recent = pd.concat(frames[-self.windows:], ignore_index=True)
        tol = tolerance * abs(float(recent.tau_kpa.mean()))
        slope = np.polyfit(recent.shear_displacement_mm, recent.tau_kpa, 1)[0]
        change = abs(frames[-1].tau_kpa.mean() - frames[-2].tau_kpa.mean())
        return abs(slope) * self.window_mm <= tol and change <= tol


@dataclass(frozen=True)
class Unload:
    """Reverse the bottom ring until τ falls below ``relieve_fraction`` of its start, stop,
    and servo the lid to ``sigma_kpa`` for ``relax_time_s``."""

    sigma_kpa: float
    relieve_fraction: float = 0.05
    max_reverse_mm: float = 3.0
    relax_time_s: float = 0.02

    def run(self, model: CellModel, fidelity: Fidelity, progress: Progress = _no_progress,
            label: str = "unload", resume: dict | None = None,
            checkpoint: Checkpoint = _no_checkpoint) -> StageResult:
        """Short (a few mm): not checkpointed inside; ``resume`` never comes."""
        v = fidelity.shear_velocity_mm_s
        frames = []
        model.set_shear_velocity(-v / 1e3)
        step_mm = 0.1 * self.max_reverse_mm
        tau0 = None
        for _ in range(10):
            frames.append(_advance(model, _steps_for_displacement(model, step_mm, v), 5, label))
            tau = float(frames[-1].tau_kpa.iloc[-1])
            tau0 = float(frames[0].tau_kpa.iloc[0]) if tau0 is None else tau0
            if tau <= self.relieve_fraction * max(tau0, 1e-9):
                break
        model.set_shear_velocity(0.0)
        model.set_normal_stress(self.sigma_kpa * 1e3, fidelity.servo_speed_mm_s / 1e3)
        frames.append(_advance(model, _steps_for_time(model, self.relax_time_s), 10, label))
        progress(label, 1.0, f"σ {frames[-1].sigma_kpa.iloc[-1]:.2f} kPa")
        records = pd.concat(frames, ignore_index=True)
        return StageResult(label, "unload", records, sigma_kpa=float(records.sigma_kpa.iloc[-1]))


@dataclass(frozen=True)
class ShearToFailure:
    """Shear at ``sigma_kpa`` until the peak of τ is passed.

    Failure: τ (smoothed over ``smooth_mm``) has fallen ``peak_drop`` below its maximum, or
    has not risen for ``plateau_mm`` of displacement; the shear point is the smoothed peak
    and the mean σ around it. Stops at ``max_displacement_mm`` otherwise (flagged).
    """

    sigma_kpa: float
    peak_drop: float = 0.03
    plateau_mm: float = 2.0
    smooth_mm: float = 0.5
    max_displacement_mm: float = 15.0

    def run(self, model: CellModel, fidelity: Fidelity, progress: Progress = _no_progress,
            label: str = "shear", resume: dict | None = None,
            checkpoint: Checkpoint = _no_checkpoint) -> StageResult:
        if resume is None:
            v = _start_shearing(model, fidelity, self.sigma_kpa)
            frames = []
        else:
            v = fidelity.shear_velocity_mm_s
            frames = list(resume["frames"])
        chunk_mm = 0.5
        n_samples = max(2, int(round(chunk_mm / fidelity.sample_displacement_mm)))
        chunk = _steps_for_displacement(model, chunk_mm, v)
        smooth = max(1, int(round(self.smooth_mm / fidelity.sample_displacement_mm)))
        start = None
        reached = False
        while True:
            frames.append(_advance(model, chunk, n_samples, label))
            rec = pd.concat(frames, ignore_index=True)
            if start is None:
                start = float(rec.shear_displacement_mm.iloc[0])
            moved = rec.shear_displacement_mm.to_numpy() - start
            tau = rec.tau_kpa.rolling(smooth, min_periods=1, center=True).mean().to_numpy()
            peak = int(np.argmax(tau))
            progress(label, min(1.0, moved[-1] / self.max_displacement_mm),
                     f"τ peak {tau[peak]:.2f} kPa at {moved[peak]:.1f} mm")
            dropped = tau[-1] < (1.0 - self.peak_drop) * tau[peak] and moved[-1] - moved[peak] > self.smooth_mm
            flat = moved[-1] - moved[peak] >= self.plateau_mm
            if tau[peak] > 0 and (dropped or flat):
                reached = True
                break
            if moved[-1] >= self.max_displacement_mm:
                break
            checkpoint({"frames": frames})
        model.set_shear_velocity(0.0)
        around = slice(max(0, peak - smooth), peak + smooth + 1)
        if not reached:
            failure, note = "none", f"no peak within {self.max_displacement_mm} mm: last τ taken"
        elif dropped:
            failure, note = "peak", ""
        else:  # the curve levelled off without falling: the point is the plateau's maximum
            failure, note = "plateau", (f"τ flat for {self.plateau_mm:g} mm after its maximum, no "
                                        f"{self.peak_drop:.0%} drop: the point is the plateau's highest smoothed τ")
        return StageResult(label, "shear", rec, sigma_kpa=float(rec.sigma_kpa.iloc[around].mean()),
                           tau_kpa=float(tau[peak]), rho_b_kg_m3=float(rec.rho_b_kg_m3.iloc[around].mean()),
                           reached=reached, note=note, failure=failure)


STAGES = {"fill": Fill, "consolidate": Consolidate, "preshear": Preshear, "unload": Unload,
          "shear": ShearToFailure}


# ---- tests --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class YieldLocusTest:
    """One yield locus per ASTM D6773.

    ``sigma_sh_kpa``: the shear normal stresses (default ``sigma_sh_fractions`` × σ_pre,
    ASTM's about 0.25 … 0.8). ``mode``: ``'astm'`` re-preshears before every shear point (the
    standard's sequence); ``'saved-preshear'`` shears every point from one saved presheared
    state (faster; the points can run in parallel). Stage settings override the stage
    defaults (``stage_options={'preshear': {'window_mm': 3}}``).
    """

    sigma_pre_kpa: float
    sigma_sh_kpa: tuple[float, ...] | None = None
    sigma_sh_fractions: tuple[float, ...] = (0.25, 0.4, 0.55, 0.7, 0.8)
    mode: str = "astm"
    stage_options: dict = field(default_factory=dict)
    name: str = "yield locus"
    source: str = "<YieldLocusTest>"

    def __post_init__(self) -> None:
        if not (self.sigma_pre_kpa > 0 and math.isfinite(self.sigma_pre_kpa)):
            raise InputError(f"{self.source}: sigma_pre_kpa = {self.sigma_pre_kpa!r}: allowed > 0")
        if self.mode not in ("astm", "saved-preshear"):
            raise InputError(f"{self.source}: mode = {self.mode!r}: allowed 'astm' or 'saved-preshear'")
        for s in self.shear_stresses_kpa:
            if not (0 < s < self.sigma_pre_kpa):
                raise InputError(f"{self.source}: shear normal stress {s!r} kPa: allowed "
                                 f"0 < σ_sh < σ_pre = {self.sigma_pre_kpa} kPa")
        for key in self.stage_options:
            if key not in STAGES:
                raise InputError(f"{self.source}: stages.{key}: unknown stage; allowed {sorted(STAGES)}")
        if len(self.shear_stresses_kpa) < 3:
            raise InputError(f"{self.source}: {len(self.shear_stresses_kpa)} shear points: allowed "
                             f"at least 3 (ASTM D6773)")

    @property
    def shear_stresses_kpa(self) -> tuple[float, ...]:
        if self.sigma_sh_kpa is not None:
            return tuple(float(s) for s in self.sigma_sh_kpa)
        return tuple(round(f * self.sigma_pre_kpa, 6) for f in self.sigma_sh_fractions)

    def stage(self, kind: str, **kwargs):
        """A stage of this test with the protocol's options applied."""
        cls = STAGES[kind]
        options = dict(self.stage_options.get(kind, {}))
        allowed = {f.name for f in fields(cls)}
        unknown = set(options) - allowed
        if unknown:
            raise InputError(f"{self.source}: stages.{kind}.{sorted(unknown)[0]}: unknown option; "
                             f"allowed {sorted(allowed - set(kwargs))}")
        options.update(kwargs)
        return cls(**options)

    def plan(self) -> list[tuple[str, object]]:
        """The stage sequence as ``(label, stage)`` pairs (labels are unique)."""
        pre = self.sigma_pre_kpa
        plan = [("fill", self.stage("fill")),
                ("consolidate", self.stage("consolidate", sigma_kpa=pre)),
                ("preshear-0", self.stage("preshear", sigma_kpa=pre))]
        for k, s in enumerate(self.shear_stresses_kpa, start=1):
            if self.mode == "astm" and k > 1:
                plan.append((f"preshear-{k - 1}", self.stage("preshear", sigma_kpa=pre)))
            plan.append((f"unload-{k}", self.stage("unload", sigma_kpa=s)))
            plan.append((f"shear-{k}", self.stage("shear", sigma_kpa=s)))
        return plan

    def to_dict(self) -> dict:
        return {"name": self.name, "sigma_pre_kpa": self.sigma_pre_kpa,
                "sigma_sh_kpa": list(self.shear_stresses_kpa), "mode": self.mode,
                "stage_options": self.stage_options}

    def run(self, material, cell=None, fidelity: Fidelity | str = "quick", *, out: str | Path | None = None,
            seed: int = 1, jobs: int = 1, resume: bool = False, progress: Progress | None = None,
            scheduler=None, report: bool = True):
        """Run the test; returns a :class:`shearlab.run.Result` (``.locus``, ``.records``,
        ``.report(path)``). With ``out`` every stage is checkpointed there, and the report
        written (``report`` False: the data files only). In saved-preshear mode the shear
        points run on ``jobs`` local processes or on the Dask cluster at ``scheduler``; in
        ASTM mode they depend on each other and run in order."""
        from shearlab.run import run_test

        return run_test(self, material, cell=cell, fidelity=fidelity, out=out, seed=seed, jobs=jobs,
                        resume=resume, progress=progress, scheduler=scheduler, report=report)


@dataclass(frozen=True)
class FlowFunctionTest:
    """Several yield loci at different consolidation stresses: the flow function σc(σ1).

    Each locus is an independent run (its own filling, seed and folder ``locus-<σ>kpa``)
    and they run as tasks (:mod:`shearlab.tasks`) on local processes or a Dask cluster; the
    points of all loci are then evaluated together (ffc per locus, σc(σ1) fits, ρb(σ1),
    φe(σ1); :func:`shearlab.analysis.evaluate_test`).
    """

    loci: tuple[YieldLocusTest, ...]
    name: str = "flow function"
    source: str = "<FlowFunctionTest>"

    def __post_init__(self) -> None:
        stresses = [locus.sigma_pre_kpa for locus in self.loci]
        if len(stresses) < 2:
            raise InputError(f"{self.source}: sigma_pre_kpa = {stresses}: allowed a list of at least two "
                             f"consolidation stresses for a flow function")
        if len(set(stresses)) != len(stresses):
            raise InputError(f"{self.source}: sigma_pre_kpa = {stresses}: a stress appears twice; "
                             f"allowed distinct values")

    @classmethod
    def at_stresses(cls, sigma_pre_kpa, template: YieldLocusTest, name: str = "flow function",
                    source: str = "<FlowFunctionTest>") -> "FlowFunctionTest":
        """One locus per consolidation stress, each shaped like ``template``."""
        loci = []
        for sigma in sigma_pre_kpa:
            if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not sigma > 0:
                raise InputError(f"{source}: sigma_pre_kpa = {sigma!r}: allowed numbers > 0 (kPa)")
            loci.append(replace(template, sigma_pre_kpa=float(sigma), sigma_sh_kpa=None,
                                name=f"sigma_pre {float(sigma):g} kPa", source=source))
        return cls(tuple(loci), name=name, source=source)

    @property
    def sigma_pre_kpa(self) -> float:
        """The largest consolidation stress (it sets the time step of every locus)."""
        return max(locus.sigma_pre_kpa for locus in self.loci)

    @property
    def mode(self) -> str:
        return self.loci[0].mode

    def to_dict(self) -> dict:
        return {"name": self.name, "loci": [locus.to_dict() for locus in self.loci]}

    def run(self, material, cell=None, fidelity: Fidelity | str = "quick", *, out: str | Path | None = None,
            seed: int = 1, jobs: int = 1, resume: bool = False, progress: Progress | None = None,
            scheduler=None):
        """Run every locus (a finished one is never rerun with ``resume``); returns a
        :class:`shearlab.run.FlowFunctionResult` (``.evaluation``, ``.loci``, ``.report(path)``)."""
        from shearlab.run import run_flow_function

        return run_flow_function(self, material, cell=cell, fidelity=fidelity, out=out, seed=seed, jobs=jobs,
                                 resume=resume, progress=progress, scheduler=scheduler)


def load_protocol(path: str | Path, material=None, sigma_pre_kpa: float | None = None):
    """A protocol file (``protocols/*.yaml``): a :class:`YieldLocusTest` (``test: yield_locus``)
    or a :class:`FlowFunctionTest` (``test: flow_function`` with a list ``sigma_pre_kpa``).

    ``sigma_pre_kpa: card`` takes the consolidation stress from the material card's reference
    section (the seed's 38.7 / 54.8 kPa); the ``sigma_pre_kpa`` argument overrides the file.
    """
    path = Path(path)
    data = read_yaml(path, what="a YAML protocol file")
    source = str(path)
    if not isinstance(data, dict):
        raise InputError(f"{source}: (top level) = {type(data).__name__}: allowed a mapping")
    allowed = {"name", "description", "test", "mode", "sigma_pre_kpa", "sigma_sh_kpa",
               "sigma_sh_fractions", "stages"}
    for key in data:
        if key not in allowed:
            raise InputError(f"{source}: {key}: unknown key; allowed {sorted(allowed)}")
    kind = data.get("test", "yield_locus")
    if kind not in ("yield_locus", "flow_function"):
        raise InputError(f"{source}: test = {kind!r}: allowed 'yield_locus' or 'flow_function'")
    pre = data.get("sigma_pre_kpa", "card") if sigma_pre_kpa is None else sigma_pre_kpa
    if kind == "flow_function":
        if sigma_pre_kpa is not None:
            raise InputError(f"--sigma-pre-kpa = {sigma_pre_kpa}: a flow-function protocol ({source}) lists its "
                             f"own consolidation stresses; allowed only with a yield-locus protocol")
        if "sigma_sh_kpa" in data:
            raise InputError(f"{source}: sigma_sh_kpa: a flow function has one locus per sigma_pre; allowed "
                             f"sigma_sh_fractions")
        if not isinstance(pre, list):
            raise InputError(f"{source}: sigma_pre_kpa = {pre!r}: allowed a list of consolidation stresses (kPa)")
        template = _locus_from(data, max([p for p in pre if isinstance(p, (int, float))] or [1.0]),
                               path, source)
        return FlowFunctionTest.at_stresses(pre, template, name=str(data.get("name", path.stem)), source=source)
    if pre == "card":
        ref = getattr(material, "reference", None) if material is not None else None
        pre = getattr(ref, "consolidation_stress_pa", None) if ref is not None else None
        pre = None if pre is None else pre / 1e3
        if pre is None:
            raise InputError(f"{source}: sigma_pre_kpa = card: the material card has no "
                             f"reference.consolidation_stress_kpa; allowed a number in kPa "
                             f"(or --sigma-pre-kpa)")
    return _locus_from(data, pre, path, source)


def _locus_from(data: dict, pre, path: Path, source: str) -> YieldLocusTest:
    if isinstance(pre, bool) or not isinstance(pre, (int, float)):
        raise InputError(f"{source}: sigma_pre_kpa = {pre!r}: allowed a number > 0 (kPa) or 'card'")
    stages = data.get("stages") or {}
    if not isinstance(stages, dict):
        raise InputError(f"{source}: stages = {stages!r}: allowed a mapping of stage options")
    kwargs = dict(sigma_pre_kpa=float(pre), mode=data.get("mode", "astm"), stage_options=stages,
                  name=str(data.get("name", path.stem)), source=source)
    if "sigma_sh_kpa" in data:
        kwargs["sigma_sh_kpa"] = tuple(data["sigma_sh_kpa"])
    if "sigma_sh_fractions" in data:
        kwargs["sigma_sh_fractions"] = tuple(data["sigma_sh_fractions"])
    test = YieldLocusTest(**kwargs)
    test.plan()  # validates the stage options now, before anything is compiled
    return test
