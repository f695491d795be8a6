"""Fluid `none`: the structure is in vacuum, every load is zero."""
from __future__ import annotations

import numpy as np

from coupler.solver_api import FluidSolver, InterfaceDescription, SolverContext


class VacuumFluid(FluidSolver):
    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        self.n = interface.n_nodes

    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        return np.zeros((self.n, 6))

    def commit(self) -> dict:
        return {}

    def checkpoint(self) -> dict:
        return {}

    def restart(self, arrays) -> None:
        pass


def build(context: SolverContext) -> VacuumFluid:
    return VacuumFluid()
