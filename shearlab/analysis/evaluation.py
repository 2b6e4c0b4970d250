"""A whole shear test: every locus, the flow function and the hopper design, in one result.

>>> from shearlab.analysis import LocusData, evaluate_test
>>> loci = [
...     LocusData("A", 2.0, 1.55, (0.6, 1.0, 1.6), (0.80, 1.02, 1.36), rho_b_kg_m3=1580, wall_friction_deg=24),
...     LocusData("B", 5.0, 3.25, (1.5, 2.5, 4.0), (1.66, 2.18, 2.95), rho_b_kg_m3=1650, wall_friction_deg=22),
...     LocusData("C", 10.0, 6.05, (3.0, 5.0, 8.0), (2.93, 3.95, 5.45), rho_b_kg_m3=1710, wall_friction_deg=21),
... ]
>>> result = evaluate_test(loci)
>>> [(locus.label, round(locus.ffc, 2), locus.flowability) for locus in result.loci]
[('A', 2.63, 'cohesive'), ('B', 2.99, 'cohesive'), ('C', 3.64, 'cohesive')]
>>> round(result.design.conical.half_angle_deg, 1), round(result.design.conical.outlet_m, 3)
(18.4, 0.165)
>>> sorted(result.to_dict())
['conventions', 'design', 'flags', 'flow_function', 'loci', 'metadata', 'shearlab_version', 'source']
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import pandas as pd

from shearlab.analysis.data import LocusData, ShearTestData, loci_from_frame, read_shear_csv
from shearlab.analysis.flags import Flag, jsonable
from shearlab.analysis.flow_function import FlowFunction, flow_function
from shearlab.analysis.hopper import PLANE_FLOW_OFFSET_DEG, STANDARD_GRAVITY, HopperDesign, design_hopper
from shearlab.analysis.locus import EvaluationOptions, LocusEvaluation, evaluate_locus
from shearlab.errors import InputError

__all__ = ["DesignOptions", "ShearTestEvaluation", "evaluate_test"]


@dataclass(frozen=True)
class DesignOptions:
    """Inputs of the hopper design beyond the shear data (see :mod:`shearlab.analysis.hopper`).

    wall_friction_deg: φx for the design; None takes the largest value in the data.
    """

    safety_margin_deg: float = 3.0
    flow_function_model: str = "linear"
    wall_friction_deg: float | None = None
    gravity_m_s2: float = STANDARD_GRAVITY
    plane_offset_deg: float = PLANE_FLOW_OFFSET_DEG


@dataclass(frozen=True)
class ShearTestEvaluation:
    """The evaluation of one shear test (one material): loci in input order, flow function,
    hopper design (None without wall friction data or with a single locus), conventions."""

    loci: tuple[LocusEvaluation, ...]
    flow_function: FlowFunction
    design: HopperDesign | None
    options: EvaluationOptions
    source: str = ""
    flags: tuple[Flag, ...] = ()
    metadata: tuple[tuple[str, str], ...] = ()

    def meta(self, key: str, default: str | None = None) -> str | None:
        """A ``# key: value`` comment of the input CSV (e.g. ``material``), or default."""
        return dict(self.metadata).get(key, default)

    def locus(self, label: str) -> LocusEvaluation:
        for locus in self.loci:
            if locus.label == label:
                return locus
        raise KeyError(label)

    @property
    def all_flags(self) -> tuple[tuple[str, Flag], ...]:
        """Every flag with where it belongs (locus label, ``<label> (Warren Spring)`` for the curved
        fit's, ``flow function``, ``design``, ``test``)."""
        out = [(l.label, f) for l in self.loci for f in l.flags]
        # the curved fit's own flags (a degenerate Warren Spring fit prints numbers that mean nothing)
        out += [(f"{l.label} (Warren Spring)", f) for l in self.loci if l.curved is not None for f in l.curved.flags]
        out += [("flow function", f) for f in self.flow_function.flags]
        if self.design is not None:
            out += [("design", f) for f in self.design.flags]
            out += [(f"design ({g.geometry})", f) for g in (self.design.conical, self.design.plane) for f in g.flags]
        out += [("test", f) for f in self.flags]
        return tuple(out)

    def to_dict(self) -> dict:
        """The JSON object of ``shearlab evaluate --json``."""
        from shearlab import __version__

        if self.design is not None:
            design = {"available": True, **self.design.to_dict()}
        else:
            reasons = [f.message for f in self.flags if f.code == "no_design"]
            design = {"available": False, "reason": reasons[0] if reasons else "not computed"}
        return jsonable({
            "source": self.source,
            "metadata": dict(self.metadata),
            "shearlab_version": __version__,
            "conventions": self.options.conventions(),
            "loci": [l.to_dict() for l in self.loci],
            "flow_function": self.flow_function.to_dict(),
            "design": design,
            "flags": [f.to_dict() for f in self.flags],
        })


