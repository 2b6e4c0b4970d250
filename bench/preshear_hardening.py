"""Does the moist ore's contact network build up tension while it is presheared?

    .venv/bin/python bench/preshear_hardening.py [--card materials/copper-ore-8mc.yaml] [--every-mm 4] [--seed 1]

Fills and consolidates the quick cell at 38.7 kPa (``protocols/saved-preshear.yaml``'s
stages, quick fidelity, one engine thread) and presheares it in one stage over the protocol's
largest displacement (40 mm, or ``--max-mm``; the steady criterion may not end it early), reading
the contact network with ``bench/contact_state.py`` every ``--every-mm`` of shear from the
stage's progress callback: τ (mean over the window), contacts, the fraction in tension,
tension over compression, median δmax/R and the pull-off the histories hold over the
compression. A table per window, printed as it goes; the last line compares the first and
the last window. (A first version ran the preshear in pieces, each a stage restarting the
servo, and labelled them 4, 8, … mm: each piece had run 6 mm, since two windows of whole steps
fall short of 4 mm and the stage adds a third. Its states equal this version's at 6, 12, …
mm to the last digit; its table is kept as ``reports/hardening/copper-ore-8mc-quick-seed1-pieces.txt``.)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from contact_state import contact_state  # noqa: E402

from shearlab.cell import build_cell  # noqa: E402
from shearlab.fidelity import Fidelity  # noqa: E402
from shearlab.material import Material  # noqa: E402
from shearlab.protocol import load_protocol  # noqa: E402
from shearlab.run import scaled_material  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--card", type=Path, default=ROOT / "materials" / "copper-ore-8mc.yaml")
    parser.add_argument("--every-mm", type=float, default=4.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sigma-pre-kpa", type=float, default=38.7)
    parser.add_argument("--max-mm", type=float, default=None, help="shear this far (default: the protocol's preshear limit)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    material = Material.from_yaml(args.card)
    fidelity = Fidelity.load("quick")
    test = load_protocol(ROOT / "protocols" / "saved-preshear.yaml", material, sigma_pre_kpa=args.sigma_pre_kpa)
    model = build_cell(fidelity.cell, scaled_material(material, fidelity), seed=args.seed,
                       dt_safety=fidelity.dt_safety, max_stress_pa=1.5 * args.sigma_pre_kpa * 1e3,
                       max_speed_m_s=max(fidelity.shear_velocity_mm_s, fidelity.servo_speed_mm_s) / 1e3, threads=1)
    plan = dict(test.plan())
    for label in ("fill", "consolidate"):
        plan[label].run(model, fidelity)
    preshear = plan["preshear-0"]
    print(f"{args.card.name}, quick cell, {model.scene.n} spheres, σ {args.sigma_pre_kpa} kPa; "
          f"filled and consolidated in {time.perf_counter() - t0:.0f} s", flush=True)
    print("shear_mm  tau_kpa  contacts  tension_%  tension/compression  median_dmax/R  pull-off/compression")
    rows = []

    def show(moved: float, tau: float, s: dict) -> None:
        rows.append((moved, tau, s))
        print(f"{moved:8.1f}  {tau:7.2f}  {s['contacts']:8d}  {100 * s['tension_fraction']:9.1f}  "
              f"{s['tension_over_compression']:19.3f}  {s['d_max_over_r'][1]:13.4f}  "
              f"{s['pull_off_over_compression']:20.2f}", flush=True)

    show(0.0, float("nan"), contact_state(model.scene))
    total = args.max_mm or preshear.max_displacement_mm
    whole = type(preshear)(**{**preshear.__dict__, "min_displacement_mm": total, "max_displacement_mm": total})
    base = model.scene.wall_index("base")
    start_mm = model.scene.wall_angle[base] * model.cell.shear_radius_m * 1e3  # as the stage measures it
    taken = [0.0]
    frames = []

    def at_window(label, fraction, status):
        # the shear done, from the ring's angle (windows of whole steps fall a little short of
        # window_mm, so a count of windows would mislabel them)
        moved = model.scene.wall_angle[base] * model.cell.shear_radius_m * 1e3 - start_mm
        if moved >= taken[-1] + 0.99 * args.every_mm:
            taken.append(moved)
            frames.append((moved, contact_state(model.scene)))

    result = whole.run(model, fidelity, progress=at_window)
    rec = result.records
    start = start_mm
    for (moved, state), before in zip(frames, taken[:-1]):
        window = rec[(rec.shear_displacement_mm - start > before) & (rec.shear_displacement_mm - start <= moved)]
        show(moved, float(window.tau_kpa.mean()), state)
    first, last = rows[1], rows[-1]
    print(f"preshear hardening: τ {first[1]:.1f} -> {last[1]:.1f} kPa over {last[0]:.0f} mm; tension/compression "
          f"{first[2]['tension_over_compression']:.3f} -> {last[2]['tension_over_compression']:.3f}; median δmax/R "
          f"{first[2]['d_max_over_r'][1]:.4f} -> {last[2]['d_max_over_r'][1]:.4f}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
