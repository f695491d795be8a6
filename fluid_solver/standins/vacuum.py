"""Fluid `none`: the structure is in vacuum, every load is zero."""
from __future__ import annotations

import numpy as np

from coupler.solver_api import FluidSolver, InterfaceDescription, SolverContext, Stateless


class VacuumFluid(Stateless, FluidSolver):
    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        self.n = interface.n_nodes

    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        return np.zeros((self.n, 6))

    def added_mass_loads(self, accelerations: np.ndarray) -> np.ndarray:
        """Vacuum: no added mass (wet modes = vacuum modes)."""
        return np.zeros_like(np.asarray(accelerations, dtype=float).reshape(-1, self.n, 6))

    def acceleration_per_velocity(self) -> float:
        return 0.0          # the loads depend on nothing


def build(context: SolverContext) -> VacuumFluid:
    return VacuumFluid()
