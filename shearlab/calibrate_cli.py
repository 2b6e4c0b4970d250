"""``shearlab calibrate CARD --target REF``: the card parameters that reproduce a laboratory locus."""

from __future__ import annotations

from pathlib import Path

import typer

from shearlab.errors import InputError, SimulationError
from shearlab.run_cli import _fail

DEFAULT_PROTOCOL = Path(__file__).resolve().parents[1] / "protocols" / "saved-preshear.yaml"


def calibrate_command(
    card: Path = typer.Argument(..., help="material card (YAML)"),
    target: str = typer.Option(..., help="laboratory CSV (shearlab evaluate format) or values: "
                                         "phi_lin_deg=46.7[,phi_e_deg=…,tau_c_kpa=…,rho_b_kg_m3=…,sigma_pre_kpa=…]"),
    parameters: str = typer.Option("k_adh", help="parameters to search: k_adh, mu_r, mu_s, phi_f (Luding's plastic limit) (comma separated)"),
    match: str = typer.Option(None, help="outputs to match (default: all the target gives): "
                                         "phi_lin_deg, phi_e_deg, tau_c_kpa, rho_b_kg_m3"),
    bounds: str = typer.Option(None, help="search bounds in card units, e.g. k_adh=1e8:2e9,mu_r=0:0.6 "
                                          "(default: k_adh card/10 … ×10, mu_r 0 … 1, mu_s 0.05 … 1.5, phi_f 1e-4 … 1e-2)"),
    fidelity: str = typer.Option("quick", help="quick, standard, fine, or a fidelity YAML file"),
    protocol: Path = typer.Option(DEFAULT_PROTOCOL, help="protocol file (YAML)"),
    sigma_pre_kpa: float = typer.Option(None, help="consolidation stress (default: the target's, else the card's)"),
    tolerance_deg: float = typer.Option(1.0, help="allowed error of the angles [°]"),
    tolerance_rel: float = typer.Option(0.10, help="allowed relative error of τc and ρb"),
    max_evaluations: int = typer.Option(10, help="most runs of the search"),
    replicas: int = typer.Option(2, help="more seeds run at the final point"),
    search_replicas: int = typer.Option(1, help="seeds averaged at every point of the search (noise / √n)"),
    slope_probe: bool = typer.Option(True, help="when the card's value meets the target at once, run one "
                                                "more point per parameter to measure the slope its "
                                                "uncertainty needs"),
    final: str = typer.Option("line", help="the calibrated value: 'line' (where the line through every "
                                           "run of the search meets the target, when it does so between "
                                           "the runs) or 'search' (the search's best point)"),
    seed: int = typer.Option(1, help="first seed of the search's runs"),
    jobs: int = typer.Option(1, help="parallel processes for the shear points of each run"),
    parallel_runs: int = typer.Option(1, help="runs of one point (its seeds, the final point's replicas) at "
                                              "once, each a process with one engine thread"),
    scheduler: str = typer.Option(None, help="Dask scheduler address (tcp://host:8786) for those runs"),
    out: Path = typer.Option(None, help="output folder (default runs/calibrate-<card>)"),
    run_reports: bool = typer.Option(True, help="write each run's report.pdf and figures (6-13 s a run; "
                                                "the data files are written either way)"),
) -> None:
    """Search card parameters until the simulated yield locus matches a target; write the
    calibrated card, every evaluation and a comparison report."""
    from shearlab.calibrate import (
        CalibrationTarget,
        calibrate,
        check_search_options,
        parameters_for,
        parse_bounds,
    )
    from shearlab.fidelity import Fidelity
    from shearlab.material import Material
    from shearlab.protocol import load_protocol

    out = out or Path("runs") / f"calibrate-{card.stem}"
    try:
        check_search_options(max_evaluations, replicas, tolerance_deg, tolerance_rel, search_replicas, final)
        material = Material.from_yaml(card)
        matched = [m.strip() for m in match.split(",") if m.strip()] if match else None
        ref = material.reference
        card_pre = None if ref is None or ref.consolidation_stress_pa is None else ref.consolidation_stress_pa / 1e3
        goal = CalibrationTarget.parse(target, sigma_pre_kpa if sigma_pre_kpa is not None else card_pre, matched)
        test = load_protocol(protocol, material, sigma_pre_kpa=goal.sigma_pre_kpa)
        names = [p.strip() for p in parameters.split(",") if p.strip()]
        searched = parameters_for(material, names, parse_bounds(bounds))
        level = Fidelity.load(fidelity)
        typer.echo(f"shearlab calibrate: {material.name} | {', '.join(names)} | target "
                   f"{', '.join(f'{k} {v:g}' for k, v in goal.values.items())} at σ_pre {goal.sigma_pre_kpa:g} kPa "
                   f"({goal.source}) | {level.name} fidelity | out {out}")

        def progress(row):
            shown = ", ".join(f"{n} {row[n]:.4g}" for n in names)
            typer.echo(f"  run {row['index']:2d} ({row['role']}, seed {row['seed']}): {shown} → φlin "
                       f"{row['phi_lin_deg']:.1f}°, φe {row['phi_e_deg']:.1f}°, τc {row['tau_c_kpa']:.2f} kPa "
                       f"({row['wall_time_s']:.0f} s)")

        result = calibrate(material, test, goal, searched, level, out=out, angle_deg=tolerance_deg,
                           relative=tolerance_rel, max_evaluations=max_evaluations, replicas=replicas,
                           seed=seed, jobs=jobs, search_replicas=search_replicas, slope_probe=slope_probe,
                           final_from=final, parallel_runs=parallel_runs, scheduler=scheduler,
                           progress=progress, run_reports=run_reports)
    except InputError as error:
        _fail(str(error))
    except SimulationError as error:
        _fail(f"calibration stopped: {error} (finished runs are kept in {out}; the same command continues)",
              code=3)
    for name, value in result.parameters.items():
        u = result.uncertainty[name]
        source = (" from the line through the runs at the search's points" if result.facts["final_from"] == "line"
                  else " (the search's best point)")
        typer.echo(f"{name} = {value:.4g}" + ("" if u is None else f" ± {u:.2g}") + f" (SI){source}")
    seeds = len(result.replicas)
    if search_replicas > 1:
        typer.echo(f"  search's best point (mean of {search_replicas} seeds): " + ", ".join(
            f"{n} {v:.2f}" for n, v in result.facts["search_point"].items()))
    for name, rep in result.facts["replicas"].items():
        spread = f" ± {rep['spread']:.2f} over {seeds} seeds" if seeds > 1 else " (one seed: no spread; --replicas)"
        inside = result.facts["target_inside_final_interval"].get(name)
        typer.echo(f"  {name}: {rep['mean']:.2f}{spread}"
                   + (f" (target {goal.values[name]:g})" if name in goal.values else "")
                   + ("" if inside is None else f"; 95 % of the mean [{rep['low_95']:.2f}, {rep['high_95']:.2f}], "
                      f"the target {'inside' if inside else 'outside'}"))
    flagged = result.facts["final_point_flagged"]
    if flagged["shear_tau_above_preshear"]:
        clean = result.facts["replicas_without_flagged"]["phi_e_deg"]
        typer.echo(f"  {flagged['shear_tau_above_preshear']} of {flagged['runs']} loci at the final point have a shear "
                   f"point above the preshear τ (φe high there); without them φe "
                   + ("has no run" if clean["mean"] is None else f"{clean['mean']:.2f}"
                      + ("" if clean["spread"] is None else f" ± {clean['spread']:.2f}")))
    line = result.facts.get("line_through_all_runs")
    if line is not None:
        (name, _value), = result.parameters.items()
        typer.echo(f"  line through all {line['runs']} runs: {name} = {line['value']:.4g} [95 %: {line['low']:.3g}, "
                   f"{line['high']:.3g}]" + ("" if line["inside_runs"] else " (outside the runs: an extrapolation)"))
    typer.echo(("converged" if result.converged else "NOT converged") + (f": {result.message}" if result.message else ""))
    typer.echo(f"written: {out / 'calibrated.yaml'}, evaluations.csv, calibration.json, comparison.pdf")
    if not result.converged:
        raise typer.Exit(1)
