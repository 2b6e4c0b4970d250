"""Evaluation of one yield locus (ASTM D6773 §11; Schulze, *Powders and Bulk Solids*, ch. 3).

Default conventions (each is an :class:`EvaluationOptions` field, and the result names the one
used):

* linearised yield locus τ = τc + m σ by least squares through the shear points, the preshear
  point P = (σpre, τpre) excluded; φlin = atan m;
* σc from the Mohr circle through the origin tangent to the locus,
  σc = 2 τc (sqrt(1 + m²) + m);
* σ1, σ2 from the Mohr circle through P tangent to the locus, the smaller root (tangency at
  σ ≤ σpre), see :func:`shearlab.analysis.mohr.consolidation_circle`;
* φe from sin φe = (σ1 − σ2)/(σ1 + σ2); φsf, the slope angle of the locus at its end near P,
  from the line through P and the shear point of highest σ; ffc = σ1/σc and its class.

>>> from shearlab.analysis import LocusData, evaluate_locus
>>> locus = LocusData("A", sigma_pre_kpa=8.0, tau_pre_kpa=5.6,
...                   sigma_sh_kpa=(2.0, 4.0, 6.0), tau_sh_kpa=(2.5, 4.0, 5.5))
>>> result = evaluate_locus(locus)
>>> round(result.tau_c_kpa, 9), round(result.sigma_c_kpa, 9), round(result.sigma_1_kpa, 9)
(1.0, 4.0, 13.6)
>>> round(result.ffc, 9), result.flowability
(3.4, 'cohesive')
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shearlab.analysis.curved import CurvedLocus, fit_warren_spring
from shearlab.analysis.data import LocusData
from shearlab.analysis.flags import Flag, jsonable
from shearlab.analysis.mohr import flowability
from shearlab.analysis.uncertainty import ConfidenceIntervals, confidence_intervals, derived_properties
from shearlab.errors import InputError

__all__ = ["EvaluationOptions", "LocusEvaluation", "evaluate_locus", "fit_line"]

SIGMA_1_METHODS = {
    "through_preshear": "Mohr circle through the measured preshear point, tangent to the locus (smaller root)",
    "locus_end": "Mohr circle tangent to the locus at its end point (the locus value at sigma_pre)",
}
PHI_SF_METHODS = {
    "preshear_to_highest": "slope of the line through the preshear point and the shear point of highest sigma",
    "locus_slope": "slope of the linearised locus (phi_sf = phi_lin)",
}
CI_METHODS = ("parametric", "bootstrap", "none")
CURVED_MODELS = (None, "warren_spring")


@dataclass(frozen=True)
class EvaluationOptions:
    """Conventions and thresholds of the evaluation (defaults follow ASTM D6773 and Schulze).

    include_preshear: fit the locus through the preshear point too (some labs do).
    sigma_1_method: ``through_preshear`` (default) or ``locus_end``.
    phi_sf_method: ``preshear_to_highest`` (default) or ``locus_slope``.
    r2_threshold: flag a fit with R² below this (needs ≥ 3 fitted points).
    standard_range, range_tolerance: flag loci whose shear points do not reach from
      standard_range[0] + tol to standard_range[1] − tol times σpre (D6773: about 0.25–0.8).
    ci_method, ci_level, n_resamples, seed: see :mod:`shearlab.analysis.uncertainty`.
    curved_model: ``warren_spring`` (default; needs ≥ 3 fitted points) or None.
    """

    include_preshear: bool = False
    sigma_1_method: str = "through_preshear"
    phi_sf_method: str = "preshear_to_highest"
    r2_threshold: float = 0.95
    standard_range: tuple[float, float] = (0.25, 0.80)
    range_tolerance: float = 0.10
    ci_method: str = "parametric"
    ci_level: float = 0.95
    n_resamples: int = 2000
    seed: int = 0
    curved_model: str | None = "warren_spring"

    def __post_init__(self) -> None:
        checks = (
            ("sigma_1_method", self.sigma_1_method in SIGMA_1_METHODS, ", ".join(SIGMA_1_METHODS)),
            ("phi_sf_method", self.phi_sf_method in PHI_SF_METHODS, ", ".join(PHI_SF_METHODS)),
            ("ci_method", self.ci_method in CI_METHODS, ", ".join(CI_METHODS)),
            ("curved_model", self.curved_model in CURVED_MODELS, "warren_spring or None"),
            ("ci_level", 0.0 < self.ci_level < 1.0, "0 < level < 1"),
            ("n_resamples", int(self.n_resamples) >= 100, "an integer >= 100"),
            ("r2_threshold", 0.0 <= self.r2_threshold <= 1.0, "0 <= R2 <= 1"),
            ("standard_range", 0.0 <= self.standard_range[0] < self.standard_range[1] <= 1.0,
             "0 <= low < high <= 1 (fractions of sigma_pre)"),
        )
        for name, ok, allowed in checks:
            if not ok:
                raise InputError(f"evaluation option {name} = {getattr(self, name)!r} (allowed: {allowed})")

    def interval_words(self) -> str:
        """How the confidence intervals were drawn, for a report's header (the seed is the
        intervals' own random draws, not a DEM run's)."""
        if self.ci_method == "none":
            return "not computed"
        draws = ("Monte-Carlo draws for the derived properties" if self.ci_method == "parametric"
                 else f"{self.n_resamples} resamples")
        return f"{self.ci_method}, {self.ci_level:.0%}, {draws}, random seed {self.seed}"

    def conventions(self) -> dict:
        """The conventions used, in words and as option values (for the JSON and the report)."""
        return {
            "fit": "least squares through the shear points"
            + (" and the preshear point" if self.include_preshear else ", preshear point excluded"),
            "include_preshear": self.include_preshear,
            "sigma_c": "Mohr circle through the origin tangent to the linearised locus",
            "sigma_1_method": self.sigma_1_method,
            "sigma_1": SIGMA_1_METHODS[self.sigma_1_method],
            "phi_sf_method": self.phi_sf_method,
            "phi_sf": PHI_SF_METHODS[self.phi_sf_method],
            "phi_e": "sin(phi_e) = (sigma_1 - sigma_2)/(sigma_1 + sigma_2)",
            "ci_method": self.ci_method,
            "ci_level": self.ci_level,
            "seed": self.seed,
            "n_resamples": self.n_resamples,
            "ci": self.interval_words(),
            "curved_model": self.curved_model,
            "r2_threshold": self.r2_threshold,
            "standard_range": list(self.standard_range),
        }


def fit_line(sigma, tau) -> tuple[float, float, float]:
    """Least-squares line τ = τc + m σ: returns (τc, m, R²); R² is NaN for a constant τ."""
    sigma = np.asarray(sigma, dtype=float)
    tau = np.asarray(tau, dtype=float)
    design = np.column_stack([np.ones_like(sigma), sigma])
    (intercept, slope), *_ = np.linalg.lstsq(design, tau, rcond=None)
    residual = tau - (intercept + slope * sigma)
    total = float(np.sum((tau - tau.mean()) ** 2))
    r2 = 1.0 - float(residual @ residual) / total if total > 0 else math.nan
    return float(intercept), float(slope), r2


@dataclass(frozen=True)
class LocusEvaluation:
    """Flow properties of one yield locus (kPa, degrees, kg/m³) with flags and intervals."""

    data: LocusData
    options: EvaluationOptions
    slope: float
    tau_c_kpa: float
    phi_lin_deg: float
    r2: float
    sigma_c_kpa: float
    sigma_1_kpa: float
    sigma_2_kpa: float
    phi_e_deg: float
    phi_sf_deg: float
    ffc: float
    flags: tuple[Flag, ...] = ()
    ci: ConfidenceIntervals | None = None
    curved: CurvedLocus | None = None
    n_fit_points: int = field(default=0)

    @property
    def label(self) -> str:
        return self.data.label

    @property
    def title(self) -> str:
        """The label as a heading: ``locus 38.7 kPa``, but a label that names itself a locus
        (a protocol's test name, "yield locus (points from one saved preshear)") as it is."""
        return self.label if "locus" in self.label.lower() else f"locus {self.label}"

    @property
    def sigma_pre_kpa(self) -> float:
        return self.data.sigma_pre_kpa

    @property
    def tau_pre_kpa(self) -> float:
        return self.data.tau_pre_kpa

    @property
    def rho_b_kg_m3(self) -> float | None:
        return self.data.rho_b_kg_m3

    @property
    def wall_friction_deg(self) -> float | None:
        return self.data.wall_friction_deg

    @property
    def flowability(self) -> str:
        return flowability(self.ffc)

    @property
    def flag_codes(self) -> tuple[str, ...]:
        return tuple(f.code for f in self.flags)

    def locus_tau(self, sigma):
        """τ of the linearised locus at σ (kPa)."""
        return self.tau_c_kpa + self.slope * np.asarray(sigma, dtype=float)

    def to_dict(self) -> dict:
        """JSON-ready dict; the keys of ``shearlab evaluate --json`` (units in the names)."""
        return jsonable({
            "locus": self.label,
            "sigma_pre_kpa": self.sigma_pre_kpa,
            "tau_pre_kpa": self.tau_pre_kpa,
            "tau_c_kpa": self.tau_c_kpa,
            "phi_lin_deg": self.phi_lin_deg,
            "sigma_c_kpa": self.sigma_c_kpa,
            "sigma_1_kpa": self.sigma_1_kpa,
            "sigma_2_kpa": self.sigma_2_kpa,
            "phi_e_deg": self.phi_e_deg,
            "phi_sf_deg": self.phi_sf_deg,
            "ffc": self.ffc,
            "flowability": self.flowability,
            "r2": self.r2,
            "flags": [f.to_dict() for f in self.flags],
            "ci": self.ci.to_dict() if self.ci is not None else None,
            "rho_b_kg_m3": self.rho_b_kg_m3,
            "wall_friction_deg": self.wall_friction_deg,
            "slope": self.slope,
            "n_shear_points": self.data.n_shear_points,
            "n_fit_points": self.n_fit_points,
            "n_preshear_rows": self.data.n_preshear_rows,
            "curved": self.curved.to_dict() if self.curved is not None else None,
        })


def evaluate_locus(data: LocusData, options: EvaluationOptions | None = None) -> LocusEvaluation:
    """Evaluate one yield locus with the conventions of ``options`` (defaults: see module).

    Raises :class:`~shearlab.errors.InputError` when no line can be fitted (fewer than 2
    fitted points, or all at one normal stress). Everything doubtful but computable is
    returned with a :class:`~shearlab.analysis.flags.Flag`.
    """
    options = options or EvaluationOptions()
    where = f"locus {data.label!r}"
    sigma_sh = np.asarray(data.sigma_sh_kpa, dtype=float)
    tau_sh = np.asarray(data.tau_sh_kpa, dtype=float)
    sigma_pre, tau_pre = data.sigma_pre_kpa, data.tau_pre_kpa
    if options.include_preshear:
        sigma_fit = np.append(sigma_sh, sigma_pre)
        tau_fit = np.append(tau_sh, tau_pre)
    else:
        sigma_fit, tau_fit = sigma_sh, tau_sh
    if sigma_fit.size < 2:
        raise InputError(
            f"{where}: {sigma_fit.size} point(s) to fit (allowed: at least 2 shear points, "
            "or 1 with the preshear point included)"
        )
    if np.ptp(sigma_fit) <= 1e-12 * max(1.0, float(np.max(sigma_fit))):
        raise InputError(f"{where}: all fitted points at sigma = {sigma_fit[0]:g} kPa (allowed: at least 2 different normal stresses)")

    flags: list[Flag] = list(data.notes)
    tau_c, slope, r2 = fit_line(sigma_fit, tau_fit)
    if abs(tau_c) <= 1e-12 * float(np.max(np.abs(tau_fit))):
        tau_c = 0.0  # round-off of an intercept through the origin: keep σc = 0 exactly, at any scale
    phi_lin = math.degrees(math.atan(slope))

    n_sh = data.n_shear_points
    if n_sh < 3:
        flags.append(Flag("few_shear_points", f"{n_sh} shear points (ASTM D6773 asks for at least 3)"))
    above_sigma = [f"{s:g}" for s in sigma_sh if s >= sigma_pre]
    if above_sigma:
        flags.append(Flag("shear_sigma_not_below_preshear",
                          f"shear point(s) at sigma = {', '.join(above_sigma)} kPa >= sigma_pre = {sigma_pre:g} kPa"))
    above_tau = [f"{t:g}" for t in tau_sh if t > tau_pre]
    if above_tau:
        flags.append(Flag("shear_tau_above_preshear",
                          f"shear point(s) with tau = {', '.join(above_tau)} kPa > tau_pre = {tau_pre:g} kPa"))
    if tau_c < 0:
        flags.append(Flag("negative_tau_c", f"tau_c = {tau_c:.3g} kPa < 0: sigma_c set to 0, ffc infinite"))
    if slope <= 0:
        flags.append(Flag("nonpositive_slope", f"locus slope {slope:.3g} <= 0 (phi_lin = {phi_lin:.1f} deg)"))
    if sigma_fit.size >= 3 and not (r2 >= options.r2_threshold):
        flags.append(Flag("low_r2", f"R2 = {r2:.3f} below {options.r2_threshold:g}"))
    ratios = sigma_sh / sigma_pre
    low_target = options.standard_range[0] + options.range_tolerance
    high_target = options.standard_range[1] - options.range_tolerance
    if ratios.min() > low_target or ratios.max() < high_target:
        flags.append(Flag(
            "range_not_standard",
            f"shear points span {ratios.min():.2f}-{ratios.max():.2f} sigma_pre; ASTM D6773 asks for about "
            f"{options.standard_range[0]:g}-{options.standard_range[1]:g} sigma_pre",
        ))

    derived = derived_properties(tau_c, slope, sigma_pre, tau_pre, sigma_1_method=options.sigma_1_method)
    sigma_c = float(derived["sigma_c_kpa"])
    sigma_1 = float(derived["sigma_1_kpa"])
    sigma_2 = float(derived["sigma_2_kpa"])
    phi_e = float(derived["phi_e_deg"])
    ffc = float(derived["ffc"])
    if options.sigma_1_method == "through_preshear" and not bool(derived["tangent"]):
        above = tau_pre - (tau_c + slope * sigma_pre)
        flags.append(Flag(
            "preshear_above_locus",
            f"the preshear point lies {above:.3g} kPa above the locus: no tangent circle through it; sigma_1 "
            "from the circle tangent at P to the locus shifted through P",
        ))
    if not all(math.isfinite(v) for v in (sigma_1, sigma_2, phi_e)):
        flags.append(Flag("undetermined", "sigma_1, sigma_2 or phi_e could not be determined from this locus"))
    elif sigma_2 <= 0:
        flags.append(Flag("sigma_2_not_positive", f"sigma_2 = {sigma_2:.3g} kPa <= 0: the consolidation circle "
                                                  "reaches tension (locus too cohesive for this sigma_pre)"))
    if math.isinf(ffc):
        flags.append(Flag("no_cohesion", "sigma_c = 0: ffc infinite (free-flowing)", "info"))

    if options.phi_sf_method == "preshear_to_highest":
        highest = int(np.argmax(sigma_sh))
        if sigma_sh[highest] < sigma_pre:
            phi_sf = math.degrees(math.atan((tau_pre - tau_sh[highest]) / (sigma_pre - sigma_sh[highest])))
        else:
            phi_sf = phi_lin
            flags.append(Flag("phi_sf_from_locus", "no shear point below sigma_pre: phi_sf = phi_lin", "info"))
    else:
        phi_sf = phi_lin

    ci = None
    if options.ci_method != "none":
        ci = confidence_intervals(
            sigma_fit, tau_fit, sigma_pre, tau_pre,
            tau_pre_sd=data.tau_pre_sd_kpa, n_preshear_rows=data.n_preshear_rows,
            sigma_1_method=options.sigma_1_method, method=options.ci_method,
            level=options.ci_level, n_resamples=int(options.n_resamples), seed=options.seed,
        )
        if ci is None:
            flags.append(Flag("no_ci", f"{sigma_fit.size} fitted points: no confidence intervals (needs 3)", "info"))

    curved = None
    if options.curved_model == "warren_spring" and sigma_fit.size >= 3:
        curved = fit_warren_spring(sigma_fit, tau_fit, sigma_pre, tau_pre)

    return LocusEvaluation(
        data=data,
        options=options,
        slope=slope,
        tau_c_kpa=tau_c,
        phi_lin_deg=phi_lin,
        r2=r2,
        sigma_c_kpa=sigma_c,
        sigma_1_kpa=sigma_1,
        sigma_2_kpa=sigma_2,
        phi_e_deg=phi_e,
        phi_sf_deg=phi_sf,
        ffc=ffc,
        flags=tuple(flags),
        ci=ci,
        curved=curved,
        n_fit_points=int(sigma_fit.size),
    )
