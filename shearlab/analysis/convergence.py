"""Observed order of convergence from paired runs at three step sizes (h, h/r, h/r²).

Richardson's argument (Roache, *Verification and Validation in Computational Science and
Engineering*, 1998, ch. 5; Oberkampf & Roy, *Verification and Validation in Scientific
Computing*, 2010, §8.6, "observed order of accuracy"): if a result depends on the step as
``f(h) = f0 + C h^p`` for small h, the changes between successive levels refined by ``r``,
``d1 = f(h/r) - f(h)`` and ``d2 = f(h/r²) - f(h/r)``, stand in the ratio ``d2 / d1 = r^-p``:
0.5 for a first-order error halving h, 0.25 for a second-order one. Then
``p = -log(d2/d1) / log(r)``, the limit is ``f0 = f(h/r²) + d2 · R / (1 - R)`` with
``R = d2/d1`` (the rest of the geometric series), and the coarse level's error is
``f(h) - f0 = -d1 / (1 - R)``.

DEM runs are chaotic, so each level's result carries a filling and trajectory scatter far
larger than round-off. The choice here (not in those texts, which treat deterministic
grids): the levels are *paired*, each seed's three runs starting from one bed (common random
numbers), and the differences are formed per seed and then averaged; the ratio is pooled over
the quantities (the shear points of one locus move together) as
``R = mean_s(Σ_q d2) / mean_s(Σ_q d1)``, its standard error by the delta method over the
seeds, its 95 % interval with Student's t on seeds − 1 degrees of freedom. When the interval
of ``d1`` reaches zero the data cannot give an order (``order`` is NaN and ``decided`` False).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class ObservedOrder:
    """Paired three-level convergence of ``quantities`` over ``seeds`` (see the module)."""

    quantities: tuple[str, ...]
    seeds: int
    refinement: float
    d1: np.ndarray  # per quantity: mean over seeds of f(h/r) - f(h)
    d1_se: np.ndarray
    d2: np.ndarray  # per quantity: mean over seeds of f(h/r²) - f(h/r)
    d2_se: np.ndarray
    ratio: float  # pooled d2/d1 (r^-p)
    ratio_se: float
    ratio_ci: tuple[float, float]
    order: float  # -log(ratio)/log(r); NaN unless 0 < ratio < 1
    limit: np.ndarray = field(repr=False)  # per quantity: the extrapolated h -> 0 mean
    coarse_error: np.ndarray = field(repr=False)  # per quantity: f(h) - limit
    decided: bool = False  # the pooled d1 differs from zero at 95 %

    def to_rows(self) -> list[dict]:
        """One row per quantity (for a CSV)."""
        return [{"quantity": q, "d1": float(self.d1[k]), "d1_se": float(self.d1_se[k]),
                 "d2": float(self.d2[k]), "d2_se": float(self.d2_se[k]),
                 "limit": float(self.limit[k]), "coarse_error": float(self.coarse_error[k])}
                for k, q in enumerate(self.quantities)]


def observed_order(coarse, middle, fine, quantities=None, refinement: float = 2.0) -> ObservedOrder:
    """The observed order of paired results at steps h, h/r and h/r².

    ``coarse``, ``middle``, ``fine``: arrays of shape (seeds, quantities), row s of each from
    the same seed's bed. Needs at least two seeds (a standard error)."""
    a, b, c = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (coarse, middle, fine))
    if not (a.shape == b.shape == c.shape):
        raise ValueError(f"observed_order: shapes {a.shape}, {b.shape}, {c.shape} differ: allowed equal (seeds, quantities)")
    seeds, n_q = a.shape
    if seeds < 2:
        raise ValueError(f"observed_order: {seeds} seed: allowed >= 2 (a standard error needs two)")
    if refinement <= 1.0:
        raise ValueError(f"observed_order: refinement {refinement!r}: allowed > 1")
    names = tuple(quantities) if quantities is not None else tuple(f"q{k}" for k in range(n_q))
    d1s, d2s = b - a, c - b
    root_n = math.sqrt(seeds)
    d1, d2 = d1s.mean(axis=0), d2s.mean(axis=0)
    d1_se, d2_se = d1s.std(axis=0, ddof=1) / root_n, d2s.std(axis=0, ddof=1) / root_n
    # pooled over the quantities, per seed; then the ratio of the means and its delta-method s.e.
    p1, p2 = d1s.sum(axis=1), d2s.sum(axis=1)
    m1, m2 = p1.mean(), p2.mean()
    var1, var2 = p1.var(ddof=1) / seeds, p2.var(ddof=1) / seeds
    cov = np.cov(p1, p2, ddof=1)[0, 1] / seeds
    t = float(stats.t.ppf(0.975, seeds - 1))
    decided = bool(abs(m1) > t * math.sqrt(var1)) if var1 > 0 else bool(m1 != 0.0)
    if m1 == 0.0:
        ratio = ratio_se = float("nan")
    else:
        ratio = m2 / m1
        ratio_se = math.sqrt(max(var2 + ratio**2 * var1 - 2.0 * ratio * cov, 0.0)) / abs(m1)
    ratio_ci = (ratio - t * ratio_se, ratio + t * ratio_se)
    in_range = decided and 0.0 < ratio < 1.0
    order = -math.log(ratio) / math.log(refinement) if in_range else float("nan")
    if in_range:
        limit = c.mean(axis=0) + d2 * ratio / (1.0 - ratio)
        coarse_error = -d1 / (1.0 - ratio)
    else:
        limit = np.full(n_q, np.nan)
        coarse_error = np.full(n_q, np.nan)
    return ObservedOrder(names, seeds, float(refinement), d1, d1_se, d2, d2_se, float(ratio),
                         float(ratio_se), (float(ratio_ci[0]), float(ratio_ci[1])), float(order),
                         limit, coarse_error, decided)
