"""shearlab.portable: elementwise maths with the C library's bits whatever loops NumPy chose."""

import math

import numpy as np
import pytest

from shearlab.analysis.mohr import effective_angle_deg
from shearlab.portable import elementwise, log, power, sphere_volume


@pytest.mark.parametrize("exponent", [3, 1.0 / 3.0, 1.5, -1.0 / 1.5, 2])
def test_power_is_the_c_librarys_pow_element_by_element(exponent):
    radii = np.random.default_rng(4).uniform(0.5e-3, 3e-3, (40, 51))
    expected = np.array([[math.pow(v, exponent) for v in row] for row in radii])
    got = power(radii, exponent)
    assert got.shape == radii.shape and got.dtype == float
    assert np.array_equal(got, expected)  # bit for bit, not approximately
    assert power(2.0, 3) == 8.0 and isinstance(power(2.0, 3), float)
    assert power(np.float64(2.5e-3), exponent) == math.pow(2.5e-3, exponent)
    assert power([], 3).shape == (0,)


def test_sphere_volume():
    assert sphere_volume(0.5) == pytest.approx(math.pi / 6.0, rel=1e-15)
    radii = np.array([1e-3, 2e-3, 3.175e-3])
    assert np.array_equal(sphere_volume(radii), np.array([4.0 / 3.0 * math.pi * math.pow(r, 3) for r in radii]))


def test_log_is_the_c_librarys_log_element_by_element():
    values = np.random.default_rng(5).uniform(1e-6, 50.0, (7, 300))
    assert np.array_equal(log(values), np.array([[math.log(v) for v in row] for row in values]))
    assert log(math.e) == 1.0 and isinstance(log(2.0), float)
    assert math.isnan(log(math.nan))
    with pytest.raises(ValueError):
        log(np.array([1.0, 0.0]))


@pytest.mark.parametrize("function", [math.asin, math.atan, math.log10, math.exp])
def test_elementwise_applies_the_math_function_to_every_element(function):
    values = np.random.default_rng(6).uniform(0.01, 0.99, (3, 400))
    assert np.array_equal(elementwise(function, values), np.array([[function(v) for v in row] for row in values]))
    assert elementwise(function, 0.5) == function(0.5)


def test_effective_angle_takes_the_c_librarys_arcsin():
    sigma_1 = np.random.default_rng(8).uniform(20.0, 90.0, 500)
    sigma_2 = sigma_1 * np.random.default_rng(9).uniform(0.05, 0.6, 500)
    expected = [math.degrees(math.asin((a - b) / (a + b))) for a, b in zip(sigma_1, sigma_2)]
    assert np.allclose(effective_angle_deg(sigma_1, sigma_2), expected, rtol=1e-15, atol=0.0)
    assert np.array_equal(effective_angle_deg(sigma_1, sigma_2),
                          np.degrees([math.asin((a - b) / (a + b)) for a, b in zip(sigma_1, sigma_2)]))
    assert effective_angle_deg(30.0, 10.0) == pytest.approx(30.0)
