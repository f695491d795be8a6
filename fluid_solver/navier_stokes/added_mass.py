"""The Navier-Stokes fluid's added-mass operator: the impulsive flow of the discretised fluid around the
immersed body (docs/wet_modes.md).

Started from rest by an impulse, an incompressible fluid moves as potential flow whatever its viscosity (the
vorticity has had no time to diffuse): the impulse the body must give it is M_a V. On our grid that flow is
the solution of the immersed-boundary projection (Taira & Colonius 2007, docs/references.md) with u* = 0:

    u = P S F,        C J u = C U          (P = I - G (D G)^-1 D: the solver's own projection, pressure
                                            KSP and boundaries; S, J: spreading and interpolation)

for the Lagrangian forces F (m/s per unit of time, i.e. m/s^2 for unit acceleration), with C the constraint:
all components (no_slip) or the normal one (no_penetration, free slip: the potential-flow limit). The
Schur complement C J P S C^T is symmetric positive semi-definite in the inner product weighted by the
points' volumes dV_L (S = J^T diag(dV_L) / dV and P is an orthogonal projection), but singular on 3D
bodies with one force unknown per point. Force patches (one unknown per ~1.5 h cube of points) make the
Galerkin system well-posed: CG, one pressure solve per iteration (see `solve`). The loads per unit acceleration
are then the solver's usual ones: -rho sum F_L dV_L mapped to the nodes plus the internal-fluid inertia
(immersed_boundary/loads.py), exactly what a time step would report for the same forcing.

The operator is linear and the configuration fixed (the body at the kinematics of `initialize`): many
right-hand sides share the operators and the KSP set-up.
"""
from __future__ import annotations

import logging
import time

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS

from ..immersed_boundary.kinematics import surface_motion
from ..immersed_boundary.loads import immersed_boundary_loads, internal_fluid_inertia_from_acceleration
from .ib_projection import ConstrainedProjection

log = logging.getLogger(__name__)


class AddedMassNotConverged(RuntimeError):
    """The constrained projection did not reach its tolerance."""


