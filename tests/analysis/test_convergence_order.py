"""Observed order of convergence from paired runs (shearlab.analysis.convergence) against
results whose step dependence is known exactly."""

import math

import numpy as np
import pytest

from shearlab.analysis.convergence import observed_order


def _levels(f0, slope, order, h, refinement, bed_offsets, noise=None):
    """Paired results f = f0 + bed + slope h^order at h, h/r, h/r² (seeds x quantities)."""
    out = []
    for level in range(3):
        step = h / refinement**level
        f = f0[None, :] + bed_offsets[:, None] + slope[None, :] * step**order
        if noise is not None:
            f = f + noise[level]
        out.append(f)
    return out


@pytest.mark.parametrize("order, refinement", [(1.0, 2.0), (2.0, 2.0), (1.0, 3.0), (1.5, 2.0)])
def test_exact_power_law_gives_its_order_limit_and_coarse_error(order, refinement):
    rng = np.random.default_rng(3)
    f0 = np.array([22.0, 27.0, 32.0, 36.0, 38.0])
    slope = np.array([1.0, 1.5, 2.0, 2.5, 2.5]) * 4.0
    beds = rng.normal(0.0, 3.0, size=4)  # the filling's offset, the same at every level
    a, b, c = _levels(f0, slope, order, 1.0, refinement, beds)
    result = observed_order(a, b, c, refinement=refinement)
    assert result.ratio == pytest.approx(refinement**-order, rel=1e-12)
    assert result.order == pytest.approx(order, rel=1e-12)
    assert result.decided
    # the limit is the seeds' mean at h -> 0; the coarse level's error is slope h^order
    np.testing.assert_allclose(result.limit, f0 + beds.mean(), rtol=1e-12)
    np.testing.assert_allclose(result.coarse_error, slope * 1.0**order, rtol=1e-12)
    np.testing.assert_allclose(result.d1, slope * (refinement**-order - 1.0), rtol=1e-12)


def test_differences_without_a_trend_give_no_order():
    rng = np.random.default_rng(5)
    base = rng.normal(30.0, 3.0, size=(3, 5))
    a, b, c = (base + rng.normal(0.0, 1.0, size=base.shape) for _ in range(3))
    result = observed_order(a, b, c)
    assert not result.decided
    assert math.isnan(result.order)
    assert np.isnan(result.limit).all()


def test_the_ratio_interval_covers_the_true_ratio_about_95_percent_of_the_time():
    """Noisy first-order data (noise a fifth of d1 per seed and point): the t interval of
    the pooled ratio covers 0.5 in about 95 % of trials."""
    rng = np.random.default_rng(11)
    f0 = np.full(5, 30.0)
    slope = np.full(5, -5.0)
    hits, trials, seeds = 0, 400, 8
    for _ in range(trials):
        beds = rng.normal(0.0, 3.0, size=seeds)
        noise = rng.normal(0.0, 0.5, size=(3, seeds, 5))
        a, b, c = _levels(f0, slope, 1.0, 1.0, 2.0, beds, noise)
        lo, hi = observed_order(a, b, c).ratio_ci
        hits += lo <= 0.5 <= hi
    assert 0.90 <= hits / trials <= 0.99


def test_bad_input_is_named():
    a = np.zeros((3, 5))
    with pytest.raises(ValueError, match="shapes"):
        observed_order(a, a, np.zeros((3, 4)))
    with pytest.raises(ValueError, match="allowed >= 2"):
        observed_order(a[:1], a[:1], a[:1])
    with pytest.raises(ValueError, match="allowed > 1"):
        observed_order(a, a + 1, a + 1.5, refinement=1.0)
