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
That holds where the forcing holds every velocity component (`no_slip`). With `no_penetration` only the
normal one is held: the fluid inside a closed section follows its lateral motion (uniform flow meets the
normal velocity of a translating section), but neither the axial motion nor the axial velocity of a tilting
section nor the spin of a round one -- nothing pushes it tangentially, so its momentum there does not
change and no correction applies: the lateral line load only, no moments. (Counting the axial part gave the
seed spool's in-plane mode, whose top member moves along its axis, a negative added mass: wet/vacuum 1.022.)

Both parts reach the nodes through the beam-surface map (`mapping.BeamSurfaceMap`): the point forces by the
transpose of the point-velocity map, the internal fluid's momentum rate as a line load (consistent weights
1/3, 1/6); either way the total force and the total moment about any point are preserved exactly.
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS, LOADS_WIDTH

from .mapping import BeamSurfaceMap
from .surface import element_geometry


def point_forces_to_nodes(point_forces: np.ndarray, point_positions: np.ndarray, surface, interface,
                          nodes: np.ndarray) -> np.ndarray:
    """Loads (n, 6) [N, N m] on the nodes from forces (m, 3) [N] acting at points (m, 3) [m] of `surface`,
    nodes (n, 3) being the current node positions [m]."""
    return BeamSurfaceMap(interface, surface).loads_to_nodes(point_forces, point_positions, nodes)


def immersed_boundary_loads(lagrangian_force: np.ndarray, lagrangian_volume: np.ndarray, density: float,
                            point_positions: np.ndarray, surface, interface, kinematics: np.ndarray) -> np.ndarray:
    """Loads (n, 6) of the fluid on the nodes from the accumulated Lagrangian forcing F_L (m, 3) [m/s^2]:
    the point force on the body is -rho F_L dV_L [N] (reaction of the forcing on the fluid)."""
    forces = -density * lagrangian_force * np.asarray(lagrangian_volume)[:, None]
    interface_map = BeamSurfaceMap(interface, surface)
    return interface_map.loads_to_nodes(forces, point_positions, interface_map.node_positions(kinematics))


def internal_fluid_inertia(interface, kinematics_old: np.ndarray, kinematics_new: np.ndarray, dt: float,
                           density: float, constraint: str = "no_slip") -> np.ndarray:
    """Loads (n, 6) rho d/dt (momentum of the fluid inside the body) [N, N m], d/dt by the backward
    difference over the step (see module docstring)."""
    rate = (np.asarray(kinematics_new, dtype=np.float64) - np.asarray(kinematics_old, dtype=np.float64)) / dt
    acceleration = np.concatenate([rate[:, KINEMATICS_FIELDS["velocity"]],
                                   rate[:, KINEMATICS_FIELDS["angular_velocity"]]], axis=1)
    return internal_fluid_inertia_from_acceleration(interface, kinematics_new, acceleration, density, constraint)


def internal_fluid_inertia_from_acceleration(interface, kinematics: np.ndarray, acceleration: np.ndarray,
                                             density: float, constraint: str = "no_slip") -> np.ndarray:
    """Loads (n, 6) [N, N m] of the internal fluid for node accelerations (n, 6): linear [m/s^2] (0:3) and
    angular [rad/s^2] (3:6), e.g. from the fluid's own time-difference formula (SBDF2: a0 v^{n+1} + a1 v^n
    + a2 v^{n-1}), at the node positions of `kinematics` (n, 12). constraint: the forcing's, `no_slip`
    (the section's fluid moves rigidly with it) or `no_penetration` (laterally only; module docstring)."""
    interface_map = BeamSurfaceMap(interface)
    elements, n = interface_map.elements, interface_map.n_nodes
    _, tangent, length, _, _ = element_geometry(interface_map.node_positions(kinematics), elements)
    d_node = np.asarray(interface.outer_diameters, dtype=np.float64)
    diameter = 0.5 * (d_node[elements[:, 0]] + d_node[elements[:, 1]])
    area = 0.25 * np.pi * diameter**2
    acceleration = np.asarray(acceleration, dtype=np.float64).reshape(n, 6)
    mass = density * area * length                                      # internal fluid per element [kg]
    # momentum rate (mass / L) a(xi) along the centre line, a linear between the nodes: a line load
    force_a, force_b = interface_map.line_load_shares(acceleration[:, 0:3])
    loads = np.zeros((n, LOADS_WIDTH))
    if constraint == "no_penetration":            # the lateral part only, no rotary inertia
        force_a = force_a - np.sum(force_a * tangent, axis=1)[:, None] * tangent
        force_b = force_b - np.sum(force_b * tangent, axis=1)[:, None] * tangent
    loads[:, 0:3] = interface_map.elements_to_nodes(mass[:, None] * force_a, mass[:, None] * force_b)
    if constraint == "no_penetration":
        return loads
    # rotary inertia of the rigid sections, rho A R^2/4 (I + t t^T) per length, R = D / 2, same weights
    alpha_a, alpha_b = interface_map.line_load_shares(acceleration[:, 3:6])
    inertia = density * area * (0.25 * diameter) ** 2 * length

    def section(alpha_share):
        axial = np.sum(alpha_share * tangent, axis=1)[:, None] * tangent
        return inertia[:, None] * (alpha_share + axial)

    loads[:, 3:6] = interface_map.elements_to_nodes(section(alpha_a), section(alpha_b))
    return loads
    loads[:, 0:3] = interface_map.elements_to_nodes(mass[:, None] * force_a, mass[:, None] * force_b)
    loads[:, 3:6] = interface_map.elements_to_nodes(section(alpha_a), section(alpha_b))
    return loads
