"""Confidence intervals on the flow properties of one linearised yield locus.

Two seeded, reproducible methods (numpy ``default_rng(seed)``):

``parametric`` (default)
    The least-squares fit gives the covariance s² (XᵀX)⁻¹ of (τc, m), s² = RSS/(n − 2).
    τc and φlin get the exact Student-t intervals (φlin = atan of the slope bounds); the derived
    σc, σ1, φe, ffc get Monte-Carlo intervals from (τc, m) drawn from the bivariate t
    distribution with n − 2 degrees of freedom. With several preshear rows, τpre is drawn as
    well, with the standard error of their mean.
``bootstrap``
    Residual bootstrap: leverage-corrected residuals e_i/sqrt(1 − h_i), centred, resampled with
    replacement onto the fitted line and refitted; percentile intervals for every quantity.
    With 3–5 shear points the bootstrap under-covers; prefer ``parametric`` for lab data.

At least 3 fitted points are needed (one residual degree of freedom); otherwise no intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from shearlab.analysis.flags import jsonable
from shearlab.analysis.mohr import consolidation_circle, effective_angle_deg, unconfined_yield_strength
from shearlab.portable import elementwise

__all__ = ["CI_QUANTITIES", "ConfidenceIntervals", "confidence_intervals", "derived_properties"]

#: The quantities that get an interval, in output order.
CI_QUANTITIES = ("tau_c_kpa", "phi_lin_deg", "phi_e_deg", "sigma_c_kpa", "sigma_1_kpa", "ffc")


@dataclass(frozen=True)
class ConfidenceIntervals:
    """Two-sided intervals at ``level`` for the quantities in :data:`CI_QUANTITIES`."""

    level: float
    method: str
    n_resamples: int
    seed: int
    bounds: tuple[tuple[str, float, float], ...]

    def __getitem__(self, name: str) -> tuple[float, float]:
        for key, low, high in self.bounds:
            if key == name:
                return low, high
        raise KeyError(name)

    def to_dict(self) -> dict:
        out: dict = {"level": self.level, "method": self.method, "n_resamples": self.n_resamples, "seed": self.seed}
        for key, low, high in self.bounds:
            out[key] = [low, high]
        return jsonable(out)


def derived_properties(tau_c, slope, sigma_pre, tau_pre, *, sigma_1_method: str = "through_preshear"):
    """Vectorised σc, σ1, σ2, φe, ffc of the locus τ = τc + m σ (σc = 0 where τc ≤ 0).

    ``sigma_1_method``: ``through_preshear`` takes the measured P; ``locus_end`` replaces τpre
    by the locus value τc + m σpre (the circle then touches the locus at its end point).
    """
    tau_c = np.asarray(tau_c, dtype=float)
    slope = np.asarray(slope, dtype=float)
    if sigma_1_method == "locus_end":
        tau_pre = tau_c + slope * sigma_pre
    circle = consolidation_circle(sigma_pre, tau_pre, tau_c, slope)
    sigma_c = np.where(tau_c > 0.0, unconfined_yield_strength(tau_c, slope), 0.0)
    sigma_1, sigma_2 = circle.sigma_1, circle.sigma_2
    with np.errstate(divide="ignore", invalid="ignore"):
        ffc = np.where(sigma_c > 0.0, sigma_1 / sigma_c, np.inf)
    return {
        "sigma_c_kpa": sigma_c,
        "sigma_1_kpa": sigma_1,
        "sigma_2_kpa": sigma_2,
        "phi_e_deg": effective_angle_deg(sigma_1, sigma_2),
        "ffc": ffc,
        "tangent": circle.tangent,
    }


def _percentiles(samples: np.ndarray, level: float) -> tuple[float, float]:
    samples = samples[np.isfinite(samples)]
    if samples.size == 0:
        return math.nan, math.nan
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(samples, [alpha, 1.0 - alpha])
    return float(low), float(high)


def _ffc_bounds(sigma_c: np.ndarray, sigma_1: np.ndarray, level: float) -> tuple[float, float]:
    # Interval of 1/ffc = σc/σ1 (always finite), inverted: an upper bound of ∞ means σc may be 0.
    low, high = _percentiles(sigma_c / sigma_1, level)
    if math.isnan(low):
        return math.nan, math.nan
    return (1.0 / high if high > 0 else math.inf), (1.0 / low if low > 0 else math.inf)


def confidence_intervals(
    sigma_fit,
    tau_fit,
    sigma_pre: float,
    tau_pre: float,
    *,
    tau_pre_sd: float = 0.0,
    n_preshear_rows: int = 1,
    sigma_1_method: str = "through_preshear",
    method: str = "parametric",
    level: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> ConfidenceIntervals | None:
    """Intervals for one locus from its fitted points (see the module docstring), or None
    when fewer than 3 points were fitted."""
    sigma = np.asarray(sigma_fit, dtype=float)
    tau = np.asarray(tau_fit, dtype=float)
    n = sigma.size
    if n < 3 or method == "none":
        return None
    rng = np.random.default_rng(seed)
    design = np.column_stack([np.ones(n), sigma])
    gram_inv = np.linalg.inv(design.T @ design)
    beta = gram_inv @ design.T @ tau
    fitted = design @ beta
    residual = tau - fitted
    dof = n - 2
    s2 = float(residual @ residual) / dof
    pre_se = tau_pre_sd / math.sqrt(n_preshear_rows) if n_preshear_rows > 1 else 0.0
    tau_pre_draws = tau_pre + pre_se * rng.standard_normal(n_resamples)

    bounds: dict[str, tuple[float, float]] = {}
    if method == "parametric":
        cov = s2 * gram_inv
        chol = np.linalg.cholesky(cov + 1e-300 * np.eye(2)) if s2 > 0 else np.zeros((2, 2))
        z = rng.standard_normal((n_resamples, 2))
        scale = np.sqrt(dof / rng.chisquare(dof, n_resamples))
        draws = beta[None, :] + (z @ chol.T) * scale[:, None]
        t_quantile = float(stats.t.ppf(0.5 + level / 2.0, dof))
        se = np.sqrt(np.diag(cov))
        bounds["tau_c_kpa"] = (float(beta[0] - t_quantile * se[0]), float(beta[0] + t_quantile * se[0]))
        slope_bounds = (beta[1] - t_quantile * se[1], beta[1] + t_quantile * se[1])
        bounds["phi_lin_deg"] = tuple(float(math.degrees(math.atan(v))) for v in slope_bounds)
    elif method == "bootstrap":
        leverage = np.einsum("ij,jk,ik->i", design, gram_inv, design)
        adjusted = residual / np.sqrt(np.clip(1.0 - leverage, 1e-12, None))
        adjusted -= adjusted.mean()
        picks = rng.integers(0, n, size=(n_resamples, n))
        tau_star = fitted[None, :] + adjusted[picks]
        draws = tau_star @ (gram_inv @ design.T).T
        bounds["tau_c_kpa"] = _percentiles(draws[:, 0], level)
        bounds["phi_lin_deg"] = _percentiles(np.degrees(elementwise(math.atan, draws[:, 1])), level)
    else:
        raise ValueError(f"unknown confidence-interval method {method!r} (allowed: parametric, bootstrap, none)")

    derived = derived_properties(draws[:, 0], draws[:, 1], sigma_pre, tau_pre_draws, sigma_1_method=sigma_1_method)
    bounds["phi_e_deg"] = _percentiles(derived["phi_e_deg"], level)
    bounds["sigma_c_kpa"] = _percentiles(derived["sigma_c_kpa"], level)
    bounds["sigma_1_kpa"] = _percentiles(derived["sigma_1_kpa"], level)
    bounds["ffc"] = _ffc_bounds(derived["sigma_c_kpa"], derived["sigma_1_kpa"], level)
    return ConfidenceIntervals(
        level=level,
        method=method,
        n_resamples=n_resamples,
        seed=seed,
        bounds=tuple((key, *bounds[key]) for key in CI_QUANTITIES),
    )
