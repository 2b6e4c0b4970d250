"""Race-free parallel force loop: 1 and 2 threads agree to round-off; runs repeat exactly.

A scene on one thread runs the serial twin of the kernel (``jit.serial_twin``), one on two
the parallel kernel: comparing them is comparing the two compiled versions as well."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from shearlab.engine import ContactLaw, Scene, plane


def two_threads(test):
    """The tests that run scenes on two threads (`make test` runs them after the rest, alone)."""
    needs = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
    return pytest.mark.two_threads(needs(test))


def dense_bed(threads):
    rng = np.random.default_rng(4)
    r = 1e-3 * (1 + 0.06 * rng.random(2000))
    # a jittered lattice compressed so that most particles touch their neighbours
    grid = np.stack(np.meshgrid(*[np.arange(n) for n in (20, 20, 5)], indexing="ij"), -1).reshape(-1, 3)
    pos = grid * 2.1e-3 + rng.normal(0, 1e-5, grid.shape) + [1e-3, 1e-3, 1.2e-3]
    vel = rng.normal(0, 0.05, pos.shape)
    law = ContactLaw("mepa", k1=4.75e8, k2=2.37e9, k_adh=3e8, n=1.5, mu_s=0.35, mu_r=0.3,
                     restitution=0.5)
    return Scene(r, pos, vel=vel, density=2500.0, law=law, periodic=(0.042, 0.042, 0),
                 walls=[plane((0, 0, 0), (0, 0, 1), name="floor")], threads=threads, dt=2e-8)


@two_threads
def test_one_and_two_threads_give_the_same_forces(monkeypatch):
    import shearlab.engine.scene as scene_module
    from shearlab.engine.step import advance_kernel, advance_kernel_one_thread

    calls = []

    def spy(name, kernel):
        def counted(*args):
            calls.append(name)
            return kernel(*args)
        return counted

    monkeypatch.setattr(scene_module, "advance_kernel", spy("parallel", advance_kernel))
    monkeypatch.setattr(scene_module, "advance_kernel_one_thread", spy("serial", advance_kernel_one_thread))
    assert not advance_kernel_one_thread.targetoptions["parallel"] and advance_kernel.targetoptions["parallel"]
    # its own name: Numba's cache keys on the name and bytecode, not on the parallel flag
    assert advance_kernel_one_thread.py_func.__qualname__ != advance_kernel.py_func.__qualname__
    one, two = dense_bed(1), dense_bed(2)
    assert one.threads == 1 and two.threads == 2
    one.advance(3000)
    assert set(calls) == {"serial"}
    calls.clear()
    two.advance(3000)
    assert set(calls) == {"parallel"}
    assert one.contact_count() > 300
    f1, f2 = one.forces, two.forces
    scale = np.abs(f1).max()
    # a few thousand steps of a chaotic system: round-off grows, but stays tiny
    np.testing.assert_allclose(f2, f1, rtol=0, atol=1e-9 * scale)


@two_threads
def test_single_force_evaluation_matches_to_1e12():
    one, two = dense_bed(1), dense_bed(2)
    one.advance(1)
    two.advance(1)
    scale = np.abs(one.forces).max()
    assert one.contact_count() > 300
    np.testing.assert_allclose(two.forces, one.forces, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(two.torques, one.torques, rtol=0, atol=1e-12 * np.abs(one.torques).max())


@two_threads
def test_same_seed_same_run():
    a, b = dense_bed(2), dense_bed(2)
    a.advance(2000)
    b.advance(2000)
    np.testing.assert_array_equal(a.positions, b.positions)


@two_threads
def test_the_result_does_not_depend_on_which_thread_took_which_chunk():
    """Each worker owns a run of chunks and takes what the others leave (``take_chunk``): one
    worker taking all of a two-thread scene's chunks, and three workers on the two threads
    (a thread runs two of them one after the other, so the first takes the second's chunks:
    the path where a slowed-down worker's chunks go to another), must give the two workers'
    run to the last bit."""
    shared, alone, three = dense_bed(2), dense_bed(2), dense_bed(2)
    alone.workers = 1  # the same chunks and force-buffer windows, one thread takes them all
    three.workers = 3
    assert shared.chunk_bounds.size - 1 > 3
    for scene in (shared, alone, three):
        scene.advance(1500)
    assert shared.contact_count() > 300
    for other in (alone, three):
        np.testing.assert_array_equal(other.positions, shared.positions)
        np.testing.assert_array_equal(other.forces, shared.forces)


def test_take_chunk_hands_out_every_chunk_once_own_run_first():
    """``take_chunk`` on one thread, as the workers would call it in any order: each worker
    gets its own run in order first, the chunks left are taken from the other runs, every
    chunk exactly once, then -1."""
    from shearlab.engine.step import chunk_counter_size, take_chunk

    n_chunks, workers = 8, 3
    counter = np.zeros(chunk_counter_size(n_chunks), dtype=np.int64)
    runs = {0: [0, 1], 1: [2, 3, 4], 2: [5, 6, 7]}  # w * 8 // 3 ...
    # worker 0 takes its run, then worker 2 takes one of its own; worker 0 goes on and
    # takes the rest of worker 1's run and then of worker 2's
    taken = [take_chunk(counter, 0, 0, workers, n_chunks) for _ in range(2)]
    assert taken == runs[0]
    assert take_chunk(counter, 0, 2, workers, n_chunks) == 5
    taken += [take_chunk(counter, 0, 0, workers, n_chunks) for _ in range(5)]
    assert taken == [0, 1, 2, 3, 4, 6, 7]
    assert [take_chunk(counter, 0, w, workers, n_chunks) for w in (0, 1, 2)] == [-1, -1, -1]
    # the per-particle counters (another base) are apart from the pair counters
    assert take_chunk(counter, 8 * n_chunks, 1, workers, n_chunks) == 2


@two_threads
def test_a_sheared_ring_shear_cell_runs_the_same_on_two_threads():
    """The cell's own physics at two threads: cylinders, bars moving with the lid (kinematic
    particles), the lid's force servo, MEPA with adhesion and rolling. A settled bed is
    sheared from one state at 1 and at 2 threads; forces and the lid's torque agree."""
    import pickle

    from shearlab.cell import RingShearCell, build_cell
    from shearlab.material import Material

    card = {"name": "thread-grains",
            "particles": {"density_kg_m3": 2500.0, "youngs_modulus_gpa": 1.0, "poisson_ratio": 0.3,
                          "size_distribution": {"kind": "truncated_gaussian", "radius_mean_mm": 2.5,
                                                "radius_spread_fraction": 0.1}},
            "contact": {"law": "mepa", "n": 1.5, "k1_n_per_m_pow_n": 2e7, "k2_n_per_m_pow_n": 1e8,
                        "k_adh_n_per_m_pow_n": 1e7, "restitution": 0.5, "static_friction": 0.4,
                        "rolling_friction": 0.1, "rolling_damping": 0.3},
            "walls": {"wall_friction": 0.0, "base_friction": 0.7}}
    cell = RingShearCell(inner_radius_m=0.02, outer_radius_m=0.045, fill_height_m=0.012, bar_count=10,
                         name="threads")
    model = build_cell(cell, Material.from_dict(card, source="thread-grains"), seed=2, threads=1,
                       max_stress_pa=1e4)
    model.scene.gravity[:] = (0.0, 0.0, -40.0)  # settles in 60 ms instead of 0.2 s
    model.scene.advance(60000)
    model.scene.gravity[:] = (0.0, 0.0, -9.81)
    model.scene.advance(10000)
    model.lower_lid_onto_bed()
    model.set_normal_stress(5e3, max_speed_m_s=0.3)
    model.scene.advance(10000)  # the lid and its bars come down onto the bed
    model.set_shear_velocity(0.1)
    two = pickle.loads(pickle.dumps(model))
    two.scene.threads = 2
    samples = {}
    for name, m in (("one", model), ("two", two)):
        samples[name] = m.scene.advance(1000, sample_every=250)
    assert two.scene.chunk_bounds.size - 1 > 2 and model.scene.chunk_bounds.size - 1 == 1
    assert model.scene.contact_count() > 200
    scale = np.abs(model.scene.forces).max()
    np.testing.assert_allclose(two.scene.forces, model.scene.forces, rtol=0, atol=1e-9 * scale)
    torque = samples["one"]["lid_torque_nm"].to_numpy()
    assert np.abs(torque).min() > 0.0  # the bars are in the bed
    np.testing.assert_allclose(samples["two"]["lid_torque_nm"].to_numpy(), torque, rtol=0,
                               atol=1e-9 * np.abs(torque).max())
    np.testing.assert_allclose(samples["two"]["lid_z_m"].to_numpy(), samples["one"]["lid_z_m"].to_numpy(),
                               rtol=0, atol=1e-12)


