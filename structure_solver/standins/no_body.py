"""Structure `none`: no body; the fluid runs alone (flow-only cases)."""
from __future__ import annotations

import numpy as np

from coupler.solver_api import InterfaceDescription, SolverContext, Stateless, StructureSolver


class NoBody(Stateless, StructureSolver):
    def interface(self) -> InterfaceDescription:
        return InterfaceDescription.empty()

    def initial_kinematics(self) -> np.ndarray:
        return np.zeros((0, 12))

    def solve(self, loads: np.ndarray) -> np.ndarray:
        return np.zeros((0, 12))


def build(context: SolverContext) -> NoBody:
    return NoBody()