class ImpulsiveAddedMass:
    """solver: NavierStokesSolver (either discretisation); body: ImmersedBody already placed (move) at
    `kinematics` (n, 12); rtol: relative residual (of the Galerkin system; of the normal equations with
    one unknown per point), weighted L2; max_iterations: per right-hand side; force_spacing: side [m] of the
    force patches (ForcePatches; 0: one force unknown per point); deflation: deflate the breathing modes
    on a refined grid (fluid.immersed_boundary.projection_deflation); local_radius: with it, the two-level
    preconditioner's local patch operator (ib_local_operator.py; 0: none); reference_positions: (nL, 3) [m]
    that assign the points to force patches (None: where they are now; the time stepping's IB projection
    takes the body at rest, and with the same patches it can reuse this operator's preconditioner)."""

    def __init__(self, solver, body, kinematics: np.ndarray, rtol: float, max_iterations: int,
                 force_spacing: float = 0.0, deflation: bool = True, local_radius: int = 0,
                 reference_positions=None):
        self.solver, self.body = solver, body
        self.kinematics = np.array(kinematics, dtype=float).reshape(-1, 12)
        self.rtol, self.max_iterations = float(rtol), int(max_iterations)
        self.projection = ConstrainedProjection(solver, body, force_spacing, rtol,
                                                reference_positions=reference_positions)
        self.patches = self.projection.patches
        if deflation and not self.patches.identity and self.projection.solve == self.projection.gmres:
            # GMRES (refined grid): deflate the breathing modes (ib_deflation.py), one pressure solve per
            # beam node once, against tens of iterations saved per right-hand side
            from .ib_deflation import BreathingDeflation

            self.projection.deflation = BreathingDeflation.build(self.projection, body.interface_map,
                                                                 translations=local_radius > 0)
            if local_radius > 0:
                from .ib_local_operator import build_local_operator

                self.projection.local = build_local_operator(self.projection, local_radius, body.comm)
        self.iterations: list[int] = []
        self.wall_time_s = 0.0

    @property
    def solves(self) -> int:
        return self.projection.solves

    @property
    def pressure_iterations(self) -> int:
        return self.projection.pressure_iterations

    def apply(self, x: np.ndarray) -> np.ndarray:
        """C J P S C^T x for one right-hand side (masked by the point weights)."""
        return self.projection.apply(x)

    # -- the operator -----------------------------------------------------------------------------------
    def targets(self, accelerations: np.ndarray) -> np.ndarray:
        """(m, nL[, 3]) constrained point velocities for node 'velocities' = the accelerations."""
        out = []
        for a in accelerations:                      # right-hand sides; each vectorised over the points
            kin = self.kinematics.copy()
            kin[:, KINEMATICS_FIELDS["velocity"]] = a[:, 0:3]
            kin[:, KINEMATICS_FIELDS["angular_velocity"]] = a[:, 3:6]
            _, velocity = surface_motion(self.body.surface, self.body.interface, kin)
            out.append(self.projection.constrain(velocity))
        return np.stack(out)

    def solve(self, targets: np.ndarray) -> np.ndarray:
        """The point unknowns (m, nL[, 3]) for every right-hand side. With force patches (the default): the
        Galerkin system R* A R f = R* b (each patch's dV_L-weighted mean constraint holds), symmetric
        positive semi-definite and consistent, by conjugate gradients (GMRES on a refined grid, whose projection
        is not symmetric: ConstrainedProjection.solve), one pressure solve per iteration.
        With one unknown per point (operator_force_spacing 0): the minimum-norm least-squares solution of
        A x = b by CGLS, two pressure solves per iteration.

        Why not CG with one unknown per point: on a 3D body that system is singular and slightly
        inconsistent. Measured on the still-water cantilever (1098 points, D/h = 7.5): 171 exactly null
        modes (force patterns whose spread field is a discrete gradient, removed by the projection), and
        1.6 % of the target normal velocities in their span: no field of the grid meets every point's
        constraint. CG then diverges and GMRES/MINRES stagnate at 1.6 % while their iterates drift along
        the null modes. CGLS stays in the range of the operator but works on the square of a condition
        number that grows ~4x per halving of h (161 iterations on the sphere at D/h = 16, 624 at 32). The
        patches remove the nearly redundant unknowns; what null space remains (a uniform pressure on a
        closed surface) meets a right-hand side with no part in it (the body's normal velocity does not
        change its volume), and CG converges in 13 (D/h = 16) and 17 (D/h = 32) iterations
        (docs/wet_modes.md)."""
        t0 = time.perf_counter()
        if self.patches.identity:
            out = self._least_squares(targets)
        else:
            out = self._galerkin(targets)
        self.wall_time_s += time.perf_counter() - t0
        return out

    def _not_converged(self, relative: float, its: int, method: str) -> AddedMassNotConverged:
        return AddedMassNotConverged(
            f"added-mass operator: the constrained projection's residual is {relative:.2e} after {its} "
            f"{method} iterations (fluid.immersed_boundary.operator_rtol {self.rtol:g}); raise "
            f"operator_max_iterations ({self.max_iterations}) or check the grid resolves the body")

    def _galerkin(self, targets: np.ndarray) -> np.ndarray:
        projection, patches = self.projection, self.patches
        out = np.zeros_like(targets)
        for j, target in enumerate(targets):
            tolerance = self.rtol * projection.norm(patches.mean(target))
            start = np.zeros((patches.count,) + target.shape[1:])
            z, its, residual = projection.solve(start, target, tolerance, self.max_iterations)   # CG | GMRES
            self.iterations.append(its)
            left = projection.norm(patches.mean(residual))
            if left > tolerance:
                raise self._not_converged(left / max(tolerance / self.rtol, 1e-300), its, "Krylov")
            out[j] = patches.to_points(z)
        return out

    def _least_squares(self, targets: np.ndarray) -> np.ndarray:
        weights = self.projection.weights
        w = weights if self.projection.normals is not None else weights[:, None]

        def dot(a, b):
            return float(np.sum(w * a * b))

        out = np.zeros_like(targets)
        for j, target in enumerate(targets):
            r = target.copy()
            s = self.apply(r)                       # A^T r (A is symmetric in the weighted inner product)
            gamma = dot(s, s)
            limit = self.rtol**2 * gamma
            x, p = np.zeros_like(target), s.copy()
            its = 0
            while gamma > limit and its < self.max_iterations:
                q = self.apply(p)
                alpha = gamma / dot(q, q)
                x += alpha * p
                r -= alpha * q
                s = self.apply(r)
                gamma, previous = dot(s, s), gamma
                p = s + (gamma / previous) * p
                its += 1
            self.iterations.append(its)
            if gamma > limit:
                raise self._not_converged(np.sqrt(gamma / max(limit, 1e-300)) * self.rtol, its, "CGLS")
            out[j] = x
        return out

    def loads(self, accelerations: np.ndarray) -> np.ndarray:
        """(m, n, 6) accelerations [m/s^2, rad/s^2] -> (m, n, 6) loads on the structure [N, N m]."""
        accelerations = np.asarray(accelerations, dtype=float).reshape(-1, self.kinematics.shape[0], 6)
        unknowns = self.solve(self.targets(accelerations))
        s, body = self.solver, self.body
        out = np.zeros_like(accelerations)
        for j, a in enumerate(accelerations):
            out[j] = (immersed_boundary_loads(self.projection.to_force(unknowns[j]), body.operators.lagrangian_volume,
                                              s.rho, body.positions, body.surface, body.interface, self.kinematics)
                      + internal_fluid_inertia_from_acceleration(body.interface, self.kinematics, a, s.rho,
                                                                 body.constraint))
        log.info("added-mass operator: %d right-hand sides, Krylov iterations %s, %d pressure solves, %.2f s",
                 accelerations.shape[0], self.iterations[-accelerations.shape[0]:], self.solves, self.wall_time_s)
        return out
