"""Strip-theory added mass for beams, the engineers' "added-mass method" (docs/design.md §3, fluid `strip_theory`).

Per node: F = -C_a rho (pi D^2 / 4) l a_n  - 1/2 rho D l C_d |v_n| v_n, where a_n, v_n are the parts of the
node's acceleration and velocity normal to the beam axis (a strip carries no added mass for motion along
its own axis), D the outer diameter (with coating) and l the node's tributary length.
With `added_mass_coefficient: wall`, C_a(e/D) = 0.68 + 1.6/(1 + 5 e/D) for e/D < 0.8, else 1.0 (DNV-RP-F105),
e the gap between the pipe's underside and the wall, evaluated at the current position.
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import InterfaceDescription, SolverContext
from fluid_solver.standins.acceleration import VelocityDrivenFluid

AXES = {"x": 0, "y": 1, "z": 2}


def wall_added_mass_coefficient(gap_over_diameter: np.ndarray) -> np.ndarray:
    """DNV-RP-F105 C_a(e/D) near a plane wall; gaps below zero (contact) are clipped to zero."""
    e = np.maximum(np.asarray(gap_over_diameter, dtype=float), 0.0)
    return np.where(e < 0.8, 0.68 + 1.6 / (1 + 5 * e), 1.0)


def node_tangents(interface: InterfaceDescription) -> np.ndarray:
    """(n, 3) unit tangents: the mean of the adjacent elements' directions, length-weighted."""
    x = interface.coordinates
    t = np.zeros_like(x)
    if len(interface.elements):
        a, b = interface.elements[:, 0], interface.elements[:, 1]
        d = x[b] - x[a]
        np.add.at(t, a, d)
        np.add.at(t, b, d)
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.divide(t, norm, out=np.zeros_like(t), where=norm > 0)


class StripTheoryFluid(VelocityDrivenFluid):
    def __init__(self, density: float, added_mass_coefficient=1.0, drag_coefficient: float = 0.0,
                 wall_height: float = 0.0, wall_normal: str = "y"):
        self.rho = float(density)
        self.ca = added_mass_coefficient
        self.cd = float(drag_coefficient)
        self.wall_height = float(wall_height)
        self.wall_axis = AXES[wall_normal]

    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        super().initialize(interface, kinematics)
        self.tangent = node_tangents(interface)
        self.diameter = interface.outer_diameters
        self.length = interface.tributary_lengths

    def added_mass_coefficients(self, kinematics: np.ndarray) -> np.ndarray:
        if self.ca != "wall":
            return np.full(self.n, float(self.ca))
        centre = self.interface.coordinates[:, self.wall_axis] + kinematics[:, self.wall_axis]
        gap = centre - 0.5 * self.diameter - self.wall_height
        return wall_added_mass_coefficient(gap / self.diameter)

    def normal_part(self, vectors: np.ndarray) -> np.ndarray:
        along = np.einsum("ij,ij->i", vectors, self.tangent)[:, None] * self.tangent
        return vectors - along

    def added_mass_per_node(self, kinematics: np.ndarray) -> np.ndarray:
        """(n,) m_a = C_a rho pi D^2/4 l [kg]."""
        return self.added_mass_coefficients(kinematics) * self.rho * np.pi * self.diameter ** 2 / 4 * self.length

    def nodal_forces(self, kinematics: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        forces = -self.added_mass_per_node(kinematics)[:, None] * self.normal_part(acceleration)
        if self.cd > 0:
            v_n = self.normal_part(kinematics[:, 6:9])
            speed = np.linalg.norm(v_n, axis=1, keepdims=True)
            forces -= 0.5 * self.rho * (self.diameter * self.length * self.cd)[:, None] * speed * v_n
        return forces


def build(context: SolverContext) -> StripTheoryFluid:
    fluid = context.case["fluid"]
    return StripTheoryFluid(fluid["density"], fluid["added_mass_coefficient"], fluid["drag_coefficient"],
                            fluid["wall_height"], fluid["wall_normal"])
