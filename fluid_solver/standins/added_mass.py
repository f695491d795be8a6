"""Lumped added mass: F = -m_a a - c_a v on every interface node (docs/design.md §3, fluid `added_mass`)."""
from __future__ import annotations

import numpy as np

from coupler.solver_api import SolverContext
from fluid_solver.standins.acceleration import VelocityDrivenFluid


class AddedMassFluid(VelocityDrivenFluid):
    """m_a [kg] and c_a [N s/m] per node, scalars or per axis (x, y, z)."""

    def __init__(self, added_mass, damping=0.0):
        self.m_a = np.broadcast_to(np.asarray(added_mass, dtype=float), (3,)).copy()
        self.c_a = np.broadcast_to(np.asarray(damping, dtype=float), (3,)).copy()

    def nodal_forces(self, kinematics: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        return -self.m_a * acceleration - self.c_a * kinematics[:, 6:9]


def build(context: SolverContext) -> AddedMassFluid:
    fluid = context.case["fluid"]
    return AddedMassFluid(fluid["added_mass"], fluid["damping"])
