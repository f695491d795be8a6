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

log = logging.getLogger(__name__)
#: pressure-solve tolerance inside the operator, relative to operator_rtol
PRESSURE_RTOL_FACTOR = 1.0e-3


class AddedMassNotConverged(RuntimeError):
    """The constrained projection did not reach its tolerance."""


class ForcePatches:
    """The force unknowns of the operator: one per patch of Lagrangian points, constant over the patch
    (R: patch -> points), with the patch-volume-weighted mean as the adjoint (R*: points -> patches).

    Why: the constraints stay at every point, but forces on points closer than the kernels can separate
    are nearly redundant unknowns -- patterns oscillating at the point spacing that move almost no fluid.
    They make the Schur complement nearly singular and its solution ill-posed; unknowns ~1.5 h apart
    remove them (see ImpulsiveAddedMass.solve).

    Patches are the points in the cubes of a lattice of side `spacing` [m]. The lattice does not share the
    body's symmetries: measured, the quasi-2D cylinder's x-y cross-coupling is 7e-5 of its added mass
    (D/h = 16), the two bending directions of a pipe differ by 4 % at D/h = 5 and by 0.2 % at D/h = 10
    (docs/wet_modes.md). (Patches in each beam element's tube coordinates keep a pipe's
    symmetry, but fail on bodies that are not tubes: the sphere's C_a came out 15-23 % low.)
    spacing 0: one unknown per point (R = identity)."""

    def __init__(self, index: np.ndarray, weights: np.ndarray):
        self.index = np.asarray(index, dtype=np.int64)
        self.count = int(self.index.max()) + 1 if self.index.size else 0
        self.identity = bool(self.count == self.index.size and np.array_equal(self.index, np.arange(self.count)))
        self.point_weights = weights
        total = np.bincount(self.index, weights=weights, minlength=self.count)
        self.weights = total                                   # patch volumes [m^3] (0: no active point)
        self._inverse = np.divide(1.0, total, out=np.zeros_like(total), where=total > 0)

    @classmethod
    def in_cubes(cls, positions: np.ndarray, weights: np.ndarray, spacing: float) -> "ForcePatches":
        """The points in each cube of side `spacing` [m] of a lattice aligned with the axes form a patch."""
        if spacing <= 0:
            return cls(np.arange(len(positions)), weights)
        keys = np.floor(np.asarray(positions) / spacing).astype(np.int64)
        _, index = np.unique(keys, axis=0, return_inverse=True)
        return cls(index.ravel(), weights)

    def to_points(self, x: np.ndarray) -> np.ndarray:
        return x if self.identity else x[self.index]

    def mean(self, y: np.ndarray) -> np.ndarray:
        """R*: the dV_L-weighted mean over each patch of point values y (nL,) or (nL, 3)."""
        if self.identity:
            return y
        wy = (self.point_weights[:, None] * y.reshape(len(self.index), -1))
        sums = np.stack([np.bincount(self.index, weights=wy[:, k], minlength=self.count)
                         for k in range(wy.shape[1])], axis=1)
        return (sums * self._inverse[:, None]).reshape((self.count,) + y.shape[1:])


class ImpulsiveAddedMass:
    """solver: NavierStokesSolver (either discretisation); body: ImmersedBody already placed (move) at
    `kinematics` (n, 12); rtol: relative residual (of the Galerkin system; of the normal equations with
    one unknown per point), weighted L2; max_iterations: per right-hand side; force_spacing: side [m] of the force patches
    (ForcePatches; 0: one force unknown per point)."""

    def __init__(self, solver, body, kinematics: np.ndarray, rtol: float, max_iterations: int,
                 force_spacing: float = 0.0):
        self.solver, self.body = solver, body
        self.kinematics = np.array(kinematics, dtype=float).reshape(-1, 12)
        self.rtol, self.max_iterations = float(rtol), int(max_iterations)
        ops = body.operators
        self.weights = ops.lagrangian_volume * body.inside          # points outside the domain: no force
        self.normals = body.normals if body.constraint == "no_penetration" else None
        active = (self.weights > 0).astype(float)
        self._mask = active if self.normals is not None else active[:, None]   # the unknowns' shape
        self._point_mask = active[:, None]
        self.patches = ForcePatches.in_cubes(body.positions, self.weights, float(force_spacing))
        s = solver
        self.grid = solver.discretisation
        self._vec = [v.duplicate() for v in s.u]
        self._tmp = [v.duplicate() for v in s.u]
        self._rhs = s.p.duplicate()
        self._phi = s.p.duplicate()
        self._frozen = [np.asarray(self.grid.dir_mask[d], dtype=bool).ravel() for d in range(3)]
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
        grid = self.grid
        self._rhs.set(0.0)
        for d in range(3):
            grid.D_proj[d].multAdd(self._vec[d], self._rhs, self._rhs)
        self._rhs.scale(-1.0)
        self._phi.set(0.0)
        ksp = grid.pressure_ksp.ksp
        saved = ksp.getTolerances()
        # the pressure solve need only be a few digits better than the outer Krylov iteration (the time
        # step's 1e-10 is for the divergence over thousands of steps); measured on the cylinder: C_a changes
        # by 1e-8
        ksp.setTolerances(rtol=PRESSURE_RTOL_FACTOR * self.rtol)
        try:
            grid.pressure_ksp.solve(self._rhs, self._phi)
        finally:
            ksp.setTolerances(*saved)
        self.solves += 1
        self.pressure_iterations += grid.pressure_ksp.iterations
        for d in range(3):
            grid.G[d].mult(self._phi, self._tmp[d])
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
        """The point unknowns (m, nL[, 3]) for every right-hand side. With force patches (the default): the
        Galerkin system R* A R f = R* b (each patch's dV_L-weighted mean constraint holds), symmetric
        positive semi-definite and consistent, by conjugate gradients, one pressure solve per iteration.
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
        patches = self.patches
        wp = patches.weights if self.normals is not None else patches.weights[:, None]

        def dot(a, b):
            return float(np.sum(wp * a * b))

        out = np.zeros_like(targets)
        for j, target in enumerate(targets):
            rhs = patches.mean(target)
            norm0 = np.sqrt(dot(rhs, rhs))
            x, r = np.zeros_like(rhs), rhs.copy()
            p, rr = r.copy(), dot(r, r)
            its = 0
            while np.sqrt(rr) > self.rtol * norm0 and its < self.max_iterations:
                q = patches.mean(self.apply(patches.to_points(p)))
                alpha = rr / dot(p, q)
                x += alpha * p
                r -= alpha * q
                rr, previous = dot(r, r), rr
                p = r + (rr / previous) * p
                its += 1
            self.iterations.append(its)
            if np.sqrt(rr) > self.rtol * norm0:
                raise self._not_converged(np.sqrt(rr) / max(norm0, 1e-300), its, "CG")
            out[j] = patches.to_points(x)
        return out

    def _least_squares(self, targets: np.ndarray) -> np.ndarray:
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
            out[j] = (immersed_boundary_loads(self._to_force(unknowns[j]), body.operators.lagrangian_volume,
                                              s.rho, body.positions, body.surface, body.interface, self.kinematics)
                      + internal_fluid_inertia_from_acceleration(body.interface, self.kinematics, a, s.rho,
                                                                 body.constraint))
        log.info("added-mass operator: %d right-hand sides, Krylov iterations %s, %d pressure solves, %.2f s",
                 accelerations.shape[0], self.iterations[-accelerations.shape[0]:], self.solves, self.wall_time_s)
        return out
