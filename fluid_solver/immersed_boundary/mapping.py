"""The beam-surface interface map: the one place that knows how the immersed surface hangs on the beam.

The interface is the structure's beam: nodes with kinematics (n, 12) and loads (n, 6), joined by straight
elements (a, b). Every Lagrangian surface point L belongs to one element at the axial coordinate xi_L and
carries the linear shape functions N_a = 1 - xi, N_b = xi (not the beam's cubic Hermite functions: the
surface follows the chord between the deformed nodes, adequate for elements about a pipe diameter long or
shorter, and exact for rigid-body motion). Cross-sections are rigid: the point sits at its reference offset
r0 from the centre line, rotated with the interpolated rotation vector.

* kinematics -> points:  x_L = N x_nodes + arm_L,  arm_L = R(N theta) r0,  U_L = N v + (N omega) x arm_L
  (R from the rotation vector by Rodrigues' formula).
* loads -> nodes, the exact transpose of the velocity map: a force P_L at the point gives node a the force
  N_a P_L and the moment N_a arm_L x P_L. Then sum_L P_L . U_L = sum_n (F_n . v_n + M_n . omega_n) for any
  node velocities (the power is the same on both sides of the interface), and since x_L = N x_nodes +
  arm_L, the total force and the total moment about any point are preserved to round-off.
* line loads -> nodes: a load density that varies linearly along an element between nodal values q_a,
  q_b (on the centre line, so no arm) gives node a the Galerkin integral c (q_a / 3 + q_b / 6) and node b
  c (q_a / 6 + q_b / 3), c the element's factor (e.g. its mass): the transpose of the same shape functions
  integrated exactly over xi. It preserves the total force and moment of the density too.
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS, LOADS_WIDTH

DISPLACEMENT = KINEMATICS_FIELDS["displacement"]
ROTATION = KINEMATICS_FIELDS["rotation"]
VELOCITY = KINEMATICS_FIELDS["velocity"]
ANGULAR_VELOCITY = KINEMATICS_FIELDS["angular_velocity"]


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


def _scatter(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum rows of values (k, c) into n rows by index (vectorised, bincount per column)."""
    return np.stack([np.bincount(index, weights=values[:, c], minlength=n) for c in range(values.shape[1])], axis=1)


class BeamSurfaceMap:
    """The shape functions of `surface`'s points on the elements of `interface` (an InterfaceDescription),
    and the maps between node and point data they define. `surface` may be None for the line-load
    integral alone (it needs only the elements)."""

    def __init__(self, interface, surface=None):
        self.coordinates = np.asarray(interface.coordinates, dtype=np.float64).reshape(-1, 3)
        self.n_nodes = self.coordinates.shape[0]
        self.elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
        self.surface = surface
        if surface is not None:
            self.first = self.elements[surface.element, 0]         # node a of each point's element
            self.second = self.elements[surface.element, 1]        # node b
            self.weight_first = (1.0 - surface.xi)[:, None]        # N_a at each point
            self.weight_second = np.asarray(surface.xi, dtype=np.float64)[:, None]   # N_b

    # -- the shape functions and their transpose ---------------------------------------------------------
    def at_points(self, node_values: np.ndarray) -> np.ndarray:
        """(m, k) node values (n, k) interpolated to the points: N values."""
        return self.weight_first * node_values[self.first] + self.weight_second * node_values[self.second]

    def to_nodes(self, point_values: np.ndarray) -> np.ndarray:
        """(n, k) point values (m, k) summed to the nodes with the shape functions: N^T values."""
        return (_scatter(self.first, self.weight_first * point_values, self.n_nodes)
                + _scatter(self.second, self.weight_second * point_values, self.n_nodes))

    # -- kinematics -> points ----------------------------------------------------------------------------
    def node_positions(self, kinematics: np.ndarray) -> np.ndarray:
        """(n, 3) deformed node positions [m]."""
        return self.coordinates + np.asarray(kinematics, dtype=np.float64).reshape(-1, 12)[:, DISPLACEMENT]

    def arms(self, kinematics: np.ndarray) -> np.ndarray:
        """(m, 3) rotated offsets arm_L of the points from their centre-line points [m]."""
        theta = self.at_points(np.asarray(kinematics, dtype=np.float64).reshape(-1, 12)[:, ROTATION])
        return rotate(theta, self.surface.offset)

    def point_motion(self, kinematics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (m, 3) [m] and velocities (m, 3) [m/s] of the points for node kinematics (n, 12)."""
        kinematics = np.asarray(kinematics, dtype=np.float64).reshape(-1, 12)
        along = self.at_points(kinematics)
        arm = rotate(along[:, ROTATION], self.surface.offset)
        positions = self.at_points(self.coordinates) + along[:, DISPLACEMENT] + arm
        velocities = along[:, VELOCITY] + np.cross(along[:, ANGULAR_VELOCITY], arm)
        return positions, velocities

    def point_normals(self, kinematics: np.ndarray) -> np.ndarray:
        """(m, 3) outward unit normals of the points in the deformed configuration (rotated with the section)."""
        theta = self.at_points(np.asarray(kinematics, dtype=np.float64).reshape(-1, 12)[:, ROTATION])
        return rotate(theta, self.surface.normal)

    # -- point loads -> nodes (the transpose of the velocity map) ----------------------------------------
    def loads_to_nodes(self, point_forces: np.ndarray, point_positions: np.ndarray,
                       nodes: np.ndarray) -> np.ndarray:
        """Loads (n, 6) [N, N m] on the nodes from forces (m, 3) [N] at the points' positions (m, 3) [m],
        nodes (n, 3) being the current node positions [m] (the arm is the position minus its centre-line
        point N nodes)."""
        arm = point_positions - self.at_points(nodes)
        loads = np.zeros((self.n_nodes, LOADS_WIDTH))
        loads[:, 0:3] = self.to_nodes(point_forces)
        loads[:, 3:6] = self.to_nodes(np.cross(arm, point_forces))
        return loads

    # -- line loads -> nodes -------------------------------------------------------------------------------
    def line_load_shares(self, node_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e, k) twice: the integrals over xi of N_a and N_b times a density interpolated linearly from
        node values (n, k) along each element, q_a / 3 + q_b / 6 and q_a / 6 + q_b / 3. Multiply by the
        element's factor (length, mass, ...) and sum with `elements_to_nodes`."""
        a, b = node_values[self.elements[:, 0]], node_values[self.elements[:, 1]]
        return a / 3.0 + b / 6.0, a / 6.0 + b / 3.0

    def elements_to_nodes(self, share_first: np.ndarray, share_second: np.ndarray) -> np.ndarray:
        """(n, k) element values (e, k) at their nodes a and b summed per node."""
        return (_scatter(self.elements[:, 0], share_first, self.n_nodes)
                + _scatter(self.elements[:, 1], share_second, self.n_nodes))
