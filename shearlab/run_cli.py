"""``shearlab run CARD``: a virtual ASTM D6773 test of a material card, with progress and report."""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import typer

from shearlab.errors import InputError, SimulationError

DEFAULT_PROTOCOL = Path(__file__).resolve().parents[1] / "protocols" / "astm-d6773.yaml"


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


class _StageProgress:
    """One rich progress bar per stage (plain lines when stdout is not a terminal)."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.console = Console(stderr=False)
        self.live = self.console.is_terminal
        self.progress = Progress(TextColumn("{task.description:<14}"), BarColumn(), TextColumn("{task.fields[status]}"),
                                 TimeElapsedColumn(), console=self.console, disable=not self.live)
        self.tasks: dict[str, int] = {}
        self.last_line = 0.0

    def __enter__(self):
        self.progress.__enter__()
        return self

    def __exit__(self, *exc):
        self.progress.__exit__(*exc)

    def __call__(self, label: str, fraction: float, status: str) -> None:
        if label not in self.tasks:
            if not self.live:
                typer.echo(f"stage {label} ...")
            self.tasks[label] = self.progress.add_task(label, total=1.0, status="")
        self.progress.update(self.tasks[label], completed=fraction, status=status)
        if not self.live and (time.monotonic() - self.last_line > 5.0 or fraction >= 1.0):
            self.last_line = time.monotonic()
            typer.echo(f"  {label}: {100 * fraction:5.1f} %  {status}")


def run_command(
    card: Path = typer.Argument(..., help="material card (YAML)"),
    protocol: Path = typer.Option(DEFAULT_PROTOCOL, help="protocol file (YAML)"),
    fidelity: str = typer.Option("quick", help="quick, standard, standard-sector, fine, or a fidelity YAML file"),
    out: Path = typer.Option(None, help="output folder (default runs/<card>-<fidelity>)"),
    jobs: int = typer.Option(1, help="parallel processes for independent shear points"),
    resume: bool = typer.Option(False, help="continue an interrupted run in --out"),
    seed: int = typer.Option(1, help="random seed of the filling"),
    sigma_pre_kpa: float = typer.Option(None, help="consolidation stress, overriding the protocol's"),
    scheduler: str = typer.Option(None, help="Dask scheduler address (tcp://host:8786) for the shear points"),
    threads: int = typer.Option(None, help="engine threads per run (default: the fidelity's, else every core); "
                                           "1 when other runs share the machine"),
) -> None:
    """Run a virtual Schulze ring shear test (ASTM D6773) and write its report.

    Engine threads: the force loops spin at OpenMP barriers, which is fastest on free cores
    and ruinous on busy ones (measured on 2 cores beside three busy processes: 31 steps/s
    with 2 threads against 8000 with 1). Beside other runs, pass ``--threads 1``."""
    from shearlab.engine.jit import check_threads
    from shearlab.fidelity import Fidelity
    from shearlab.material import Material
    from shearlab.protocol import load_protocol
    from shearlab.study import error_estimate_for
    from shearlab.tasks import check_scheduler

    try:  # everything the run needs is read and checked before anything is compiled
        material = Material.from_yaml(card)
        test = load_protocol(protocol, material, sigma_pre_kpa=sigma_pre_kpa)
        fid = Fidelity.load(fidelity)
        if threads is not None:
            check_threads(threads, "--threads")  # before a resumed scene would cap it silently
            fid = dataclasses.replace(fid, threads=threads)
        if out is None:
            out = Path("runs") / f"{card.stem}-{fid.name}"
        if not (1 <= jobs <= 64):
            raise InputError(f"--jobs = {jobs}: allowed 1 … 64")
        check_scheduler(scheduler)
    except InputError as error:
        _fail(str(error))
    stresses = ", ".join(f"{locus.sigma_pre_kpa:g}" for locus in getattr(test, "loci", [test]))
    typer.echo(f"shearlab run: {material.name} | {test.name} ({test.mode}) at σ_pre = "
               f"{stresses} kPa | {fid.name} fidelity | out {out}")
    # before the wait: how wrong this fidelity was measured to be, and what its runs cost
    typer.echo(f"error estimate: {error_estimate_for(fid, material)}")
    try:
        with _StageProgress() as progress:
            result = test.run(material, fid.cell, fid, out=out, seed=seed, jobs=jobs, resume=resume,
                              progress=progress, scheduler=scheduler)
    except InputError as error:
        _fail(str(error))
    except SimulationError as error:
        _fail(f"the run stopped: {error} (finished stages are kept in {out}; continue with --resume "
              f"after the fix)", code=3)
    facts = result.facts
    if hasattr(result, "loci"):  # a flow function
        typer.echo(f"done in {facts['wall_time_s']:.0f} s: {len(result.loci)} loci")
        for locus_result in result.loci:
            _echo_locus(locus_result.test.sigma_pre_kpa, locus_result.locus, locus_result.facts)
        ff = result.flow_function
        if ff is not None and ff.linear is not None:
            typer.echo(f"flow function: sigma_c = {ff.linear.slope:.3f} sigma_1 + {ff.linear.intercept_kpa:.2f} kPa")
        typer.echo(f"report: {out / 'report.pdf'}")
        sys.stdout.flush()
        return
    typer.echo(f"done in {facts['wall_time_s']:.0f} s: {facts['particles']} particles, {facts['steps']} steps, "
               f"inertial number {facts['inertial_number']:.1e}")
    _echo_locus(test.sigma_pre_kpa, result.locus, facts)
    if result.locus is not None:
        typer.echo(f"report: {out / 'report.pdf'}")
    sys.stdout.flush()


def _echo_locus(sigma_pre_kpa: float, locus, facts: dict) -> None:
    if locus is None:
        typer.echo(f"sigma_pre {sigma_pre_kpa:g} kPa: no yield locus: {facts.get('note', '')}")
        return
    typer.echo(f"sigma_pre {sigma_pre_kpa:g} kPa: phi_e = {locus.phi_e_deg:.1f} deg, phi_lin = {locus.phi_lin_deg:.1f} deg, "
               f"tau_c = {locus.tau_c_kpa:.2f} kPa, sigma_c = {locus.sigma_c_kpa:.2f} kPa, "
               f"sigma_1 = {locus.sigma_1_kpa:.2f} kPa, ffc = {locus.ffc if locus.ffc is None else round(locus.ffc, 2)}")
