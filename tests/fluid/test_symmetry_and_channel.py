"""Axis symmetry of the discretisation and a wall-bounded exact solution (plane Poiseuille flow)."""
import numpy as np
import pytest

from fluid_cases import PERIODIC
from fluid_solver.navier_stokes import NavierStokesSolver

L = 2 * np.pi


def tg_in_plane(n, plane, steps=16, nu=0.05):
    """Taylor-Green in the (a, b) axis plane, one cell along the third axis; returns the max error."""
    a, b = plane
    c = 3 - a - b
    cells = [n, n, n]
    cells[c] = 1
    upper = [L, L, L]
    upper[c] = L / n
    s = NavierStokesSolver(dict(domain={"lower": [0, 0, 0], "upper": upper}, base_cells=cells,
                                boundaries=dict(PERIODIC), density=1.0, viscosity=nu))

    def exact(t):
        out = []
        for d in range(3):
            x = s.discretisation.face_coordinates(d)
            shape = s.discretisation.layout.owned_face_box(d)[1]
            if d == a:
                f = -np.cos(x[a]) * np.sin(x[b])
            elif d == b:
                f = np.sin(x[a]) * np.cos(x[b])
            else:
                f = np.zeros(shape)
            out.append(np.broadcast_to(f * np.exp(-2 * nu * t), shape).ravel())
        return out

    for d, f in enumerate(exact(0.0)):
        s.u[d].setArray(f)
    for _ in range(steps):
        s.step(1.0 / steps)
    return max(np.abs(s.u[d].getArray() - f).max() for d, f in enumerate(exact(s.t)))


def test_taylor_green_is_the_same_in_every_axis_plane():
    # the operators treat all axes alike: the same flow in the xy, yz and zx planes (and with the axes
    # swapped) has the same error up to rounding; any index slip along one axis would break this
    errors = [tg_in_plane(16, p) for p in ((0, 1), (1, 2), (2, 0), (1, 0))]
    assert errors[0] < 0.05
    assert np.allclose(errors, errors[0], rtol=1e-8, atol=1e-13), errors


def poiseuille_error(n, walls, f=1.0, nu=1.0, H=1.0):
    bcs = dict(PERIODIC, y_min="wall", y_max="wall" if walls == "wall" else "slip")
    s = NavierStokesSolver(dict(domain={"lower": [0, 0, 0], "upper": [0.25, H, 0.25]}, base_cells=[4, n, 2],
                                boundaries=bcs, density=1.0, viscosity=nu, body_force=[f, 0.0, 0.0]))
    for _ in range(60):                  # viscous time H^2/nu = 1 s; 6 s with implicit steps of 0.1 s
        s.step(0.1)
    y = (np.arange(n) + 0.5) * H / n
    exact = f / (2 * nu) * y * ((H if walls == "wall" else 2 * H) - y)
    u = s.u[0].getArray().reshape(s.discretisation.layout.faces(0))
    profile = u.mean(axis=(0, 2))
    assert np.abs(u - profile[None, :, None]).max() < 1e-10          # uniform along x and z
    assert np.abs(s.u[1].getArray()).max() < 1e-10
    return np.abs(profile - exact).max() / exact.max()


@pytest.mark.parametrize("walls", ["wall", "slip_top"])
def test_plane_poiseuille_flow_driven_by_a_body_force(walls):
    # periodic in x and z, no-slip at y = 0 and y = H, body force f along x (case key body_force):
    # steady u(y) = f/(2 nu) y (H - y). With the top wall replaced by slip: u = f/(2 nu) y (2H - y).
    # The interior stencil is exact for a parabola; the ghost-cell wall rule (wall half a cell out) is
    # second order. Measured relative errors: 1.59e-2, 3.92e-3 (walls, 8 and 16 cells), 3.9e-3, 9.8e-4 (slip).
    errors = [poiseuille_error(n, walls) for n in (8, 16)]
    order = np.log2(errors[0] / errors[1])
    assert order > 1.9 and errors[1] < 5e-3, errors


def test_3d_cavity_keeps_the_mirror_symmetry_about_its_mid_plane():
    # 3D lid-driven cube (lid along x, walls everywhere), 12^3, Re 100: the flow is symmetric about
    # z = 1/2 (u, v even, w odd). Every operator and the boundary fill must respect that to rounding.
    n = 12
    s = NavierStokesSolver(dict(
        domain={"lower": [0, 0, 0], "upper": [1, 1, 1]}, base_cells=[n, n, n], density=1.0, viscosity=0.01,
        boundaries={"x_min": "wall", "x_max": "wall", "y_min": "wall",
                    "y_max": {"type": "wall", "velocity": [1, 0, 0]}, "z_min": "wall", "z_max": "wall"}))
    for _ in range(50):
        s.step(0.8 / n)
    u, v, w = (s.u[d].getArray().reshape(s.discretisation.layout.faces(d)) for d in range(3))
    assert np.abs(u).max() > 0.5 and np.abs(w).max() > 1e-3          # a real 3D flow
    assert np.abs(u - u[:, :, ::-1]).max() < 1e-12
    assert np.abs(v - v[:, :, ::-1]).max() < 1e-12
    assert np.abs(w + w[:, :, ::-1]).max() < 1e-12
    assert s.max_divergence() < 1e-9
