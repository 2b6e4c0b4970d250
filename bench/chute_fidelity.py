"""How wrong the quick chute fidelity is: two finished chute runs of one card, compared.

    .venv/bin/python bench/chute_fidelity.py reports/chute/copper-ore-8mc-quick \\
        reports/chute/copper-ore-8mc-standard [--names quick,standard] [--out reports/chute/copper-ore-8mc-standard]

Runs made with ``shearlab chute CARD --fidelity quick`` and ``--fidelity standard`` (the
reference, last). Prints every output at the runs' common end time and the quick run's error
against the reference (``shearlab.chute_fidelity``), and writes ``error_estimates.json`` to
``--out`` (beside the reference run), which every later ``shearlab chute`` report of this card and scene quotes. The last
line is the wall-time ratio reference / quick.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shearlab.chute_fidelity import compare_chute_runs  # noqa: E402
from shearlab.errors import InputError  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="chute run folders, the reference last")
    parser.add_argument("--names", default="quick,standard", help="their fidelities, in the same order")
    parser.add_argument("--out", type=Path, default=None, help="where error_estimates.json goes")
    args = parser.parse_args()
    names = [n.strip() for n in args.names.split(",")]
    if len(names) != len(args.runs):
        raise SystemExit(f"--names: {len(names)} names for {len(args.runs)} runs")
    try:
        est = compare_chute_runs(dict(zip(names, args.runs)), out=args.out)
    except InputError as error:
        raise SystemExit(f"error: {error}") from None
    ref = est["reference"]
    print(f"{est['material']} | {est['scene']} | compared at t = {est['t_s']:.3f} s | reference {ref} | one run each")
    print(f"{'output':32s}" + "".join(f"{n:>14s}" for n in names) + "   error of " + ", ".join(n for n in names if n != ref))
    for key in est["rungs"][ref]["values"]:
        cells = "".join(f"{est['rungs'][n]['values'][key]:14.4g}" for n in names)
        errs = []
        for n in names:
            if n == ref:
                continue
            e = est["rungs"][n]["errors"][key]
            rel = f" ({100 * e['relative']:+.0f} %)" if e.get("relative") is not None else ""
            errs.append(f"{e['absolute']:+.4g}{rel}" if e["absolute"] is not None else "–")
        print(f"{key:32s}{cells}   " + ", ".join(errs))
    for n in names:
        r = est["rungs"][n]
        print(f"{n}: stiffness x {r['stiffness_scale']}, {r['duration_s']} s simulated, wall time {r['wall_time_s']:.0f} s, "
              f"{r['particle_steps']:.3g} particle-steps")
    quick = est["rungs"][names[0]]
    print(f"wall time {ref} / {names[0]}: {est['rungs'][ref]['wall_time_s'] / quick['wall_time_s']:.2f}")


if __name__ == "__main__":
    main()
