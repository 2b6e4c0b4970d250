"""The contact network of a presheared bed: how much of it pulls, and how much it could pull.

    .venv/bin/python bench/contact_state.py RUN_DIR [RUN_DIR ...]

Reads a ``shearlab run`` folder's ``checkpoint.pkl`` (kept by every run, not committed: it is
large) and, from its saved presheared state (saved-preshear protocol; else the model where
the run stopped), evaluates every particle-particle contact's elastic normal force with the
engine's own kernel (``engine.laws.normal_force`` at zero approach speed, so without the
dashpot). Prints per run: contacts, the fraction in tension, total tension over total
compression, the history overlap δmax over the mean radius (percentiles), and the pull-off
force the contacts' histories hold, ``k_adh (k2 - k1) δmax^n / (k2 + k_adh)`` summed, over the
total compression. Written to look at why cohesive beds harden in the preshear (README).
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from shearlab.engine.laws import history_columns, normal_force  # noqa: E402
from shearlab.run import CHECKPOINT  # noqa: E402

ON = True  # a compiled selector: anything but None


def contact_state(scene) -> dict:
    law = scene.law
    if law.normal != "mepa":
        raise SystemExit(f"contact_state: the scene's law is {law.normal}, not MEPA")
    count = int(scene.start[-1])
    touching = scene.in_contact[:count].astype(bool)
    owner = np.repeat(np.arange(scene.n), np.diff(scene.start))[touching]
    other = scene.partner[:count][touching]
    d = scene.pos[owner] - scene.pos[other]
    if scene._periodic is not None:
        d -= scene.shift[:count][touching] * scene.periodic_length
    r_i, r_j = scene.radius[owner], scene.radius[other]
    delta = r_i + r_j - np.linalg.norm(d, axis=1)
    col = history_columns(scene._tangential is not None, scene._rolling is not None, False)
    hist = scene.hist[:count][touching]
    rows = np.maximum(scene.row_of[owner], scene.row_of[other])
    adhesive = ON if scene._adhesive is not None else None
    force = np.empty(delta.size)
    for k in range(delta.size):
        p = scene.params[rows[k]]
        force[k] = normal_force(p, delta[k], r_i[k] * r_j[k] / (r_i[k] + r_j[k]), 1.0, 0.0,
                                hist[k, col], hist[k, col + 1], None, ON, adhesive)[0]
    x_max, d_max = hist[:, col], hist[:, col + 1]
    compression = force[force > 0].sum()
    pull_off = law.k_adh * (law.k2 - law.k1) * x_max / (law.k2 + law.k_adh)
    return {"contacts": int(delta.size), "tension_fraction": float((force < 0).mean()),
            "tension_over_compression": float(abs(force[force < 0].sum()) / compression),
            "d_max_over_r": np.percentile(d_max / scene.radius.mean(), [10, 50, 90, 99]),
            "pull_off_over_compression": float(pull_off.sum() / compression)}


def main() -> None:
    for folder in map(Path, sys.argv[1:] or ["reports/quick/copper-ore-8mc-38.7kpa-saved"]):
        with open(folder / CHECKPOINT, "rb") as handle:
            state = pickle.load(handle)
        model = pickle.loads(state["saved_preshear"]) if state.get("saved_preshear") else state["model"]
        s = contact_state(model.scene)
        print(f"{folder}: {s['contacts']} contacts, {100 * s['tension_fraction']:.1f} % in tension, "
              f"tension / compression {s['tension_over_compression']:.3f}, δmax/R at 10/50/90/99 % "
              f"{' / '.join(f'{v:.4f}' for v in s['d_max_over_r'])}, pull-off held / compression "
              f"{s['pull_off_over_compression']:.2f}")


if __name__ == "__main__":
    main()
