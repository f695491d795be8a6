"""Interface acceleration from the velocity history, as a fluid would see it.

A fluid that is told velocities, not accelerations, differentiates in time. Second-order backward
differences (variable-step BDF2, BDF1 on the first step: the coefficients of
fluid_solver/time_discretisation.py, the ones the Navier-Stokes stepper uses) keep the lag out of the
added-mass force: a first-order difference (v_{n+1} - v_n)/dt lags by dt/2, which
acts as a negative damping of order m_a w^2 dt / 2 and makes the coupled oscillator grow.
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import FluidSolver, InterfaceDescription

from ..time_discretisation import TimeDiscretisation


class VelocityHistory:
    """Committed velocities v_n, v_{n-1} and step sizes; `acceleration(v_new, dt)` for the current step."""

    time = TimeDiscretisation("sbdf2")

    def __init__(self, v0: np.ndarray):
        self.v_n = np.array(v0, dtype=float)
        self.v_nm1: np.ndarray | None = None
        self.dt_prev: float | None = None

    def _coefficients(self, dt: float):
        return self.time.coefficients(dt, None if self.v_nm1 is None else self.dt_prev)

    def coefficient(self, dt: float) -> float:
        """d a / d v_new [1/s] of this step's difference formula (its a0)."""
        return self._coefficients(dt).a0

    def acceleration(self, v_new: np.ndarray, dt: float) -> np.ndarray:
        return self._coefficients(dt).derivative(v_new, self.v_n, self.v_nm1)

    def commit(self, v_new: np.ndarray, dt: float) -> None:
        self.v_nm1, self.v_n, self.dt_prev = self.v_n, np.array(v_new, dtype=float), dt

    def state(self) -> dict[str, np.ndarray]:
        out = {"v_n": self.v_n}
        if self.v_nm1 is not None:
            out.update(v_nm1=self.v_nm1, dt_prev=np.array(self.dt_prev))
        return {k: np.array(v, copy=True) for k, v in out.items()}

    def set_state(self, arrays: dict[str, np.ndarray]) -> None:
        self.v_n = np.array(arrays["v_n"])
        self.v_nm1 = np.array(arrays["v_nm1"]) if "v_nm1" in arrays else None
        self.dt_prev = float(arrays["dt_prev"]) if "dt_prev" in arrays else None


class VelocityDrivenFluid(FluidSolver):
    """Base of the analytic fluids whose loads depend on the interface velocity and its time derivative:
    keeps the velocity history (saved per step, committed on `commit`) so `solve` stays a pure function of
    (state, input). Subclasses implement `nodal_forces(kinematics, acceleration) -> (n, 3)` [N]."""

    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        self.interface = interface
        self.n = interface.n_nodes
        self.history = VelocityHistory(kinematics[:, 6:9])
        self._last_velocity = kinematics[:, 6:9].copy()
        self.initial_kinematics = np.array(kinematics, dtype=float).reshape(-1, 12)
        self._operator_solves = 0

    def added_mass_loads(self, accelerations: np.ndarray) -> np.ndarray:
        """The analytic operator: `nodal_forces` at rest (zero velocity: no drag, no damping) in the initial
        configuration, for each right-hand side (see FluidSolver.added_mass_loads)."""
        accelerations = np.asarray(accelerations, dtype=float).reshape(-1, self.n, 6)
        at_rest = self.initial_kinematics.copy()
        at_rest[:, 6:12] = 0.0
        loads = np.zeros_like(accelerations)
        for j, a in enumerate(accelerations):          # m right-hand sides, each vectorised over the nodes
            loads[j, :, 0:3] = self.nodal_forces(at_rest, a[:, 0:3])
        self._operator_solves += accelerations.shape[0]
        return loads

    def added_mass_statistics(self) -> dict:
        return {"cells": 0, "solves": int(self._operator_solves)}

    def acceleration_per_velocity(self) -> float:
        return self.history.coefficient(self.dt)

    def begin_step(self, t: float, dt: float) -> None:
        self.dt = dt

    def nodal_forces(self, kinematics: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        velocity = kinematics[:, 6:9]
        loads = np.zeros((self.n, 6))
        loads[:, 0:3] = self.nodal_forces(kinematics, self.history.acceleration(velocity, self.dt))
        self._last_velocity = velocity.copy()
        return loads

    def commit(self) -> dict:
        self.history.commit(self._last_velocity, self.dt)
        return {}

    def checkpoint(self) -> dict[str, np.ndarray]:
        return self.history.state()

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        self.history.set_state(arrays)
