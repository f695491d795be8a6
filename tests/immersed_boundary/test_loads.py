"""Point forces -> beam-node loads: total force and total moment about any point are preserved exactly
(round-off relative 1e-12), and the internal-fluid inertia has the right total."""
import numpy as np
import pytest

from ib_beams import polyline_beam, straight_beam
from fluid_solver.immersed_boundary import (StaggeredBox, ImmersedBody, generate_surface,
                                            internal_fluid_inertia, point_forces_to_nodes, surface_motion)
from fluid_solver.immersed_boundary.kinematics import node_positions


def test_total_force_and_moment_about_any_point_are_preserved(rng):
    beam = polyline_beam([[0, 0, 0], [2.0, 0, 0], [2.0, 1.0, 0.5], [3.0, 1.0, 0.5]], 0.3, 0.2)
    surface = generate_surface(beam, 0.05)
    kin = rng.normal(scale=0.02, size=(beam.n_nodes, 12))
    positions, _ = surface_motion(surface, beam, kin)
    nodes = node_positions(beam, kin)
    forces = rng.normal(size=(surface.n_points, 3))
    loads = point_forces_to_nodes(forces, positions, surface, beam, nodes)
    np.testing.assert_allclose(loads[:, :3].sum(axis=0), forces.sum(axis=0), rtol=1e-12, atol=1e-12)
    for pivot in (np.zeros(3), rng.normal(size=3) * 10.0):
        moment_points = np.cross(positions - pivot, forces).sum(axis=0)
        moment_nodes = (np.cross(nodes - pivot, loads[:, :3]) + loads[:, 3:]).sum(axis=0)
        scale = np.abs(np.cross(positions - pivot, forces)).sum()
        np.testing.assert_allclose(moment_nodes, moment_points, rtol=0, atol=1e-13 * scale)


def test_internal_fluid_inertia_totals(rng):
    """Uniform acceleration a: total force rho V a, V = sum pi D^2/4 L; moment about the origin
    = sum over elements of (centroid x rho V_e a), as for a distributed load."""
    D, rho, dt = 0.25, 1025.0, 0.01
    beam = polyline_beam([[0, 0, 0], [1.0, 0, 0], [1.0, 1.5, 0]], 0.25, D)
    old = np.zeros((beam.n_nodes, 12))
    new = old.copy()
    a = np.array([0.3, -1.2, 0.7])
    new[:, 6:9] = a * dt
    loads = internal_fluid_inertia(beam, old, new, dt, rho)
    e = beam.elements
    length = np.linalg.norm(beam.coordinates[e[:, 1]] - beam.coordinates[e[:, 0]], axis=1)
    volume = np.pi * D**2 / 4 * length
    np.testing.assert_allclose(loads[:, :3].sum(axis=0), rho * volume.sum() * a, rtol=1e-12)
    mid = 0.5 * (beam.coordinates[e[:, 0]] + beam.coordinates[e[:, 1]])
    expected = np.cross(mid, rho * volume[:, None] * a).sum(axis=0)
    np.testing.assert_allclose((np.cross(beam.coordinates, loads[:, :3]) + loads[:, 3:]).sum(axis=0), expected,
                               rtol=1e-12, atol=1e-9)
    # angular acceleration alpha about the axis of a straight beam: torque rho (pi R^4 / 2) L alpha
    straight = straight_beam([0, 0, 0], [2.0, 0, 0], 8, D)
    spin = np.zeros((straight.n_nodes, 12))
    spin[:, 9] = 2.0 * dt
    torque = internal_fluid_inertia(straight, np.zeros_like(spin), spin, dt, rho)[:, 3:].sum(axis=0)
    np.testing.assert_allclose(torque, [rho * np.pi * (D / 2) ** 4 / 2 * 2.0 * 2.0, 0, 0], rtol=1e-12)


def test_body_loads_are_the_forcing_reaction_plus_internal_inertia():
    """Body impulsively started in fluid at rest: sum of the loads = -rho sum F_L dV_L + rho V dU/dt."""
    box = StaggeredBox.uniform([0, 0, 0], [1, 1, 0.25], [24, 24, 6], (True, True, True))
    D, rho, dt = 0.3, 1000.0, 1e-3
    beam = straight_beam([0.5, 0.5, 0.0], [0.5, 0.5, 0.25], 2, D)
    surface = generate_surface(beam, box.h, domain_lower=[0, 0, 0], domain_upper=[1, 1, 0.25],
                               periodic=[True] * 3)
    body = ImmersedBody(beam, surface, box, "roma3", forcing_iterations=5)
    old = np.zeros((3, 12))
    new = old.copy()
    new[:, 6] = 0.5
    body.move(new)
    result = body.force([np.zeros(box.face_shape(d)) for d in range(3)], dt)
    loads = body.loads(rho, old, new, dt)
    ib = -rho * (result.lagrangian_force * body.operators.lagrangian_volume[:, None]).sum(axis=0)
    inside = rho * np.pi * D**2 / 4 * 0.25 * np.array([0.5, 0, 0]) / dt
    np.testing.assert_allclose(loads[:, :3].sum(axis=0), ib + inside, rtol=1e-12, atol=1e-9)
    assert ib[0] < 0.0 < inside[0]         # the forcing pushes the fluid forward; the fluid pushes back


