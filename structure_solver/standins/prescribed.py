"""Prescribed rigid harmonic motion of a beam geometry (docs/design.md §3, structure `prescribed`).

x(t) = A sin(2 pi f t + phase) for every node; the fluid loads are recorded (by the coupler), not used. For verifying the
fluid (e.g. the oscillating cylinder's added mass and damping).
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import InterfaceDescription, SolverContext, Stateless, StructureSolver
from structure_solver.standins.polyline import discretise


class PrescribedMotion(Stateless, StructureSolver):
    """x(t) is a function of time alone: nothing to carry between steps or to checkpoint."""

    def __init__(self, points, element_length, outer_diameter, amplitude, frequency, phase=0.0):
        self.nodes, self.elements, self.tributary = discretise(points, element_length)
        self.diameter = float(outer_diameter)
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.omega = 2 * np.pi * float(frequency)
        self.phase = float(phase)
        self.t_new = 0.0

    def interface(self) -> InterfaceDescription:
        n = len(self.nodes)
        return InterfaceDescription(self.nodes, np.arange(n), self.tributary, np.full(n, self.diameter),
                                    elements=self.elements)

    def kinematics_at(self, t: float) -> np.ndarray:
        out = np.zeros((len(self.nodes), 12))
        out[:, 0:3] = self.amplitude * np.sin(self.omega * t + self.phase)
        out[:, 6:9] = self.amplitude * self.omega * np.cos(self.omega * t + self.phase)
        return out

    def initial_kinematics(self) -> np.ndarray:
        return self.kinematics_at(0.0)

    def begin_step(self, t: float, dt: float) -> None:
        self.t_new = t + dt

    def solve(self, loads: np.ndarray) -> np.ndarray:
        return self.kinematics_at(self.t_new)       # the loads are recorded by the coupler, not used

    def commit(self) -> dict:
        return {"probes/body/displacement": self.kinematics_at(self.t_new)[0, 0:3]}



def build(context: SolverContext) -> PrescribedMotion:
    s = context.case["structure"]
    return PrescribedMotion(s["geometry"]["points"], s["geometry"]["element_length"],
                            s["section"]["outer_diameter"], s["motion"]["amplitude"], s["motion"]["frequency"],
                            s["motion"]["phase"])
