"""The beam-surface map: its two directions are adjoint (round-off), for point data and for line loads."""
import numpy as np

from ib_beams import polyline_beam
from fluid_solver.immersed_boundary import BeamSurfaceMap, generate_surface


def bent_beam_and_map():
    beam = polyline_beam([[0, 0, 0], [2.0, 0, 0], [2.0, 1.0, 0.5], [3.0, 1.0, 0.5]], 0.3, 0.2)
    return beam, BeamSurfaceMap(beam, generate_surface(beam, 0.05))


def test_spreading_to_the_nodes_is_the_transpose_of_interpolation_to_the_points(rng):
    beam, interface_map = bent_beam_and_map()
    node_values = rng.normal(size=(beam.n_nodes, 3))
    point_values = rng.normal(size=(interface_map.surface.n_points, 3))
    left = np.sum(interface_map.at_points(node_values) * point_values)
    right = np.sum(node_values * interface_map.to_nodes(point_values))
    assert abs(left - right) <= 1e-13 * np.sum(np.abs(point_values))


def test_node_loads_do_the_same_work_as_the_point_forces_on_a_deformed_moving_beam(rng):
    """sum_L P_L . U_L = sum_n F_n . v_n + M_n . omega_n for any node velocities: the load map is the exact
    transpose of the velocity map (bent beam, finite displacements and rotations)."""
    beam, interface_map = bent_beam_and_map()
    kinematics = rng.normal(scale=0.05, size=(beam.n_nodes, 12))
    kinematics[:, 3:6] *= 5.0                                    # rotations of ~0.25 rad
    positions, velocities = interface_map.point_motion(kinematics)
    forces = rng.normal(size=positions.shape)
    loads = interface_map.loads_to_nodes(forces, positions, interface_map.node_positions(kinematics))
    power_points = np.sum(forces * velocities)
    power_nodes = np.sum(loads[:, 0:3] * kinematics[:, 6:9]) + np.sum(loads[:, 3:6] * kinematics[:, 9:12])
    scale = np.sum(np.abs(forces * velocities))
    assert abs(power_points - power_nodes) <= 1e-13 * scale, (power_points, power_nodes)


def test_line_load_shares_are_the_exact_integral_of_the_shape_functions(rng):
    """sum_e c_e integral q(xi) . w(xi) dxi = sum_n (load_n . w_n) for densities q and test values w both
    linear along the elements (2-point Gauss is exact for the quadratic integrand)."""
    beam = polyline_beam([[0, 0, 0], [1.0, 0, 0], [1.0, 0.5, 0.5]], 0.2, 0.2)
    interface_map = BeamSurfaceMap(beam)
    q = rng.normal(size=(beam.n_nodes, 3))
    w = rng.normal(size=(beam.n_nodes, 3))
    factor = rng.uniform(0.5, 2.0, size=beam.elements.shape[0])[:, None]
    share_a, share_b = interface_map.line_load_shares(q)
    loads = interface_map.elements_to_nodes(factor * share_a, factor * share_b)
    a, b = beam.elements[:, 0], beam.elements[:, 1]
    integral = 0.0
    for xi in (0.5 - 0.5 / np.sqrt(3), 0.5 + 0.5 / np.sqrt(3)):
        q_xi, w_xi = (1 - xi) * q[a] + xi * q[b], (1 - xi) * w[a] + xi * w[b]
        integral += 0.5 * np.sum(factor * q_xi * w_xi)
    scale = np.sum(factor) * np.abs(q).max() * np.abs(w).max()
    assert abs(np.sum(loads * w) - integral) <= 1e-13 * scale, (np.sum(loads * w), integral)
