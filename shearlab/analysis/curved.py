"""Curved yield loci: the Warren Spring fit and Mohr circles tangent to any curve.

Warren Spring equation (Ashton, Cheng, Farley & Valentin 1965; see Schulze, *Powders and
Bulk Solids*, ch. 3, and Peleg et al., Powder Technol. 197 (2010) 268):

    (τ / C)^n = (σ + T) / T,   i.e.   τ(σ) = C ((σ + T)/T)^(1/n),   σ ≥ −T,

with C the cohesion (τ at σ = 0), T the isostatic tensile strength and n ≥ 1 the curvature
index (n = 1 is the straight line τ = C + (C/T) σ). The power-law locus with a tensile offset,
τ = a (σ + σt)^b, is the same family (σt = T, b = 1/n, a = C T^(−1/n)), so one fit serves both;
``CurvedLocus.power_law()`` gives (a, σt, b). σc and σ1, σ2 follow as for the line, but
the tangency is found numerically: the Mohr circle with centre (x, 0) touches the curve where
the distance from the centre to the curve equals the radius.

>>> fit = fit_warren_spring([1.0, 2.0, 3.0, 4.0], [1.25, 1.5, 1.75, 2.0], 5.0, 2.2)
>>> round(fit.exponent, 6), round(fit.sigma_c_kpa, 6)   # a straight line: n = 1, σc = 2 τc (√(1+m²) + m)
(1.0, 2.561553)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq, least_squares

from shearlab.analysis.flags import Flag, jsonable
from shearlab.analysis.mohr import effective_angle_deg
from shearlab.portable import log, power

__all__ = ["CurvedLocus", "fit_warren_spring", "origin_circle_tangent", "preshear_circle_tangent"]

_GRID = 1201


def _nearest_point(centre: float, curve: Callable[[np.ndarray], np.ndarray], lo: float, hi: float):
    """Squared distance from (centre, 0) to the curve on [lo, hi], and the σ where it is reached.

    A grid search refined by three nested finer grids around the best node: the squared
    distance is smooth near its minimum, so this is exact to round-off for our purposes and
    much cheaper than a scalar minimiser per call.
    """
    a, b = lo, hi
    best_d2, best_s = math.inf, lo
    for count in (_GRID, 121, 121, 121):
        grid = np.linspace(a, b, count)
        d2 = (grid - centre) ** 2 + curve(grid) ** 2
        i = int(np.nanargmin(d2))
        if d2[i] < best_d2:
            best_d2, best_s = float(d2[i]), float(grid[i])
        step = (b - a) / (count - 1)
        a, b = max(lo, grid[i] - step), min(hi, grid[i] + step)
        if b <= a:
            break
    return best_d2, best_s


def _nearest_d2_many(centres: np.ndarray, curve, lo: float, hi: float) -> np.ndarray:
    """Coarse squared distances for many centres at once (for bracketing only)."""
    grid = np.linspace(lo, hi, _GRID)
    tau2 = curve(grid) ** 2
    return np.min((grid[None, :] - centres[:, None]) ** 2 + tau2[None, :], axis=1)


def origin_circle_tangent(curve: Callable[[np.ndarray], np.ndarray], lo: float, hi: float):
    """Centre c of the Mohr circle through the origin tangent to the curve (σc = 2c).

    Solves min_σ [(σ − c)² + τ(σ)²] = c² for c > 0 (Brent). Returns (c, σ at tangency), or
    (0, nan) when the curve passes through or below the origin (no cohesion).
    """
    if float(curve(np.array([0.0]))[0]) <= 0.0:
        return 0.0, math.nan

    def gap(c: float) -> float:
        return _nearest_point(c, curve, lo, max(hi, 2.0 * c))[0] - c * c

    upper = max(hi, 1e-9)
    for _ in range(60):
        if gap(upper) < 0.0:
            break
        upper *= 2.0
    else:  # pragma: no cover - a curve rising faster than any circle
        return math.nan, math.nan
    c = brentq(gap, 1e-12 * upper, upper, xtol=1e-13 * upper, rtol=1e-13)
    return float(c), _nearest_point(c, curve, lo, max(hi, 2.0 * c))[1]


def preshear_circle_tangent(
    curve: Callable[[np.ndarray], np.ndarray], lo: float, sigma_pre: float, tau_pre: float
):
    """Centre and radius of the circle through P = (σpre, τpre) tangent to the curve.

    The curve is searched on [lo, σpre] (the locus ends at its tangency point, left of P);
    the smaller of the two tangent centres is taken, as for the straight line. Returns
    (centre, radius, σ at tangency), or NaNs when P lies above the curve (no tangent circle).
    """

    def clearance(x: float) -> float:
        return _nearest_point(x, curve, lo, sigma_pre)[0] - ((sigma_pre - x) ** 2 + tau_pre**2)

    span = max(sigma_pre - lo, 1e-9)
    candidates = np.linspace(lo, sigma_pre + 2.0 * tau_pre + 0.5 * span, 241)
    values = _nearest_d2_many(candidates, curve, lo, sigma_pre) - ((sigma_pre - candidates) ** 2 + tau_pre**2)
    best = int(np.argmax(values))
    if values[best] <= 0.0:
        return math.nan, math.nan, math.nan
    left = lo - 1e-6 * span
    negative = np.nonzero(values[:best] < 0.0)[0]
    if negative.size:
        left = float(candidates[negative[-1]])
    x = brentq(clearance, left, float(candidates[best]), xtol=1e-13 * span, rtol=1e-13)
    radius = math.hypot(sigma_pre - x, tau_pre)
    return float(x), float(radius), _nearest_point(x, curve, lo, sigma_pre)[1]


@dataclass(frozen=True)
class CurvedLocus:
    """A Warren Spring fit of one locus and the flow properties read from it (kPa, degrees)."""

    model: str
    cohesion_kpa: float
    tensile_strength_kpa: float
    exponent: float
    r2: float
    sigma_c_kpa: float
    sigma_1_kpa: float
    sigma_2_kpa: float
    phi_e_deg: float
    phi_end_deg: float
    flags: tuple[Flag, ...] = ()

    @property
    def ffc(self) -> float:
        return self.sigma_1_kpa / self.sigma_c_kpa if self.sigma_c_kpa > 0 else math.inf

    def power_law(self) -> tuple[float, float, float]:
        """The same curve as τ = a (σ + σt)^b: returns (a [kPa^(1−b)], σt [kPa], b)."""
        b = 1.0 / self.exponent
        return self.cohesion_kpa * self.tensile_strength_kpa ** (-b), self.tensile_strength_kpa, b

    def tau(self, sigma):
        """τ(σ) of the fitted curve (NaN below −T)."""
        sigma = np.asarray(sigma, dtype=float)
        base = (sigma + self.tensile_strength_kpa) / self.tensile_strength_kpa
        with np.errstate(invalid="ignore"):
            return np.where(base >= 0.0, self.cohesion_kpa * power(np.abs(base), 1.0 / self.exponent), np.nan)

    def to_dict(self) -> dict:
        return jsonable({
            "model": self.model,
            "cohesion_kpa": self.cohesion_kpa,
            "tensile_strength_kpa": self.tensile_strength_kpa,
            "exponent_n": self.exponent,
            "r2": self.r2,
            "sigma_c_kpa": self.sigma_c_kpa,
            "sigma_1_kpa": self.sigma_1_kpa,
            "sigma_2_kpa": self.sigma_2_kpa,
            "phi_e_deg": self.phi_e_deg,
            "phi_end_deg": self.phi_end_deg,
            "ffc": self.ffc,
            "flags": [f.to_dict() for f in self.flags],
        })


def _warren_spring(params: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    cohesion, tensile, n = math.exp(params[0]), math.exp(params[1]), params[2]
    return cohesion * power(np.maximum((sigma + tensile) / tensile, 0.0), 1.0 / n)


def _warren_spring_jacobian(params: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """d τ / d(ln C, ln T, n) of τ = C ((σ + T)/T)^(1/n)."""
    tensile, n = math.exp(params[1]), params[2]
    tau = _warren_spring(params, sigma)
    base = np.maximum((sigma + tensile) / tensile, 1e-300)
    return np.column_stack([
        tau,
        -(tau / n) * sigma / (sigma + tensile),
        -tau * log(base) / n**2,
    ])


def fit_warren_spring(
    sigma_kpa: Sequence[float],
    tau_kpa: Sequence[float],
    sigma_pre_kpa: float,
    tau_pre_kpa: float,
    *,
    exponent_bounds: tuple[float, float] = (1.0, 3.0),
) -> CurvedLocus:
    """Least-squares Warren Spring fit (C, T > 0, n within ``exponent_bounds``) and its σc, σ1, σ2.

    Needs at least 3 points (3 parameters). φe from sin φe = (σ1 − σ2)/(σ1 + σ2) of the circle
    tangent to the curve; ``phi_end_deg`` is the slope angle of the curve at that tangency
    point (the curved-locus estimate of φsf).
    """
    sigma = np.asarray(sigma_kpa, dtype=float)
    tau = np.asarray(tau_kpa, dtype=float)
    if sigma.size < 3:
        raise ValueError("a Warren Spring fit needs at least 3 points")
    slope, intercept = np.polyfit(sigma, tau, 1) if np.ptp(sigma) > 0 else (0.0, float(tau.mean()))
    slope = max(float(slope), 1e-3)
    cohesion0 = max(float(intercept), 0.05 * float(tau.mean()), 1e-6)
    tensile0 = cohesion0 / slope
    best = None
    scale = float(np.sum(tau**2))
    for n0 in (1.0, 1.5, 2.0, 2.5):
        n0 = min(max(n0, exponent_bounds[0]), exponent_bounds[1])
        result = least_squares(
            lambda p: _warren_spring(p, sigma) - tau,
            x0=[math.log(cohesion0), math.log(tensile0), n0],
            jac=lambda p: _warren_spring_jacobian(p, sigma),
            bounds=([-30.0, -30.0, exponent_bounds[0]], [30.0, 30.0, exponent_bounds[1]]),
            x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=500,
        )
        if best is None or result.cost < best.cost:
            best = result
        if best.cost <= 1e-24 * scale:  # exact fit: no need for further starts
            break
    cohesion, tensile, n = math.exp(best.x[0]), math.exp(best.x[1]), float(best.x[2])
    residual = _warren_spring(best.x, sigma) - tau
    total = float(np.sum((tau - tau.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / total if total > 0 else math.nan
    flags = []
    if n >= exponent_bounds[1] - 1e-6:
        flags.append(Flag("ws_exponent_at_bound", f"Warren Spring n reached its upper bound {exponent_bounds[1]:g}"))

    def curve(s: np.ndarray) -> np.ndarray:
        return _warren_spring(best.x, s)

    lo = -tensile
    centre_c, _ = origin_circle_tangent(curve, lo, sigma_pre_kpa)
    centre_1, radius_1, sigma_touch = preshear_circle_tangent(curve, lo, sigma_pre_kpa, tau_pre_kpa)
    def slope_at(s: float) -> float:
        base = (s + tensile) / tensile
        return cohesion / (n * tensile) * base ** (1.0 / n - 1.0) if base > 0 else math.inf

    if math.isnan(centre_1):
        # As for the line: use the circle tangent at P to the curve shifted up through P.
        end_slope = slope_at(sigma_pre_kpa)
        centre_1 = sigma_pre_kpa + tau_pre_kpa * end_slope
        radius_1 = tau_pre_kpa * math.hypot(1.0, end_slope)
        sigma_touch = sigma_pre_kpa
        flags.append(Flag(
            "preshear_above_curve",
            f"the preshear point lies {tau_pre_kpa - float(curve(np.array([sigma_pre_kpa]))[0]):.3g} kPa above "
            "the Warren Spring curve: sigma_1 from the circle tangent at P to the curve shifted through P",
        ))
    sigma_1, sigma_2 = centre_1 + radius_1, centre_1 - radius_1
    phi_e = float(effective_angle_deg(sigma_1, sigma_2))
    phi_end = math.degrees(math.atan(slope_at(sigma_touch)))
    if tensile < 1e-6 * sigma_pre_kpa:
        flags.append(Flag(
            "ws_degenerate",
            f"Warren Spring fit degenerate: tensile strength T = {tensile:.2g} kPa -> 0 (the curve runs into "
            "the origin with a vertical tangent); its sigma_c is not meaningful, use the linear locus",
        ))
    return CurvedLocus(
        model="warren_spring",
        cohesion_kpa=cohesion,
        tensile_strength_kpa=tensile,
        exponent=n,
        r2=r2,
        sigma_c_kpa=2.0 * centre_c,
        sigma_1_kpa=sigma_1,
        sigma_2_kpa=sigma_2,
        phi_e_deg=phi_e,
        phi_end_deg=phi_end,
        flags=tuple(flags),
    )
