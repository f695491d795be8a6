"""Rigid body on springs with one interface node (docs/design.md §3, structure `oscillator`).

m a + c v + k x = F(t), integrated with the average-acceleration Newmark rule (unconditionally stable,
energy-conserving, period error (w dt)^2/12). Rotations stay zero. Writes the probe "body".
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import InterfaceDescription, SolverContext, StructureSolver


class Oscillator(StructureSolver):
    def __init__(self, mass, stiffness, damping=0.0, position=(0, 0, 0), x0=(0, 0, 0), v0=(0, 0, 0),
                 outer_diameter=1.0, length=1.0):
        self.m = float(mass)
        self.k = np.broadcast_to(np.asarray(stiffness, dtype=float), (3,)).copy()
        self.c = np.broadcast_to(np.asarray(damping, dtype=float), (3,)).copy()
        self.position = np.asarray(position, dtype=float)
        self.diameter, self.length = float(outer_diameter), float(length)
        self.x = np.asarray(x0, dtype=float).copy()
        self.v = np.asarray(v0, dtype=float).copy()
        self.a = (-self.c * self.v - self.k * self.x) / self.m   # no fluid load at t = 0
        self._trial = None

    def interface(self) -> InterfaceDescription:
        return InterfaceDescription(self.position[None, :], np.array([0]), np.array([self.length]),
                                    np.array([self.diameter]), mass_per_length=np.array([self.m / self.length]))

    def kinematics(self, x, v) -> np.ndarray:
        out = np.zeros((1, 12))
        out[0, 0:3], out[0, 6:9] = x, v
        return out

    def initial_kinematics(self) -> np.ndarray:
        return self.kinematics(self.x, self.v)

    def begin_step(self, t: float, dt: float) -> None:
        self.dt = dt

    def solve(self, loads: np.ndarray) -> np.ndarray:
        dt, m, c, k = self.dt, self.m, self.c, self.k
        force = loads[0, 0:3]
        x_pred = self.x + dt * self.v + 0.25 * dt * dt * self.a
        v_pred = self.v + 0.5 * dt * self.a
        a_new = (force - c * v_pred - k * x_pred) / (m + 0.5 * dt * c + 0.25 * dt * dt * k)
        x_new = x_pred + 0.25 * dt * dt * a_new
        v_new = v_pred + 0.5 * dt * a_new
        self._trial = (x_new, v_new, a_new)
        return self.kinematics(x_new, v_new)

    def linear_response(self, loads: np.ndarray) -> np.ndarray:
        """Newmark's d a = d F / (m + dt c / 2 + dt^2 k / 4), d x = dt^2 d a / 4, d v = dt d a / 2."""
        dt = self.dt
        da = np.asarray(loads, dtype=float).reshape(-1, 1, 6)[:, :, 0:3] / (
            self.m + 0.5 * dt * self.c + 0.25 * dt * dt * self.k)
        out = np.zeros((da.shape[0], 1, 12))
        out[:, :, 0:3], out[:, :, 6:9] = 0.25 * dt * dt * da, 0.5 * dt * da
        return out

    def commit(self) -> dict:
        self.x, self.v, self.a = self._trial
        energy = 0.5 * self.m * self.v @ self.v + 0.5 * self.k @ (self.x * self.x)
        return {"probes/body/displacement": self.x.copy(), "structure/energy": np.array(energy)}

    def wet_modes_start(self, subspace: int) -> dict[str, np.ndarray]:
        """Three translational DOFs: K = diag(k), M = m I; the node's rotations stay zero."""
        import scipy.sparse as sp

        from structure_solver.wet_modes import WetModalSubspace

        def to_interface(X):
            shapes = np.zeros((X.shape[1], 1, 6))
            shapes[:, 0, 0:3] = X.T
            return shapes

        self._wet = WetModalSubspace(sp.diags(self.k), sp.diags(np.full(3, self.m)), to_interface,
                                     lambda L: np.asarray(L)[:, 0, 0:3].T, subspace=min(subspace, 3))
        return self._wet.start()

    def wet_modes_step(self, loads: np.ndarray, count: int) -> dict[str, np.ndarray]:
        return self._wet.step(loads, count)

    def checkpoint(self) -> dict:
        return {"x": self.x.copy(), "v": self.v.copy(), "a": self.a.copy()}

    def restart(self, arrays) -> None:
        self.x, self.v, self.a = (np.array(arrays[k]) for k in ("x", "v", "a"))


def build(context: SolverContext) -> Oscillator:
    s = context.case["structure"]
    return Oscillator(s["mass"], s["stiffness"], s["damping"], s["position"], s["initial_displacement"],
                      s["initial_velocity"], s["outer_diameter"], s["length"])
