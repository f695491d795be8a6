"""Natural frequencies of steel tubes against the exact Timoshenko references (docs/references.md §2).

Tube: the seed case's 10" schedule-120 pipe (D_o = 0.27305 m, D_i = 0.23017 m), bare steel, L/D = 15
(L = 4.09575 m): thick enough that Euler-Bernoulli is off by 4-11 % for modes 2-3 while the Timoshenko element
must be within 0.3 %.
"""
import math

import numpy as np
import pytest

from beams import TUBE, bending_pairs, cantilever, section_constants, simply_supported
from timoshenko_reference import EB_CANTILEVER, cantilever_omegas, simply_supported_omega

L = 15 * TUBE.outer_diameter
EI, KGA, RHO_A, RHO_I = section_constants()
REF_CANTILEVER = cantilever_omegas(EI, KGA, RHO_A, RHO_I, L, 3) / (2 * math.pi)
REF_SIMPLY = np.array([simply_supported_omega(EI, KGA, RHO_A, RHO_I, L, n) for n in (1, 2, 3)]) / (2 * math.pi)
EB_CANT = np.array(EB_CANTILEVER) ** 2 / (2 * math.pi * L ** 2) * math.sqrt(EI / RHO_A)
EB_SIMPLY = np.array([1, 2, 3]) ** 2 * math.pi / (2 * L ** 2) * math.sqrt(EI / RHO_A)
MESH = 24   # elements; measured worst error at this mesh: 0.104 % (simply supported, mode 3)


def test_reference_reduces_to_euler_bernoulli():
    """The determinant reference with a rigid-shear, inertia-free section gives the textbook beta L."""
    w = cantilever_omegas(EI, 1e9 * EI, RHO_A, 1e-12 * RHO_I, L, 3)
    beta_l = np.sqrt(w * L ** 2 / math.sqrt(EI / RHO_A))
    np.testing.assert_allclose(beta_l, EB_CANTILEVER, rtol=2e-6)   # table given to 7 digits


def test_thick_tube_is_where_euler_bernoulli_fails():
    """At L/D = 15 Euler-Bernoulli is > 2 % off from mode 2 on (so the checks below do test shear)."""
    assert np.all(np.abs(EB_CANT[1:] / REF_CANTILEVER[1:] - 1) > 0.02)
    assert np.all(np.abs(EB_SIMPLY[1:] / REF_SIMPLY[1:] - 1) > 0.02)


@pytest.mark.parametrize("support, reference", [(cantilever, REF_CANTILEVER), (simply_supported, REF_SIMPLY)],
                         ids=["cantilever", "simply_supported"])
def test_first_three_bending_pairs(support, reference):
    """Modes 1-3 each as a degenerate pair (the two bending planes of a round tube), < 0.3 % at 24 elements.
    The element converges at second order here (below), and 24 elements leave <= 0.11 % on mode 3."""
    pairs = bending_pairs(support(L, MESH), 3)
    np.testing.assert_allclose(pairs[:, 0], pairs[:, 1], rtol=1e-9)       # same in both planes
    err = np.abs(pairs[:, 0] / reference - 1)
    assert np.all(err < 3e-3), err


@pytest.mark.parametrize("support, reference", [(cantilever, REF_CANTILEVER), (simply_supported, REF_SIMPLY)],
                         ids=["cantilever", "simply_supported"])
def test_convergence_order_with_shear(support, reference):
    """Observed order under refinement 8 -> 16 -> 32 elements. The interdependent-interpolation Timoshenko
    element has constant shear strain per element, so the shear energy and the frequency error converge at
    order 2 when shear matters (Phi ~ 2-7 here); measured 2.02-2.11."""
    errors = np.array([np.abs(bending_pairs(support(L, n), 3)[:, 0] / reference - 1) for n in (8, 16, 32)])
    order = np.log2(errors[:-1] / errors[1:])
    assert np.all((order > 1.85) & (order < 2.3)), order


def test_convergence_order_without_shear():
    """In the Euler-Bernoulli limit (kappa -> infinity, Phi -> 0) the same element is the Hermite cubic with
    consistent mass: order 4 in frequency (measured 3.8-4.5 from 4 -> 8 -> 16 elements)."""
    import dataclasses

    rigid_shear = dataclasses.replace(TUBE, shear_coefficient=1e6)
    ei, kga, rho_a, rho_i = section_constants(rigid_shear)
    ref = np.array([simply_supported_omega(ei, kga, rho_a, rho_i, L, n) for n in (1, 2, 3)]) / (2 * math.pi)
    errors = np.array([np.abs(bending_pairs(simply_supported(L, n, section=rigid_shear), 3)[:, 0] / ref - 1)
                       for n in (4, 8, 16)])
    order = np.log2(errors[:-1] / errors[1:])
    assert np.all(order > 3.7), order


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 2, 3)], ids=["x", "y", "z", "oblique"])
def test_frequencies_do_not_depend_on_orientation(direction):
    """Local axes are well defined for any direction, vertical included: same spectrum (cantilever)."""
    from structure_solver.timoshenko.eigen import natural_modes

    from beams import RIGID, straight_tube

    beam = straight_tube(L, 12, direction=direction)
    beam.add_support(0, RIGID, RIGID)
    beam.assemble()
    f = natural_modes(beam.K, beam.M, 8).frequencies_hz
    ref = bending_pairs(cantilever(L, 12), 1)[0, 0]
    np.testing.assert_allclose(f[:2], ref, rtol=1e-9)


def test_sparse_and_dense_eigen_paths_agree(monkeypatch):
    """Above eigen.DENSE_LIMIT DOFs ARPACK shift-invert is used; both paths give the same spectrum and
    mass-normalised shapes (160 elements = 966 DOFs)."""
    from structure_solver.timoshenko import eigen

    beam = cantilever(L, 160)
    assert beam.ndof > eigen.DENSE_LIMIT
    sparse = eigen.natural_modes(beam.K, beam.M, 8)
    monkeypatch.setattr(eigen, "DENSE_LIMIT", 10 ** 6)
    dense = eigen.natural_modes(beam.K, beam.M, 8)
    np.testing.assert_allclose(sparse.omega, dense.omega, rtol=1e-9)
    gram = sparse.shapes.T @ (beam.M @ sparse.shapes)
    np.testing.assert_allclose(gram, np.eye(8), atol=1e-8)
