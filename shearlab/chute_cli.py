"""``shearlab chute CARD``: the transfer-chute scene with progress, checkpoints and report."""

from __future__ import annotations

from pathlib import Path

import typer

from shearlab.errors import InputError, SimulationError
from shearlab.run_cli import _StageProgress, _fail


def chute_command(
    card: Path = typer.Argument(..., help="material card (YAML)"),
    scene: Path = typer.Option(None, help="chute scene file (default protocols/transfer-chute.yaml)"),
    fidelity: str = typer.Option("quick", help="a fidelity the scene file defines (quick, standard, fine)"),
    out: Path = typer.Option(None, help="output folder (default runs/chute-<card>-<fidelity>)"),
    resume: bool = typer.Option(False, help="continue an interrupted run in --out"),
    seed: int = typer.Option(1, help="seed of the inflow"),
    threads: int = typer.Option(None, help="engine threads (default: all; 1 beside other busy processes)"),
) -> None:
    """Feed the card's ore through a belt-to-belt transfer chute; write the mass flows, the
    hold-up and build-up per plate, the agglomerates, VTK snapshots and a report."""
    from shearlab.chute import DEFAULT_SCENE, ChuteScene, run_chute
    from shearlab.chute_fidelity import chute_error_estimate
    from shearlab.engine.jit import check_threads
    from shearlab.material import Material

    if scene is None:  # shown relative to where the user stands, as the card is
        try:
            scene = DEFAULT_SCENE.relative_to(Path.cwd())
        except ValueError:
            scene = DEFAULT_SCENE
    out = out or Path("runs") / f"chute-{card.stem}-{fidelity}"
    try:
        material = Material.from_yaml(card)
        spec = ChuteScene.from_yaml(scene)
        fid = spec.fidelity(fidelity)
        if threads is not None:
            check_threads(threads, "--threads")
        typer.echo(f"shearlab chute: {material.name} | {spec.name} | {fid.name} fidelity "
                   f"(stiffness × {fid.stiffness_scale:g}) | out {out}")
        # before the wait: how wrong this fidelity was measured to be, and what its runs cost
        typer.echo(f"error estimate: {chute_error_estimate(fid.name, material.name, spec.name)}")
        with _StageProgress() as bar:
            def progress(fraction, row):
                bar("chute", fraction, f"t {row['time_s']:.3f} s, {row['particles']} particles, "
                                       f"out {row['removed_kg']:.2f} kg")

            result = run_chute(material, spec, fidelity, out=out, seed=seed, resume=resume, threads=threads,
                               progress=progress)
    except InputError as error:
        _fail(str(error))
    except SimulationError as error:
        _fail(f"chute stopped: {error} (finished intervals are kept in {out / 'checkpoint.pkl'}; "
              f"--resume continues after the fix)", code=3)
    f = result.facts
    last = result.records.iloc[-1]
    typer.echo(f"simulated {f['duration_s']:.3g} s: in {last.inserted_kg:.3f} kg, out {last.removed_kg:.3f} kg, "
               f"in the scene {last.in_scene_kg:.3f} kg; wall time {f['wall_time_s']:.0f} s")
    build = {c[len('buildup_'):-3]: last[c] for c in result.records.columns if c.startswith("buildup_")}
    typer.echo("build-up [kg]: " + ", ".join(f"{k} {v:.3f}" for k, v in build.items()))
    if len(result.clusters):
        cl = result.clusters[result.clusters.time_s == result.clusters.time_s.max()]
        typer.echo(f"clusters at the end: {len(cl)}, largest {int(cl.particles.max())} particles "
                   f"({cl.equivalent_radius_mm.max():.1f} mm equivalent radius)")
    typer.echo(f"written: {out / 'report.pdf'}, flow.csv, clusters.csv, run.json, snapshots/")
