"""Verification of forcing + loads against potential flow: the added mass of a circular cylinder
(docs/references.md §3 "Added mass": C_a = 1 in unbounded fluid; the IB force includes the internal fluid, without the
correction C_a comes out about 2).

Set-up: quasi-2D cylinder, D = 0.1 m, centred in a closed square box of side 1 m (slip walls), periodic
along its axis, fluid at rest, impulsively started to U in one step. With no viscosity and no advection the
step's velocity is the projection of the IB forcing, so iterating (forcing, projection) to convergence gives
the discrete potential flow; the impulse on the body is -m_a U. Reference: a cylinder (radius a) inside a
concentric circular container of radius b has C_a = (b^2 + a^2) / (b^2 - a^2), and the added mass decreases
as the container grows (the flow in a smaller container, extended by rest, is admissible in a larger one,
so Kelvin's minimum-energy theorem orders the energies); the square lies between its inscribed (b = 0.5 m)
and circumscribed (b = 0.707 m) circles, so 1.0101 <= C_a <= 1.0202.
"""
import numpy as np
import pytest

from ib_beams import straight_beam
from ib_projection import WallBoxProjection
from fluid_solver.immersed_boundary import ImmersedBody, StaggeredBox, generate_surface, internal_fluid_inertia

D, U, DT, RHO = 0.1, 1.0, 1e-3, 1000.0


def impulsive_added_mass(cells_per_diameter, constraint, retraction_h, outer_iterations):
    n = 10 * cells_per_diameter
    depth = 4.0 / n                                       # 4 cells along the periodic cylinder axis
    box = StaggeredBox.uniform([0, 0, 0], [1.0, 1.0, depth], [n, n, 4], (False, False, True))
    beam = straight_beam([0.5, 0.5, 0.0], [0.5, 0.5, depth], 1, D)
    surface = generate_surface(beam, box.h, retraction=retraction_h * box.h, domain_lower=[0, 0, 0],
                               domain_upper=[1.0, 1.0, depth], periodic=[False, False, True])
    body = ImmersedBody(beam, surface, box, "roma3", forcing_iterations=3, constraint=constraint)
    rest = np.zeros((2, 12))
    moving = rest.copy()
    moving[:, 6] = U
    body.move(moving)
    project = WallBoxProjection(box)
    velocities = [np.zeros(box.face_shape(d)) for d in range(3)]
    impulse = np.zeros((surface.n_points, 3))
    for _ in range(outer_iterations):
        result = body.force(velocities, DT)
        impulse += result.lagrangian_force
        velocities = project(result.velocities)
    assert np.max(np.abs(project.divergence(velocities))) < 1e-9 * U / box.h
    body.last_result.lagrangian_force = impulse           # the whole step's forcing
    loads = body.loads(RHO, rest, moving, DT)
    displaced = RHO * np.pi * D**2 / 4 * depth
    # the internal-fluid term alone is worth exactly C_a = 1: without it the result would read about 2
    assert np.sum(internal_fluid_inertia(beam, rest, moving, DT, RHO)[:, 0]) == pytest.approx(displaced * U / DT)
    return -loads[:, 0].sum() * DT / (displaced * U)


def test_free_slip_immersed_cylinder_has_the_potential_flow_added_mass():
    """D/h = 16, Breugem retraction 0.3 h, normal-velocity forcing. Measured C_a = 1.178, 1.048, 1.010 at
    D/h = 5, 10, 20 (error shrinking about 4x per halving of h); at D/h = 16 the discretisation error is
    below 2 %, so the window is the container bracket widened by 0.02."""
    c_a = impulsive_added_mass(16, "no_penetration", 0.3, 80)
    assert 1.0101 - 0.02 <= c_a <= 1.0202 + 0.02, c_a       # measured 1.0197


def test_without_breugem_retraction_the_added_mass_comes_out_high():
    """docs/references.md §4: the effective surface lies outside the points, so without retraction C_a ~ D_eff^2 is
    too high. Measured at D/h = 16: 1.177 without, 1.020 with 0.3 h; asserted: more than 5 % above the
    container bracket."""
    assert impulsive_added_mass(16, "no_penetration", 0.0, 80) > 1.0202 + 0.05
