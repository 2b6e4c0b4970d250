"""Ring shear cell: geometry, torque-to-τ, filling and the servo."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from shearlab.cell import CellModel, RingShearCell, build_cell
from shearlab.engine import Scene, cylinder, plane
from shearlab.engine.insertion import insert_spheres
from shearlab.errors import InputError
from shearlab.run import numpy_simd

from .conftest import TEST_CELL


def test_area_and_torque_radius():
    cell = RingShearCell.standard()
    assert cell.area_m2 == pytest.approx(math.pi * (0.1**2 - 0.05**2))
    # r_m = (2/3)(Ro^3 - Ri^3)/(Ro^2 - Ri^2) = 77.78 mm for the standard cell
    assert cell.shear_radius_m == pytest.approx(2 / 3 * (1e-3 - 1.25e-4) / (1e-2 - 2.5e-3))
    assert 1e3 * cell.shear_radius_m == pytest.approx(77.7778, abs=1e-4)
    # it is the torque arm of a uniform shear stress: ∫ τ r dA / (τ A)
    r = np.linspace(0.05, 0.1, 200001)
    arm = np.trapezoid(r * 2 * np.pi * r, r) / np.trapezoid(2 * np.pi * r, r)
    assert cell.shear_radius_m == pytest.approx(arm, rel=1e-9)


def test_particle_count_of_the_standard_cell(test_material):
    from shearlab.material import Material

    ore = Material.from_yaml("materials/copper-ore-8mc.yaml")
    n = RingShearCell.standard().particle_count(ore)
    assert 3900 < n < 4200  # DESIGN.md: about 4000 spheres
    assert RingShearCell.quick().particle_count(ore) < 1000


def test_torque_to_shear_stress_on_a_rigid_body_case(test_material):
    """Spheres pressed against a rotating lid (gravity up) slide with friction μ N each while
    they spin up (a few ms at 10 rad/s): the lid torque is Σ μ m g r_i, and τ = T/(A r_m)
    equals μ σ for an area-uniform layer."""
    cell = RingShearCell(inner_radius_m=0.03, outer_radius_m=0.06, fill_height_m=0.01, name="rigid")
    n = 400
    r = 1e-3
    lid_z = 0.02
    pos = insert_spheres(np.full(n, r), "annulus", (cell.inner_radius_m, cell.outer_radius_m,
                                                    lid_z - 2 * r, lid_z), seed=5)
    pos[:, 2] += 1e-7  # a touch of overlap with the lid
    rho = np.hypot(pos[:, 0], pos[:, 1])
    mu = 0.5
    # rolling friction and adhesion a millionth of the card's: no effect at the 1 % asserted,
    # and the scene runs the ring cell's kernel variant instead of compiling one of its own
    card = test_material.contact_law()
    law = card.with_(mu_s=mu, mu_r=1e-6 * card.mu_r, k_adh=1e-6 * card.k_adh)
    walls = [plane((0, 0, 0), (0, 0, 1), name="base"),
             cylinder((0, 0, 0), (0, 0, 1), 0.001, inside=False, name="inner"),
             cylinder((0, 0, 0), (0, 0, 1), 1.0, inside=True, name="outer"),
             plane((0, 0, lid_z), (0, 0, -1), law=law, omega=-10.0, axis=(0, 0, 1), name="lid")]
    scene = Scene(np.full(n, r), pos, density=2500.0, law=law, walls=walls, gravity=(0, 0, 9.81))
    mass = 4 / 3 * math.pi * r**3 * 2500.0
    model = CellModel(cell, test_material, scene, n, n * mass, 0.0, 0)
    scene.advance(int(0.001 / scene.dt))
    records = model.records(scene.advance(int(0.002 / scene.dt), sample_every=int(0.001 / scene.dt)), "rigid")
    assert np.abs(scene.angular_velocities).max() * r < 0.3  # still sliding: slower than the lid
    sigma = n * mass * 9.81 / cell.area_m2
    # the lid turns clockwise: the spheres' friction drags it counter-clockwise, τ > 0
    expected_tau = mu * mass * 9.81 * rho.sum() / (cell.area_m2 * cell.shear_radius_m)
    assert records.sigma_kpa.iloc[-1] == pytest.approx(sigma / 1e3, rel=1e-3)
    assert records.tau_kpa.iloc[-1] == pytest.approx(expected_tau / 1e3, rel=1e-2)
    assert expected_tau == pytest.approx(mu * sigma, rel=0.05)  # area-uniform: mean r ≈ r_m


def test_build_fills_the_annulus_without_overlap(test_material):
    model = build_cell(TEST_CELL, test_material, seed=2)
    scene = model.scene
    free = scene.kin_group < 0
    pos, rad = scene.pos[free], scene.radius[free]
    radial = np.hypot(pos[:, 0], pos[:, 1])
    assert np.all(radial - rad >= TEST_CELL.inner_radius_m - 1e-12)
    assert np.all(radial + rad <= TEST_CELL.outer_radius_m + 1e-12)
    assert free.sum() == TEST_CELL.particle_count(test_material)
    assert (~free).sum() > 0  # bars on base and lid
    assert scene.contact_count() == 0
    # base bars move with the base, lid bars with the lid
    assert set(np.unique(scene.kin_group[~free])) == {0, 3}


# NumPy's loops below AVX-512 (the level AVX2 hosts get): NPY_DISABLE_CPU_FEATURES, read at import
AVX2_LOOPS = "X86_V4 AVX512_ICL AVX512_SPR"


@pytest.mark.skipif("X86_V4" not in numpy_simd().split(),
                    reason="NumPy has no AVX-512 loops on this host: both processes would run the same loops")
def test_a_seed_fills_the_same_bed_whatever_loops_numpy_chose(test_material):
    """The same cell and seed, built and run 400 steps in two processes, one with NumPy's
    AVX-512 loops and one held to the AVX2 ones (what AVX2 hosts use): positions, velocities,
    masses equal to the bit (shearlab/portable.py; before it, r**3 and
    truncnorm.rvs gave other masses and radii, and the quick demo another locus)."""
    script = textwrap.dedent(f"""
        import hashlib
        from shearlab.cell import RingShearCell, build_cell
        from shearlab.material import Material
        cell = RingShearCell(inner_radius_m={TEST_CELL.inner_radius_m!r}, outer_radius_m={TEST_CELL.outer_radius_m!r},
                             fill_height_m={TEST_CELL.fill_height_m!r}, bar_count={TEST_CELL.bar_count!r}, name="test")
        scene = build_cell(cell, Material.from_yaml({str(test_material.card_path)!r}), seed=3, threads=1).scene
        scene.advance(400)
        for name in ("radius", "inv_mass", "pos", "vel", "omega"):
            print(name, hashlib.sha256(getattr(scene, name).tobytes()).hexdigest())
        """)
    outputs = []
    for disabled in ("", AVX2_LOOPS):
        env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": disabled}
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        outputs.append(done.stdout)
    assert outputs[0] == outputs[1]
    assert outputs[0].count("\n") == 5


@pytest.mark.parametrize(
    "changes, field",
    [({"inner_radius_m": 0.05, "outer_radius_m": 0.04}, "inner_radius_m"),
     ({"roughness": "sandpaper"}, "roughness"),
     ({"bar_count": 0}, "bar_count"),
     ({"fill_height_m": -1.0}, "fill_height_m")],
)
def test_bad_cell_names_the_field(changes, field):
    with pytest.raises(InputError, match=field):
        RingShearCell(**{**RingShearCell().__dict__, **changes})


def test_servo_holds_the_normal_stress(finished_run):
    """Once it has settled (the second half of every preshear and shear stage), the lid holds
    σ within 5 % on average. The first samples after an unload overshoot by up to ~10 % in
    this tiny cell; the evaluation uses the measured σ of each point, not the nominal one."""
    result, _ = finished_run
    for stage in result.stages:
        if stage.kind in ("preshear", "shear"):
            sigma = stage.records.sigma_kpa.iloc[len(stage.records) // 2:]
            nominal = 10.0 if stage.kind == "preshear" else result.test.shear_stresses_kpa[int(stage.label.split("-")[1]) - 1]
            assert sigma.mean() == pytest.approx(nominal, rel=0.05), stage.label


@pytest.mark.parametrize("changes, message", [
    ({"fill_height_m": 0.004}, "fill_height_mm = 4: allowed >= 10"),
    ({"inner_radius_m": 0.036, "outer_radius_m": 0.045}, "outer_radius_mm - inner_radius_mm = 9"),
])
def test_a_nearly_empty_or_narrow_cell_is_refused_before_anything_is_built(test_material, tmp_path, changes, message):
    """Extreme case: a cell with less than two particle diameters of bed (or of annulus)
    stops with the field, its value and the smallest allowed, and writes nothing."""
    from shearlab.run import run_test

    from .conftest import TEST_FIDELITY, small_test

    cell = RingShearCell(**{**TEST_CELL.__dict__, **changes})
    with pytest.raises(InputError, match=message):
        run_test(small_test(), test_material, cell=cell, fidelity=TEST_FIDELITY, out=tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_records_bulk_density_and_displacement_conventions(test_material):
    """``rho_b_kg_m3`` is the free particles' mass over the cell volume below the lid's face,
    ``A h`` with the bars' volume inside it (as a ring shear tester weighs its cell and reads
    the lid height; the bars are not subtracted), and the shear displacement is the base's
    angle times r_m. σ and τ keep the lid's sign convention (compression and drag > 0)."""
    cell = RingShearCell.quick()
    samples = pd.DataFrame({"step": [0, 10], "time_s": [0.0, 1e-5], "lid_fz_n": [100.0, 120.0],
                            "lid_torque_nm": [2.0, 3.0], "lid_z_m": [0.02, 0.019],
                            "base_angle_rad": [0.0, 0.05], "kinetic_energy_j": [0.0, 0.0],
                            "max_overlap_ratio": [0.0, 0.0], "contacts": [0, 0]})
    model = CellModel(cell, test_material, None, 100, 0.5, 0.006, 1)
    records = model.records(samples, "synthetic")
    np.testing.assert_allclose(records.rho_b_kg_m3, 0.5 / (cell.area_m2 * np.array([0.02, 0.019])), rtol=1e-12)
    np.testing.assert_allclose(records.lid_height_mm, [20.0, 19.0], rtol=1e-12)
    np.testing.assert_allclose(records.shear_displacement_mm, [0.0, 50.0 * cell.shear_radius_m], rtol=1e-12)
    np.testing.assert_allclose(records.sigma_kpa, np.array([100.0, 120.0]) / cell.area_m2 / 1e3, rtol=1e-12)
    np.testing.assert_allclose(records.tau_kpa, np.array([2.0, 3.0]) / (cell.area_m2 * cell.shear_radius_m) / 1e3,
                               rtol=1e-12)
    assert (records.stage == "synthetic").all()
