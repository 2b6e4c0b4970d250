"""The energy ledger on the ring shear cell: walls (servo lid, rotating base with bars,
cylinders), gravity, kinetic and elastic energy and dissipation balance on every stage."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shearlab.cell import build_cell
from shearlab.engine.ledger import energy_balance
from shearlab.protocol import Consolidate, Fill, Preshear, ShearToFailure, Unload

from .conftest import SHORT_STAGES, TEST_CELL, TEST_FIDELITY


@pytest.fixture(scope="module")
def ledger_stages(test_material):
    """The tiny ring shear cell, built with the ledger, through fill, consolidation, preshear
    and one shear point."""
    model = build_cell(TEST_CELL, test_material, seed=3, max_stress_pa=15e3,
                       max_speed_m_s=TEST_FIDELITY.servo_speed_mm_s / 1e3, ledger=True)
    stages = (Fill(**SHORT_STAGES["fill"]), Consolidate(sigma_kpa=10.0, **SHORT_STAGES["consolidate"]),
              Preshear(sigma_kpa=10.0, **SHORT_STAGES["preshear"]), Unload(sigma_kpa=5.0, **SHORT_STAGES["unload"]),
              ShearToFailure(sigma_kpa=5.0, **SHORT_STAGES["shear"]))
    results = [stage.run(model, TEST_FIDELITY) for stage in stages]
    return {r.kind: r.records for r in results}


@pytest.mark.parametrize("stage", ["fill", "consolidate", "preshear", "shear"])
def test_ring_shear_stages_close_their_books(ledger_stages, stage):
    """Work of the walls (servo lid, rotating base with bars, cylinders) and gravity = kinetic
    + elastic change + dissipation, to 0.5 % of the energy turned over on every stage."""
    books = energy_balance(ledger_stages[stage])
    assert abs(books["error_fraction"]) < 5e-3, books
    assert books["dissipated"] > 0
    if stage in ("preshear", "shear"):
        assert books["wall_work"] > 0.9 * books["work_in"]  # the rotating ring does the work
        assert books["friction"] > books["damping"]  # shear dissipates by sliding


def test_records_carry_the_ledger(ledger_stages):
    records = pd.concat(ledger_stages.values(), ignore_index=True)
    for column in ("wall_work_j", "gravity_work_j", "elastic_energy_j", "damping_j", "friction_j", "plastic_j"):
        assert column in records and np.all(np.isfinite(records[column]))
    assert records.wall_work_j.is_monotonic_increasing or records.wall_work_j.iloc[-1] > 0
