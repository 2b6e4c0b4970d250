"""The energy ledger's balance: work in = kinetic + elastic change + dissipation.

A scene built with ``ledger=True`` records, at every sample, the running work of the walls
and of gravity on the free particles, the elastic energy stored in the contacts and the
running dissipation (dashpots, friction caps, plastic flow) and the energy the tangential
and rolling springs gain when their stiffness grows with the overlap; see
``laws.contact_energy`` for each term. :func:`energy_balance` closes the books between two
samples. The closure error is not zero: the dashpot and cap terms use the half-step
velocities the forces used, so the books close to first order in the step; the error's size
and its convergence are what ``tests/engine/test_ledger.py`` measures.
"""

from __future__ import annotations

import pandas as pd

from shearlab.errors import InputError

DISSIPATION_COLUMNS = ("damping_j", "friction_j", "plastic_j")


def energy_balance(samples: pd.DataFrame, first: int = 0, last: int = -1) -> dict:
    """The ledger between samples ``first`` and ``last`` (row positions) of a ledger scene.

    Returns the terms (J): ``work_in`` (walls + gravity + the springs' ``stiffening``),
    ``kinetic_change``,
    ``elastic_change``, ``dissipated`` (and its parts ``damping``, ``friction``,
    ``plastic``), ``error = work_in - kinetic_change - elastic_change - dissipated`` and
    ``error_fraction``, the error over the energy turned over (the larger of ``|work_in|``
    and ``dissipated + |kinetic_change| + |elastic_change|``).
    """
    missing = [c for c in ("wall_work_j", "gravity_work_j", "stiffening_j", "elastic_energy_j",
                           *DISSIPATION_COLUMNS)
               if c not in samples]
    if missing:
        raise InputError(f"energy_balance: samples without {missing[0]}: allowed the samples "
                         f"of a scene built with ledger=True")
    a, b = samples.iloc[first], samples.iloc[last]
    delta = {c: float(b[c] - a[c]) for c in samples.columns if c.endswith("_j")}
    work_in = delta["wall_work_j"] + delta["gravity_work_j"] + delta["stiffening_j"]
    dissipated = sum(delta[c] for c in DISSIPATION_COLUMNS)
    kinetic = delta["kinetic_energy_j"]
    elastic = delta["elastic_energy_j"]
    error = work_in - kinetic - elastic - dissipated
    turnover = max(abs(work_in), dissipated + abs(kinetic) + abs(elastic), 1e-300)
    return {"work_in": work_in, "wall_work": delta["wall_work_j"], "gravity_work": delta["gravity_work_j"],
            "stiffening": delta["stiffening_j"],
            "kinetic_change": kinetic, "elastic_change": elastic, "dissipated": dissipated,
            "damping": delta["damping_j"], "friction": delta["friction_j"], "plastic": delta["plastic_j"],
            "error": error, "error_fraction": error / turnover}
