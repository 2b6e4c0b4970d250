"""``shearlab chute`` on a tiny scene: mass balance, belts, outputs, resume, bad scene files."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from shearlab.chute import ChuteScene, run_chute
from shearlab.cli import app
from shearlab.errors import InputError
from shearlab.material import Material

CARD = "materials/copper-ore-8mc.yaml"
TINY = """\
name: tiny chute
scene: chute
duration_s: 0.06
sample_interval_s: 0.01
snapshot_interval_s: 0.03
checkpoint_interval_s: 0.02
walls: {plate_friction: 0.5}
inflow: {box_mm: [-100, -40, -30, 30, 205, 240], mass_rate_kg_s: 0.5, velocity_m_s: [1.0, 0, 0]}
plates:
  - {name: feed-belt, corner_mm: [-120, -50, 200], edge_u_mm: [140, 0, 0], edge_v_mm: [0, 100, 0], belt_speed_m_s: 1.0}
  - {name: hood, corner_mm: [100, -60, 0], edge_u_mm: [0, 120, 0], edge_v_mm: [0, 0, 300]}
  - {name: receiving-belt, corner_mm: [-50, -80, 0], edge_u_mm: [400, 0, 0], edge_v_mm: [0, 160, 0], belt_speed_m_s: 1.5}
deletion_boxes_mm:
  - [300, 500, -200, 200, -50, 300]
fidelities:
  quick: {stiffness_scale: 0.001, dt_safety: 0.5}
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("chute")
    (folder / "tiny.yaml").write_text(TINY)
    spec = ChuteScene.from_yaml(folder / "tiny.yaml")
    material = Material.from_yaml(CARD)
    result = run_chute(material, spec, "quick", out=folder / "run", threads=1)
    return folder, spec, material, result


def test_the_chute_run_balances_its_mass_and_writes_its_outputs(tiny):
    folder, spec, _, result = tiny
    rec = result.records
    assert len(rec) == 6 and rec.time_s.iloc[-1] == pytest.approx(0.06, abs=0.01)
    # mass in = in the scene + out, to round-off; the inflow delivers its rate within a particle
    assert np.allclose(rec.inserted_kg, rec.in_scene_kg + rec.removed_kg, rtol=1e-12)
    particle = 4 / 3 * np.pi * 3.49e-3**3 * Material.from_yaml(CARD).density
    # what the set rate owes is inserted or still owed (the box was not clear), a few particles
    assert (rec.inserted_kg + rec.owed_kg).iloc[-1] == pytest.approx(0.5 * rec.time_s.iloc[-1], rel=1e-9)
    assert rec.owed_kg.max() < 6 * particle
    assert {"holdup_feed-belt_kg", "holdup_hood_kg", "buildup_hood_kg", "holdup_receiving-belt_kg"} <= set(rec)
    assert "buildup_feed-belt_kg" not in rec  # belts carry, they do not build up
    assert rec["holdup_feed-belt_kg"].iloc[-1] > 0  # the ore landed on the feed belt
    # the scene's wall friction, not the card's frictionless ring-shear cylinders
    assert result.facts["wall_laws"]["hood"]["mu_s"] == 0.5 and result.facts["wall_laws"]["feed-belt"]["mu_s"] == 0.7
    physics = result.facts["physics"]
    assert physics["triangles"] and physics["conveyors"] and not physics["cylinders"] and not physics["periodic"]
    out = folder / "run"
    for name in ("report.pdf", "flow.csv", "clusters.csv", "run.json", "flow.png", "snapshots/walls.vtk",
                 "snapshots/particles_00003.vtk", "snapshots/particles_00006.vtk"):
        assert (out / name).exists(), name
    assert pd.read_csv(out / "flow.csv").shape == rec.shape
    clusters = pd.read_csv(out / "clusters.csv")
    assert set(clusters.time_s.round(3)) == {0.03, 0.06}
    last = clusters[clusters.time_s == clusters.time_s.max()]
    assert last.particles.sum() == rec.particles.iloc[-1]  # every particle in exactly one cluster


