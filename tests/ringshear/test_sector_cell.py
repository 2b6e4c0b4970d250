"""A sector of the ring shear cell (``sector_fraction``): geometry, bars, stresses, messages.

The stresses are checked against the whole ring the sector stands for: the sector's
particles and bars copied round the ring in a scene without a sector, sheared by the same
rotating base, give the same σ and τ.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from shearlab.cell import BASE, RingShearCell, build_cell
from shearlab.engine import Scene
from shearlab.errors import InputError
from shearlab.fidelity import PROTOCOL_DIR, Fidelity

from .conftest import TEST_CELL

FIFTH = replace(TEST_CELL, sector_fraction=0.2, name="test-fifth")  # 10 bars: 2 in the sector


def turn(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    out = v.copy()
    out[:, 0] = c * v[:, 0] - s * v[:, 1]
    out[:, 1] = s * v[:, 0] + c * v[:, 1]
    return out


def test_sector_geometry_and_filling(test_material):
    whole = TEST_CELL
    assert FIFTH.area_m2 == pytest.approx(whole.area_m2 / 5, rel=1e-12)
    assert FIFTH.shear_radius_m == whole.shear_radius_m
    assert FIFTH.particle_count(test_material) == round(whole.particle_count(test_material) / 5)
    model = build_cell(FIFTH, test_material, seed=3)
    scene = model.scene
    assert scene.physics["sector"]
    assert scene.sector_angle == pytest.approx(2 * math.pi / 5)
    free = scene.kin_group < 0
    pos, rad = scene.pos[free], scene.radius[free]
    assert free.sum() == FIFTH.particle_count(test_material)
    # every centre at least its radius inside both seams: no overlap with an image
    assert np.all(pos[:, 1] >= rad - 1e-12)
    assert np.all(pos[:, 0] * math.sin(scene.sector_angle) - pos[:, 1] * math.cos(scene.sector_angle) >= rad - 1e-12)
    assert scene.contact_count() == 0
    # two bars on the base, half a bar pitch (18°) off the seams: at 18° and 54°
    bars = scene.pos[scene.kin_group == BASE]
    angles = np.unique(np.round(np.degrees(np.arctan2(bars[:, 1], bars[:, 0])), 6))
    np.testing.assert_allclose(angles, [18.0, 54.0])


@pytest.mark.parametrize("fraction, message", [
    (0.3, r"sector_fraction = 0.3: allowed 1 \(the whole ring\) or 1/k"),
    (1 / 3, r"bar_count = 10: allowed a fraction that holds a whole number of bars .* 1/2, 1/5, 1/10"),
    (0.0, "sector_fraction = 0.0: allowed"),
])
def test_bad_sector_fraction_names_the_field(fraction, message):
    with pytest.raises(InputError, match=message):
        replace(TEST_CELL, sector_fraction=fraction)


def test_sector_fraction_from_a_file():
    cell = RingShearCell.from_dict({"preset": "standard", "sector_fraction": "1/10"}, source="fine.yaml")
    assert cell.sector_fraction == pytest.approx(0.1) and cell.bar_count == 20
    assert cell.describe()["sector_fraction"] == pytest.approx(0.1)
    with pytest.raises(InputError, match=r"fine.yaml: cell.sector_fraction = 'a tenth': allowed a number or a ratio"):
        RingShearCell.from_dict({"sector_fraction": "a tenth"}, source="fine.yaml")


def test_sector_stresses_are_those_of_the_whole_ring(test_material):
    """Bed falling onto the rotating base with its bars (which cross the seams): the base's
    force and torque over the sector's area equal the whole ring's over its area."""
    model = build_cell(FIFTH, test_material, seed=3, threads=1)
    sector = model.scene
    copies = 5
    # the whole ring: the sector's particles and bars (in its caller's order) turned round
    pos, vel = sector.positions, sector.velocities
    kin = sector._to_caller(sector.kin_group)
    radius = sector._to_caller(sector.radius)
    ring = Scene(np.tile(radius, copies), np.vstack([turn(pos, m * sector.sector_angle) for m in range(copies)]),
                 vel=np.vstack([turn(vel, m * sector.sector_angle) for m in range(copies)]),
                 kinematic=np.tile(kin, copies), density=test_material.density, law=sector.law,
                 walls=sector.walls, dt=sector.dt, skin=sector.skin, threads=1)
    for row, law in enumerate(sector.laws):
        ring.params[row] = law.row()
    omega = 12.0  # 20° in 30 ms: the bars (18° off the seams) cross one
    for scene in (sector, ring):
        scene.gravity[:] = (0.0, 0.0, -40.0)
        for name in ("base", "inner", "outer"):
            scene.set_wall_motion(name, omega=omega)
    steps = int(0.03 / sector.dt)
    s = sector.advance(steps, sample_every=steps // 3)
    r = ring.advance(steps, sample_every=steps // 3)
    whole = replace(FIFTH, sector_fraction=1.0)
    sigma_s, tau_s = FIFTH.stresses(s.base_fz_n, s.base_torque_nm)
    sigma_r, tau_r = whole.stresses(r.base_fz_n, r.base_torque_nm)
    assert abs(tau_r[-1]) > 1.0 and abs(sigma_r[-1]) > 10.0  # Pa: the bed is on the base, dragged
    np.testing.assert_allclose(sigma_s, sigma_r, rtol=1e-9)
    np.testing.assert_allclose(tau_s, tau_r, rtol=1e-6)
    # base bars have crossed a seam and were wrapped
    turned = np.degrees(sector.wall_angle[BASE])
    assert turned > 36.0 / 2


def test_a_whole_ring_is_described_as_before_sectors():
    """run.json and checkpoint identities of whole-cell runs made before sectors still match."""
    assert "sector_fraction" not in RingShearCell.standard().describe()
    assert FIFTH.describe()["sector_fraction"] == pytest.approx(0.2)


@pytest.mark.parametrize("path", sorted(PROTOCOL_DIR.glob("fidelity-*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_fidelity_loads_with_a_cell_that_tiles(path, test_material):
    level = Fidelity.load(path.stem.removeprefix("fidelity-"))
    assert level.name == path.stem.removeprefix("fidelity-") and level.source == str(path)
    cell = level.cell
    k = round(1 / cell.sector_fraction)
    assert cell.sector_fraction == pytest.approx(1 / k) and cell.bar_count % k == 0
    whole = replace(cell, sector_fraction=1.0)
    assert cell.area_m2 == pytest.approx(whole.area_m2 / k, rel=1e-12)
    assert abs(cell.particle_count(test_material) - whole.particle_count(test_material) / k) <= 0.5
