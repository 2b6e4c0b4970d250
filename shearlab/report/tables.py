"""CSV tables of an evaluation: ``flow_properties.csv`` and ``shear_points.csv``.

``flow_properties.csv`` has one row per locus with the keys of the JSON locus objects
(``shearlab evaluate --json``); nested values are flattened: ``flags`` becomes the flag codes
joined by ``;`` (and ``flag_messages``), ``ci`` becomes ``ci_<quantity>_low`` /
``ci_<quantity>_high``, ``curved`` becomes ``ws_<key>`` (Warren Spring fit; ``ws_flags`` its flag codes, e.g.
``ws_degenerate``).

``shear_points.csv`` has one row per point: the measured σ, τ, their ratio to σpre, the
linearised locus at that σ and the residual, and whether the point was fitted.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from shearlab.analysis.evaluation import ShearTestEvaluation
from shearlab.analysis.uncertainty import CI_QUANTITIES

__all__ = [
    "flow_properties_frame",
    "frame_to_csv_text",
    "shear_points_frame",
    "write_flow_properties_csv",
    "write_shear_points_csv",
]

_WS_KEYS = ("cohesion_kpa", "tensile_strength_kpa", "exponent_n", "r2", "sigma_c_kpa", "sigma_1_kpa",
            "sigma_2_kpa", "phi_e_deg", "phi_end_deg", "ffc")


def flow_properties_frame(evaluation: ShearTestEvaluation) -> pd.DataFrame:
    """One row per locus, in the JSON keys (flattened as described in the module docstring)."""
    rows = []
    for locus in evaluation.loci:
        d = locus.to_dict()
        flags = d.pop("flags")
        ci = d.pop("ci")
        curved = d.pop("curved")
        row = dict(d)
        row["flags"] = ";".join(f["code"] for f in flags)
        row["flag_messages"] = " | ".join(f["message"] for f in flags)
        for quantity in CI_QUANTITIES:
            low, high = (ci[quantity] if ci else (None, None))
            row[f"ci_{quantity}_low"] = low
            row[f"ci_{quantity}_high"] = high
        row["ci_level"] = ci["level"] if ci else None
        row["ci_method"] = ci["method"] if ci else None
        for key in _WS_KEYS:
            row[f"ws_{key}"] = curved[key] if curved else None
        row["ws_flags"] = ";".join(f["code"] for f in curved["flags"]) if curved else None
        rows.append(row)
    return pd.DataFrame(rows)


def shear_points_frame(evaluation: ShearTestEvaluation) -> pd.DataFrame:
    """One row per measured point (preshear point first in each locus)."""
    rows = []
    for locus in evaluation.loci:
        data = locus.data
        include_pre = locus.options.include_preshear
        points = [("preshear", data.sigma_pre_kpa, data.tau_pre_kpa, include_pre)]
        points += [("shear", s, t, True) for s, t in zip(data.sigma_sh_kpa, data.tau_sh_kpa)]
        for kind, sigma, tau, fitted in points:
            tau_line = float(locus.locus_tau(sigma))
            rows.append({
                "locus": locus.label,
                "kind": kind,
                "sigma_kpa": sigma,
                "tau_kpa": tau,
                "sigma_over_sigma_pre": sigma / data.sigma_pre_kpa,
                "tau_locus_kpa": tau_line,
                "residual_kpa": tau - tau_line,
                "in_fit": fitted,
                "n_preshear_rows": data.n_preshear_rows if kind == "preshear" else None,
                "rho_b_kg_m3": data.rho_b_kg_m3,
                "wall_friction_deg": data.wall_friction_deg,
            })
    return pd.DataFrame(rows)


def frame_to_csv_text(frame: pd.DataFrame) -> str:
    """CSV text with 6 significant digits, infinities as empty cells, ``\\n`` line ends."""
    buffer = io.StringIO()
    frame.replace([np.inf, -np.inf], np.nan).to_csv(buffer, index=False, float_format="%.6g", lineterminator="\n")
    return buffer.getvalue()


def write_flow_properties_csv(path: str | Path, evaluation: ShearTestEvaluation) -> Path:
    """Write ``flow_properties.csv`` (infinite ffc as an empty cell; see the ``flags``)."""
    path = Path(path)
    path.write_text(frame_to_csv_text(flow_properties_frame(evaluation)), encoding="utf-8")
    return path


def write_shear_points_csv(path: str | Path, evaluation: ShearTestEvaluation) -> Path:
    """Write ``shear_points.csv``."""
    path = Path(path)
    path.write_text(frame_to_csv_text(shear_points_frame(evaluation)), encoding="utf-8")
    return path
