"""bench/convergence.py's planning: a rerun does only what is missing, and never pairs runs
of two beds."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
convergence = pytest.importorskip("convergence")


def _store(folder, variant, seed, fill_md5=None):
    row = {"variant": variant, "seed": seed, "outcome": "locus"}
    if fill_md5 is not None:
        row["fill_md5"] = fill_md5
    (folder / f"{variant}-seed{seed}.json").write_text(json.dumps(row))


def test_missing_paired_variants_reuse_the_stored_bed_or_rerun_the_seed(tmp_path):
    _store(tmp_path, "reference", 1, "aa")
    _store(tmp_path, "dt-half", 1, "aa")  # fingerprinted: only dt-quarter is missing
    _store(tmp_path, "reference", 2)
    _store(tmp_path, "dt-half", 2)  # stored without a fingerprint: the seed runs again
    _store(tmp_path, "reference", 3, "bb")
    _store(tmp_path, "dt-half", 3, "cc")  # two beds: the seed runs again
    _store(tmp_path, "stiffness-1", 4)
    rows, tasks = convergence.plan(["reference", "dt-half", "dt-quarter", "stiffness-1"], [1, 2, 3, 4],
                                   tmp_path)
    card = str(convergence.CARD)
    assert tasks[("paired", 1)] == (1, ("dt-quarter",), str(tmp_path), "aa", card)
    assert tasks[("paired", 2)] == (2, ("reference", "dt-half", "dt-quarter"), str(tmp_path), None, card)
    assert tasks[("paired", 3)] == (3, ("reference", "dt-half", "dt-quarter"), str(tmp_path), None, card)
    assert tasks[("paired", 4)] == (4, ("reference", "dt-half", "dt-quarter"), str(tmp_path), None, card)
    assert tasks[("stiffness-1", 1)] == ("stiffness-1", 1, card) and ("stiffness-1", 4) not in tasks
    assert sorted((r["variant"], r["seed"]) for r in rows) == [("dt-half", 1), ("reference", 1), ("stiffness-1", 4)]


def test_a_paired_variant_alone_brings_its_reference(tmp_path):
    _store(tmp_path, "reference", 1, "aa")
    card = "materials/copper-ore-8mc-plastic-limit.yaml"
    rows, tasks = convergence.plan(["dt-quarter"], [1, 5], tmp_path, card)
    assert tasks[("paired", 1)] == (1, ("dt-quarter",), str(tmp_path), "aa", card)
    assert tasks[("paired", 5)] == (5, ("reference", "dt-quarter"), str(tmp_path), None, card)
    assert [(r["variant"], r["seed"]) for r in rows] == [("reference", 1)]


def test_every_variant_stored_runs_nothing(tmp_path):
    for variant in ("reference", "dt-half", "dt-quarter"):
        _store(tmp_path, variant, 1, "aa")
    rows, tasks = convergence.plan(["reference", "dt-half", "dt-quarter"], [1], tmp_path)
    assert tasks == {} and len(rows) == 3
