"""Elementwise maths on arrays with the C library's result on every host, so a seed repeats
its run and its evaluation.

NumPy chooses its loops when it is imported, by what the processor can do. On a host with
AVX-512 (NumPy's ``X86_V4`` level) ``x ** 3``, ``np.power``, ``np.exp``, ``np.log``,
``np.log10``, ``np.cbrt``, ``np.arcsin``, ``np.arctan`` … on an array use NumPy's own
vectorised approximations; on an AVX2 host the same calls go to the C library (glibc's
``pow``, ``exp``, …), as Python's :mod:`math` does. Measured on 20 001 values: ``x ** 3``
differed from ``math.pow`` in its last bit in 1005 elements on an AVX-512 host and in none
on AVX2 (``NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL"`` gives the AVX2 loops on the
AVX-512 host), ``np.arcsin`` in 1709. A particle mass ``4/3 π r³ ρ`` one bit off is enough
for a chaotic granular run to take another path: the quick demo from one seed gave φe 80.8°
on AVX-512 hosts and 61.1° on AVX2 hosts until its masses and radii were computed this way
(and a curved locus fitted to the same points moved in its sixth digit). Sums, products,
``sqrt``, ``sin``/``cos`` and ``arctan2`` gave the same bits under both loops and stay with
NumPy; scalars (``np.float64 ** 3``, Python floats) go to the C library already, but a
NumPy function of a scalar (``np.exp(np.float64(x))``) does not. The compiled kernels are
not affected: Numba's code for znver1 (AVX2) and znver5 (AVX-512) wrote the same records.

Used for: masses and volumes (scene, cell, inflow), the size table's weights and moments,
cluster radii; in the evaluation φe's arcsin, the Warren Spring fit, the flow function's
log-log fit, the bootstrap's arctan; the calibration's log-k_adh line. Everything here works
element by element through :mod:`math` (a few hundred nanoseconds an element: for the
arrays a scene is built from and an evaluation's grids, not for a time loop).
"""

from __future__ import annotations

import math

import numpy as np


def elementwise(function, x):
    """``function`` (one of :mod:`math`'s, a float of a float) on every element of ``x``: an
    array of its shape for an array, a float for a scalar."""
    values = np.asarray(x, dtype=float)
    out = np.fromiter((function(v) for v in values.ravel().tolist()), dtype=float, count=values.size)
    return out.reshape(values.shape) if values.ndim else float(out[0])


def power(x, exponent: float):
    """``x ** exponent`` element by element with :func:`math.pow` (the C library's ``pow``)."""
    e = float(exponent)
    return elementwise(lambda v: math.pow(v, e), x)


def log(x):
    """Natural logarithm element by element with :func:`math.log` (the C library's ``log``).
    Non-positive values raise ``ValueError``."""
    return elementwise(math.log, x)


def sphere_volume(radius):
    """``4/3 π r³`` (m³) of each radius (m), with :func:`power` (the C library's ``r³``)."""
    return 4.0 / 3.0 * math.pi * power(radius, 3)
