"""Lumped added mass: F = -m_a a - c_a v on every interface node (DESIGN §3, fluid `added_mass`)."""
from __future__ import annotations

import numpy as np

from coupler.solver_api import FluidSolver, InterfaceDescription, SolverContext
from fluid_solver.standins.acceleration import VelocityHistory


class AddedMassFluid(FluidSolver):
    """m_a [kg] and c_a [N s/m] per node, scalars or per axis (x, y, z)."""

    def __init__(self, added_mass, damping=0.0):
        self.m_a = np.broadcast_to(np.asarray(added_mass, dtype=float), (3,)).copy()
        self.c_a = np.broadcast_to(np.asarray(damping, dtype=float), (3,)).copy()
        self.history: VelocityHistory | None = None
        self.dt = None
        self._last_velocity = None
        self.n = 0

    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        self.n = interface.n_nodes
        self.history = VelocityHistory(kinematics[:, 6:9])

    def begin_step(self, t: float, dt: float) -> None:
        self.dt = dt

    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        v = kinematics[:, 6:9]
        a = self.history.acceleration(v, self.dt)
        loads = np.zeros((self.n, 6))
        loads[:, 0:3] = -self.m_a * a - self.c_a * v
        self._last_velocity = v.copy()
        return loads

    def commit(self) -> dict:
        self.history.commit(self._last_velocity, self.dt)
        return {}


def build(context: SolverContext) -> AddedMassFluid:
    fluid = context.case["fluid"]
    return AddedMassFluid(fluid["added_mass"], fluid["damping"])
