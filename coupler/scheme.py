"""The coupling scheme of one time step (docs/design.md §2), independent of how the solvers are reached.

`fluid` and `structure` are anything with `begin_step(t, dt)`, `solve(array) -> array` and `commit()`:
the solver objects themselves (in-process, for tests) or the coupler's MPI proxies.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coupler import acceleration as acceleration_methods
from coupler.convergence import Measure, MeasureResult, evaluate_all
from coupler.interface_jacobian import VELOCITY_ROWS
from coupler.predictor import Predictor


class CouplingNotConverged(RuntimeError):
    """max_iterations reached with on_max_iterations: abort."""


@dataclass
class StepResult:
    iterations: int
    converged: bool
    measures: list[MeasureResult]
    loads: np.ndarray
    kinematics: np.ndarray
    omegas: list = field(default_factory=list)

    @property
    def residual(self) -> float:
        """The largest relative residual of the last iteration (progress display)."""
        finite = [m.relative for m in self.measures if np.isfinite(m.relative)]
        return max(finite) if finite else 0.0


def format_iteration(step, t, k, measures, omega) -> str:
    parts = [f"step {step:6d} t={t:.6g} it {k:3d}"]
    for m in measures:
        parts.append(f"{m.data} |d|={m.norm:.3e} rel={m.relative:.3e}{' ok' if m.holds else ''}")
    if omega is not None:
        parts.append(f"omega={omega:.4g}")
    return "  ".join(parts)


class CouplingScheme:
    """One step of serial Dirichlet-Neumann coupling: predictor, fluid, structure, convergence measures,
    acceleration (docs/design.md §2)."""

    def __init__(self, coupling: dict, log=None):
        self.explicit = coupling["scheme"] == "explicit"
        self.max_iterations = 1 if self.explicit else coupling["max_iterations"]
        self.min_iterations = 1 if self.explicit else coupling["min_iterations"]
        self.on_max = coupling["on_max_iterations"]
        self.measures = [Measure.from_case(spec) for spec in coupling["convergence"]]
        self.acceleration = acceleration_methods.from_case(coupling["acceleration"])
        self.predictor = Predictor(coupling["predictor"])
        self.wet_predictor = coupling["predictor"] == "added_mass"
        self.converged_history: list[np.ndarray] = []      # the last three steps' kinematics, newest first
        self.log = log or (lambda line: None)

    def initialize(self, kinematics0: np.ndarray) -> None:
        kinematics0 = np.asarray(kinematics0, dtype=float)
        self.predictor.push(kinematics0)
        self.kinematics_last = kinematics0
        self.loads_last = np.zeros((kinematics0.shape[0], 6))

    def advance(self, fluid, structure, step: int, t: float, dt: float) -> StepResult:
        """Iterate the step t -> t + dt; the caller commits both solvers afterwards."""
        fluid.begin_step(t, dt)
        structure.begin_step(t, dt)
        x = self.predictor.predict()
        self.acceleration.begin_step(self.kinematics_last, dt)
        jacobian = getattr(self.acceleration, "jacobian", None)
        if jacobian is not None:
            self.prepare_jacobian(jacobian, fluid, structure, dt, x)
            if self.wet_predictor and len(self.converged_history) == 3:
                self.set_kappa(jacobian, float(fluid.acceleration_per_velocity()))
                x = self.added_mass_prediction(jacobian, structure, x, dt)
        loads_prev = self.loads_last
        omegas = []
        for k in range(1, self.max_iterations + 1):
            loads = np.asarray(fluid.solve(x), dtype=float)
            if jacobian is not None and k == 1:
                self.set_kappa(jacobian, float(fluid.acceleration_per_velocity()))
            x_tilde = np.asarray(structure.solve(loads), dtype=float)
            measures = evaluate_all(self.measures, loads, loads_prev, x_tilde, x)
            converged = self.explicit or (k >= self.min_iterations and all(m.holds for m in measures))
            omega = self.acceleration.omega if k > 1 else None
            self.log(format_iteration(step, t + dt, k, measures, omega))
            if converged or k == self.max_iterations:
                break
            x = self.acceleration.next(x, x_tilde)
            omegas.append(self.acceleration.omega)
            loads_prev = loads
        if not converged and self.on_max == "abort":
            raise CouplingNotConverged(
                f"step {step} (t = {t + dt:.6g} s) did not converge in {self.max_iterations} coupling iterations: "
                + ", ".join(f"{m.data} rel {m.relative:.2e}" for m in measures if not m.holds)
                + " (raise coupling.max_iterations, relax the convergence limits or set "
                  "on_max_iterations: accept)")
        self.acceleration.end_step()
        self.predictor.push(x_tilde)
        self.converged_history = [x_tilde] + self.converged_history[:2]
        self.kinematics_last, self.loads_last = x_tilde, loads
        return StepResult(k, converged, measures, loads, x_tilde, omegas)

    def set_kappa(self, jacobian, kappa: float) -> None:
        """The step's da/dv [1/s] for the Jacobian."""
        if jacobian.kappa is not None and kappa != jacobian.kappa:
            # another time discretisation (BDF1 -> BDF2, a new dt): the reused secants describe another Jacobian
            self.acceleration.forget_past()
        jacobian.kappa = kappa

    def added_mass_prediction(self, jacobian, structure, x: np.ndarray, dt: float) -> np.ndarray:
        """`predictor: added_mass`: one Newton step from the extrapolated x on the interface model whose
        loads are the last step's minus the added mass times the change of acceleration,
        F(x) ~ F^n - M^_a (a(x) - a^n), with a from the BDF2 weights at constant dt (a0 = kappa, a1 = -4/3 a0,
        a2 = 1/3 a0). Why: the load is dominated by the added mass times an acceleration that is a small
        difference of velocities, so the extrapolated velocity misses the load by tens of per cent (the
        seed spool: 57 % at the first try, docs/fsi.md); the model puts the wet dynamics into the first try.
        Costs one structure solve; the fluid's memory (what the model leaves out) is for the iterations."""
        velocity = lambda kin: np.asarray(kin, dtype=float)[:, VELOCITY_ROWS]     # noqa: E731
        x_n, x_n1, x_n2 = self.converged_history
        kappa = jacobian.kappa
        change = kappa * ((velocity(x) - velocity(x_n)) - (4.0 / 3.0) * (velocity(x_n) - velocity(x_n1))
                          + (1.0 / 3.0) * (velocity(x_n1) - velocity(x_n2)))
        loads = self.loads_last + jacobian.added_mass_loads(change)
        x_tilde = np.asarray(structure.solve(loads), dtype=float)
        return x - jacobian.solve(x_tilde - x, dt)

    def prepare_jacobian(self, jacobian, fluid, structure, dt: float, x: np.ndarray) -> None:
        """The Jacobian's data (coupler/interface_jacobian.py), on the structure's first vacuum modes B, once
        per run: `added_mass` asks the fluid's added-mass operator for M_a B; `fluid_step` measures the
        fluid's own step response instead, by finite differences of `solve` around the first iterate x
        with the velocities perturbed along each shape (m + 1 fluid solves), divided by da/dv. Then the
        structure's response to it, once per step size."""
        if not jacobian.ready:
            basis = structure.wet_modes_start(jacobian.modes)["basis"]
            if jacobian.source == "fluid_step":
                loads, what = self.sample_fluid_step(fluid, x, basis), "step response"
            else:
                loads, what = fluid.added_mass_loads(basis), "added-mass operator"
            figures = jacobian.set_operator(basis, loads)
            self.log(f"initial Jacobian: the fluid's {what} on {figures['basis']} vacuum modes "
                     f"(rank {figures['rank']}, largest modal added mass {figures['largest_modal_added_mass']:.4g}"
                     f", asymmetry {figures['asymmetry']:.2e})")
        if not jacobian.has_response(dt):
            jacobian.set_response(dt, structure.linear_response(jacobian.response_loads()))

    @staticmethod
    def sample_fluid_step(fluid, x: np.ndarray, basis: np.ndarray) -> np.ndarray:
        """-M_a,step B: the fluid's load change per interface acceleration, (m, n, 6), from one solve at x and
        one per shape with its velocities raised by a shape of 1e-4 m/s at most (linear response: small
        against the solver's tolerance-limited noise, small against any pluck's velocities)."""
        base = np.asarray(fluid.solve(x), dtype=float)
        kappa = float(fluid.acceleration_per_velocity())
        loads = np.zeros_like(basis)
        for j, shape in enumerate(basis):
            eps = 1e-4 / max(np.abs(shape).max(), 1e-300)
            perturbed = np.array(x, dtype=float)
            perturbed[:, VELOCITY_ROWS] += eps * shape
            loads[j] = (np.asarray(fluid.solve(perturbed), dtype=float) - base) / (eps * kappa)
        return loads
