"""shearlab study: the ladder's table, errors, recommendation, restart, and the error a run states."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from shearlab.cli import app
from shearlab.errors import InputError
from shearlab.fidelity import Fidelity
from shearlab.study import OUTPUTS, Tolerances, error_estimate_for, recommend, summarise

from .conftest import SHORT_STAGES, TEST_CARD, TEST_CELL


def _runs(values: dict[str, list[dict]]) -> pd.DataFrame:
    rows = []
    for name, replicas in values.items():
        for seed, v in enumerate(replicas, start=1):
            row = {"fidelity": name, "seed": seed, "wall_time_s": v["t"], "particle_steps": 1e6 * v["t"],
                   "particles": 100, "inertial_number": 1e-3, "evaluated": True,
                   "time_fill_s": 0.1 * v["t"], "time_consolidate_s": 0.2 * v["t"],
                   "time_preshear_s": 0.3 * v["t"], "time_points_s": 0.4 * v["t"]}
            row.update({o: v.get(o, 1.0) for o in OUTPUTS})
            rows.append(row)
    return pd.DataFrame(rows)


def test_errors_spread_and_the_cheapest_rung_inside_the_tolerances():
    runs = _runs({
        "coarse": [dict(t=1, phi_e_deg=40.0, phi_lin_deg=35, tau_c_kpa=2.0, sigma_c_kpa=8.0),
                   dict(t=1, phi_e_deg=42.0, phi_lin_deg=35, tau_c_kpa=2.0, sigma_c_kpa=8.0)],
        "middle": [dict(t=10, phi_e_deg=44.4, phi_lin_deg=36.6, tau_c_kpa=2.1, sigma_c_kpa=8.6),
                   dict(t=12, phi_e_deg=44.6, phi_lin_deg=36.4, tau_c_kpa=2.1, sigma_c_kpa=8.6)],
        "finest": [dict(t=100, phi_e_deg=45.0, phi_lin_deg=37.0, tau_c_kpa=2.0, sigma_c_kpa=8.0),
                   dict(t=100, phi_e_deg=45.0, phi_lin_deg=37.0, tau_c_kpa=2.0, sigma_c_kpa=8.0)],
    })
    table = summarise(runs, ["coarse", "middle", "finest"], Tolerances())
    coarse, middle, finest = (table.iloc[i] for i in range(3))
    assert coarse.phi_e_deg == pytest.approx(41.0)
    assert coarse.phi_e_deg_error == pytest.approx(-4.0)            # degrees for angles
    assert coarse.phi_e_deg_spread == pytest.approx(np.std([40, 42], ddof=1))
    assert middle.tau_c_kpa_error == pytest.approx(0.05)             # relative for stresses
    assert middle.sigma_c_kpa_error == pytest.approx(0.075)
    assert middle.wall_time_s == pytest.approx(11.0)
    assert middle.share_points == pytest.approx(0.4)
    assert not coarse.within_tolerance and middle.within_tolerance and finest.within_tolerance
    assert recommend(table, Tolerances()) == "middle"
    # the error's standard error, Welch's: sqrt(s_rung²/n + s_finest²/n); none for the finest
    assert coarse.phi_e_deg_error_se == pytest.approx(np.sqrt(np.var([40, 42], ddof=1) / 2))
    assert middle.phi_lin_deg_error_se == pytest.approx(np.sqrt(np.var([36.6, 36.4], ddof=1) / 2))
    assert middle.tau_c_kpa_error_se == pytest.approx(0.0) and np.isnan(finest.phi_e_deg_error_se)
    spread_finest = _runs({"coarse": [dict(t=1, phi_e_deg=40.0), dict(t=1, phi_e_deg=42.0)],
                           "finest": [dict(t=9, phi_e_deg=44.0), dict(t=9, phi_e_deg=47.0), dict(t=9, phi_e_deg=45.0)]})
    both = summarise(spread_finest, ["coarse", "finest"], Tolerances()).iloc[0]
    assert both.phi_e_deg_error_se == pytest.approx(np.sqrt(np.var([40, 42], ddof=1) / 2
                                                            + np.var([44, 47, 45], ddof=1) / 3))
    one_finest = _runs({"coarse": [dict(t=1, phi_e_deg=40.0), dict(t=1, phi_e_deg=42.0)],
                        "finest": [dict(t=9, phi_e_deg=44.0)]})
    lower = summarise(one_finest, ["coarse", "finest"], Tolerances()).iloc[0]  # the coarse share only
    assert lower.phi_e_deg_error_se == pytest.approx(np.sqrt(np.var([40, 42], ddof=1) / 2))
    single = summarise(_runs({"coarse": [dict(t=1, phi_e_deg=40.0)], "finest": [dict(t=9, phi_e_deg=44.0)]}),
                       ["coarse", "finest"], Tolerances()).iloc[0]
    assert np.isnan(single.phi_e_deg_error_se)                          # no spread anywhere: unknown
    from shearlab.study import StudyResult
    assert "stopped after" not in StudyResult(runs, table, "middle", "finest", Tolerances()).markdown()  # old task.json
    # a cohesionless reference (τc ≈ 0): study.md gives the difference in kPa, not a ratio to round-off
    from shearlab.study import study_markdown
    dry = _runs({"coarse": [dict(t=1, tau_c_kpa=1.2), dict(t=1, tau_c_kpa=1.4)], "finest": [dict(t=9, tau_c_kpa=-0.01)]})
    dry_table = summarise(dry, ["coarse", "finest"], Tolerances())
    assert dry_table.iloc[0].tau_c_kpa_error_abs == pytest.approx(1.31)
    text = study_markdown(dry_table, "finest", "finest", Tolerances())
    assert "(+1.31 kPa against ≈ 0)" in text and "%" not in text.split("\n")[2].split("|")[5]
    # a tighter tolerance on stresses rules the middle rung out
    strict = summarise(runs, ["coarse", "middle", "finest"], Tolerances(relative=0.05))
    assert recommend(strict, Tolerances(relative=0.05)) == "finest"


def test_the_verdict_judges_each_error_against_its_noise_with_welchs_interval():
    """decide(): inside / outside / undecided from the error's 95 % interval, checked against
    scipy's Welch t-test interval (an independent implementation), and the seeds a rung that
    would decide it against the large-sample formula."""
    from scipy import stats

    from shearlab.study import decide

    rung, finest = pd.Series([44.0, 46.5, 45.2]), pd.Series([46.0, 47.0])
    interval = stats.ttest_ind(rung, finest, equal_var=False).confidence_interval(0.95)
    error = rung.mean() - finest.mean()
    far = max(abs(interval.low), abs(interval.high))    # |error| + the interval's half width
    assert decide(rung, finest, "absolute", 46.5, far + 1e-6) == ("inside", pytest.approx(np.nan, nan_ok=True))
    verdict, seeds = decide(rung, finest, "absolute", 46.5, far - 1e-3)
    margin = abs(abs(error) - (far - 1e-3))
    assert verdict == "undecided"
    assert seeds == np.ceil(1.959964**2 * (rung.var(ddof=1) + finest.var(ddof=1)) / margin**2)
    # a tolerance below the whole interval: shown outside (rungs far apart, so that the
    # interval does not straddle 0)
    apart = rung - 10.0
    low = stats.ttest_ind(apart, finest, equal_var=False).confidence_interval(0.95)
    assert decide(apart, finest, "absolute", 46.5, min(abs(low.low), abs(low.high)) - 1e-6)[0] == "outside"
    assert decide(apart, finest, "absolute", 46.5, min(abs(low.low), abs(low.high)) + 1e-3)[0] == "undecided"
    # a relative output: the interval and spreads in units of the finest mean
    tau, tau_finest = pd.Series([2.2, 2.3, 2.1]), pd.Series([2.0, 2.05])
    rel = stats.ttest_ind(tau / tau_finest.mean(), tau_finest / tau_finest.mean(), equal_var=False)
    high = max(abs(v) for v in rel.confidence_interval(0.95))
    assert decide(tau, tau_finest, "relative", tau_finest.mean(), high + 1e-6)[0] == "inside"
    assert decide(tau, tau_finest, "relative", tau_finest.mean(), high - 1e-4)[0] == "undecided"
    # one run on a side: no spread, its seeds from the other side's spread
    verdict, seeds = decide(rung, finest.iloc[:1], "absolute", 46.0, 0.5)
    margin = abs(abs(rung.mean() - 46.0) - 0.5)
    assert verdict == "no spread" and seeds == np.ceil(1.959964**2 * 2 * rung.var(ddof=1) / margin**2)
    # identical replicas: no noise, the mean decides
    assert decide(pd.Series([1.0, 1.0]), pd.Series([1.5, 1.5]), "absolute", 1.5, 1.0)[0] == "inside"
    assert decide(pd.Series([1.0, 1.0]), pd.Series([2.5, 2.5]), "absolute", 2.5, 1.0)[0] == "outside"


def test_a_rungs_verdict_and_the_seeds_that_would_decide_it_in_study_md(tmp_path):
    from shearlab.study import StudyResult, study_markdown, verdict_text, write_study

    same = dict(phi_lin_deg=37.0, tau_c_kpa=2.0, sigma_c_kpa=8.0)
    runs = _runs({
        # φe 2° low with a spread of 1°: undecided, outside by its mean
        "coarse": [dict(t=1, phi_e_deg=42.0, **same), dict(t=1, phi_e_deg=43.0, **same),
                   dict(t=1, phi_e_deg=44.0, **same)],
        # φe 0.3° off with little scatter: shown inside on every deciding output
        "middle": [dict(t=10, phi_e_deg=45.2, **same), dict(t=10, phi_e_deg=45.4, **same),
                   dict(t=10, phi_e_deg=45.3, **same)],
        "finest": [dict(t=100, phi_e_deg=45.0, **same), dict(t=100, phi_e_deg=45.1, **same),
                   dict(t=100, phi_e_deg=44.9, **same)]})
    table = summarise(runs, ["coarse", "middle", "finest"], Tolerances())
    coarse, middle, finest = (table.iloc[i] for i in range(3))
    assert coarse.phi_e_deg_verdict == "undecided" and coarse.tau_c_kpa_verdict == "inside"
    assert coarse.verdict == "undecided" and coarse.seeds_to_decide == coarse.phi_e_deg_seeds_to_decide
    # 1.96² (1² + 0.1²) / (2 - 1)² = 3.88: four seeds a rung would show φe outside
    assert coarse.seeds_to_decide == 4
    # one more coarse run (1 s) and one more finest (100 s)
    assert coarse.runs_to_decide == 2 and coarse.time_to_decide_s == pytest.approx(101.0)
    assert verdict_text(coarse) == ("undecided: outside by its mean on φe; ≈4 seeds a rung would show it "
                                    "(2 more runs, ≈2 min at their wall times)")
    assert middle.verdict == "inside" and verdict_text(middle) == "inside" and verdict_text(finest) == "reference"
    assert recommend(table, Tolerances()) == "middle"
    text = study_markdown(table, "middle", "finest", Tolerances())
    assert text.split("\n")[2].endswith("| undecided: outside by its mean on φe; ≈4 seeds a rung would show it "
                                        "(2 more runs, ≈2 min at their wall times) |")
    assert "not yet by its noise" not in text             # the recommended rung is shown inside
    (tmp_path / "grains").mkdir()
    write_study(StudyResult(runs, table, "middle", "finest", Tolerances(), tmp_path / "grains",
                            facts={"material": "grains", "test": {}}))
    written = json.loads((tmp_path / "grains" / "error_estimates.json").read_text())["rungs"]
    assert written["coarse"]["verdict"] == "undecided" and written["coarse"]["seeds_to_decide"] == 4
    assert written["coarse"]["runs_to_decide"] == 2 and written["coarse"]["time_to_decide_s"] == pytest.approx(101.0)
    assert written["coarse"]["phi_e_deg_verdict"] == "undecided" and written["middle"]["verdict_text"] == "inside"
    from types import SimpleNamespace
    quoted = error_estimate_for(SimpleNamespace(name="coarse"), "grains", search=tmp_path)
    assert quoted.endswith("; at 95 %: undecided: outside by its mean on φe; ≈4 seeds a rung would show it "
                           "(2 more runs, ≈2 min at their wall times)")
    # a rung inside by its means but not by its noise: study.md says so beside the recommendation
    noisy = runs.copy()
    noisy.loc[noisy.fidelity == "middle", "phi_e_deg"] = [44.0, 46.6, 45.3]
    table = summarise(noisy, ["coarse", "middle", "finest"], Tolerances())
    assert recommend(table, Tolerances()) == "middle" and table.iloc[1].verdict == "undecided"
    assert "**middle** is inside the tolerances by its mean, not yet by its noise: undecided: inside by its means" \
        in study_markdown(table, "middle", "finest", Tolerances())
    # one shown outside decides the rung, whatever the others
    far = runs.copy()
    far.loc[far.fidelity == "coarse", "phi_lin_deg"] = [30.0, 30.1, 29.9]
    coarse = summarise(far, ["coarse", "middle", "finest"], Tolerances()).iloc[0]
    assert coarse.verdict == "outside" and verdict_text(coarse) == "outside on φlin" and np.isnan(coarse.seeds_to_decide)


def test_a_run_a_guard_stops_is_a_result_of_its_rung_not_the_end_of_the_study(tmp_path, monkeypatch):
    import shearlab.run
    from shearlab.errors import SimulationError
    from shearlab.study import StudyResult, _task

    def stopped(payload):
        raise SimulationError("overlap 10 % of a radius at 0.63 s: the contacts are too soft for the load")

    monkeypatch.setattr(shearlab.run, "_locus_task", stopped)
    row = _task((None, None, Fidelity.load("quick"), 2, str(tmp_path / "quick" / "seed-2"), True))
    assert not row["evaluated"] and "too soft" in row["stopped"] and np.isnan(row["phi_e_deg"])
    assert json.loads((tmp_path / "quick" / "seed-2" / "task.json").read_text())["stopped"] == row["stopped"]
    # the rung's statistics are its other runs'; it is not recommended even inside the tolerances
    runs = _runs({"coarse": [dict(t=1, phi_e_deg=45.0, phi_lin_deg=37, tau_c_kpa=2.0, sigma_c_kpa=8.0)] * 2,
                  "finest": [dict(t=100, phi_e_deg=45.0, phi_lin_deg=37.0, tau_c_kpa=2.0, sigma_c_kpa=8.0)] * 2})
    runs["stopped"] = ""
    runs = pd.concat([runs, pd.DataFrame([{**row, "fidelity": "coarse", "seed": 3}])], ignore_index=True)
    table = summarise(runs, ["coarse", "finest"], Tolerances())
    coarse = table.iloc[0]
    assert coarse.replicas == 3 and coarse.evaluated == 2 and coarse.stopped == 1
    assert coarse.phi_e_deg == 45.0 and coarse.phi_e_deg_error == 0.0 and not coarse.within_tolerance
    assert recommend(table, Tolerances()) == "finest"
    text = StudyResult(runs, table, "finest", "finest", Tolerances()).markdown()
    assert "| coarse | 3 (1 stopped) |" in text and "coarse seed 3: stopped after" in text and "too soft" in text
    without = summarise(runs[runs.stopped == ""], ["coarse", "finest"], Tolerances())
    assert recommend(without, Tolerances()) == "coarse"   # the same runs without the stop: coarse


def test_durations_read_as_seconds_minutes_or_hours():
    from shearlab.study import duration_text

    assert [duration_text(t) for t in (0.4, 59.4, 59.7, 60.0, 101.0, 3569.0, 3599.0, 3600.0, 15909.0, 35819.0,
                                       35999.0, 178275.0)] == \
        ["0 s", "59 s", "1 min", "1 min", "2 min", "59 min", "1.0 h", "1.0 h", "4.4 h", "9.9 h", "10 h", "50 h"]


def test_bad_tolerances_and_ladders_are_refused():
    with pytest.raises(InputError, match="tolerance-deg"):
        Tolerances(angle_deg=0.0)
    from shearlab.study import run_study

    with pytest.raises(InputError, match="two or more"):
        run_study(None, None, [Fidelity.load("quick")])


def test_a_run_states_the_error_its_fidelity_was_measured_to_have(tmp_path):
    quick = Fidelity.load("quick")
    assert "none measured yet" in error_estimate_for(quick, "x", search=tmp_path)
    (tmp_path / "copper").mkdir()
    (tmp_path / "copper" / "error_estimates.json").write_text(json.dumps({
        "material": "copper-ore-8mc", "finest": "fine", "test": {"name": "a locus", "sigma_pre_kpa": 38.7}, "rungs": {
            "quick": {"replicas": 3, "wall_time_s": 200, "phi_e_deg_error": -0.8, "tau_c_kpa_error": 0.12,
                      "tau_c_kpa_error_se": 0.05},
            "fine": {"replicas": 3, "wall_time_s": 9000, "phi_e_deg_spread": 0.4, "tau_c_kpa_spread": 0.3}}}))
    text = error_estimate_for(quick, "copper-ore-8mc", search=tmp_path)
    assert "against fine" in text and text.endswith("φe -0.8°") and "τc +12 % ± 5 %" in text and "a locus at σpre 38.7 kPa" in text
    # the error against its run time: a run of the rung and of its reference, as the study measured them
    assert text.startswith("against fine (2.5 h a run) in ") and "3 replicas, 3 min a run)" in text
    # a study with the verdict (error_estimates.json of today's studies) quotes it too
    estimates = json.loads((tmp_path / "copper" / "error_estimates.json").read_text())
    estimates["rungs"]["quick"]["verdict_text"] = "undecided: outside by its mean on τc; ≈9 seeds a rung would show it"
    (tmp_path / "copper" / "error_estimates.json").write_text(json.dumps(estimates))
    with_verdict = error_estimate_for(quick, "copper-ore-8mc", search=tmp_path)
    assert with_verdict == text + "; at 95 %: undecided: outside by its mean on τc; ≈9 seeds a rung would show it"
    assert "(errors are measured against it, 2.5 h a run)" in error_estimate_for(Fidelity.load("fine"), "copper-ore-8mc",
                                                                                search=tmp_path)
    # a cohesionless finest τc: the difference in kPa, not a ratio to round-off
    (tmp_path / "dry").mkdir()
    (tmp_path / "dry" / "error_estimates.json").write_text(json.dumps({
        "material": "dry-ore", "finest": "fine", "rungs": {"quick": {
            "replicas": 5, "stopped": 2, "wall_time_s": 200, "tau_c_kpa_error": 151.0, "tau_c_kpa_error_abs": 1.27,
            "tau_c_kpa_finest": -0.01, "phi_e_deg_error": -5.3}}}))
    dry = error_estimate_for(quick, "dry-ore", search=tmp_path)
    assert "τc +1.27 kPa against ≈ 0" in dry and "15100 %" not in dry and "φe -5.3°" in dry
    assert "5 replicas, 2 stopped by a guard, 3 min a run)" in dry and "stopped" not in text
    assert dry.startswith("against fine in ")  # a study without its reference's wall time says none
    # a card is known by its physics before its name: the same card shipped under another
    # name quotes its own study, not that of the name it shares a prefix with
    from shearlab.material import Material
    from shearlab.study import card_physics

    from .conftest import ROOT
    card = Material.from_yaml(ROOT / "materials" / "copper-ore-8mc.yaml")
    renamed = card.with_(name="copper-ore-8mc-renamed")
    (tmp_path / "same-physics").mkdir()
    (tmp_path / "same-physics" / "error_estimates.json").write_text(json.dumps({
        "material": "another-name", "physics": json.loads(json.dumps(card_physics(card), default=str)),
        "finest": "fine", "rungs": {"quick": {"replicas": 5, "wall_time_s": 200, "phi_e_deg_error": 2.5}}}))
    assert "another-name" in error_estimate_for(quick, renamed, search=tmp_path)
    assert "another-name" in error_estimate_for(quick, card, search=tmp_path)   # physics before the name
    stiffer = card.with_(k_adh=2 * card.k_adh)
    assert "(copper-ore-8mc," in error_estimate_for(quick, stiffer, search=tmp_path)  # then the name



def test_a_run_quotes_the_best_study_of_each_reference(tmp_path):
    """Of two studies against the same finest rung the one with more runs of it is quoted;
    a study against another reference measures another error and is quoted too, the
    costliest reference first."""
    def study(folder, finest, finest_runs, finest_time_s, error):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "error_estimates.json").write_text(json.dumps({
            "material": "ore", "finest": finest, "rungs": {
                "standard-sector": {"replicas": 3, "wall_time_s": 2000, "phi_lin_deg_error": error},
                finest: {"replicas": finest_runs, "wall_time_s": finest_time_s}}}))

    sector = Fidelity.load("standard-sector")
    study("a-two-standard-runs", "standard", 2, 12000, -3.0)
    study("b-three-standard-runs", "standard", 3, 13000, -1.6)
    text = error_estimate_for(sector, "ore", search=tmp_path)
    assert "b-three-standard-runs" in text and "-1.6°" in text and "a-two-standard-runs" not in text and "; " not in text
    study("c-fine-sector", "fine-sector", 2, 20000, +0.4)
    text = error_estimate_for(sector, "ore", search=tmp_path)
    fine, standard = text.split("; ")
    assert fine.startswith("against fine-sector (5.6 h a run) in") and "c-fine-sector" in fine and "+0.4°" in fine
    assert standard.startswith("against standard (3.6 h a run) in") and "b-three-standard-runs" in standard
    # the reference rung itself is the finest of its one study, until a study measures it
    fine_sector = Fidelity.load("fine-sector")
    assert error_estimate_for(fine_sector, "ore", search=tmp_path).startswith("the finest rung of")
    (tmp_path / "d-fine").mkdir()
    (tmp_path / "d-fine" / "error_estimates.json").write_text(json.dumps({
        "material": "ore", "finest": "fine", "rungs": {
            "fine-sector": {"replicas": 2, "wall_time_s": 20000, "phi_lin_deg_error": -0.3},
            "fine": {"replicas": 1, "wall_time_s": 60000}}}))
    text = error_estimate_for(fine_sector, "ore", search=tmp_path)
    assert text.startswith("against fine (17 h a run) in") and "-0.3°" in text and "; " not in text


def test_of_two_studies_sharing_their_reference_runs_the_ladder_is_quoted(tmp_path):
    """A pair study that adopts a ladder's reference runs (the same replicas) ties with the
    ladder on them; the study that measured more rungs against the reference is quoted, so
    the reference rung is "the finest rung of" the ladder, whichever path sorts first."""
    def study(folder, rungs):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "error_estimates.json").write_text(json.dumps({
            "material": "ore", "finest": "standard", "rungs": {
                **{r: {"replicas": 3, "wall_time_s": 2000, "phi_lin_deg_error": -1.0} for r in rungs},
                "standard": {"replicas": 3, "wall_time_s": 13000, "phi_e_deg_spread": 2.3}}}))

    study("a-pair", ["fine-sector"])
    study("b-ladder", ["quick", "standard-sector", "standard-half"])
    text = error_estimate_for(Fidelity.load("standard"), "ore", search=tmp_path)
    assert text.startswith("the finest rung of") and "b-ladder" in text and "a-pair" not in text
    # a rung only the pair measured is quoted from it
    text = error_estimate_for(Fidelity.load("fine-sector"), "ore", search=tmp_path)
    assert text.startswith("against standard (3.6 h a run) in") and "a-pair" in text


@pytest.mark.slow
def test_study_command_runs_the_ladder_and_never_recomputes_a_finished_run(tmp_path, monkeypatch):
    card = tmp_path / "test-grains.yaml"
    card.write_text(yaml.safe_dump(TEST_CARD))
    protocol = tmp_path / "locus.yaml"
    protocol.write_text(yaml.safe_dump({"name": "study locus", "mode": "saved-preshear", "sigma_pre_kpa": 10.0,
                                        "sigma_sh_fractions": [0.3, 0.5, 0.7], "stages": SHORT_STAGES}))
    # a narrower, shallower annulus than the tiny cell (about 60 % of its spheres): the
    # study's machinery needs runs, not good ones
    cell = {"preset": "quick", "inner_radius_mm": 1e3 * TEST_CELL.inner_radius_m, "outer_radius_mm": 40.0,
            "fill_height_mm": 10.0, "bar_count": TEST_CELL.bar_count, "name": "test"}
    rungs = []
    for name, speed in (("fast", 200.0), ("slow", 100.0)):
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump({"name": name, "cell": cell, "shear_velocity_mm_s": speed,
                                        "servo_speed_mm_s": 300.0, "sample_displacement_mm": 0.2,
                                        "steady_tolerance": 0.1, "replicas": 2}))
        rungs.append(str(path))
    out = tmp_path / "study"
    args = ["study", str(card), "--fidelities", ",".join(rungs), "--protocol", str(protocol),
            "--out", str(out), "--jobs", "1", "--no-run-reports"]  # run_tasks on processes: test_protocol
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    runs = pd.read_csv(out / "study_runs.csv")
    assert list(runs.fidelity) == ["fast", "fast", "slow", "slow"] and list(runs.seed) == [1, 2, 1, 2]
    table = pd.read_csv(out / "study.csv")
    assert table.iloc[1].phi_e_deg_error == 0.0 and np.isfinite(table.iloc[0].phi_e_deg_error)
    assert table.iloc[0].phi_e_deg_spread > 0.0               # different seeds, different fillings
    for folder in out.glob("*/seed-*"):                       # every run was really consolidated
        assert (folder / "evaluation.json").exists() and not (folder / "report.pdf").exists()  # --no-run-reports
        points = pd.read_csv(folder / "points.csv")
        assert points[points.kind == "preshear"].sigma_kpa.iloc[0] == pytest.approx(10.0, rel=0.2)
    estimates = json.loads((out / "error_estimates.json").read_text())
    assert set(estimates["rungs"]) == {"fast", "slow"} and estimates["recommended"] in ("fast", "slow")
    assert estimates["rungs"]["fast"]["verdict"] in ("inside", "outside", "undecided")
    assert estimates["rungs"]["slow"]["verdict_text"] == "reference"
    assert (out / "study.png").stat().st_size > 10_000 and "Recommended" in (out / "study.md").read_text()
    stamps = {p: p.stat().st_mtime for p in out.glob("*/seed-*/task.json")}
    assert len(stamps) == 4
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and {p: p.stat().st_mtime for p in stamps} == stamps

    # runs made elsewhere are adopted as tasks, not rerun: one seed per rung, both adopted
    out2 = tmp_path / "adopting"
    adopt = ["--replicas", "fast=1,slow=1", "--adopt", str(out / "fast" / "seed-1"), "--adopt", str(out / "slow" / "seed-1")]
    args2 = ["study", str(card), "--fidelities", ",".join(rungs), "--protocol", str(protocol), "--no-run-reports",
             "--out", str(out2)]
    result = CliRunner().invoke(app, args2 + adopt)
    assert result.exit_code == 0, result.output
    adopted = pd.read_csv(out2 / "study_runs.csv")
    assert list(adopted.fidelity) == ["fast", "slow"] and list(adopted.seed) == [1, 1]
    for name in ("fast", "slow"):
        mine, theirs = adopted[adopted.fidelity == name].iloc[0], runs[(runs.fidelity == name) & (runs.seed == 1)].iloc[0]
        assert mine.phi_e_deg == theirs.phi_e_deg and mine.particle_steps == theirs.particle_steps  # not rerun
        # a rerun's task holds its whole simulation (task time >= wall time); an adopted one only
        # loads the finished checkpoint. Against its own wall time, not another task's: a loaded host
        # slows a task's imports as much as a run, and a 0.3 ratio to the first task failed once
        assert mine.wall_time_s == pytest.approx(theirs.wall_time_s, abs=30.0) and mine.task_time_s < mine.wall_time_s
        assert mine.adopted_from == str(out / name / "seed-1") and mine.threads == 1
    assert "adopted from" in (out2 / "study.md").read_text()
    assert CliRunner().invoke(app, args2 + adopt).exit_code == 0   # adopting again: the same study
    # the same command, with relative paths, in a checkout moved (or cloned) with its study
    import shutil
    monkeypatch.chdir(tmp_path)
    relative = ["--replicas", "fast=1,slow=1", "--adopt", "study/fast/seed-1", "--adopt", "study/slow/seed-1"]
    assert CliRunner().invoke(app, args2[:-1] + ["relative"] + relative).exit_code == 0
    for folder in ("study", "relative"):
        shutil.copytree(tmp_path / folder, tmp_path / "moved" / folder)
    monkeypatch.chdir(tmp_path / "moved")
    result = CliRunner().invoke(app, args2[:-1] + ["relative"] + relative)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "moved" / "relative" / "study_runs.csv").read_text() == (tmp_path / "relative" / "study_runs.csv").read_text()
    monkeypatch.chdir(tmp_path)
    # a finished run shipped without its checkpoint (as in reports/) is known by its run.json
    shipped = tmp_path / "shipped"
    shutil.copytree(out / "slow" / "seed-1", shipped)
    (shipped / "checkpoint.pkl").unlink()
    (shipped / "task.json").unlink()
    out3 = tmp_path / "from-files"
    args3 = ["study", str(card), "--fidelities", ",".join(rungs), "--protocol", str(protocol), "--no-run-reports",
             "--out", str(out3),
             "--replicas", "fast=1,slow=1", "--adopt", str(out / "fast" / "seed-1"), "--adopt", str(shipped)]
    result = CliRunner().invoke(app, args3)
    assert result.exit_code == 0, result.output
    from_files = pd.read_csv(out3 / "study_runs.csv").set_index("fidelity").loc["slow"]
    theirs = runs[(runs.fidelity == "slow") & (runs.seed == 1)].iloc[0]
    for column in ["wall_time_s", "particle_steps", "steps", *OUTPUTS, *(f"time_{k}_s" for k in
                                                                          ("fill", "consolidate", "preshear", "points"))]:
        assert from_files[column] == pytest.approx(theirs[column], rel=1e-12), column  # re-evaluated, not rerun
    assert from_files.task_time_s == 0.0 and from_files.adopted_from == str(shipped)
    assert not (out3 / "slow" / "seed-1" / "checkpoint.pkl").exists()
    # a run.json of another seed's card, or one written before it held the card's values, is refused
    facts = json.loads((shipped / "run.json").read_text())
    (shipped / "run.json").write_text(json.dumps({**facts, "card_values": {**facts["card_values"], "contact": {**facts["card_values"]["contact"], "static_friction": 0.5}}}))
    result = CliRunner().invoke(app, args3[:-7] + [str(tmp_path / "refused"), "--adopt", str(shipped)])
    assert result.exit_code == 2 and "another card" in result.stderr, result.output
    (shipped / "run.json").write_text(json.dumps({k: v for k, v in facts.items() if k != "card_values"}))
    result = CliRunner().invoke(app, args3[:-7] + [str(tmp_path / "refused"), "--adopt", str(shipped)])
    assert result.exit_code == 2 and "card_values" in result.stderr and not (tmp_path / "refused").exists()
    # refused in one line, before anything is copied
    refusals = [
        (["--replicas", "fast=1,slow=1", "--adopt", str(out / "fast" / "seed-2")], "seed 2 at fast"),
        (["--adopt", str(tmp_path)], "no checkpoint.pkl"),
        (["--adopt", str(out / "fast" / "seed-1"), "--adopt", str(out / "fast" / "seed-1")], "a second run"),
        (["--replicas", "fast=2,quick=1"], "rung 'quick'"),
        (["--replicas", "fast=two"], "not rung=count"),
        (["--replicas", "0"], "allowed 1 … 100"),
    ]
    for extra, message in refusals:
        result = CliRunner().invoke(app, args2[:-1] + [str(tmp_path / "refused")] + extra)
        assert result.exit_code == 2 and message in result.stderr, (extra, result.output)
        assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "refused").exists()
    # a task folder that holds another run is not overwritten
    result = CliRunner().invoke(app, args + ["--adopt", str(out2 / "slow" / "seed-1")])
    assert result.exit_code == 2 and "already has a run there" in result.stderr
    # a run of another card is refused
    other = tmp_path / "other-grains.yaml"
    other.write_text(yaml.safe_dump({**TEST_CARD, "contact": {**TEST_CARD["contact"], "static_friction": 0.5}}))
    result = CliRunner().invoke(app, ["study", str(other), "--fidelities", ",".join(rungs), "--protocol",
                                      str(protocol), "--out", str(tmp_path / "refused"), "--adopt",
                                      str(out / "fast" / "seed-1")])
    assert result.exit_code == 2 and "another card" in result.stderr and not (tmp_path / "refused").exists()


def test_bad_study_options_are_one_line(tmp_path):
    from .conftest import ROOT

    result = CliRunner().invoke(app, ["study", str(ROOT / "materials" / "copper-ore-8mc.yaml"),
                                      "--fidelities", "quick", "--out", str(tmp_path / "never")])
    assert result.exit_code == 2 and "two or more" in result.stderr
    result = CliRunner().invoke(app, ["study", str(ROOT / "materials" / "copper-ore-8mc.yaml"),
                                      "--tolerance-rel", "-1", "--out", str(tmp_path / "never")])
    assert result.exit_code == 2 and "tolerance-rel" in result.stderr
    assert not (tmp_path / "never").exists()
