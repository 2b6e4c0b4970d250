"""Does a quicker run give the same shear points? Time step halved, stiffness scaled.

    .venv/bin/python bench/convergence.py [--variants a,b] [--seeds 1,2,3] [--jobs 2] [--out reports/convergence]
                                          [--card materials/copper-ore-8mc.yaml]

The 8 % mc card (or ``--card``) at quick fidelity (``protocols/fidelity-quick.yaml``: the quick cell, 876
spheres) through the shipped saved-preshear protocol (``protocols/saved-preshear.yaml``,
five shear points) at 38.7 kPa, for each variant and seed (the seed draws the filling;
seeds give the replica spread; the reference runs are quick-fidelity replicas of what
``shearlab run`` does):

* ``reference``: stiffness × 0.1 (quick fidelity's scaling), dt safety 0.5;
* ``dt-half``, ``dt-quarter``: the same with dt safety 0.25 and 0.125 (issue 5: halving dt
  must move the shear points less than the replica spread);
* ``stiffness-1``, ``stiffness-0.01``: stiffness × 1 and × 0.01 (with k_adh scaled alike, which
  keeps the pull-off force of a contact at a given maximum force: ``shearlab.run.scaled_material``).

The dt variants are *paired* with the reference: each seed's bed is filled once at the
reference time step, and consolidation, preshear and the shear points then run from that same
bed at every dt. A fill is a random packing; the paired difference removes the packing's part
of the spread (a common-random-numbers comparison; the runs still part chaotically after the
fill, which is the noise left). Each finished run is stored (``runs/<variant>-seed<k>.json``)
with its bed's fingerprint, and a rerun does only what is missing: a seed's missing dt
variants start from its bed filled again and checked against that fingerprint (rows stored
without one are run again with them). Stiffness variants change the packing itself and are
filled anew. (A first version ran in the stability bench's 406-sphere cell, 2.5 diameters deep:
there two runs from the same bed at dt and dt/2 gave shear points 3× apart in either
direction, so that cell measures noise, not dt; its runs are kept in
``reports/convergence/stability-cell/``.)

Per variant: the shear points' mean and spread over the seeds, and the largest difference of
each shear point's τ from the reference against the reference's spread; for paired variants
also the mean paired difference and its standard error. With dt, dt/2 and dt/4 for two
seeds or more, the time step's observed order (``shearlab.analysis.convergence``: the ratio
of the changes from dt/2 to dt/4 and from dt to dt/2, 0.5 for a first-order error) and the
shear points' limit at dt → 0 (``dt_order.csv``). A run that stops (too soft for the load)
is shown with its message. The last lines are the verdicts for dt.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import pickle
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from shearlab.analysis import evaluate_test  # noqa: E402
from shearlab.analysis.convergence import observed_order  # noqa: E402
from shearlab.cell import build_cell  # noqa: E402
from shearlab.errors import InputError, SimulationError  # noqa: E402
from shearlab.material import Material  # noqa: E402
from shearlab.protocol import YieldLocusTest, load_protocol  # noqa: E402
from shearlab.run import _run_point, _timed_stage, scaled_material, shear_points_frame  # noqa: E402
from shearlab.tasks import run_tasks  # noqa: E402
from shearlab.fidelity import Fidelity  # noqa: E402
from stability import _markdown  # noqa: E402

CARD = ROOT / "materials" / "copper-ore-8mc.yaml"
PROTOCOL = ROOT / "protocols" / "saved-preshear.yaml"
SIGMA_PRE_KPA = 38.7
FIDELITY = Fidelity.load("quick")
CELL = FIDELITY.cell

VARIANTS = {
    "reference": {},
    "dt-half": {"dt_safety": 0.25},
    "dt-quarter": {"dt_safety": 0.125},
    "stiffness-1": {"stiffness_scale": 1.0},
    "stiffness-0.01": {"stiffness_scale": 0.01},
}
PAIRED = ("reference", "dt-half", "dt-quarter")  # share each seed's fill


def _test(card: Path = CARD) -> YieldLocusTest:
    return load_protocol(PROTOCOL, Material.from_yaml(card), sigma_pre_kpa=SIGMA_PRE_KPA)


POINTS = len(_test().shear_stresses_kpa)  # the protocol's fractions of σpre: the same for every card


def _preshear_mm(stages: list) -> float:
    """How far the (first) preshear sheared before its steady-state criterion stopped it: on a
    card whose bed hardens through the preshear this sets the shear points."""
    shear = next(stage.records.shear_displacement_mm for stage in stages if stage.kind == "preshear")
    return float(shear.iloc[-1] - shear.iloc[0])


def _row(variant: str, seed: int, t0: float, stages: list, dt: float, steps: int) -> dict:
    points = shear_points_frame(stages, variant)
    shear = points[points.kind == "shear"].reset_index(drop=True)
    pre = points[points.kind == "preshear"].iloc[0]
    row = {"variant": variant, "seed": seed, **VARIANTS[variant], "outcome": "locus",
           "wall_time_s": time.perf_counter() - t0, "dt_s": dt, "steps": steps,
           "tau_pre_kpa": float(pre.tau_kpa), "preshear_mm": _preshear_mm(stages),
           **{f"tau_{k + 1}_kpa": float(t) for k, t in enumerate(shear.tau_kpa)},
           **{f"sigma_{k + 1}_kpa": float(s) for k, s in enumerate(shear.sigma_kpa)}}
    if (points.kind == "shear").sum() >= 2:
        locus = evaluate_test(points[["locus", "kind", "sigma_kpa", "tau_kpa", "rho_b_kg_m3"]]).loci[0]
        row.update(phi_lin_deg=locus.phi_lin_deg, phi_e_deg=locus.phi_e_deg, tau_c_kpa=locus.tau_c_kpa)
    return row


def run_paired(task: tuple[int, tuple[str, ...], str | None, str | None, str]) -> list[dict]:
    """One seed's fill at the reference dt, then the saved-preshear locus from that bed at the
    dt of each paired variant (the same stages as ``YieldLocusTest.run``: its plan, and the
    shear points through ``shearlab.run._run_point``). Each variant's row is written to the
    runs folder (the task's third item) as soon as it is done, so an interrupted seed keeps
    its finished variants. Every row carries ``fill_md5``, the filled bed's fingerprint; the
    task's fourth item, when not None, is the fingerprint its seed's stored rows were run
    from, and a bed that differs stops the task (no pair of two beds). The fifth is the card."""
    seed, variants, runs_dir, expected_fill, card = task
    material = scaled_material(Material.from_yaml(card), FIDELITY)
    plan = _test(card).plan()
    t0 = time.perf_counter()
    model = build_cell(CELL, material, seed=seed, dt_safety=FIDELITY.dt_safety,
                       max_stress_pa=1.5 * SIGMA_PRE_KPA * 1e3,
                       max_speed_m_s=max(FIDELITY.shear_velocity_mm_s, FIDELITY.servo_speed_mm_s) / 1e3)
    fill = _timed_stage(model, "fill", plan[0][1], FIDELITY)
    filled, fill_time, dt_ref = pickle.dumps(model), time.perf_counter() - t0, model.scene.dt
    fill_md5 = fill_fingerprint(model)
    if expected_fill is not None and fill_md5 != expected_fill:
        raise RuntimeError(f"seed {seed}: the bed filled now ({fill_md5}) is not the one its stored paired runs in "
                           f"{runs_dir} started from ({expected_fill}; other code or another host kind): move "
                           f"those runs away to run the seed's variants anew")
    rows = []
    for variant in variants:
        fidelity = replace(FIDELITY, name=variant, **VARIANTS[variant])
        t0 = time.perf_counter() - fill_time  # each variant is charged the shared fill
        model = pickle.loads(filled)
        model.scene.dt = dt_ref * fidelity.dt_safety / FIDELITY.dt_safety
        try:
            stages = [fill] + [_timed_stage(model, label, stage, fidelity) for label, stage in plan[1:3]]
            saved = pickle.dumps(model)
            for group in zip(plan[3::2], plan[4::2]):  # (unload-k, shear-k) pairs
                results, _ = pickle.loads(_run_point((saved, list(group), fidelity, model.scene.threads)))
                stages += results
        except (InputError, SimulationError) as error:
            rows.append({"variant": variant, "seed": seed, **VARIANTS[variant], "outcome": "stopped",
                         "message": str(error).splitlines()[0], "wall_time_s": time.perf_counter() - t0,
                         "fill_md5": fill_md5, "card": _card_name(card)})
            if runs_dir is not None:
                _write_row(Path(runs_dir), rows[-1])
            continue
        rows.append(_row(variant, seed, t0, stages, model.scene.dt, int(sum(s.steps for s in stages))))
        rows[-1].update(fill_md5=fill_md5, card=_card_name(card))
        if runs_dir is not None:
            _write_row(Path(runs_dir), rows[-1])
    return rows


def fill_fingerprint(model) -> str:
    """md5 of a filled bed's positions and radii (which bed a paired run started from)."""
    digest = hashlib.md5(np.ascontiguousarray(model.scene.pos).tobytes())
    digest.update(np.ascontiguousarray(model.scene.radius).tobytes())
    return digest.hexdigest()


def _write_row(runs_dir: Path, row: dict) -> None:
    (runs_dir / f"{row['variant']}-seed{row['seed']}.json").write_text(json.dumps(row, indent=1, default=float))


def run_one(task: tuple[str, int, str]) -> dict:
    variant, seed, card = task
    fidelity = replace(FIDELITY, name=variant, **VARIANTS[variant])
    t0 = time.perf_counter()
    try:
        result = _test(card).run(Material.from_yaml(card), CELL, fidelity, seed=seed)
    except (InputError, SimulationError) as error:
        return {"variant": variant, "seed": seed, **VARIANTS[variant], "outcome": "stopped",
                "message": str(error).splitlines()[0], "wall_time_s": time.perf_counter() - t0,
                "card": _card_name(card)}
    return {**_row(variant, seed, t0, result.stages, result.facts["dt_s"], result.facts["steps"]),
            "card": _card_name(card)}


def run_any(task) -> list[dict]:
    """A paired task ``(seed, variants, runs folder, fill fingerprint, card)`` or a single one
    ``(variant, seed, card)``."""
    return run_paired(task) if isinstance(task[1], tuple) else [run_one(task)]


def _card_name(card) -> str:
    path = Path(card).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per variant: mean and spread (sample std over seeds) of each τ, and the largest
    |mean τ - reference mean τ| over the points, in units of the reference spread. Paired
    variants also get, per point, the mean of (τ - τ_reference) over the seeds both finished
    and its standard error (``paired_*``): their largest |mean| over the reference spread is
    the dt verdict's figure."""
    taus = ["tau_pre_kpa"] + [f"tau_{k + 1}_kpa" for k in range(POINTS)]
    ok = runs[runs.outcome == "locus"]
    ref = ok[ok.variant == "reference"].set_index("seed")
    ref_mean = ref[taus].mean()
    ref_spread = ref[taus].std(ddof=1)
    rows = []
    for variant in [v for v in VARIANTS if (runs.variant == v).any()]:
        group = ok[ok.variant == variant]
        row = {"variant": variant, "runs": int((runs.variant == variant).sum()), "loci": len(group),
               "wall_time_s": float(runs[runs.variant == variant].wall_time_s.mean())}
        if len(group):
            diff = (group[taus].mean() - ref_mean).abs()
            row.update({f"{t}": float(group[t].mean()) for t in taus})
            row.update({f"{t}_spread": float(group[t].std(ddof=1)) if len(group) > 1 else float("nan") for t in taus})
            row["max_diff_kpa"] = float(diff.max())
            row["max_diff_over_ref_spread"] = float((diff / ref_spread).max())
            for name in ("phi_lin_deg", "phi_e_deg", "tau_c_kpa"):
                if name in group:
                    row[name] = float(group[name].mean())
            if variant in PAIRED and variant != "reference":
                both = group.set_index("seed")[taus].join(ref[taus].add_suffix("_ref"), how="inner")
                d = pd.DataFrame({t: both[t] - both[f"{t}_ref"] for t in taus})
                row["pairs"] = len(d)
                for t in taus:
                    row[f"paired_{t}"] = float(d[t].mean())
                    row[f"paired_{t}_se"] = float(d[t].std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
                row["paired_max_over_ref_spread"] = float((d[taus[1:]].mean().abs() / ref_spread[taus[1:]]).max())
        if (runs[runs.variant == variant].outcome == "stopped").any():
            row["message"] = "; ".join(sorted(set(runs[runs.variant == variant].message.dropna())))[:200]
        rows.append(row)
    return pd.DataFrame(rows)


def dt_order(runs: pd.DataFrame):
    """The time step's observed order from the paired reference, dt-half and dt-quarter runs
    (``shearlab.analysis.convergence``; refinement 2), pooled over the five shear points, and
    the preshear τ's on its own; None unless two seeds have all three loci."""
    ok = runs[runs.outcome == "locus"]
    levels = [ok[ok.variant == v].set_index("seed") for v in PAIRED]
    seeds = sorted(set.intersection(*(set(level.index) for level in levels)))
    if len(seeds) < 2:
        return None
    shear = [f"tau_{k + 1}_kpa" for k in range(POINTS)]
    points = observed_order(*(level.loc[seeds, shear].to_numpy() for level in levels), quantities=shear)
    pre = observed_order(*(level.loc[seeds, ["tau_pre_kpa"]].to_numpy() for level in levels),
                         quantities=["tau_pre_kpa"])
    return points, pre


def _order_markdown(points, pre) -> str:
    lines = ["", f"## Observed order of the time step ({points.seeds} paired seeds; dt, dt/2, dt/4)", "",
             "| quantity | d1 = τ(dt/2) − τ(dt) (kPa) | d2 = τ(dt/4) − τ(dt/2) (kPa) | τ at dt → 0 (kPa) | error at dt (kPa) |",
             "|---|---|---|---|---|"]
    for result in (pre, points):
        for row in result.to_rows():
            lines.append(f"| {row['quantity']} | {row['d1']:+.2f} ± {row['d1_se']:.2f} | {row['d2']:+.2f} ± "
                         f"{row['d2_se']:.2f} | {row['limit']:.2f} | {row['coarse_error']:+.2f} |")
    for label, result in (("shear points, pooled", points), ("preshear τ", pre)):
        lines.append(f"\n{label}: d2/d1 = {result.ratio:.3f} ± {result.ratio_se:.3f} (95 % {result.ratio_ci[0]:.2f} "
                     f"to {result.ratio_ci[1]:.2f}; first order 0.5, second 0.25), observed order "
                     f"{result.order:.2f}{'' if result.decided else ' (d1 not distinguished from zero: no order)'}")
    return "\n".join(lines) + "\n"


def plan(variants: list[str], seeds: list[int], runs_dir: Path, card: Path = CARD) -> tuple[list[dict], dict]:
    """The stored rows to reuse and the tasks still to run (a paired task per seed, a single
    one per unpaired variant and seed)."""
    rows, tasks = [], {}
    for seed in seeds:
        missing, stored = [], []
        for variant in variants:
            path = runs_dir / f"{variant}-seed{seed}.json"
            if path.exists():
                (stored if variant in PAIRED else rows).append(json.loads(path.read_text()))
            elif variant in PAIRED:
                missing.append(variant)
            else:
                tasks[(variant, seed)] = (variant, seed, str(card))
        reference = runs_dir / f"reference-seed{seed}.json"
        if missing and "reference" not in variants and reference.exists():
            stored.append(json.loads(reference.read_text()))  # the pairs' reference, also when not asked for
        if not missing:
            rows += stored
            continue
        # a seed's missing paired variants start from its bed filled again, checked against
        # the fingerprint its stored variants carry; stored rows without one (or from two
        # beds) are run again with the missing ones, so that every pair shares one bed
        prints = {row.get("fill_md5") for row in stored}
        if stored and (None in prints or len(prints) > 1):
            missing, stored = [v for v in PAIRED if v in missing or any(r["variant"] == v for r in stored)], []
        if "reference" not in missing and not any(r["variant"] == "reference" for r in stored):
            missing.insert(0, "reference")
        rows += stored
        tasks[("paired", seed)] = (seed, tuple(missing), str(runs_dir), prints.pop() if stored else None, str(card))
    return rows, tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "convergence")
    parser.add_argument("--card", type=Path, default=CARD, help="material card (default: the 8 %% mc card)")
    args = parser.parse_args()
    try:
        Material.from_yaml(args.card)
    except InputError as error:
        parser.error(str(error))
    variants = [v for v in args.variants.split(",") if v]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"--variants: unknown {unknown}; allowed {list(VARIANTS)}")
    seeds = [int(s) for s in args.seeds.split(",")]
    runs_dir = args.out / "runs"  # one file per finished run: a rerun skips it
    runs_dir.mkdir(parents=True, exist_ok=True)
    rows, tasks = plan(variants, seeds, runs_dir, args.card)
    t0 = time.perf_counter()

    for key, new_rows in run_tasks(run_any, tasks, jobs=args.jobs):
        for row in new_rows:
            if key[0] != "paired":  # a paired task stores each of its rows as it finishes
                _write_row(runs_dir, row)
            rows.append(row)
            print(f"{row['variant']:15s} seed {row['seed']}  {row['outcome']:7s} {row['wall_time_s']:7.1f} s  "
                  f"{row.get('message', '')[:100]}", flush=True)
    runs = pd.DataFrame(rows)
    runs.to_csv(args.out / "convergence_runs.csv", index=False)
    table = summary(runs)
    table.to_csv(args.out / "convergence.csv", index=False)
    order = dt_order(runs)
    order_text = _order_markdown(*order) if order else ""
    (args.out / "convergence.md").write_text(_markdown(table) + order_text)
    print(table.to_string(index=False))
    if order:
        points, pre = order
        pd.DataFrame(pre.to_rows() + points.to_rows()).to_csv(args.out / "dt_order.csv", index=False)
        print(order_text)
    dt = table[table.variant == "dt-half"]
    if len(dt) and "paired_max_over_ref_spread" in dt and np.isfinite(dt.paired_max_over_ref_spread.iloc[0]):
        ratio = float(dt.paired_max_over_ref_spread.iloc[0])
        print(f"convergence: halving dt moves the shear points (paired, {int(dt.pairs.iloc[0])} seeds) by at most "
              f"{ratio:.2f} reference spreads ({'inside' if ratio < 1 else 'outside'} the replica spread); "
              f"{time.perf_counter() - t0:.0f} s in this call")
    if order:
        points = order[0]
        head = (f"dt order: d(dt/4 - dt/2) / d(dt/2 - dt) = {points.ratio:.2f} ± {points.ratio_se:.2f} over the shear "
                f"points ({points.seeds} paired seeds; first order 0.5, second 0.25): ")
        if np.isfinite(points.order):
            print(head + f"observed order {points.order:.2f}; at the reference dt the shear points lie "
                  f"{float(np.mean(points.coarse_error)):+.2f} kPa from their dt -> 0 limit (mean of the five)")
        else:
            print(head + f"no order (the changes are not a converging sequence at these seeds: mean d1 "
                  f"{float(np.mean(points.d1)):+.2f} kPa, d2 {float(np.mean(points.d2)):+.2f} kPa over the five points)")
    for variant in ("stiffness-0.01", "stiffness-1"):
        row = table[table.variant == variant]
        if len(row) and np.isfinite(row.max_diff_over_ref_spread.iloc[0]):
            ratio = float(row.max_diff_over_ref_spread.iloc[0])
            print(f"stiffness scaling: {variant} ({int(row.loci.iloc[0])} loci) against the reference's "
                  f"× 0.1 moves a mean shear point by at most {ratio:.2f} reference spreads "
                  f"({'inside' if ratio < 1 else 'outside'} the replica spread); φlin "
                  f"{float(row.phi_lin_deg.iloc[0]):.1f}°, φe {float(row.phi_e_deg.iloc[0]):.1f}°, "
                  f"τc {float(row.tau_c_kpa.iloc[0]):.1f} kPa; {float(row.wall_time_s.iloc[0]):.0f} s per run")


if __name__ == "__main__":
    main()