def test_the_feed_belt_carries_the_ore_at_its_speed(tiny):
    _, _, _, result = tiny
    final = result.final
    on_belt = final[(final.z_m > 0.2) & (final.z_m < 0.21) & (final.x_m < 0.0)]
    assert len(on_belt) > 5
    # inserted at the belt speed, landing on the belt moving at it: carried at 1 m/s
    assert np.median(on_belt.speed_m_s) == pytest.approx(1.0, rel=0.05)


def test_a_killed_chute_run_resumes_to_the_same_records(tiny):
    folder, spec, material, result = tiny

    class Killed(Exception):
        pass

    def kill_after_three(fraction, row):
        if fraction >= 0.5 - 1e-9:
            raise Killed

    out = folder / "killed"
    with pytest.raises(Killed):
        run_chute(material, spec, "quick", out=out, threads=1, progress=kill_after_three)
    resumed = run_chute(material, spec, "quick", out=out, threads=1, resume=True)
    pd.testing.assert_frame_equal(resumed.records, result.records, rtol=1e-12)


@pytest.mark.parametrize("change, message", [
    ("scene: chute\n", "scene = None: allowed 'chute'"),
    ("duration_s: 0.06\n", "duration_s = (missing)"),
    ("[300, 500, -200, 200, -50, 300]", "deletion_boxes_mm[0] = [300, 500, -200, 200, -50]"),
    ("edge_v_mm: [0, 0, 300]", "plates[1].edge_v_mm = [0, 0, 300, 1]: allowed a list of 3 finite numbers"),
    ("belt_speed_m_s: 1.5}", "plates[2].belt_speed_m_s = 'fast': allowed a number in [-50, 50]"),
    ("walls: {plate_friction: 0.5}", "walls.plate_friction = -0.5: allowed a number in [0, 5]"),
])
def test_bad_scene_files_get_one_line_and_exit_2(tmp_path, change, message):
    bad = {
        "scene: chute\n": TINY.replace("scene: chute\n", ""),
        "duration_s: 0.06\n": TINY.replace("duration_s: 0.06\n", ""),
        "[300, 500, -200, 200, -50, 300]": TINY.replace("[300, 500, -200, 200, -50, 300]", "[300, 500, -200, 200, -50]"),
        "edge_v_mm: [0, 0, 300]": TINY.replace("edge_v_mm: [0, 0, 300]", "edge_v_mm: [0, 0, 300, 1]"),
        "belt_speed_m_s: 1.5}": TINY.replace("belt_speed_m_s: 1.5}", "belt_speed_m_s: fast}"),
        "walls: {plate_friction: 0.5}": TINY.replace("plate_friction: 0.5", "plate_friction: -0.5"),
    }[change]
    path = tmp_path / "bad.yaml"
    path.write_text(bad)
    result = CliRunner().invoke(app, ["chute", CARD, "--scene", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(path) in lines[0]
    assert message in lines[0]
    assert not (tmp_path / "o").exists()  # nothing half-written


def test_an_unknown_fidelity_is_refused(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    result = CliRunner().invoke(app, ["chute", CARD, "--scene", str(path), "--fidelity", "fine"])
    assert result.exit_code == 2 and "fidelity = 'fine': allowed one of the scene file's fidelities: quick" in result.output


def test_a_variant_scene_names_only_what_it_changes(tmp_path):
    """``based_on``: the base file's fields with the variant's laid over them (mappings merge,
    the rest is replaced); the variant's adhesion reaches the plates' laws."""
    from shearlab.chute import build_scene

    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "sticky.yaml").write_text("based_on: tiny.yaml\nname: sticky tiny\n"
                                          "walls: {adhesion_fraction: 0.5}\nduration_s: 0.02\n")
    base = ChuteScene.from_yaml(tmp_path / "tiny.yaml")
    sticky = ChuteScene.from_yaml(tmp_path / "sticky.yaml")
    assert sticky.name == "sticky tiny" and sticky.duration_s == 0.02
    assert sticky.plates == base.plates and sticky.inflow_box_m == base.inflow_box_m
    assert sticky.plate_friction == 0.5 and sticky.adhesion_fraction == 0.5  # merged walls
    assert "based on" in sticky.source and "tiny.yaml" in sticky.source
    material = Material.from_yaml(CARD)
    fidelity = sticky.fidelity("quick")
    scene, _, _ = build_scene(sticky, material, fidelity)
    k_adh = material.with_stiffness_scale(fidelity.stiffness_scale).k_adh
    laws = {w.name: w.law for w in scene.walls}
    assert laws["hood.0"].k_adh == pytest.approx(0.5 * k_adh) and laws["feed-belt.1"].k_adh == pytest.approx(0.5 * k_adh)
    dry, _, _ = build_scene(base, material, fidelity)
    assert all(w.law.k_adh == 0.0 for w in dry.walls)  # the card's: no ore-to-steel adhesion


@pytest.mark.parametrize("based_on, message", [
    ("missing.yaml", "based_on = 'missing.yaml': allowed an existing scene file"),
    ("loop.yaml", "based_on = 'loop.yaml': allowed a scene file that is not based on this one"),
    ("[1, 2]", "based_on = [1, 2]: allowed the path of another scene file"),
])
def test_a_bad_base_scene_gets_one_line(tmp_path, based_on, message):
    (tmp_path / "loop.yaml").write_text("based_on: loop.yaml\n")
    path = tmp_path / "variant.yaml"
    path.write_text(f"based_on: {based_on}\n")
    result = CliRunner().invoke(app, ["chute", CARD, "--scene", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and message in result.output, result.output
    assert not (tmp_path / "o").exists()


class _Still:
    """A scene as plate_loads reads it: positions, radii, masses, velocities, contacts."""

    def __init__(self, pos, speed, pairs, adhesive):
        self.positions = np.asarray(pos, dtype=float)
        self.n = len(self.positions)
        self.radii = np.full(self.n, 3e-3)
        self.masses = np.arange(1.0, self.n + 1.0)  # particle k weighs k + 1 kg: sums say who
        self.velocities = np.zeros((self.n, 3))
        self.velocities[:, 0] = speed
        i, j = np.array(pairs).T
        self._pairs = pd.DataFrame({"i": i, "j": j, "overlap_m": 1e-6, "adhesive": adhesive})

    def contact_pairs(self):
        return self._pairs


def test_build_up_is_the_ore_at_rest_on_a_plate_with_what_is_bonded_to_it(tmp_path):
    """On the hood (the plane x = 100 mm): 0 touches it at rest, 1 and 2 hang on 0 by
    adhesive contacts at rest, 3 is bonded to 2 but moving and 4 hangs on 3 at rest (not
    held through a moving particle), 5 touches the hood moving, 6 rests alone elsewhere, 7
    rests against 0 without adhesion. Build-up 0 + 1 + 2; dry, only 0."""
    from shearlab.chute import plate_loads

    (tmp_path / "tiny.yaml").write_text(TINY)
    spec = ChuteScene.from_yaml(tmp_path / "tiny.yaml")
    x = 0.1 - 3e-3
    pos = [[x, 0, 0.15], [x - 6e-3, 0, 0.15], [x - 12e-3, 0, 0.15], [x - 18e-3, 0, 0.15],
           [x - 24e-3, 0, 0.15], [x, 0.03, 0.25], [-0.05, 0, 0.1], [x - 6e-3, 0, 0.156]]
    speed = [0, 0.01, 0.02, 1.0, 0.0, 1.0, 0.0, 0.0]
    pairs = [(0, 1), (1, 2), (2, 3), (3, 4), (0, 7)]
    moist = plate_loads(_Still(pos, speed, pairs, [True, True, True, True, False]), spec)
    assert moist["holdup_hood_kg"] == 1 + 6             # touching: 0 and 5
    assert moist["buildup_hood_kg"] == 1 + 2 + 3         # at rest: 0 with 1 and 2 hanging on it
    dry = plate_loads(_Still(pos, speed, pairs, [False] * 5), spec)
    assert dry["buildup_hood_kg"] == 1 and dry["holdup_hood_kg"] == 7
    assert "buildup_feed-belt_kg" not in moist


def _write_stl(path, corner, edge_u, edge_v, n_u, n_v, ascii=False):
    """A parallelogram split into 2 n_u n_v facets, written as an STL file (numpy-stl)."""
    from stl import mesh as stl_mesh

    corner, edge_u, edge_v = (np.asarray(x, dtype=float) for x in (corner, edge_u, edge_v))
    facets = []
    for a in range(n_u):
        for b in range(n_v):
            p = [corner + (a + da) / n_u * edge_u + (b + db) / n_v * edge_v for da, db in ((0, 0), (1, 0), (1, 1), (0, 1))]
            facets += [(p[0], p[1], p[2]), (p[0], p[2], p[3])]
    data = np.zeros(len(facets), dtype=stl_mesh.Mesh.dtype)
    data["vectors"] = np.array(facets)
    stl_mesh.Mesh(data).save(str(path), mode=1 if ascii else 2)  # stl.Mode.ASCII / BINARY


def test_an_stl_plate_is_read_relative_to_its_scene_file_in_its_units(tmp_path):
    """The hood of the tiny scene as 160 facets in an STL file (metres, shifted by an offset),
    named from a variant in another folder: the same rectangle, in the scene's triangles."""
    from shearlab.chute import build_scene

    (tmp_path / "parts").mkdir()
    _write_stl(tmp_path / "parts" / "hood.stl", (0.0, -0.06, -0.01), (0, 0.12, 0), (0, 0, 0.3), 8, 10, ascii=True)
    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "parts" / "stl-hood.yaml").write_text(textwrap.dedent("""\
        based_on: ../tiny.yaml
        plates:
          - {name: feed-belt, corner_mm: [-120, -50, 200], edge_u_mm: [140, 0, 0], edge_v_mm: [0, 100, 0], belt_speed_m_s: 1.0}
          - {name: hood, stl: hood.stl, stl_units: m, offset_mm: [100, 0, 10]}
          - {name: receiving-belt, corner_mm: [-50, -80, 0], edge_u_mm: [400, 0, 0], edge_v_mm: [0, 160, 0], belt_speed_m_s: 1.5}
        """))
    spec = ChuteScene.from_yaml(tmp_path / "parts" / "stl-hood.yaml")
    hood = spec.plates[1]
    assert hood.stl == str(tmp_path / "parts" / "hood.stl") and len(hood.triangles()) == 160
    vertices = np.array([v for t in hood.triangles() for v in t])
    np.testing.assert_allclose(vertices.min(0), [0.1, -0.06, 0.0], atol=1e-7)   # float32 in the file
    np.testing.assert_allclose(vertices.max(0), [0.1, 0.06, 0.3], atol=1e-7)
    area = sum(0.5 * np.linalg.norm(np.cross(b - a, c - a)) for a, b, c in hood.triangles())
    assert area == pytest.approx(0.12 * 0.3, rel=1e-6)
    scene, _, _ = build_scene(spec, Material.from_yaml(CARD), spec.fidelity("quick"))
    hood_walls = [w for w in scene.walls if w.name.startswith("hood.")]
    assert len(hood_walls) == 160 and len({w.group for w in hood_walls}) == 1   # one group: shared edges once


@pytest.mark.parametrize("plate, message", [
    ("{name: hood, stl: missing.stl}", "plates[1].stl = "),
    ("{name: hood, stl: garbage.stl}", "allowed an STL file with at least one facet"),
    ("{name: hood, stl: hood.stl, stl_units: inch}", "plates[1].stl_units = 'inch': allowed mm or m"),
    ("{name: hood, stl: hood.stl, belt_speed_m_s: 1.0}", "plates[1].belt_speed_m_s = 1.0: allowed one of name, stl"),
])
def test_a_bad_stl_plate_gets_one_line(tmp_path, plate, message):
    _write_stl(tmp_path / "hood.stl", (100, -60, 0), (0, 120, 0), (0, 0, 300), 2, 2)
    (tmp_path / "garbage.stl").write_text("this is not a mesh\n")
    path = tmp_path / "bad.yaml"
    path.write_text(TINY.replace("{name: hood, corner_mm: [100, -60, 0], edge_u_mm: [0, 120, 0], edge_v_mm: [0, 0, 300]}", plate))
    result = CliRunner().invoke(app, ["chute", CARD, "--scene", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and str(path) in lines[0] and message in lines[0], lines
    assert not (tmp_path / "o").exists()


def _fake_chute_run(folder, removed, hood, clustered, stiffness, material="copper-ore-8mc", duration=0.3):
    """A chute run's files as the comparison reads them (flow, clusters, run.json)."""
    folder.mkdir(parents=True)
    times = np.arange(1, int(round(duration / 0.1)) + 1) * 0.1
    pd.DataFrame({"time_s": times, "removed_kg": removed * times / times[-1], "in_scene_kg": 1.0,
                  "holdup_hood_kg": hood, "buildup_hood_kg": 0.5 * hood, "holdup_receiving-belt_kg": 0.2}
                 ).to_csv(folder / "flow.csv", index=False)
    rows = []
    for t in times:
        rows += [{"particles": 5, "mass_kg": clustered, "equivalent_radius_mm": 4.0, "time_s": t},
                 {"particles": 1, "mass_kg": 1.0 - clustered, "equivalent_radius_mm": 2.0, "time_s": t}]
    pd.DataFrame(rows).to_csv(folder / "clusters.csv", index=False)
    (folder / "run.json").write_text(json.dumps({"material": material, "scene": "belt-to-belt transfer chute",
                                                 "fidelity": {"stiffness_scale": stiffness}, "duration_s": duration,
                                                 "wall_time_s": 10.0 / stiffness, "particle_steps": 1e6}))


def test_a_quick_chute_run_is_compared_with_a_finer_one_at_their_common_end(tmp_path):
    from shearlab.chute_fidelity import chute_error_estimate, compare_chute_runs

    _fake_chute_run(tmp_path / "q", removed=2.0, hood=0.3, clustered=0.9, stiffness=0.01)
    _fake_chute_run(tmp_path / "s", removed=1.5, hood=0.4, clustered=0.8, stiffness=0.1, duration=0.5)
    est = compare_chute_runs({"quick": tmp_path / "q", "standard": tmp_path / "s"}, out=tmp_path)
    assert est["t_s"] == pytest.approx(0.3) and est["reference"] == "standard"
    ref = est["rungs"]["standard"]["values"]
    assert ref["outflow_kg"] == pytest.approx(1.5 * 0.3 / 0.5)      # the reference read at t = 0.3 s
    errors = est["rungs"]["quick"]["errors"]
    assert errors["outflow_kg"]["relative"] == pytest.approx((2.0 - 0.9) / 0.9)
    assert errors["holdup_hood_kg"]["absolute"] == pytest.approx(-0.1)
    assert errors["buildup_kg"]["relative"] == pytest.approx(-0.25)
    assert errors["clustered_fraction"]["absolute"] == pytest.approx(0.1)
    assert errors["in_scene_kg"]["relative"] == 0.0
    text = chute_error_estimate("quick", "copper-ore-8mc", "belt-to-belt transfer chute", search=tmp_path)
    assert "against standard" in text and "outflow +122 %" in text and "build-up -25 %" in text
    # with what a run of each cost (10 s / stiffness scale in these fakes): the error against its run time
    assert text.startswith("against standard (2 min a run) at t = 0.3 s in ") and "(one run each, no spread, 17 min a run)" in text
    assert chute_error_estimate("standard", "copper-ore-8mc", "belt-to-belt transfer chute", search=tmp_path).endswith(
        "(errors of quicker fidelities are measured against it; one run, no spread, 2 min a run)")
    assert "none measured" in chute_error_estimate("quick", "copper-ore-dry", "belt-to-belt transfer chute", search=tmp_path)
    assert "reference" in chute_error_estimate("standard", "copper-ore-8mc", "belt-to-belt transfer chute", search=tmp_path)
    _fake_chute_run(tmp_path / "dry", removed=2.0, hood=0.3, clustered=0.0, stiffness=0.01, material="copper-ore-dry")
    with pytest.raises(InputError, match="allowed the same material as .*copper-ore-dry"):
        compare_chute_runs({"quick": tmp_path / "dry", "standard": tmp_path / "s"})
    # a second card's comparison, beside its reference run one folder down, is found by card
    _fake_chute_run(tmp_path / "dry-standard", removed=1.0, hood=0.3, clustered=0.0, stiffness=0.1,
                    material="copper-ore-dry")
    compare_chute_runs({"quick": tmp_path / "dry", "standard": tmp_path / "dry-standard"}, out=tmp_path / "dry-standard")
    dry = chute_error_estimate("quick", "copper-ore-dry", "belt-to-belt transfer chute", search=tmp_path)
    assert "dry-standard/error_estimates.json" in dry and "outflow +100 %" in dry
    assert "outflow +122 %" in chute_error_estimate("quick", "copper-ore-8mc", "belt-to-belt transfer chute", search=tmp_path)


def test_the_chute_command_states_its_fidelitys_measured_error_before_it_runs(tmp_path, monkeypatch):
    """The committed comparison of the shipped card and scene, quoted before the run starts
    (the run itself is stopped at once: the line is what is tested)."""
    import shearlab.chute
    from shearlab.errors import SimulationError

    def stopped(*args, **kwargs):
        raise SimulationError("stopped by the test")

    monkeypatch.setattr(shearlab.chute, "run_chute", stopped)
    result = CliRunner().invoke(app, ["chute", CARD, "--out", str(tmp_path / "o")])
    assert result.exit_code == 3 and "stopped by the test" in result.output
    line = result.output.splitlines()[1]
    assert line.startswith("error estimate: against standard (") and " a run) at t = " in line
    assert "reports/chute/copper-ore-8mc-standard/error_estimates.json (one run each, no spread, " in line
    assert "outflow " in line


def test_the_shipped_chute_scenes_parse_and_the_curved_spoon_is_its_stl_part():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "protocols"
    scenes = {p.name: ChuteScene.from_yaml(p) for p in sorted(root.glob("transfer-chute*.yaml"))}
    assert {"transfer-chute.yaml", "transfer-chute-adhesive-liners.yaml", "transfer-chute-curved-spoon.yaml"} <= set(scenes)
    flat = {p.name: p for p in scenes["transfer-chute.yaml"].plates}
    curved = {p.name: p for p in scenes["transfer-chute-curved-spoon.yaml"].plates}
    assert set(curved) == set(flat) and curved["hood"] == flat["hood"]
    spoon = np.array([v for t in curved["spoon"].triangles() for v in t])
    assert len(curved["spoon"].triangles()) == 32
    # the same two edges as the flat spoon, the ends at 55 and 15 deg (facets: the chords)
    ends = [(spoon[:, 0].max(), spoon[:, 2].max()), (spoon[:, 0].min(), spoon[:, 2].min())]
    np.testing.assert_allclose(ends, [(0.35, 0.25), (0.05, 0.04)], atol=1e-6)
    np.testing.assert_allclose([spoon[:, 1].min(), spoon[:, 1].max()], [-0.2, 0.2], atol=1e-7)
