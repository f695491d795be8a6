"""Hydrodynamic loads on the beam nodes from the immersed-boundary forces.

Force of the fluid on the body (Uhlmann 2005, docs/references.md §3 "Added mass"):

    F = -sum_L rho F_L dV_L + rho d/dt integral_body u dV,

the second term being the inertia of the fluid inside the body, which the IB forcing also accelerates.
Choice made here: cross-sections are rigid, so the fluid inside element e moves with it and its momentum is
rho A_e (integral of the centre-line velocity along the element) with A_e = pi D_e^2 / 4 the *physical*
outer section (the retracted points' effective surface coincides with it); the centre-line velocity is
interpolated linearly between the nodes, as for the surface points. d/dt is the backward difference
(kinematics(t + dt) - kinematics(t)) / dt, matching a forcing applied over that step. The internal fluid
also carries the rotary inertia of the rigid sections, rho A R^2 / 4 (I + t t^T) per length.

Mapping to nodes: a point force P at x on element (a, b) at xi goes to node a as (1 - xi) P plus the moment
(x - x_a) x (1 - xi) P, and to node b as xi P plus (x - x_b) x xi P. Since
x_a x (1 - xi) P + (x - x_a) x (1 - xi) P + (same for b) = x x P, the total force and the total moment about
any point are preserved exactly. The internal-fluid loads, distributed along the element, are mapped by the
same rule integrated exactly over xi (consistent weights 1/3, 1/6 for linear densities).
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS, LOADS_WIDTH

from .kinematics import node_positions
from .surface import element_geometry


def _scatter(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum rows of values (k, 3) into n rows by index (vectorised, bincount per column)."""
    return np.stack([np.bincount(index, weights=values[:, c], minlength=n) for c in range(values.shape[1])], axis=1)


def point_forces_to_nodes(point_forces: np.ndarray, point_positions: np.ndarray, surface, interface,
                          nodes: np.ndarray) -> np.ndarray:
    """Loads (n, 6) [N, N m] on the nodes from forces (m, 3) [N] acting at points (m, 3) [m] of `surface`,
    nodes (n, 3) being the current node positions [m]."""
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    first = elements[surface.element, 0]
    second = elements[surface.element, 1]
    share_first = (1.0 - surface.xi)[:, None] * point_forces
    share_second = surface.xi[:, None] * point_forces
    n = nodes.shape[0]
    loads = np.zeros((n, LOADS_WIDTH))
    loads[:, 0:3] = _scatter(first, share_first, n) + _scatter(second, share_second, n)
    loads[:, 3:6] = (_scatter(first, np.cross(point_positions - nodes[first], share_first), n)
                     + _scatter(second, np.cross(point_positions - nodes[second], share_second), n))
    return loads


def immersed_boundary_loads(lagrangian_force: np.ndarray, lagrangian_volume: np.ndarray, density: float,
                            point_positions: np.ndarray, surface, interface, kinematics: np.ndarray) -> np.ndarray:
    """Loads (n, 6) of the fluid on the nodes from the accumulated Lagrangian forcing F_L (m, 3) [m/s^2]:
    the point force on the body is -rho F_L dV_L [N] (reaction of the forcing on the fluid)."""
    forces = -density * lagrangian_force * np.asarray(lagrangian_volume)[:, None]
    return point_forces_to_nodes(forces, point_positions, surface, interface, node_positions(interface, kinematics))


def internal_fluid_inertia(interface, kinematics_old: np.ndarray, kinematics_new: np.ndarray, dt: float,
                           density: float) -> np.ndarray:
    """Loads (n, 6) rho d/dt (momentum of the fluid inside the body) [N, N m], d/dt by the backward
    difference over the step (see module docstring)."""
    rate = (np.asarray(kinematics_new, dtype=np.float64) - np.asarray(kinematics_old, dtype=np.float64)) / dt
    acceleration = np.concatenate([rate[:, KINEMATICS_FIELDS["velocity"]],
                                   rate[:, KINEMATICS_FIELDS["angular_velocity"]]], axis=1)
    return internal_fluid_inertia_from_acceleration(interface, kinematics_new, acceleration, density)


def internal_fluid_inertia_from_acceleration(interface, kinematics: np.ndarray, acceleration: np.ndarray,
                                             density: float) -> np.ndarray:
    """Loads (n, 6) [N, N m] of the internal fluid for node accelerations (n, 6): linear [m/s^2] (0:3) and
    angular [rad/s^2] (3:6), e.g. from the fluid's own time-difference formula (SBDF2: a0 v^{n+1} + a1 v^n
    + a2 v^{n-1}), at the node positions of `kinematics` (n, 12)."""
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    n = interface.n_nodes
    nodes = node_positions(interface, kinematics)
    _, tangent, length, _, _ = element_geometry(nodes, elements)
    d_node = np.asarray(interface.outer_diameters, dtype=np.float64)
    diameter = 0.5 * (d_node[elements[:, 0]] + d_node[elements[:, 1]])
    area = 0.25 * np.pi * diameter**2
    acceleration = np.asarray(acceleration, dtype=np.float64).reshape(n, 6)
    accel, alpha = acceleration[:, 0:3], acceleration[:, 3:6]
    a, b = elements[:, 0], elements[:, 1]
    mass = density * area * length                                      # internal fluid per element [kg]
    # force density q(xi) = mass/L * (a_a (1 - xi) + a_b xi); node a gets integral (1 - xi) q L dxi
    force_a = mass[:, None] * (accel[a] / 3.0 + accel[b] / 6.0)
    force_b = mass[:, None] * (accel[a] / 6.0 + accel[b] / 3.0)
    # moment about the receiving node: integral (1 - xi) (x(xi) - x_a) x q = L t x mass (a_a + a_b) / 12
    lever = length[:, None] * tangent
    moment_a = np.cross(lever, mass[:, None] * (accel[a] + accel[b]) / 12.0)
    moment_b = -moment_a
    # rotary inertia of the rigid sections: rho A R^2/4 (I + t t^T) per length, consistent split
    inertia_per_length = density * area * (0.25 * diameter) ** 2            # rho A R^2 / 4, R = D / 2
    alpha_a = alpha[a] / 3.0 + alpha[b] / 6.0
    alpha_b = alpha[a] / 6.0 + alpha[b] / 3.0

    def section(alpha_share):
        axial = np.sum(alpha_share * tangent, axis=1)[:, None] * tangent
        return (inertia_per_length * length)[:, None] * (alpha_share + axial)

    loads = np.zeros((n, LOADS_WIDTH))
    loads[:, 0:3] = _scatter(a, force_a, n) + _scatter(b, force_b, n)
    loads[:, 3:6] = (_scatter(a, moment_a + section(alpha_a), n) + _scatter(b, moment_b + section(alpha_b), n))
    return loads
