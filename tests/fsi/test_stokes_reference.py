"""The references the immersed-boundary tests measure against: the exact cylinder and the discrete layer."""
import numpy as np
import pytest

from stokes_reference import discrete_stokes_layer_damping, stokes_coefficients


@pytest.mark.parametrize("wall", ["node", "face"])
def test_discrete_stokes_layer_converges_at_second_order(wall):
    err = [abs(discrete_stokes_layer_damping(r, wall) - 1.0) for r in (4.0, 8.0, 16.0, 32.0)]
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.1), orders


def test_discrete_stokes_layer_matches_a_direct_solve():
    # the closed form against the linear system of the same scheme on 400 cells (the layer has decayed)
    nu, omega, h = 1.0, 2.0, 0.8                 # delta = 1, delta/h = 1.25
    n = 400
    for wall in ("node", "face"):
        A = np.zeros((n, n), dtype=complex)
        rhs = np.zeros(n, dtype=complex)
        for j in range(n):
            A[j, j] = 1j * omega + 2 * nu / h**2
            if j + 1 < n:
                A[j, j + 1] = -nu / h**2
            if j > 0:
                A[j, j - 1] = -nu / h**2
        if wall == "node":                       # unknowns u_1..u_n, u_0 = 1
            rhs[0] = nu / h**2
            u = np.linalg.solve(A, rhs)
            shear = (1.0 - u[0]) / h
        else:                                    # unknowns u_0..u_{n-1}, ghost 2 - u_0
            A[0, 0] += nu / h**2
            rhs[0] = 2 * nu / h**2
            u = np.linalg.solve(A, rhs)
            shear = 2 * (1.0 - u[0]) / h
        delta = np.sqrt(2 * nu / omega)
        assert abs(shear.real * delta - discrete_stokes_layer_damping(delta / h, wall)) < 1e-12


def test_stokes_cylinder_boundary_layer_limit():
    # large beta: G = 1 + 4/(ka) + O(1/(ka)^2) with ka = (1 + i) R / delta, so C_a - 1 and the damping
    # both tend to 2 delta / R (Stokes' boundary-layer limit)
    D, f = 0.02, 0.05
    for beta in (1e3, 1e4):
        nu = D * D * f / beta
        delta = np.sqrt(nu / (np.pi * f))
        ca, damping = stokes_coefficients(D, f, nu)
        limit = 2 * delta / (D / 2)
        assert abs((ca - 1) / limit - 1) < 3 * delta / D and abs(damping / limit - 1) < 3 * delta / D
