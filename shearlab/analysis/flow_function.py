"""Quantities over several yield loci: flow function σc(σ1), compaction ρb(σ1), φe(σ1).

Fits (Schulze, *Powders and Bulk Solids*, ch. 3; Jenike 1964):

* linear flow function        σc = a σ1 + b                      (least squares)
* power-law flow function     σc = k (σ1 / 1 kPa)^n  kPa          (least squares in log–log;
  loci with σc = 0 left out)
* compaction (compressibility) ρb = ρb0 (σ1 / σ0)^β, σ0 = 1 kPa    (least squares in log–log)
* φe(σ1): straight-line interpolation between loci, constant beyond the measured range.

>>> ff = flow_function_from_points([5.0, 10.0, 20.0], [2.0, 3.0, 5.0])
>>> round(ff.linear.slope, 6), round(ff.linear.intercept_kpa, 6)
(0.2, 1.0)
>>> round(float(ff.sigma_c_at(10.0, "linear")), 6)
3.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from shearlab.analysis.flags import Flag, jsonable
from shearlab.analysis.locus import LocusEvaluation, fit_line
from shearlab.portable import log

__all__ = [
    "CompactionFit",
    "FlowFunction",
    "LinearFlowFunction",
    "PowerLawFlowFunction",
    "flow_function",
    "flow_function_from_points",
]

SIGMA_0_KPA = 1.0


@dataclass(frozen=True)
class LinearFlowFunction:
    """σc = slope · σ1 + intercept_kpa."""

    slope: float
    intercept_kpa: float
    r2: float

    def __call__(self, sigma_1_kpa):
        return self.slope * np.asarray(sigma_1_kpa, dtype=float) + self.intercept_kpa

    def to_dict(self) -> dict:
        return jsonable({"slope": self.slope, "intercept_kpa": self.intercept_kpa, "r2": self.r2})


@dataclass(frozen=True)
class PowerLawFlowFunction:
    """σc = coefficient_kpa · (σ1 / 1 kPa)^exponent; r2 of the log–log fit."""

    coefficient_kpa: float
    exponent: float
    r2: float

    def __call__(self, sigma_1_kpa):
        return self.coefficient_kpa * (np.asarray(sigma_1_kpa, dtype=float) / SIGMA_0_KPA) ** self.exponent

    def to_dict(self) -> dict:
        return jsonable({"coefficient_kpa": self.coefficient_kpa, "exponent": self.exponent,
                         "sigma_ref_kpa": SIGMA_0_KPA, "r2": self.r2})


@dataclass(frozen=True)
class CompactionFit:
    """ρb = rho_b0_kg_m3 · (σ1 / sigma_0_kpa)^beta; r2 of the log–log fit."""

    rho_b0_kg_m3: float
    beta: float
    r2: float
    sigma_0_kpa: float = SIGMA_0_KPA

    def __call__(self, sigma_1_kpa):
        return self.rho_b0_kg_m3 * (np.asarray(sigma_1_kpa, dtype=float) / self.sigma_0_kpa) ** self.beta

    def to_dict(self) -> dict:
        return jsonable({"rho_b0_kg_m3": self.rho_b0_kg_m3, "sigma_0_kpa": self.sigma_0_kpa,
                         "beta": self.beta, "r2": self.r2})


@dataclass(frozen=True)
class FlowFunction:
    """Per-locus points (in locus order) and the fits through them."""

    labels: tuple[str, ...]
    sigma_1_kpa: tuple[float, ...]
    sigma_c_kpa: tuple[float, ...]
    phi_e_deg: tuple[float, ...]
    rho_b_kg_m3: tuple[float | None, ...]
    linear: LinearFlowFunction | None
    power_law: PowerLawFlowFunction | None
    compaction: CompactionFit | None
    flags: tuple[Flag, ...] = ()

    @property
    def ffc(self) -> tuple[float, ...]:
        return tuple(s1 / sc if sc > 0 else math.inf for s1, sc in zip(self.sigma_1_kpa, self.sigma_c_kpa))

    @property
    def sigma_1_range_kpa(self) -> tuple[float, float]:
        return float(min(self.sigma_1_kpa)), float(max(self.sigma_1_kpa))

    def sigma_c_at(self, sigma_1_kpa, model: str = "linear"):
        """σc of the chosen fit (``linear`` or ``power_law``) at σ1."""
        fit = self.linear if model == "linear" else self.power_law if model == "power_law" else None
        if fit is None:
            raise ValueError(f"no {model!r} flow-function fit (allowed: linear, power_law; needs 2 loci)")
        return fit(sigma_1_kpa)

    def phi_e_at(self, sigma_1_kpa) -> float:
        """φe by straight-line interpolation in σ1, held constant outside the measured range."""
        order = np.argsort(self.sigma_1_kpa)
        return float(np.interp(sigma_1_kpa, np.asarray(self.sigma_1_kpa)[order], np.asarray(self.phi_e_deg)[order]))

    def rho_b_at(self, sigma_1_kpa) -> float | None:
        """ρb from the compaction fit, or the single measured value, or None without data."""
        if self.compaction is not None:
            return float(self.compaction(sigma_1_kpa))
        known = [r for r in self.rho_b_kg_m3 if r is not None]
        return float(np.mean(known)) if known else None

    def to_dict(self) -> dict:
        return jsonable({
            "loci": list(self.labels),
            "sigma_1_kpa": list(self.sigma_1_kpa),
            "sigma_c_kpa": list(self.sigma_c_kpa),
            "ffc": list(self.ffc),
            "phi_e_deg": list(self.phi_e_deg),
            "rho_b_kg_m3": list(self.rho_b_kg_m3),
            "linear": self.linear.to_dict() if self.linear else None,
            "power_law": self.power_law.to_dict() if self.power_law else None,
            "compaction": self.compaction.to_dict() if self.compaction else None,
            "flags": [f.to_dict() for f in self.flags],
        })


def _loglog_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """ln y = ln c + e ln x: returns (c, e, R² in log space)."""
    intercept, exponent, r2 = fit_line(log(x), log(y))
    return math.exp(intercept), exponent, r2


def flow_function_from_points(
    sigma_1_kpa: Sequence[float],
    sigma_c_kpa: Sequence[float],
    *,
    phi_e_deg: Sequence[float] | None = None,
    rho_b_kg_m3: Sequence[float | None] | None = None,
    labels: Sequence[str] | None = None,
) -> FlowFunction:
    """Fit the flow function (and compaction, when densities are given) through given points."""
    s1 = np.asarray(sigma_1_kpa, dtype=float)
    sc = np.asarray(sigma_c_kpa, dtype=float)
    n = s1.size
    labels = tuple(labels) if labels is not None else tuple(str(i + 1) for i in range(n))
    phi_e = tuple(float(v) for v in phi_e_deg) if phi_e_deg is not None else tuple(math.nan for _ in range(n))
    rho = tuple(None if r is None else float(r) for r in rho_b_kg_m3) if rho_b_kg_m3 is not None else (None,) * n
    flags: list[Flag] = []
    if n < 3:
        flags.append(Flag("few_loci", f"{n} yield loci: a flow function needs at least 3"))
    linear = power = compaction = None
    if n >= 2 and np.ptp(s1) > 0:
        intercept, slope, r2 = fit_line(s1, sc)
        linear = LinearFlowFunction(slope=slope, intercept_kpa=intercept, r2=r2)
        positive = sc > 0
        if positive.sum() >= 2 and np.ptp(s1[positive]) > 0:
            coefficient, exponent, r2_log = _loglog_fit(s1[positive], sc[positive])
            power = PowerLawFlowFunction(coefficient_kpa=coefficient, exponent=exponent, r2=r2_log)
            if positive.sum() < n:
                flags.append(Flag("power_law_partial",
                                  f"{n - positive.sum()} locus/loci with sigma_c = 0 left out of the power-law fit", "info"))
        if linear.intercept_kpa < 0:
            flags.append(Flag("negative_ff_intercept",
                              f"linear flow function crosses sigma_c = 0 at sigma_1 = {-intercept / slope:.3g} kPa"
                              if slope > 0 else "linear flow function has a negative intercept"))
    known = np.array([r is not None for r in rho])
    if known.sum() >= 2 and np.ptp(s1[known]) > 0:
        rho0, beta, r2_rho = _loglog_fit(s1[known], np.array([r for r in rho if r is not None]))
        compaction = CompactionFit(rho_b0_kg_m3=rho0, beta=beta, r2=r2_rho)
    return FlowFunction(
        labels=labels,
        sigma_1_kpa=tuple(float(v) for v in s1),
        sigma_c_kpa=tuple(float(v) for v in sc),
        phi_e_deg=phi_e,
        rho_b_kg_m3=rho,
        linear=linear,
        power_law=power,
        compaction=compaction,
        flags=tuple(flags),
    )


def flow_function(loci: Sequence[LocusEvaluation]) -> FlowFunction:
    """The flow function, compaction and φe(σ1) of evaluated loci (any order)."""
    return flow_function_from_points(
        [l.sigma_1_kpa for l in loci],
        [l.sigma_c_kpa for l in loci],
        phi_e_deg=[l.phi_e_deg for l in loci],
        rho_b_kg_m3=[l.rho_b_kg_m3 for l in loci],
        labels=[l.label for l in loci],
    )
