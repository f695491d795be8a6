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
bodies: CGLS finds its minimum-norm least-squares solution (see `solve`); each iteration costs two
pressure solves. The loads per unit acceleration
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

log = logging.getLogger(__name__)
#: pressure-solve tolerance inside the operator, relative to operator_rtol
PRESSURE_RTOL_FACTOR = 1.0e-3


class AddedMassNotConverged(RuntimeError):
    """The constrained projection did not reach its tolerance."""


class ImpulsiveAddedMass:
    """solver: NavierStokesSolver (uniform or refined); body: ImmersedBody already placed (move) at
    `kinematics` (n, 12); rtol: relative residual of the normal equations (weighted L2);
    max_iterations: CGLS iterations per right-hand side."""

    def __init__(self, solver, body, kinematics: np.ndarray, rtol: float, max_iterations: int):
        self.solver, self.body = solver, body
        self.kinematics = np.array(kinematics, dtype=float).reshape(-1, 12)
        self.rtol, self.max_iterations = float(rtol), int(max_iterations)
        ops = body.operators
        self.weights = ops.lagrangian_volume * body.inside          # points outside the domain: no force
        self.normals = body.normals if body.constraint == "no_penetration" else None
        active = (self.weights > 0).astype(float)
        self._mask = active if self.normals is not None else active[:, None]   # the unknowns' shape
        self._point_mask = active[:, None]
        s = solver
        self._vec = [v.duplicate() for v in s.u]
        self._tmp = [v.duplicate() for v in s.u]
        self._rhs = s.p.duplicate()
        self._phi = s.p.duplicate()
        self._frozen = [np.asarray(s.dir_mask[d], dtype=bool).ravel() for d in range(3)]
        self.solves = 0
        self.pressure_iterations = 0
        self.iterations: list[int] = []
        self.wall_time_s = 0.0

    # -- the Schur complement -------------------------------------------------------------------------------
    def _to_force(self, x: np.ndarray) -> np.ndarray:
        """Unknowns (nL,) normal or (nL, 3) -> point forces (nL, 3), zero at points that take no part."""
        force = x[:, None] * self.normals if self.normals is not None else x
        return force * self._point_mask

    def _constrain(self, velocity: np.ndarray) -> np.ndarray:
        return np.sum(velocity * self.normals, axis=1) if self.normals is not None else velocity

    def _project(self) -> None:
        """self._vec <- P self._vec (one pressure solve; the body-free projection of the solver)."""
        s = self.solver
        self._rhs.set(0.0)
        for d in range(3):
            s.D_proj[d].multAdd(self._vec[d], self._rhs, self._rhs)
        self._rhs.scale(-1.0)
        self._phi.set(0.0)
        ksp = s.pressure_ksp.ksp
        saved = ksp.getTolerances()
        # the pressure solve need only be a few digits better than the outer CGLS (the time step's 1e-10
        # is for the divergence over thousands of steps); measured on the cylinder: C_a changes by 1e-8
        ksp.setTolerances(rtol=PRESSURE_RTOL_FACTOR * self.rtol)
        try:
            s.pressure_ksp.solve(self._rhs, self._phi)
        finally:
            ksp.setTolerances(*saved)
        self.solves += 1
        self.pressure_iterations += s.pressure_ksp.iterations
        for d in range(3):
            s.G[d].mult(self._phi, self._tmp[d])
            self._vec[d].axpy(-1.0, self._tmp[d])

    def apply(self, x: np.ndarray) -> np.ndarray:
        """C J P S C^T x for one right-hand side (masked by the point weights)."""
        ops = self.body.operators
        spread = ops.spread(self._to_force(x))
        for d in range(3):
            values = np.ravel(spread[d]).copy()
            values[self._frozen[d]] = 0.0                # Dirichlet faces keep their value
            self._vec[d].setArray(values)
        self._project()
        faces = [self._vec[d].getArray(readonly=True) for d in range(3)]
        velocity = ops.interpolate(faces)
        comm = self.body.comm
        if comm is not None and comm.Get_size() > 1:
            from mpi4py import MPI

            comm.Allreduce(MPI.IN_PLACE, velocity, op=MPI.SUM)
        return self._constrain(velocity) * self._mask

    # -- the operator -----------------------------------------------------------------------------------
    def targets(self, accelerations: np.ndarray) -> np.ndarray:
        """(m, nL[, 3]) constrained point velocities for node 'velocities' = the accelerations."""
        out = []
        for a in accelerations:                      # right-hand sides; each vectorised over the points
            kin = self.kinematics.copy()
            kin[:, KINEMATICS_FIELDS["velocity"]] = a[:, 0:3]
            kin[:, KINEMATICS_FIELDS["angular_velocity"]] = a[:, 3:6]
            _, velocity = surface_motion(self.body.surface, self.body.interface, kin)
            out.append(self._constrain(velocity) * self._mask)
        return np.stack(out)

    def solve(self, targets: np.ndarray) -> np.ndarray:
        """The unknowns (m, nL[, 3]) for every right-hand side, by CGLS (conjugate gradients on the normal
        equations) in the dV_L-weighted inner product.

        Why not CG on the Schur complement itself: on a 3D body it is singular and the constraints are
        slightly inconsistent. Measured on the still-water cantilever (1098 points, D/h = 7.5): 171 exactly
        null modes (force patterns whose spread field is a discrete gradient, removed by the projection),
        and 1.6 % of the target normal velocities in their span: no field of the grid meets every point's
        constraint. CG then diverges and GMRES/MINRES stagnate at 1.6 % while their iterates drift along the
        null modes (the body force with them). CGLS stays in the range of the operator and converges to the
        minimum-norm least-squares forces (measured: the net force within 6e-6 of the pseudo-inverse's after
        45 iterations); on consistent problems (the quasi-2D cylinder) it converges to the exact solution."""
        t0 = time.perf_counter()
        w = self.weights if self.normals is not None else self.weights[:, None]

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
                raise AddedMassNotConverged(
                    f"added-mass operator: the constrained projection's normal-equation residual is "
                    f"{np.sqrt(gamma / max(limit, 1e-300)) * self.rtol:.2e} after {its} CGLS iterations "
                    f"(fluid.immersed_boundary.operator_rtol {self.rtol:g}); raise operator_max_iterations "
                    f"({self.max_iterations}) or check the grid resolves the body")
            out[j] = x
        self.wall_time_s += time.perf_counter() - t0
        return out

    def loads(self, accelerations: np.ndarray) -> np.ndarray:
        """(m, n, 6) accelerations [m/s^2, rad/s^2] -> (m, n, 6) loads on the structure [N, N m]."""
        accelerations = np.asarray(accelerations, dtype=float).reshape(-1, self.kinematics.shape[0], 6)
        unknowns = self.solve(self.targets(accelerations))
        s, body = self.solver, self.body
        out = np.zeros_like(accelerations)
        for j, a in enumerate(accelerations):
            out[j] = (immersed_boundary_loads(self._to_force(unknowns[j]), body.operators.lagrangian_volume, s.rho, body.positions,
                                              body.surface, body.interface, self.kinematics)
                      + internal_fluid_inertia_from_acceleration(body.interface, self.kinematics, a, s.rho))
        log.info("added-mass operator: %d right-hand sides, CGLS iterations %s, %d pressure solves, %.2f s",
                 accelerations.shape[0], self.iterations[-accelerations.shape[0]:], self.solves, self.wall_time_s)
        return out
