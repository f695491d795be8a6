"""The immersed boundary's body-forcing hook (navier_stokes/immersed_forcing.py): its contract with a
stand-in solver, and the real stepper with it."""
from types import SimpleNamespace

import numpy as np

from coupler.solver_api import InterfaceDescription
from fluid_solver.immersed_boundary import ImmersedBody, StaggeredBox, generate_surface
from fluid_solver.navier_stokes import NavierStokesSolver
from fluid_solver.navier_stokes.immersed_forcing import ImmersedForcing


class ArrayVec:
    """The two PETSc Vec methods the hook uses, on a numpy array."""

    def __init__(self, values):
        self.values = np.array(values, dtype=float)

    def getArray(self, readonly=False):
        return self.values

    def setArray(self, values):
        self.values[...] = values


def _beam(start, end, n_elements, diameter):
    """A straight beam of n_elements between two points [m]."""
    t = np.linspace(0.0, 1.0, n_elements + 1)[:, None]
    start, end = np.asarray(start, float), np.asarray(end, float)
    n = n_elements + 1
    tributary = np.full(n, float(np.linalg.norm(end - start)) / n_elements)
    tributary[[0, -1]] *= 0.5
    return InterfaceDescription(start + t * (end - start), np.arange(n), tributary, np.full(n, float(diameter)),
                                elements=np.stack([np.arange(n - 1), np.arange(1, n)], axis=1))


def test_hook_forces_u_star_with_dt_one_over_a0_and_leaves_dirichlet_faces():
    cells = (16, 16, 4)
    periodic = (False, False, True)
    dx = np.array([1.0 / 16, 1.0 / 16, 0.1 / 4])
    box = StaggeredBox(np.zeros(3), dx, [0, 0, 0], [15, 15, 3], cells, periodic)
    shapes = [box.owned_face_shape(d) for d in range(3)]
    assert shapes[0] == (17, 16, 4) and shapes[2] == (16, 16, 4)
    beam = _beam([0.5, 0.5, 0.0], [0.5, 0.5, 0.1], 2, 0.3)
    surface = generate_surface(beam, float(dx[0]), domain_lower=[0, 0, 0], domain_upper=[1, 1, 0.1],
                               periodic=periodic)
    body = ImmersedBody(beam, surface, box, "roma3", forcing_iterations=3, layout="owned")
    kinematics = np.zeros((3, 12))
    kinematics[:, 6] = 0.2
    body.move(kinematics)
    masks = []
    for d in range(3):
        mask = np.zeros(shapes[d], dtype=bool)
        if d == 0:
            mask[[0, -1]] = True          # u on the x walls
        masks.append(mask.ravel())
    solver = SimpleNamespace(nu=0.0, discretisation=SimpleNamespace(face_shape=lambda d: shapes[d], dir_mask=masks))
    hook = ImmersedForcing(body, method="direct")
    u_star = [ArrayVec(np.zeros(int(np.prod(s)))) for s in shapes]
    a0 = 1.5 / 0.01                       # SBDF2 at dt = 0.01 s
    hook(solver, u_star, 0.01, a0)
    result = body.last_result
    for d in range(3):
        np.testing.assert_allclose(u_star[d].values, (result.force_density[d] / a0).ravel(), atol=1e-15)
        assert np.all(u_star[d].values[masks[d]] == 0.0)
    # the forcing's time step is 1 / a0: doubling a0 gives the same u* and twice the force
    again = [ArrayVec(np.zeros(int(np.prod(s)))) for s in shapes]
    hook(solver, again, 0.01, 2.0 * a0)
    for d in range(3):
        np.testing.assert_allclose(again[d].values, u_star[d].values, atol=1e-14)
    np.testing.assert_allclose(body.last_result.lagrangian_force, 2.0 * result.lagrangian_force, rtol=1e-12,
                               atol=1e-9)
    assert result.slip[-1] < result.slip[0]
    assert np.max(np.abs(u_star[0].values)) > 0.1      # the body moved the fluid near it


def test_multi_direct_forcing_stops_the_flow_inside_a_fixed_cylinder():
    # uniform 0.5 m/s stream (periodic x, slip y) past a fixed cylinder D = 0.25 m along z, 32^2 x 2 cells,
    # 40 steps of 0.01 s. The forcing acts on u* before the projection, so the body velocity is met to the
    # forcing's slip and the projection's correction, not exactly: measured u = 0.044 m/s at the axis.
    n, Lz = 32, 2.0 / 32
    s = NavierStokesSolver(dict(
        domain={"lower": [0, 0, 0], "upper": [1, 1, Lz]}, base_cells=[n, n, 2],
        boundaries={"x_min": "periodic", "x_max": "periodic", "y_min": "slip", "y_max": "slip",
                    "z_min": "periodic", "z_max": "periodic"},
        density=1.0, viscosity=0.01, initial_condition={"type": "uniform", "velocity": [0.5, 0, 0]}))
    grid = s.discretisation
    beam = _beam([0.5, 0.5, 0.0], [0.5, 0.5, Lz], 1, 0.25)
    surface = generate_surface(beam, float(grid.dx[0]), domain_lower=[0, 0, 0], domain_upper=[1, 1, Lz],
                               periodic=grid.layout.periodic)
    body = ImmersedBody(beam, surface, grid.immersed_box(), "roma3", forcing_iterations=3, layout="owned")
    body.move(np.zeros((2, 12)))
    s.body_forcing = ImmersedForcing(body, viscous_forcing="explicit", method="direct")
    slips = []
    for _ in range(40):
        s.step(0.01)
        slips.append(body.last_result.slip)
    u = s.u[0].getArray().reshape(grid.layout.faces(0))
    assert abs(u[n // 2, n // 2].mean()) < 0.1 * 0.5          # stopped inside the body
    assert u[0, 2].mean() > 0.8 * 0.5                         # the stream goes on away from it
    assert s.max_divergence() < 1e-9                          # projection after the forcing
    assert slips[-1][-1] < slips[-1][0]                       # the forcing iterations converge