def _as_test_data(data) -> ShearTestData:
    if isinstance(data, ShearTestData):
        return data
    if isinstance(data, (str, Path)):
        return read_shear_csv(data)
    if isinstance(data, pd.DataFrame):
        return loci_from_frame(data)
    if isinstance(data, LocusData):
        return ShearTestData(loci=(data,), source="")
    loci = tuple(data)
    if not all(isinstance(l, LocusData) for l in loci):
        raise InputError("evaluate_test: data must be a ShearTestData, LocusData items, a CSV path or a DataFrame")
    return ShearTestData(loci=loci, source="")


def evaluate_test(
    data: ShearTestData | Sequence[LocusData] | LocusData | str | Path | pd.DataFrame,
    options: EvaluationOptions | None = None,
    design: DesignOptions | None = None,
) -> ShearTestEvaluation:
    """Evaluate every locus, then the flow function and the hopper design.

    ``data``: a :class:`ShearTestData` (from :func:`read_shear_csv`), LocusData items, a CSV
    path or a DataFrame in the CSV's columns. Labels must be unique.
    """
    test = _as_test_data(data)
    options = options or EvaluationOptions()
    design = design or DesignOptions()
    if not test.loci:
        raise InputError(f"{test.source or 'evaluate_test'}: no yield loci (allowed: at least one)")
    labels = [l.label for l in test.loci]
    duplicates = sorted({x for x in labels if labels.count(x) > 1})
    if duplicates:
        raise InputError(f"{test.source or 'evaluate_test'}: locus label {duplicates[0]!r} used twice (allowed: unique labels)")
    loci = tuple(evaluate_locus(l, options) for l in test.loci)
    flow = flow_function(loci)
    flags: list[Flag] = []
    hopper = None
    walls = [l.wall_friction_deg for l in loci if l.wall_friction_deg is not None]
    wall = design.wall_friction_deg if design.wall_friction_deg is not None else (max(walls) if walls else None)
    if wall is None:
        flags.append(Flag("no_design", "no wall friction angle (column wall_friction_deg): hopper design skipped", "info"))
    elif flow.linear is None and design.flow_function_model == "linear":
        flags.append(Flag("no_design", "fewer than 2 loci at different sigma_1: no flow function, hopper design skipped", "info"))
    elif design.flow_function_model == "power_law" and flow.power_law is None:
        flags.append(Flag("no_design", "no power-law flow function (needs 2 loci with sigma_c > 0): hopper design skipped", "info"))
    elif any(not math.isfinite(l.phi_e_deg) for l in loci):
        flags.append(Flag("no_design", "phi_e undetermined for a locus: hopper design skipped"))
    else:
        hopper = design_hopper(
            flow, wall,
            safety_margin_deg=design.safety_margin_deg,
            flow_function_model=design.flow_function_model,
            gravity=design.gravity_m_s2,
            plane_offset_deg=design.plane_offset_deg,
        )
        if design.wall_friction_deg is None and len(set(walls)) > 1:
            flags.append(Flag("design_wall_friction", f"design uses the largest wall friction angle, {wall:.3g} deg "
                                                      f"(measured {min(walls):.3g}-{max(walls):.3g} deg)", "info"))
    return ShearTestEvaluation(loci=loci, flow_function=flow, design=hopper, options=options,
                               source=test.source, flags=tuple(flags), metadata=test.metadata)
