"""Geometric stiffness: axial tension raises simply supported frequencies as
omega^2 = omega_0^2 (1 + N L^2 / (E I n^2 pi^2)) (docs/references.md §2; an Euler-Bernoulli result).

Slender tube L/D = 50, 40 elements, modes 1-3, N = -0.5, 0.5 and 2 times the Euler load.
"""
import dataclasses
import math

import numpy as np
import pytest

from beams import TUBE, bending_pairs, section_constants, simply_supported

L = 50 * TUBE.outer_diameter
EI = section_constants()[0]
N_CRITICAL = math.pi ** 2 * EI / L ** 2     # Euler buckling load of the first mode [N]
FRACTIONS = pytest.mark.parametrize("fraction", [0.5, 2.0, -0.5], ids=["tension 0.5 Ncr", "tension 2 Ncr",
                                                                        "compression 0.5 Ncr"])


def _ratio_and_expected(fraction, section):
    N = fraction * N_CRITICAL
    f0 = bending_pairs(simply_supported(L, 40, section=section), 3)[:, 0]
    f = bending_pairs(simply_supported(L, 40, section=section, axial_force=N), 3)
    np.testing.assert_allclose(f[:, 0], f[:, 1], rtol=1e-9)       # both planes stiffen alike
    n = np.arange(1, 4)
    return (f[:, 0] / f0) ** 2, 1 + N * L ** 2 / (EI * n ** 2 * math.pi ** 2)


@FRACTIONS
def test_tension_stiffening_euler_bernoulli_limit(fraction):
    """With rigid shear (kappa = 1e8) the formula is the exact answer of the discretised problem up to the
    O(h^4) mesh error: measured <= 8e-7 at 40 elements, checked to 2e-6."""
    ratio, expected = _ratio_and_expected(fraction, dataclasses.replace(TUBE, shear_coefficient=1e8))
    np.testing.assert_allclose(ratio, expected, rtol=2e-6)


@FRACTIONS
def test_tension_stiffening_with_shear(fraction):
    """With Cowper's kappa the Timoshenko answer departs from the Euler-Bernoulli formula by the shear
    flexibility (measured 0.07-0.33 % at L/D = 50, growing with n and |N|); checked to 0.5 %."""
    ratio, expected = _ratio_and_expected(fraction, TUBE)
    np.testing.assert_allclose(ratio, expected, rtol=5e-3)
