"""Mohr-circle geometry of a linearised yield locus (pure numpy, vectorised).

All functions take and return plain floats or numpy arrays of one stress unit (the callers
use kPa); angles are in degrees where the name says ``_deg``. The yield locus is the line
``tau = tau_c + slope * sigma`` (Schulze, *Powders and Bulk Solids*, ch. 3; ASTM D6773 §11).

>>> round(float(unconfined_yield_strength(1.0, 0.75)), 12)
4.0
>>> circle = consolidation_circle(8.0, 5.6, 1.0, 0.75)
>>> [round(float(v), 9) for v in (circle.centre, circle.radius, circle.sigma_1, circle.sigma_2)]
[8.0, 5.6, 13.6, 2.4]
>>> flowability(3.4)
'cohesive'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shearlab.portable import elementwise

__all__ = [
    "ConsolidationCircle",
    "FLOWABILITY_CLASSES",
    "consolidation_circle",
    "effective_angle_deg",
    "flowability",
    "unconfined_yield_strength",
]


def unconfined_yield_strength(tau_c, slope):
    """Unconfined yield strength σc of the Mohr circle through the origin tangent to the locus.

    σc = 2 τc (sqrt(1 + m²) + m), m the slope (= 2 τc tan(45° + φlin/2)); Schulze ch. 3.
    A negative τc gives a negative value: the caller decides what that means (it flags it).
    """
    tau_c = np.asarray(tau_c, dtype=float)
    slope = np.asarray(slope, dtype=float)
    return 2.0 * tau_c * (np.hypot(1.0, slope) + slope)


@dataclass(frozen=True)
class ConsolidationCircle:
    """The Mohr circle through the preshear point P tangent to the locus (arrays or floats).

    ``tangent`` is False where P lies above the locus (B² < C): there the circle is the one
    tangent, at P, to the locus shifted parallel through P, and the caller must flag it.
    """

    centre: np.ndarray
    radius: np.ndarray
    tangent: np.ndarray

    @property
    def sigma_1(self):
        """Major principal stress σ1 = centre + radius."""
        return self.centre + self.radius

    @property
    def sigma_2(self):
        """Minor principal stress σ2 = centre − radius."""
        return self.centre - self.radius


def consolidation_circle(sigma_pre, tau_pre, tau_c, slope) -> ConsolidationCircle:
    """Circle through P = (σpre, τpre) with its centre on the σ axis, tangent to the locus.

    Tangency of the circle (centre x, radius R, R² = (σpre − x)² + τpre²) to τ = τc + m σ
    gives x² − 2 B x + C = 0 with B = σpre (1 + m²) + τc m and
    C = (1 + m²)(σpre² + τpre²) − τc² (ASTM D6773 / Schulze). The smaller root is taken, so
    the tangency point lies at σ ≤ σpre; it is computed as C / (B + sqrt(B² − C)) to avoid
    cancellation. Where B² < C the point lies above the locus and no such circle exists; the
    circle tangent at P to the parallel locus through P is returned (centre σpre + m τpre,
    radius τpre sqrt(1 + m²)), which is also the limit of the tangent case as P reaches the
    locus, with ``tangent`` False.
    """
    sigma_pre = np.asarray(sigma_pre, dtype=float)
    tau_pre = np.asarray(tau_pre, dtype=float)
    tau_c = np.asarray(tau_c, dtype=float)
    slope = np.asarray(slope, dtype=float)
    one_m2 = 1.0 + slope * slope
    b = sigma_pre * one_m2 + tau_c * slope
    c = one_m2 * (sigma_pre**2 + tau_pre**2) - tau_c**2
    discriminant = b * b - c
    # Round-off tolerance: P exactly on the locus gives B² = C (one tangent circle, at P).
    tangent = discriminant >= -1e-12 * b * b
    root = np.sqrt(np.where(tangent, np.maximum(discriminant, 0.0), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        centre_tangent = np.where(b + root > 0.0, c / (b + root), b - root)
    centre_shifted = sigma_pre + slope * tau_pre
    centre = np.where(tangent, centre_tangent, centre_shifted)
    radius = np.where(
        tangent,
        np.sqrt((sigma_pre - centre) ** 2 + tau_pre**2),
        tau_pre * np.sqrt(one_m2),
    )
    return ConsolidationCircle(centre=centre, radius=radius, tangent=tangent)


def effective_angle_deg(sigma_1, sigma_2):
    """Effective angle of internal friction: sin φe = (σ1 − σ2)/(σ1 + σ2) (Jenike; Schulze)."""
    sigma_1 = np.asarray(sigma_1, dtype=float)
    sigma_2 = np.asarray(sigma_2, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (sigma_1 - sigma_2) / (sigma_1 + sigma_2)
    return np.degrees(elementwise(math.asin, np.clip(ratio, -1.0, 1.0)))  # portable.py: same bits on every host


#: Jenike's flowability classes by ffc = σ1/σc (Schulze, ch. 3): lower bound, name.
FLOWABILITY_CLASSES = (
    (-math.inf, "not flowing"),
    (1.0, "very cohesive"),
    (2.0, "cohesive"),
    (4.0, "easy-flowing"),
    (10.0, "free-flowing"),
)


def flowability(ffc: float | None) -> str:
    """Class of a flow function coefficient: < 1 not flowing, 1–2 very cohesive, 2–4 cohesive,
    4–10 easy-flowing, ≥ 10 free-flowing (an infinite ffc, σc = 0, is free-flowing)."""
    if ffc is None or (isinstance(ffc, float) and math.isnan(ffc)):
        return "undetermined"
    name = FLOWABILITY_CLASSES[0][1]
    for lower, label in FLOWABILITY_CLASSES:
        if ffc >= lower:
            name = label
    return name
