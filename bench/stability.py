"""Stiff and extreme cases of the ring shear test: each gives a locus or stops with its cause.

    .venv/bin/python bench/stability.py [--cases a,b] [--jobs 2] [--out reports/stability]

Every case is the 8 % mc copper-ore card (the seed's Table 1) with one change, run as a
saved-preshear locus in a small cell (Ri 25, Ro 50 mm, 16 mm fill) at stiffness ×0.1 and
50 mm/s. Per case: the outcome (a locus, or the one-line message the run stopped with), the
locus (φe, φlin, τc, ffc), the largest overlap / radius seen in any stage, the largest
kinetic energy, time step, steps and wall time. The last line counts completed, stopped and
non-finite outcomes (a non-finite number in a report would be a bug).

Cases that change the exponent n keep the force at a reference overlap: ``k' = k δ_ref^(n-n')``
with ``δ_ref = (σ_pre d² / k1)^(1/n)``, the overlap of one contact carrying σ_pre over d².
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pandas as pd  # noqa: E402
from shearlab.yamlio import read_yaml  # noqa: E402

from shearlab.cell import RingShearCell  # noqa: E402
from shearlab.errors import InputError, SimulationError  # noqa: E402
from shearlab.fidelity import Fidelity  # noqa: E402
from shearlab.material import Material  # noqa: E402
from shearlab.protocol import YieldLocusTest  # noqa: E402
from shearlab.tasks import run_tasks  # noqa: E402

CARD = ROOT / "materials" / "copper-ore-8mc.yaml"
CELL = RingShearCell(inner_radius_m=0.025, outer_radius_m=0.05, fill_height_m=0.016, bar_count=10,
                     name="stability")
FIDELITY = Fidelity(name="stability", cell=CELL, stiffness_scale=0.1, shear_velocity_mm_s=50.0,
                    dt_safety=0.5, servo_speed_mm_s=50.0, sample_displacement_mm=0.1,
                    steady_tolerance=0.03, source="bench/stability.py")
STAGES = {
    "fill": {"max_time_s": 0.4},
    "consolidate": {"max_time_s": 0.2, "tolerance": 0.03},
    "preshear": {"window_mm": 1.5, "min_displacement_mm": 4.0, "max_displacement_mm": 12.0},
    "unload": {"relax_time_s": 0.01},
    "shear": {"plateau_mm": 1.0, "max_displacement_mm": 6.0},
}
SIGMA_PRE_KPA = 38.7


def _reference_overlap(card: dict, sigma_kpa: float) -> float:
    c = card["contact"]
    d = 2e-3 * card["particles"]["size_distribution"]["radius_mean_mm"]
    return (sigma_kpa * 1e3 * d * d / c["k1_n_per_m_pow_n"]) ** (1.0 / c["n"])


def _with_exponent(card: dict, n_new: float) -> dict:
    c = card["contact"]
    delta = _reference_overlap(card, SIGMA_PRE_KPA)
    factor = delta ** (c["n"] - n_new)
    for key in ("k1_n_per_m_pow_n", "k2_n_per_m_pow_n", "k_adh_n_per_m_pow_n"):
        c[key] *= factor
    c["n"] = n_new
    return card


def _scale(key: str, factor: float):
    def change(card):
        card["contact"][key] *= factor
        return card
    return change


def _set(section: str, key: str, value):
    def change(card):
        card[section][key] = value
        return card
    return change


def _equal_k1_k2(card):
    card["contact"]["k1_n_per_m_pow_n"] = card["contact"]["k2_n_per_m_pow_n"]
    return card


def _size_ratio_3(card):
    size = card["particles"]["size_distribution"]
    size.pop("radius_min_mm", None)
    size.pop("radius_max_mm", None)
    size["radius_spread_fraction"] = 0.5  # r_mean (1 ± 0.5): r_max / r_min = 3
    size["radius_std_fraction"] = 0.5
    return card


# name: (what it checks, card change, cell changes, sigma_pre_kpa)
CASES = {
    "baseline": ("Table 1 as it is", None, {}, SIGMA_PRE_KPA),
    "k2-x10": ("stiff: k2 ×10 (auto dt)", _scale("k2_n_per_m_pow_n", 10.0), {}, SIGMA_PRE_KPA),
    "k2-x100": ("stiff: k2 ×100 (auto dt)", _scale("k2_n_per_m_pow_n", 100.0), {}, SIGMA_PRE_KPA),
    "k1=k2": ("no plasticity: k1 = k2", _equal_k1_k2, {}, SIGMA_PRE_KPA),
    "n=1": ("linear MEPA (Luding), same force at δ_ref", lambda c: _with_exponent(c, 1.0), {}, SIGMA_PRE_KPA),
    "n=2": ("n = 2, same force at δ_ref", lambda c: _with_exponent(c, 2.0), {}, SIGMA_PRE_KPA),
    "k_adh-x4": ("very high adhesion: k_adh ×4 (= k2)", _scale("k_adh_n_per_m_pow_n", 4.0), {}, SIGMA_PRE_KPA),
    "sigma-1kPa": ("σpre 1 kPa", None, {}, 1.0),
    "sigma-200kPa": ("σpre 200 kPa", None, {}, 200.0),
    "mu_s=0": ("no sliding friction", _set("contact", "static_friction", 0.0), {}, SIGMA_PRE_KPA),
    "mu_r=0": ("no rolling resistance", _set("contact", "rolling_friction", 0.0), {}, SIGMA_PRE_KPA),
    "size-ratio-3": ("r_max / r_min = 3", _size_ratio_3, {}, SIGMA_PRE_KPA),
    "nearly-empty": ("fill height 1 particle diameter", None, {"fill_height_m": 0.00635}, SIGMA_PRE_KPA),
    "overfilled": ("solid fraction 0.7 (denser than the bed can pack)", None, {"solid_fraction": 0.7}, SIGMA_PRE_KPA),
}


def run_case(name: str) -> dict:
    what, change, cell_changes, sigma_pre = CASES[name]
    card = read_yaml(CARD)
    card = change(copy.deepcopy(card)) if change else card
    row = {"case": name, "checks": what, "sigma_pre_kpa": sigma_pre}
    t0 = time.perf_counter()
    try:
        material = Material.from_dict(card, source=f"{CARD.name} ({name})")
        cell = RingShearCell(**{**CELL.__dict__, **cell_changes})
        test = YieldLocusTest(sigma_pre_kpa=sigma_pre, sigma_sh_fractions=(0.3, 0.5, 0.7), mode="saved-preshear",
                              stage_options=STAGES, name=f"stability {name}")
        result = test.run(material, cell, FIDELITY, seed=1)
    except (InputError, SimulationError) as error:
        row.update(outcome="stopped", message=str(error).splitlines()[0], wall_time_s=time.perf_counter() - t0)
        return row
    records = result.records
    row.update(outcome="locus" if result.locus is not None else "no locus",
               message=result.facts.get("note", ""), wall_time_s=time.perf_counter() - t0,
               particles=result.facts["particles"], dt_s=result.facts["dt_s"], steps=result.facts["steps"],
               max_overlap_ratio=float(records.max_overlap_ratio.max()),
               max_kinetic_energy_j=float(records.kinetic_energy_j.max()),
               sigma_preshear_kpa=next((s.sigma_kpa for s in result.stages if s.kind == "preshear"), None),
               stages_not_reached=",".join(s.label for s in result.stages if not s.reached))
    if result.locus is not None:
        locus = result.locus
        row.update(phi_e_deg=locus.phi_e_deg, phi_lin_deg=locus.phi_lin_deg, tau_c_kpa=locus.tau_c_kpa,
                   sigma_c_kpa=locus.sigma_c_kpa, ffc=locus.ffc,
                   flags="; ".join(f.code for f in locus.flags) if locus.flags else "")
    return row


def _finite(row: dict) -> bool:
    """No NaN or infinity, except ffc = σ1/σc = ∞ of a locus without cohesion (σc = 0; the
    evaluation flags it no_cohesion): that is the definition, not a blow-up."""
    for key, v in row.items():
        if not isinstance(v, float) or math.isfinite(v):
            continue
        if key == "ffc" and v == math.inf and row.get("sigma_c_kpa") == 0.0:
            continue
        return False
    return True


def _markdown(table: pd.DataFrame) -> str:
    def cell(v):
        if isinstance(v, float):
            return "–" if not math.isfinite(v) else f"{v:.3g}"
        return str(v).replace("|", "/")
    lines = ["| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "stability")
    parser.add_argument("--force", action="store_true", help="rerun cases that have a result")
    args = parser.parse_args()
    names = [c for c in args.cases.split(",") if c]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        parser.error(f"--cases: unknown {unknown}; allowed {list(CASES)}")
    t0 = time.perf_counter()
    rows = {}
    cases_dir = args.out / "cases"  # one file per finished case: a rerun skips it (--force redoes)
    cases_dir.mkdir(parents=True, exist_ok=True)
    for name in names:
        done = cases_dir / f"{name}.json"
        if done.exists() and not args.force:
            rows[name] = json.loads(done.read_text())
    todo = {n: n for n in names if n not in rows}
    for name, row in run_tasks(run_case, todo, jobs=args.jobs):
        rows[name] = row
        (cases_dir / f"{name}.json").write_text(json.dumps(row, indent=1, default=float))
        print(f"{name:14s} {row['outcome']:8s} {row['wall_time_s']:7.1f} s  {row.get('message', '')[:120]}", flush=True)
    names = [n for n in names if n in rows]
    table = pd.DataFrame([rows[n] for n in names])
    table.to_csv(args.out / "stability.csv", index=False)
    cols = ["case", "checks", "outcome", "phi_e_deg", "phi_lin_deg", "tau_c_kpa", "ffc", "max_overlap_ratio",
            "dt_s", "wall_time_s", "message"]
    shown = table[[c for c in cols if c in table.columns]]
    (args.out / "stability.md").write_text(_markdown(shown))
    (args.out / "stability.json").write_text(json.dumps({"fidelity": FIDELITY.to_dict(), "stages": STAGES},
                                                        indent=1, default=str))
    print(shown.to_string(index=False))
    non_finite = sum(1 for r in rows.values() if r["outcome"] == "locus" and not _finite(r))
    done = sum(1 for r in rows.values() if r["outcome"] == "locus")
    stopped = sum(1 for r in rows.values() if r["outcome"] == "stopped")
    case_time = sum(r["wall_time_s"] for r in rows.values())
    print(f"stability: {len(rows)} cases, {case_time:.0f} s of runs (1 thread each; {time.perf_counter() - t0:.0f} s "
          f"in this call, finished cases are read back): {done} loci, {stopped} stopped "
          f"with a message, {non_finite} with NaN or infinite numbers (ffc = ∞ at σc = 0 excepted)")


if __name__ == "__main__":
    main()
