"""Beam kinematics -> surface points: rigid motions are reproduced exactly (round-off tolerances)."""
import numpy as np
from scipy.spatial.transform import Rotation

from ib_beams import polyline_beam
from fluid_solver.immersed_boundary import generate_surface, rotate, surface_motion


def test_rodrigues_matches_scipy_for_small_and_large_angles(rng):
    vectors = rng.normal(size=(400, 3))
    theta = rng.normal(size=(400, 3)) * np.repeat([1e-9, 1e-5, 1e-3, 0.5, 3.0], 80)[:, None]
    expected = Rotation.from_rotvec(theta).apply(vectors)
    np.testing.assert_allclose(rotate(theta, vectors), expected, rtol=0, atol=1e-14 * 10)


def rigid_kinematics(beam, translation, rotation_vector, centre, velocity, angular_velocity):
    """Node kinematics of a rigid motion x -> c + R (X - c) + T with velocity V + Omega x (x - c)."""
    R = Rotation.from_rotvec(rotation_vector).as_matrix()
    X = beam.coordinates
    x = centre + (X - centre) @ R.T + translation
    kin = np.zeros((beam.n_nodes, 12))
    kin[:, 0:3] = x - X
    kin[:, 3:6] = rotation_vector
    kin[:, 6:9] = velocity + np.cross(angular_velocity, x - centre)
    kin[:, 9:12] = angular_velocity
    return kin, R


def test_rigid_motion_moves_points_rigidly(rng):
    beam = polyline_beam([[0, 0, 0], [1.0, 0, 0], [1.0, 0.7, 0.2]], 0.15, 0.12)
    surface = generate_surface(beam, 0.03, retraction=0.005)
    centre = np.array([0.3, -0.2, 0.5])
    translation = np.array([0.05, -0.02, 0.01])
    theta = np.array([0.3, -0.7, 0.4])           # a large rotation: 0.86 rad
    V = np.array([0.2, 0.1, -0.3])
    Omega = np.array([1.5, -0.4, 0.9])
    kin, R = rigid_kinematics(beam, translation, theta, centre, V, Omega)
    positions, velocities = surface_motion(surface, beam, kin)
    expected = centre + (surface.reference_positions - centre) @ R.T + translation
    np.testing.assert_allclose(positions, expected, atol=1e-13)
    # distances between points preserved (sample of pairs)
    i, j = rng.integers(0, surface.n_points, (2, 2000))
    np.testing.assert_allclose(np.linalg.norm(positions[i] - positions[j], axis=1),
                               np.linalg.norm(surface.reference_positions[i] - surface.reference_positions[j], axis=1),
                               atol=1e-13)
    # rigid velocity field V + Omega x (x - c)
    np.testing.assert_allclose(velocities, V + np.cross(Omega, positions - centre), atol=1e-13)


def test_velocity_is_v_plus_omega_cross_arm_for_a_deforming_beam(rng):
    beam = polyline_beam([[0, 0, 0], [1.0, 0, 0]], 0.25, 0.1)
    surface = generate_surface(beam, 0.03)
    kin = rng.normal(scale=0.01, size=(beam.n_nodes, 12))
    positions, velocities = surface_motion(surface, beam, kin)
    e = beam.elements[surface.element]
    xi = surface.xi[:, None]
    along = (1 - xi) * kin[e[:, 0]] + xi * kin[e[:, 1]]
    centre = (1 - xi) * (beam.coordinates[e[:, 0]] + kin[e[:, 0], :3]) + xi * (beam.coordinates[e[:, 1]] + kin[e[:, 1], :3])
    arm = positions - centre
    np.testing.assert_allclose(np.linalg.norm(arm, axis=1), np.linalg.norm(surface.offset, axis=1), rtol=1e-12)
    np.testing.assert_allclose(velocities, along[:, 6:9] + np.cross(along[:, 9:12], arm), atol=1e-14)
    np.testing.assert_allclose(arm, Rotation.from_rotvec(along[:, 3:6]).apply(surface.offset), atol=1e-14)