def test_internal_inertia_of_a_non_uniform_acceleration_matches_quadrature(rng):
    """Random node accelerations on a bent beam: total force and moment about the origin equal the
    integrals of the linear momentum-rate density rho A a(xi) (2-point Gauss, exact for these quadratic
    integrands) plus the sections' rotary inertia; round-off tolerance."""
    from fluid_solver.immersed_boundary import internal_fluid_inertia_from_acceleration
    D, rho = 0.2, 1025.0
    beam = polyline_beam([[0, 0, 0], [1.0, 0, 0], [1.0, 0.5, 0.5]], 0.2, D)
    kin = np.zeros((beam.n_nodes, 12))
    acc = rng.normal(size=(beam.n_nodes, 6))
    loads = internal_fluid_inertia_from_acceleration(beam, kin, acc, rho)
    e = beam.elements
    xa, xb = beam.coordinates[e[:, 0]], beam.coordinates[e[:, 1]]
    length = np.linalg.norm(xb - xa, axis=1)
    t = (xb - xa) / length[:, None]
    A = np.pi * D**2 / 4
    force = np.zeros(3)
    moment = np.zeros(3)
    for xi in (0.5 - 0.5 / np.sqrt(3), 0.5 + 0.5 / np.sqrt(3)):
        q = rho * A * ((1 - xi) * acc[e[:, 0], :3] + xi * acc[e[:, 1], :3]) * (0.5 * length)[:, None]
        force += q.sum(axis=0)
        moment += np.cross((1 - xi) * xa + xi * xb, q).sum(axis=0)
    alpha_mean = 0.5 * (acc[e[:, 0], 3:] + acc[e[:, 1], 3:])
    rotary = rho * A * (D / 4) ** 2 * length[:, None] * (alpha_mean + np.sum(alpha_mean * t, axis=1)[:, None] * t)
    moment += rotary.sum(axis=0)
    np.testing.assert_allclose(loads[:, :3].sum(axis=0), force, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose((np.cross(beam.coordinates, loads[:, :3]) + loads[:, 3:]).sum(axis=0), moment,
                               rtol=1e-12, atol=1e-10)


def test_no_penetration_internal_inertia_is_lateral_only(rng):
    """With only the normal velocity held, the fluid inside follows the sections' lateral motion only: an
    axial acceleration of a straight pipe and any angular acceleration load nothing, a lateral one
    rho A L a; on a bent beam the total force is the quadrature of the lateral part of rho A a(xi)."""
    from fluid_solver.immersed_boundary import internal_fluid_inertia_from_acceleration
    D, rho = 0.2, 1025.0
    straight = polyline_beam([[0, 0, 0], [2.0, 0, 0]], 0.25, D)
    kin = np.zeros((straight.n_nodes, 12))
    axial_and_spin = np.zeros((straight.n_nodes, 6))
    axial_and_spin[:, 0], axial_and_spin[:, 3:6] = 3.0, rng.normal(size=(straight.n_nodes, 3))
    assert np.abs(internal_fluid_inertia_from_acceleration(straight, kin, axial_and_spin, rho,
                                                           "no_penetration")).max() < 1e-12
    lateral = np.zeros((straight.n_nodes, 6))
    lateral[:, 1] = 3.0
    loads = internal_fluid_inertia_from_acceleration(straight, kin, lateral, rho, "no_penetration")
    assert loads[:, 1].sum() == pytest.approx(rho * np.pi * D**2 / 4 * 2.0 * 3.0, rel=1e-12)
    np.testing.assert_array_equal(loads, internal_fluid_inertia_from_acceleration(straight, kin, lateral, rho))
    bent = polyline_beam([[0, 0, 0], [1.0, 0, 0], [1.0, 0.5, 0.5]], 0.2, D)
    kin = np.zeros((bent.n_nodes, 12))
    acc = rng.normal(size=(bent.n_nodes, 6))
    loads = internal_fluid_inertia_from_acceleration(bent, kin, acc, rho, "no_penetration")
    e = bent.elements
    xa, xb = bent.coordinates[e[:, 0]], bent.coordinates[e[:, 1]]
    length = np.linalg.norm(xb - xa, axis=1)
    t = (xb - xa) / length[:, None]
    mean = 0.5 * (acc[e[:, 0], :3] + acc[e[:, 1], :3])
    lateral_mean = mean - np.sum(mean * t, axis=1)[:, None] * t
    force = (rho * np.pi * D**2 / 4 * length[:, None] * lateral_mean).sum(axis=0)
    np.testing.assert_allclose(loads[:, :3].sum(axis=0), force, rtol=1e-12, atol=1e-10)
    assert np.abs(loads[:, 3:]).max() == 0.0
