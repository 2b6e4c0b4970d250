"""The report: files, CSV contents, PDF pages rendered with pdftoppm, axis labels with units."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from shearlab import __version__
from shearlab.analysis import evaluate_test
from shearlab.errors import InputError
from shearlab.report import build_png_figures, build_report_pages, match_reference, validate_records, write_report
from shearlab.report.tables import flow_properties_frame, shear_points_frame

LAB = Path(__file__).parents[1] / "analysis" / "data" / "lab_three_loci.csv"
REFERENCE = Path(__file__).parent / "data" / "reference_lab.csv"
UNIT = re.compile(r"[\[(][^\])]*[A-Za-z°%-][^\])]*[\])]")  # a unit in brackets or parentheses
MATERIAL = "illustrative copper ore"
RUN_FACTS = {"fidelity": "coarse (sector 1/8, stiffness x0.1)", "wall_time_s": 812.5,
             "error_estimate": {"sigma_c_kpa": 0.12, "phi_e_deg": 0.8}, "particles": 512}


def stage_records() -> pd.DataFrame:
    """Synthetic stage records (two loci, preshear then shear) in the documented columns."""
    frames = []
    for locus, sigma_pre, tau_pre in (("L1", 3.0, 2.97), ("L2", 7.0, 6.66)):
        t = np.linspace(0.0, 20.0, 200)
        tau = tau_pre * (1 - np.exp(-t / 2.0))
        frames.append(pd.DataFrame({"time_s": t, "tau_kpa": tau, "sigma_kpa": sigma_pre,
                                    "shear_displacement_mm": 0.5 * t, "stage": "preshear", "locus": locus}))
        t2 = np.linspace(20.0, 30.0, 100)
        frames.append(pd.DataFrame({"time_s": t2, "tau_kpa": 0.8 * tau_pre * (1 - np.exp(-(t2 - 20.0))),
                                    "sigma_kpa": 0.6 * sigma_pre, "shear_displacement_mm": 0.5 * t2,
                                    "stage": "shear", "locus": locus}))
    return pd.concat(frames, ignore_index=True)


@pytest.fixture(scope="module")
def evaluation():
    return evaluate_test(LAB)


@pytest.fixture(scope="module")
def reference():
    return evaluate_test(REFERENCE)


@pytest.fixture(scope="module")
def report(tmp_path_factory, evaluation, reference):
    out = tmp_path_factory.mktemp("report") / "out"
    files = write_report(out, evaluation, records=stage_records(), run_facts=RUN_FACTS, reference=reference,
                         material_name=MATERIAL, data_source=str(LAB), date="2024-05-06")
    return files


def test_files_written(report):
    names = {p.name for p in report.all()}
    assert {"report.pdf", "flow_properties.csv", "shear_points.csv", "evaluation.json"} <= names
    assert {"yield_loci.png", "flow_function.png", "density_phi_e.png", "hopper_design.png", "records.png",
            "reference_comparison.png", "yield_loci_detail.png"} <= names
    for path in report.all():
        assert path.stat().st_size > 500, path
    assert report.pdf.read_bytes().startswith(b"%PDF")


def test_without_pages_only_the_tables_are_written_and_they_are_the_same(report, evaluation, tmp_path):
    """``pages=False`` (batches of runs): the CSV and JSON tables, byte for byte those of the
    full report, and no PDF or figure."""
    files = write_report(tmp_path / "tables", evaluation, records=stage_records(), run_facts=RUN_FACTS,
                         material_name=MATERIAL, data_source=str(LAB), date="2024-05-06", pages=False)
    assert files.pdf is None and files.figures == {}
    assert sorted(p.name for p in (tmp_path / "tables").iterdir()) == [
        "evaluation.json", "flow_properties.csv", "shear_points.csv"]
    for name in ("flow_properties_csv", "shear_points_csv", "evaluation_json"):
        assert getattr(files, name).read_bytes() == getattr(report, name).read_bytes(), name
    assert [p.name for p in files.all()] == ["flow_properties.csv", "shear_points.csv", "evaluation.json"]


def test_flow_properties_csv_has_the_json_keys(report, evaluation):
    table = pd.read_csv(report.flow_properties_csv)
    assert list(table["locus"]) == ["L1", "L2", "L3"]
    json_keys = [k for k in evaluation.loci[0].to_dict() if k not in ("flags", "ci", "curved")]
    for key in json_keys:
        assert key in table.columns, key
    for column in ("flags", "ci_tau_c_kpa_low", "ci_ffc_high", "ws_sigma_c_kpa"):
        assert column in table.columns
    for row, locus in zip(table.itertuples(), evaluation.loci):
        assert row.sigma_1_kpa == pytest.approx(locus.sigma_1_kpa, rel=1e-5)
        assert row.phi_e_deg == pytest.approx(locus.phi_e_deg, rel=1e-5)
        assert row.ci_sigma_c_kpa_low == pytest.approx(locus.ci["sigma_c_kpa"][0], rel=1e-5)


def test_shear_points_csv(report, evaluation):
    table = pd.read_csv(report.shear_points_csv)
    assert len(table) == sum(1 + l.data.n_shear_points for l in evaluation.loci)
    shear = table[table["kind"] == "shear"]
    assert shear["in_fit"].all() and not table[table["kind"] == "preshear"]["in_fit"].any()
    assert np.allclose(shear["residual_kpa"], shear["tau_kpa"] - shear["tau_locus_kpa"], atol=1e-4)  # 6 significant digits


def test_evaluation_json(report, evaluation):
    payload = json.loads(report.evaluation_json.read_text())
    assert payload["loci"][0]["sigma_1_kpa"] == pytest.approx(evaluation.loci[0].sigma_1_kpa)
    assert payload["shearlab_version"] == __version__


def _pdftoppm() -> str:
    path = shutil.which("pdftoppm")
    if path is None:
        pytest.skip("pdftoppm not installed (Debian package poppler-utils; .ci/run installs it)")
    return path


def test_pdf_pages_render_and_are_not_blank(report, tmp_path):
    pdftoppm = _pdftoppm()
    subprocess.run([pdftoppm, "-r", "30", "-png", str(report.pdf), str(tmp_path / "page")], check=True,
                   capture_output=True, timeout=60)
    pages = sorted(tmp_path.glob("page*.png"))
    assert len(pages) >= 6  # summary, loci, flow function, design, records, run facts, reference
    for page in pages:
        image = mpimg.imread(page)[..., :3]
        ink = np.mean(image.min(axis=2) < 0.85)  # fraction of non-white pixels
        assert ink > 0.01, f"{page.name} is blank ({ink:.4f} ink)"
        assert image.std() > 0.02, page.name


def test_pdf_text_has_title_block_sections_and_equations(report):
    pdftotext = shutil.which("pdftotext")
    if pdftotext is None:
        pytest.skip("pdftotext not installed (Debian package poppler-utils)")
    text = subprocess.run([pdftotext, "-layout", str(report.pdf), "-"], check=True, capture_output=True,
                          text=True, timeout=60).stdout
    for fragment in (MATERIAL, "2024-05-06", f"shearlab {__version__}", str(LAB), "Flow properties per yield locus",
                     "Yield loci with fitted lines and Mohr circles", "ffc = 1", "ffc = 2", "ffc = 4", "ffc = 10",
                     "Mass-flow hopper design", "(J1)", "(J6)", "Stage records", "Run facts", "wall time [s]",
                     "812.5", "Comparison with the reference", "Quality flags", "critical_point_extrapolated"):
        assert fragment in text, fragment


def _labelled_axes(fig):
    return [ax for ax in fig.axes if ax.axison]


def test_every_figure_axis_has_a_label_with_a_unit(evaluation, reference):
    records = stage_records()
    pages = build_report_pages(evaluation, records=records, run_facts=RUN_FACTS, reference=reference,
                               material_name=MATERIAL)
    figures = list(build_png_figures(evaluation, records=records, reference=reference).items())
    checked = 0
    for name, fig in pages + figures:
        for ax in _labelled_axes(fig):
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert label.strip(), f"{name}: an axis without a label"
                assert UNIT.search(label), f"{name}: label {label!r} has no unit in brackets"
            checked += 1
    assert checked >= 15
    # and the pages with plots really contain plotting axes
    assert any(_labelled_axes(fig) for name, fig in pages if name == "flow function")


def test_reference_pairing(evaluation, reference):
    pairs = match_reference(evaluation, reference)
    assert [(a.label, b.label) for a, b in pairs] == [("L1", "L1"), ("L2", "L2")]


def test_records_validation():
    with pytest.raises(InputError, match="missing column 'tau_kpa'"):
        validate_records(pd.DataFrame({"time_s": [0.0]}))
    with pytest.raises(InputError, match="'time_s' or 'shear_displacement_mm'"):
        validate_records(pd.DataFrame({"tau_kpa": [1.0]}))
    with pytest.raises(InputError, match=r"row 1, column 'tau_kpa'"):
        validate_records(pd.DataFrame({"time_s": [0.0, 1.0], "tau_kpa": [1.0, "x"]}))


def test_out_path_that_is_a_file_is_refused(tmp_path, evaluation):
    target = tmp_path / "report"
    target.write_text("not a folder")
    with pytest.raises(InputError, match="not a folder"):
        write_report(target, evaluation, png=False)


def test_tables_without_curved_fit_or_intervals():
    from shearlab.analysis import EvaluationOptions

    bare = evaluate_test(LAB, EvaluationOptions(ci_method="none", curved_model=None))
    table = flow_properties_frame(bare)
    assert table["ci_sigma_c_kpa_low"].isna().all() and table["ws_sigma_c_kpa"].isna().all()
    assert len(shear_points_frame(bare)) == 15


def test_every_table_cell_text_fits_its_cell(evaluation):
    # a run's long facts (the test's stresses, the card's reference) ran off the page's edge
    long_facts = dict(RUN_FACTS, test="yield locus (points from one saved preshear): sigma_pre 38.7 kPa, "
                      "sigma_sh 9.675, 15.48, 21.285, 27.09, 30.96 kPa",
                      reference="consolidation_stress_kpa 38.7, jenike_internal_friction_deg 46.7, "
                      "dem_internal_friction_deg 44.8, moisture_content_percent 8.0, bulk_density 1350-1797")
    pages = build_report_pages(evaluation, run_facts=long_facts, material_name=MATERIAL)
    tables = 0
    for name, fig in pages:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        renderer = FigureCanvasAgg(fig).get_renderer()
        fig.draw(renderer)  # lays the tables out
        for ax in fig.axes:
            for table in ax.tables:
                tables += 1
                for (row, col), cell in table.get_celld().items():
                    text = cell.get_text()
                    if not text.get_text():
                        continue
                    box, inside = text.get_window_extent(renderer), cell.get_window_extent(renderer)
                    assert box.width <= inside.width + 1.0, f"{name}: cell ({row}, {col}) {text.get_text()!r}"
                    assert box.height <= inside.height + 1.0, f"{name}: cell ({row}, {col}) {text.get_text()!r}"
        if name == "run facts":
            cells = [c.get_text().get_text() for ax in fig.axes for t in ax.tables for c in t.get_celld().values()]
            assert any("\n" in c and "30.96 kPa" in c for c in cells)  # wrapped, nothing cut
    assert tables >= 4


def test_stage_styles_tell_the_astm_sequence_apart():
    from shearlab.report.figures import stage_styles
    stages = ["fill", "consolidate", "preshear-0"]
    for k in range(1, 6):
        stages += [f"unload-{k}", f"shear-{k}", f"preshear-{k}"]
    styles = stage_styles(stages)
    shear_colours = [styles[f"shear-{k}"][0] for k in range(1, 6)]
    assert len(set(shear_colours)) == 5  # 18 stages, yet every point its own colour
    assert {styles[f"preshear-{k}"][0] for k in range(6)} == {"k"}
    assert not set(shear_colours) & {styles["fill"][0], styles["consolidate"][0], "k"}
    for k in range(1, 6):  # an unloading in its point's colour, dashed
        assert styles[f"unload-{k}"][:2] == (styles[f"shear-{k}"][0], "--")
    legend = [entry for _, _, entry in styles.values() if entry is not None]
    assert len(legend) == len(set(legend)) == 9  # fill, consolidate, preshear, unload, 5 shears
    # unnumbered or unknown stages take the palette in order, each its own entry
    plain = stage_styles(["preshear", "shear", "relax"])
    assert plain["preshear"][0] == "k" and plain["shear"][0] != plain["relax"][0]
    assert [entry for _, _, entry in plain.values()] == ["preshear", "shear", "relax"]
