"""The transfer-chute report: ``report.pdf`` (A4 portrait pages, matplotlib) and PNG figures.

Pages: (1) the run (card, scene, fidelity, time step, particle-steps, wall time, error
estimate) and the mass balance; mass flow in and out against time; (2) hold-up and build-up
per plate against time; (3) the agglomerates: cluster size distribution at the last snapshot
and the largest clusters over time; (4) side and top views of the last state. Rendered in
memory first, so a failure writes nothing.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

A4 = (8.27, 11.69)


def _rate(records, column: str) -> np.ndarray:
    t = records.time_s.to_numpy()
    m = records[column].to_numpy()
    return np.gradient(m, t) if len(t) > 1 else np.zeros_like(m)


def _facts_page(result) -> Figure:
    f = result.facts
    rec = result.records
    fig = Figure(figsize=A4)
    fig.text(0.08, 0.95, f"shearlab transfer chute: {f['material']}", fontsize=14, weight="bold")
    last = rec.iloc[-1] if len(rec) else None
    lines = [
        f"scene: {f['scene']} ({f['scene_file']})",
        f"card: {f['card']}",
        f"fidelity: {f['fidelity']['name']} (stiffness × {f['fidelity']['stiffness_scale']:g}, "
        f"dt safety {f['fidelity']['dt_safety']:g}); error estimate: {f['error_estimate']}",
        f"simulated {f['duration_s']:.3g} s in {f['steps']} steps of {f['dt_s']:.3e} s; "
        f"{f['particle_steps']:.3g} particle-steps; wall time {f['wall_time_s']:.0f} s "
        f"({f['particle_steps'] / max(f['wall_time_s'], 1e-9) / 1e6:.2f} M particle-steps/s)",
        f"compiled physics: " + ", ".join(k if v is True else f"{k} {v}" for k, v in f["physics"].items()
                                            if v is not False),
    ]
    if last is not None:
        lines += [
            f"inflow set {f['mass_rate_set_kg_s']:g} kg/s; inserted {last.inserted_kg:.3f} kg "
            f"({f['particles_inserted']} particles), removed {last.removed_kg:.3f} kg, in the scene "
            f"{last.in_scene_kg:.3f} kg, still owed {last.owed_kg:.4f} kg",
            f"mass balance: inserted − removed − in scene = "
            f"{last.inserted_kg - last.removed_kg - last.in_scene_kg:.2e} kg",
        ]
    if len(rec):
        lines.append("per plate: hold-up at the end / build-up at the end / largest build-up in the second half [kg]")
        for row in plate_summary(rec):
            lines.append(f"  {row['plate']:<18} {row['holdup_end_kg']:8.4f}" + (
                f" / {row['buildup_end_kg']:8.4f} / {row['buildup_max_second_half_kg']:8.4f}"
                if "buildup_end_kg" in row else "   (belt)"))
    cl = result.clusters
    if len(cl):
        last = cl[cl.time_s == cl.time_s.max()]
        multi = last[last.particles >= 2]
        lines.append(f"agglomerates at the end: {len(multi)} clusters of 2 or more particles holding "
                     f"{multi.mass_kg.sum() / max(last.mass_kg.sum(), 1e-300):.3f} of the mass; the largest "
                     f"{int(last.particles.max())} particles ({last.equivalent_radius_mm.max():.1f} mm)")
    for k, line in enumerate(lines):
        fig.text(0.08, 0.91 - 0.02 * k, line, fontsize=7, family="monospace")
    ax = fig.add_axes([0.12, 0.08, 0.8, 0.4])
    if len(rec):
        ax.plot(rec.time_s, _rate(rec, "inserted_kg"), label="in (inflow)")
        ax.plot(rec.time_s, _rate(rec, "removed_kg"), label="out (deleted off the belt)")
        ax.plot(rec.time_s, rec.in_scene_kg, "--", color="0.4", label="in the scene [kg]")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("mass flow [kg/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("mass flow in and out", fontsize=10)
    return fig


def _plates(records) -> list[str]:
    return [c[len("holdup_"):-3] for c in records.columns if c.startswith("holdup_")]


def plate_summary(records) -> list[dict]:
    """Per plate: hold-up at the end, and build-up at the end and its largest value over the
    second half of the run (kg)."""
    half = records[records.time_s >= 0.5 * records.time_s.max()]
    rows = []
    for name in _plates(records):
        row = {"plate": name, "holdup_end_kg": float(records[f"holdup_{name}_kg"].iloc[-1])}
        if f"buildup_{name}_kg" in records:
            row["buildup_end_kg"] = float(records[f"buildup_{name}_kg"].iloc[-1])
            row["buildup_max_second_half_kg"] = float(half[f"buildup_{name}_kg"].max())
        rows.append(row)
    return rows


def _two_panels() -> tuple[Figure, object, object]:
    fig = Figure(figsize=A4)
    return fig, fig.add_axes([0.12, 0.56, 0.8, 0.36]), fig.add_axes([0.12, 0.1, 0.8, 0.36])


def _plates_page(result) -> Figure:
    rec = result.records
    fig, ax1, ax2 = _two_panels()
    for k, name in enumerate(_plates(rec)):  # one colour per plate on both panels
        ax1.plot(rec.time_s, rec[f"holdup_{name}_kg"], color=f"C{k % 10}", label=name)
        if f"buildup_{name}_kg" in rec:
            ax2.plot(rec.time_s, rec[f"buildup_{name}_kg"], color=f"C{k % 10}", label=name)
    ax1.set_title("hold-up: mass touching each plate [kg]", fontsize=10)
    ax2.set_title("build-up: ore at rest on plates that are not belts, with what is bonded to it [kg]", fontsize=10)
    for ax in (ax1, ax2):
        ax.set_xlabel("time [s]")
        ax.set_ylabel("mass [kg]")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7, ncol=2)
    return fig


def _clusters_page(result) -> Figure:
    cl = result.clusters
    fig, ax1, ax2 = _two_panels()
    if len(cl):
        t_last = cl.time_s.max()
        last = cl[cl.time_s == t_last]
        sizes = last.particles.to_numpy()
        bins = np.unique(np.round(np.logspace(0, np.log10(max(sizes.max(), 2)) + 0.01, 20)))
        ax1.hist(sizes, bins=np.append(bins, bins[-1] + 1), weights=last.mass_kg, color="C0")
        ax1.set_xscale("log")
        singles = float(last.mass_kg[last.particles == 1].sum()) / max(float(last.mass_kg.sum()), 1e-300)
        ax1.set_title(f"cluster sizes at t = {t_last:.3g} s: {len(last)} clusters; mass fraction of single "
                      f"particles {singles:.3f}; largest {int(sizes.max())} particles", fontsize=9)
        by_time = cl.groupby("time_s")
        ax2.plot(by_time.particles.max().index, by_time.particles.max().values, "o-", label="largest cluster")
        multi = by_time.particles.apply(lambda s: (s >= 2).sum())
        ax2.plot(multi.index, multi.values, "s-", label="clusters of ≥ 2")
        ax2.legend(fontsize=8)
    ax1.set_xlabel("particles per cluster")
    ax1.set_ylabel("mass [kg]")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("count")
    ax2.set_title("agglomerates over time (bonded: touching under an adhesive law)", fontsize=9)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    return fig


def _views_page(result) -> Figure:
    fig = Figure(figsize=A4)
    ax1 = fig.add_axes([0.1, 0.55, 0.85, 0.38])
    ax2 = fig.add_axes([0.1, 0.08, 0.85, 0.38])
    for plate in result.facts.get("plates_m", []):
        corners = np.array(plate)
        ax1.plot(corners[:, 0], corners[:, 2], "-", color="0.3", lw=1)
        ax2.plot(corners[:, 0], corners[:, 1], "-", color="0.7", lw=0.8)
    final = result.final
    if final is not None and len(final):
        points = ax1.scatter(final.x_m, final.z_m, s=1.5, c=final.speed_m_s, cmap="viridis")
        fig.colorbar(points, ax=ax1, label="speed [m/s]", shrink=0.7)
        ax2.scatter(final.x_m, final.y_m, s=1.5, color="C1")
    elif result.out is not None and sorted((result.out / "snapshots").glob("particles_*.vtk")):
        from shearlab.vtk import read_particles_vtk  # a report redrawn from a finished run's files

        pos = read_particles_vtk(sorted((result.out / "snapshots").glob("particles_*.vtk"))[-1])["pos"]
        ax1.scatter(pos[:, 0], pos[:, 2], s=1.5, color="C0")
        ax2.scatter(pos[:, 0], pos[:, 1], s=1.5, color="C1")
    ax1.set_title(f"side view (x–z) at the end, t = {result.facts['duration_s']:.3g} s", fontsize=9)
    ax2.set_title("top view (x–y)", fontsize=9)
    for ax in (ax1, ax2):
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    ax1.set_ylabel("z [m]")
    ax2.set_ylabel("y [m]")
    return fig


def write_chute_report(result, path: Path) -> Path:
    """Write ``report.pdf`` (and ``flow.png``, ``plates.png``, ``clusters.png`` beside it)."""
    matplotlib.use("Agg")
    pages = [_facts_page(result), _plates_page(result), _clusters_page(result), _views_page(result)]
    buffer = io.BytesIO()
    with PdfPages(buffer) as pdf:
        for fig in pages:
            pdf.savefig(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    for fig, name in zip(pages[:3], ("flow.png", "plates.png", "clusters.png")):
        fig.savefig(path.parent / name, dpi=90)
    path.write_bytes(buffer.getvalue())
    return path
