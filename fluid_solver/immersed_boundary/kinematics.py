"""Beam kinematics -> positions and velocities of the Lagrangian surface points.

Cross-sections are rigid. Along an element the node displacements u, rotation vectors theta, velocities v
and angular velocities omega are interpolated *linearly* in xi (not with the beam's cubic Hermite shape
functions: the surface follows the chord between the deformed nodes, which is adequate when elements are
about one pipe diameter long or shorter, and is exact for rigid-body motion, see below). A point at
(element, xi, r0) then sits at

    x_L = X_c(xi) + u(xi) + R(theta(xi)) r0,       U_L = v(xi) + omega(xi) x (R(theta(xi)) r0),

with R the rotation matrix of the rotation vector (Rodrigues). For a rigid motion (u_n = c + R(X_n - c) - X_n,
theta_n = const) the linear interpolation of u is exact, so points move rigidly.
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS


def rotate(rotation_vector: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate vectors (m, 3) by rotation vectors (m, 3) [rad] (Rodrigues):
    R r = r + a (theta x r) + b theta x (theta x r), a = sin|theta|/|theta|, b = (1 - cos|theta|)/|theta|^2,
    with Taylor series for small angles (no division by zero, full double precision)."""
    theta = np.asarray(rotation_vector, dtype=np.float64)
    angle2 = np.sum(theta * theta, axis=-1)
    angle = np.sqrt(angle2)
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle2 / 6.0 + angle2**2 / 120.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle2 / 24.0 + angle2**2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    cross = np.cross(theta, vectors)
    return vectors + a[..., None] * cross + b[..., None] * np.cross(theta, cross)


def node_positions(interface, kinematics: np.ndarray) -> np.ndarray:
    """(n, 3) deformed beam-node positions [m]."""
    return np.asarray(interface.coordinates, dtype=np.float64) + kinematics[:, KINEMATICS_FIELDS["displacement"]]


def surface_motion(surface, interface, kinematics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m, 3) [m] and velocities (m, 3) [m/s] of the surface points for node kinematics (n, 12)."""
    kinematics = np.asarray(kinematics, dtype=np.float64).reshape(-1, 12)
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    first = elements[surface.element, 0]
    second = elements[surface.element, 1]
    w1 = (1.0 - surface.xi)[:, None]
    w2 = surface.xi[:, None]
    along = w1 * kinematics[first] + w2 * kinematics[second]     # (m, 12) linear interpolation
    coordinates = np.asarray(interface.coordinates, dtype=np.float64)
    centre = w1 * coordinates[first] + w2 * coordinates[second]
    arm = rotate(along[:, KINEMATICS_FIELDS["rotation"]], surface.offset)
    positions = centre + along[:, KINEMATICS_FIELDS["displacement"]] + arm
    velocities = along[:, KINEMATICS_FIELDS["velocity"]] + np.cross(along[:, KINEMATICS_FIELDS["angular_velocity"]], arm)
    return positions, velocities


def surface_normals(surface, interface, kinematics: np.ndarray) -> np.ndarray:
    """(m, 3) outward unit normals of the points in the deformed configuration (rotated with the section)."""
    kinematics = np.asarray(kinematics, dtype=np.float64).reshape(-1, 12)
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    rotation = KINEMATICS_FIELDS["rotation"]
    theta = ((1.0 - surface.xi)[:, None] * kinematics[elements[surface.element, 0], rotation]
             + surface.xi[:, None] * kinematics[elements[surface.element, 1], rotation])
    return rotate(theta, surface.normal)