def _annulus(sector: float | None):
    """test_sector's quarter of a ring of particles between the cell's cylinders, as a
    periodic sector or (``None``) as particles in the full ring."""
    from test_sector import LAW, cell_walls, sector_particles  # tests/engine is on sys.path

    radius, pos, vel, omega = sector_particles(math.pi / 2)
    return Scene(radius, pos, vel=vel, omega=omega, density=2500.0, law=LAW, dt=2e-6, skin=2e-4,
                 walls=cell_walls(8.0), sector=sector, threads=1)


@pytest.mark.parametrize("make, steps", [(lambda: dense_bed(1), 1000), (lambda: _annulus(None), 3000),
                                         (lambda: _annulus(math.pi / 2), 3000)],
                         ids=["periodic bed", "ring cell", "sector"])
def test_the_parallel_kernel_on_one_thread_steps_as_its_serial_twin(make, steps, monkeypatch):
    """The parallel kernel run on one thread against the serial twin a one-thread scene runs:
    the same source compiled twice, so the same steps up to round-off. These are the scenes
    of the two-thread tests (a periodic MEPA bed, the annulus between cylinders, a sector):
    their parallel variants compile here, inside the suite's two-worker part, and the
    two-thread tests after it load them from Numba's cache instead of compiling them alone."""
    import shearlab.engine.scene as scene_module
    from shearlab.engine.step import advance_kernel

    twin, parallel = make(), make()
    twin.advance(steps)
    monkeypatch.setattr(scene_module, "advance_kernel_one_thread", advance_kernel)
    parallel.advance(steps)
    assert parallel.threads == 1 and twin.contact_count() >= 10
    scale = np.abs(twin.forces).max()
    np.testing.assert_allclose(parallel.forces, twin.forces, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(parallel.positions, twin.positions, rtol=0, atol=1e-12)


@two_threads
def test_a_scene_saved_with_the_shared_counter_runs_on():
    """A checkpoint from before the owned chunk runs holds the old, shorter counter array
    (16 + 8 chunks entries); unpickling gives it the new one (``Scene.__setstate__``) and it
    steps as a fresh scene does, to the bit."""
    import pickle

    fresh, old = dense_bed(2), dense_bed(2)
    chunks = old.chunk_bounds.size - 1
    old.chunk_counter = np.zeros(16 + 8 * chunks, dtype=np.int64)
    saved = pickle.loads(pickle.dumps(old))
    for scene in (fresh, saved):
        scene.advance(500)
    assert saved.chunk_counter.size == fresh.chunk_counter.size
    np.testing.assert_array_equal(saved.positions, fresh.positions)
