"""The immersed-boundary library's forcing callback driving this solver (the integration contract)."""
import numpy as np

from coupler.solver_api import InterfaceDescription
from fluid_solver.immersed_boundary import ImmersedBody, generate_surface
from fluid_solver.immersed_boundary.hooks import box_of_layout, navier_stokes_forcing
from fluid_solver.navier_stokes import NavierStokesSolver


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
    beam = InterfaceDescription(np.array([[0.5, 0.5, 0.0], [0.5, 0.5, Lz]]), np.arange(2), np.full(2, Lz / 2),
                                np.full(2, 0.25), elements=np.array([[0, 1]]))
    surface = generate_surface(beam, float(s.dx[0]), domain_lower=[0, 0, 0], domain_upper=[1, 1, Lz],
                               periodic=s.layout.periodic)
    body = ImmersedBody(beam, surface, box_of_layout(s.x0, s.dx, s.layout), "roma3", forcing_iterations=3,
                        layout="owned")
    body.move(np.zeros((2, 12)))
    record = []
    s.body_forcing = navier_stokes_forcing(body, record)
    for _ in range(40):
        s.step(0.01)
    u = s.u[0].getArray().reshape(s.layout.faces(0))
    assert abs(u[n // 2, n // 2].mean()) < 0.1 * 0.5          # stopped inside the body
    assert u[0, 2].mean() > 0.8 * 0.5                         # the stream goes on away from it
    assert s.max_divergence() < 1e-9                          # projection after the forcing
    assert record[-1].slip[-1] < record[-1].slip[0]           # the forcing iterations converge
