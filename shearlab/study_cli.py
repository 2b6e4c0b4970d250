"""``shearlab study CARD``: error against run time over a ladder of fidelities."""

from __future__ import annotations

from pathlib import Path

import typer

from shearlab.errors import InputError, SimulationError
from shearlab.run_cli import _fail

DEFAULT_PROTOCOL = Path(__file__).resolve().parents[1] / "protocols" / "saved-preshear.yaml"


def study_command(
    card: Path = typer.Argument(..., help="material card (YAML)"),
    fidelities: str = typer.Option("quick,standard,fine", help="rungs, quickest first, finest last (names or files)"),
    replicas: str = typer.Option(None, help="seeds per rung: one count, or per rung as quick=5,standard=1 "
                                            "(default: each fidelity's replicas)"),
    adopt: list[Path] = typer.Option(None, "--adopt", help="a finished shearlab run folder to take as one of "
                                                           "the study's runs instead of rerunning it (repeatable)"),
    protocol: Path = typer.Option(DEFAULT_PROTOCOL, help="protocol file (YAML)"),
    out: Path = typer.Option(None, help="output folder (default runs/study-<card>)"),
    jobs: int = typer.Option(1, help="local processes for the independent runs"),
    scheduler: str = typer.Option(None, help="Dask scheduler address (tcp://host:8786) for the runs"),
    sigma_pre_kpa: float = typer.Option(None, help="consolidation stress, overriding the protocol's"),
    tolerance_deg: float = typer.Option(1.0, help="allowed error of φlin and φe against the finest rung [°]"),
    tolerance_rel: float = typer.Option(0.10, help="allowed relative error of τc and σc against the finest rung"),
    run_reports: bool = typer.Option(True, help="write each run's report.pdf and figures (6-13 s a run; "
                                                "the data files are written either way)"),
) -> None:
    """Run a fidelity ladder with replicas; table, plot and the recommended fidelity."""
    from shearlab.fidelity import Fidelity
    from shearlab.material import Material
    from shearlab.protocol import load_protocol
    from shearlab.study import Tolerances, run_study

    try:
        material = Material.from_yaml(card)
        test = load_protocol(protocol, material, sigma_pre_kpa=sigma_pre_kpa)
        ladder = [Fidelity.load(name.strip()) for name in fidelities.split(",") if name.strip()]
        tolerances = Tolerances(tolerance_deg, tolerance_rel)
        out = out or Path("runs") / f"study-{card.stem}"

        def progress(key, row):
            if row.get("stopped"):
                typer.echo(f"  {key[0]} seed {key[1]}: stopped after {row['wall_time_s']:.0f} s: {row['stopped']}")
                return
            typer.echo(f"  {key[0]} seed {key[1]}: {row['wall_time_s']:.0f} s, φe {row['phi_e_deg']:.1f}°, "
                       f"τc {row['tau_c_kpa']:.2f} kPa")

        typer.echo(f"shearlab study: {material.name} | {test.name} at σ_pre = {test.sigma_pre_kpa} kPa | "
                   f"{' < '.join(f.name for f in ladder)} | out {out}")
        result = run_study(material, test, ladder, replicas=replicas, out=out, jobs=jobs,
                           scheduler=scheduler, tolerances=tolerances, progress=progress, adopt=adopt or (),
                           run_reports=run_reports)
    except InputError as error:
        _fail(str(error))
    except SimulationError as error:
        _fail(f"the study stopped: {error} (finished runs are kept in {out}; run the same command "
              f"again to continue)", code=3)
    typer.echo(result.markdown())
    typer.echo(f"written: {out / 'study.md'}, study.csv, study_runs.csv, study.png, error_estimates.json")
