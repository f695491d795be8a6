"""The immersed-boundary projection: Lagrangian forces and pressure that hold the body's constraint and
incompressibility together (Taira & Colonius 2007; docs/fsi.md "The IB projection").

After the viscous predictor u*, find point unknowns x [m/s] (the velocity change the force gives the fluid
in one step: the Lagrangian force per unit mass is F_L = a0 x) such that

    u^{n+1} = P (u* + S C^T x),        C J u^{n+1} = C U

with P = I - G (D G)^-1 D the solver's own projection (pressure KSP and boundaries), S and J the spreading
and interpolation, C the constraint (every component: no_slip; the normal one: no_penetration) and U the
points' velocities. Direct forcing sets J u* = U and lets the projection take part of it away again; here
the projection is inside the constraint. The Schur complement A = C J P S C^T is the operator of the
impulsive flow (added_mass.py uses the same class with u* = 0): symmetric positive semi-definite in the
dV_L-weighted inner product, singular on 3D bodies with one unknown per point. One unknown per patch of
points (ForcePatches) makes the Galerkin system R* A R z = R* b well-posed; conjugate gradients solve it
(restarted GMRES on a refined grid, where P is not symmetric), one pressure solve per iteration.
"""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np

#: pressure-solve tolerance inside the constrained solve, relative to its own tolerance
PRESSURE_RTOL_FACTOR = 1.0e-2


@contextmanager
def _relative_tolerance(ksp, rtol: float | None):
    """A PETSc KSP's relative tolerance set to rtol for the block (None: left as it is)."""
    if rtol is None:
        yield
        return
    saved = ksp.getTolerances()
    ksp.setTolerances(rtol=rtol)
    try:
        yield
    finally:
        ksp.setTolerances(*saved)


class ForcePatches:
    """The force unknowns: one per patch of Lagrangian points, constant over the patch (R: patch ->
    points), with the patch-volume-weighted mean as the adjoint (R*: points -> patches).

    Why: the constraints stay at every point, but forces on points closer than the kernels can separate
    are nearly redundant unknowns -- patterns oscillating at the point spacing that move almost no fluid.
    They make the Schur complement nearly singular and its solution ill-posed; unknowns ~1.5 h apart
    remove them (see ImpulsiveAddedMass.solve).

    Patches are the points in the cubes of a lattice of side `spacing` [m]. The lattice does not share the
    body's symmetries: measured, the quasi-2D cylinder's x-y cross-coupling is 7e-5 of its added mass
    (D/h = 16), the two bending directions of a pipe differ by 4 % at D/h = 5 and by 0.2 % at D/h = 10
    (docs/wet_modes.md). (Patches in each beam element's tube coordinates keep a pipe's
    symmetry, but fail on bodies that are not tubes: the sphere's C_a came out 15-23 % low.)
    spacing 0: one unknown per point (R = identity). The membership is fixed when the patches are made
    (a moving body's points keep their patch), the weights follow the points (`reweight`)."""

    def __init__(self, index: np.ndarray, weights: np.ndarray, cubes: np.ndarray | None = None):
        self.index = np.asarray(index, dtype=np.int64)
        self.cubes = None if cubes is None else np.asarray(cubes, dtype=np.int64)   # (count, 3) lattice cubes
        self.count = int(self.index.max()) + 1 if self.index.size else 0
        self.identity = bool(self.count == self.index.size and np.array_equal(self.index, np.arange(self.count)))
        self.reweight(weights)

    def reweight(self, weights: np.ndarray) -> None:
        """Point weights dV_L [m^3] (0: a point that takes no part)."""
        self.point_weights = np.asarray(weights, dtype=float)
        total = np.bincount(self.index, weights=self.point_weights, minlength=self.count)
        self.weights = total                                   # patch volumes [m^3] (0: no active point)
        self._inverse = np.divide(1.0, total, out=np.zeros_like(total), where=total > 0)

    @classmethod
    def in_cubes(cls, positions: np.ndarray, weights: np.ndarray, spacing: float) -> "ForcePatches":
        """The points in each cube of side `spacing` [m] of a lattice aligned with the axes form a patch."""
        if spacing <= 0:
            return cls(np.arange(len(positions)), weights)
        keys = np.floor(np.asarray(positions) / spacing).astype(np.int64)
        cubes, index = np.unique(keys, axis=0, return_inverse=True)
        return cls(index.ravel(), weights, cubes)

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


class ConstrainedProjection:
    """solver: NavierStokesSolver; body: its ImmersedBody (moved to the kinematics of the solve before
    `refresh`); force_spacing: patch side [m] (0: one unknown per point); rtol: the solve's tolerance, which
    sets the inner pressure solves' (PRESSURE_RTOL_FACTOR rtol); reference_positions: (nL, 3) [m] that
    assign the points to patches. The work vectors are the layout of the solver's grid at construction:
    make a new one after a regrid."""

    def __init__(self, solver, body, force_spacing: float, rtol: float, reference_positions=None):
        self.solver, self.body = solver, body
        self.grid = solver.discretisation
        self.rtol = float(rtol)
        # the patches of the points where they are in `reference_positions` (default: where they are now)
        positions = body.positions if reference_positions is None else reference_positions
        self.patches = ForcePatches.in_cubes(positions, self._point_weights(), float(force_spacing))
        self._vec = [v.duplicate() for v in solver.u]
        self._tmp = [v.duplicate() for v in solver.u]
        self._rhs = solver.p.duplicate()
        self._phi = solver.p.duplicate()
        # the pressure of the solve's correction S C^T (x - x0): sum of each Krylov apply's pressure times its
        # coefficient (see pressure_change)
        self.pressure_change = solver.p.duplicate()
        self._frozen = [np.asarray(self.grid.dir_mask[d], dtype=bool).ravel() for d in range(3)]
        self._divergence_per_velocity = None
        self.solves = 0
        self.pressure_iterations = 0
        self.deflation = None                  # GMRES's preconditioner (ib_deflation.BreathingDeflation)
        self.local = None                      # and its fine level (ib_local_operator.LocalPatchOperator)
        self._preconditioner = (None, None, None)
        # CG where the Schur complement is symmetric (uniform grid), GMRES where it is not (composite grid)
        self.solve = self.conjugate_gradients if getattr(self.grid, "symmetric_projection", True) else self.gmres
        self.refresh()

    def _point_weights(self) -> np.ndarray:
        return self.body.operators.lagrangian_volume * self.body.inside       # outside the domain: no force

    def refresh(self) -> None:
        """Take the body's current points: weights, normals (no_penetration) and the unknowns' mask."""
        body = self.body
        self.weights = self._point_weights()
        self.patches.reweight(self.weights)
        self.normals = body.normals if body.constraint == "no_penetration" else None
        active = (self.weights > 0).astype(float)
        self.mask = active if self.normals is not None else active[:, None]     # the unknowns' shape
        self._point_mask = active[:, None]

    # -- C, C^T and the operator ----------------------------------------------------------------------------
    def to_force(self, x: np.ndarray) -> np.ndarray:
        """C^T: unknowns (nL,) normal or (nL, 3) -> point vectors (nL, 3), zero at points that take no part."""
        force = x[:, None] * self.normals if self.normals is not None else x
        return force * self._point_mask

    def constrain(self, velocity: np.ndarray) -> np.ndarray:
        """C: point velocities (nL, 3) -> the constrained components, masked."""
        out = np.sum(velocity * self.normals, axis=1) if self.normals is not None else velocity
        return out * self.mask

    def spread(self, x: np.ndarray) -> list:
        """S C^T x: the three face arrays (flat, owned faces) of point unknowns x; Dirichlet faces 0."""
        spread = self.body.operators.spread(self.to_force(x))
        out = []
        for d in range(3):
            values = np.ravel(spread[d]).copy()
            values[self._frozen[d]] = 0.0                # Dirichlet faces keep their value
            out.append(values)
        return out

    def interpolate(self, vecs) -> np.ndarray:
        """C J of three PETSc Vecs (or flat arrays) of face velocities on the owned faces (all ranks get the
        sum over the fluid ranks)."""
        faces = [v if isinstance(v, np.ndarray) else v.getArray(readonly=True) for v in vecs]
        velocity = self.body.operators.interpolate(faces)
        comm = self.body.comm
        if comm is not None and comm.Get_size() > 1:
            from mpi4py import MPI

            comm.Allreduce(MPI.IN_PLACE, velocity, op=MPI.SUM)
        return self.constrain(velocity)

    def project(self, vecs, inner_rtol: float | None = None, velocity_tolerance: float | None = None) -> None:
        """vecs <- P vecs: one pressure solve at relative tolerance inner_rtol (default PRESSURE_RTOL_FACTOR
        rtol; the time step's 1e-10 is for the divergence over thousands of steps; measured on the
        cylinder's added mass: C_a changes by 1e-8). velocity_tolerance [m/s]: the RMS velocity error the
        solve may leave instead, the residual c velocity_tolerance (c: `divergence_per_velocity`), as a
        relative tolerance between inner_rtol and PRESSURE_RTOL_FACTOR. Why: a field whose divergence
        nearly cancels (the start u* + S C^T x0 of a step, u* holding the last pressure's gradient) has a
        right-hand side far below c times its velocity scale (the seed spool: ~1e-3 of it), and a tolerance
        relative to it asks for far more than the constraint can use."""
        if inner_rtol is None:
            inner_rtol = PRESSURE_RTOL_FACTOR * self.rtol
        grid = self.grid
        self._divergence(vecs, self._rhs)
        self._rhs.scale(-1.0)
        if velocity_tolerance is not None and velocity_tolerance > 0.0:
            allowed = self.divergence_per_velocity() * velocity_tolerance / max(self._rhs.norm(), 1e-300)
            inner_rtol = max(inner_rtol, min(PRESSURE_RTOL_FACTOR, allowed))
        self._phi.set(0.0)
        with _relative_tolerance(grid.pressure_ksp.ksp, inner_rtol):
            grid.pressure_ksp.solve(self._rhs, self._phi)
        self.solves += 1
        self.pressure_iterations += grid.pressure_ksp.iterations
        for d in range(3):
            grid.G[d].mult(self._phi, self._tmp[d])
            vecs[d].axpy(-1.0, self._tmp[d])

    def _divergence(self, vecs, out) -> None:
        """out <- D vecs: the divergence of three face Vecs, the pressure solve's right-hand side up to sign."""
        out.set(0.0)
        for d in range(3):
            self.grid.D_proj[d].multAdd(vecs[d], out, out)

    def divergence_ratio(self, y: np.ndarray) -> float:
        """|D S C^T y|_2 / |y| for patch values y (|y| the weighted RMS [m/s]); own work vectors, since the
        projection's may hold a caller's field."""
        field = [v.duplicate() for v in self._vec]
        rhs = self._rhs.duplicate()
        for d, values in enumerate(self.spread(self.patches.to_points(y))):
            field[d].setArray(values)
        self._divergence(field, rhs)
        ratio = rhs.norm() / max(self.norm(y), 1e-300)
        for v in field + [rhs]:
            v.destroy()
        return ratio

    def divergence_per_velocity(self) -> float:
        """c: `divergence_ratio` of a fixed pseudo-random y on the patches (once per projection). It converts
        a velocity error into the pressure solve's residual: a relative residual e of the solve for
        D S C^T y leaves a velocity error of about e |y|, whatever the pattern: measured, this ratio varied
        by +-3 % over a step's Krylov directions on the seed spool (34 092 points) and by +-10 % over random
        patterns on the 64 patches of the D/h = 16 cylinder."""
        if self._divergence_per_velocity is None:
            shape = (self.patches.count,) if self.normals is not None else (self.patches.count, 3)
            y = np.random.default_rng(0).standard_normal(shape) * (self.patch_weights() > 0)
            self._divergence_per_velocity = self.divergence_ratio(y)
        return self._divergence_per_velocity

    @property
    def last_pressure(self):
        """The pressure [m^2/s] of the last `project` (a PETSc Vec, overwritten by the next)."""
        return self._phi

    def correction(self, x: np.ndarray, diffusion=None, inner_rtol: float | None = None) -> list:
        """The velocity change of point unknowns x on the owned faces (three flat arrays): S C^T x, or
        H^-1 S C^T x with diffusion = the stepper's three Helmholtz KrylovSolvers (the force inside the
        implicit viscous step), solved to their own tolerance, or to relative inner_rtol inside the Krylov
        iteration (see `inner_rtol`: an error in applying A there is an error like the pressure's)."""
        spread = self.spread(x)
        if diffusion is None:
            return spread
        out = []
        for d in range(3):
            self._tmp[d].setArray(spread[d])
            self._vec[d].set(0.0)
            with _relative_tolerance(diffusion[d].ksp, inner_rtol):
                diffusion[d].solve(self._tmp[d], self._vec[d], warm_start=False)
            out.append(self._vec[d].getArray(readonly=True).copy())
        return out

    def apply(self, x: np.ndarray, base=None, diffusion=None, inner_rtol: float | None = None,
              velocity_tolerance: float | None = None) -> np.ndarray:
        """C J P (base + S C^T x) for point unknowns x (base: three Vecs, default 0); with `diffusion`
        (see `correction`) C J P (base + H^-1 S C^T x); inner_rtol: the pressure solve's (see `project`) and
        the Helmholtz solves' (None: theirs); velocity_tolerance: the pressure solve's, see `project`."""
        change = self.correction(x, diffusion, inner_rtol)
        for d in range(3):
            if base is None:
                self._vec[d].setArray(change[d])
            else:
                self._vec[d].setArray(base[d].getArray(readonly=True) + change[d])
        self.project(self._vec, inner_rtol, velocity_tolerance)
        return self.interpolate(self._vec)

    def inner_rtol(self, tolerance: float, residual_norm: float) -> float:
        """The pressure solve's relative tolerance for the Krylov iteration whose residual's weighted RMS is
        `residual_norm` [m/s], for a solve to `tolerance` [m/s]: PRESSURE_RTOL_FACTOR tolerance /
        residual_norm, at most PRESSURE_RTOL_FACTOR. An error e in applying A to a basis vector changes the
        solution by about e times that vector's coefficient, which shrinks with the residual, so the inner
        solves may loosen as the outer one converges (inexact Krylov: Bouras & Fraysse 2005, Simoncini &
        Szyld 2003). From a cold start (residual ~ the velocity scale) this is PRESSURE_RTOL_FACTOR rtol; a
        warm start from a close solution begins looser."""
        return PRESSURE_RTOL_FACTOR * min(1.0, tolerance / max(residual_norm, 1e-300))

    def preconditioner(self):
        """GMRES's right preconditioner, patch values -> patch values: with both a deflation of the
        breathing modes (ib_deflation.py) and a local patch operator set, the two-level preconditioner of
        the two (ib_local_operator.py); with one of them, that one; else the identity. (CG takes none: they
        are not symmetric.)"""
        deflation, local, made = self._preconditioner
        if deflation is self.deflation and local is self.local and made is not None:
            return made
        if self.deflation is not None and self.local is not None:
            from .ib_local_operator import TwoLevelPreconditioner

            made = TwoLevelPreconditioner(self.deflation, self.local)
        elif self.deflation is not None:
            made = self.deflation
        elif self.local is not None:
            made = self.local.solve
        else:
            made = (lambda values: values)
        self._preconditioner = (self.deflation, self.local, made)
        return made

    # -- the Galerkin system on the patches -------------------------------------------------------------
    def patch_weights(self) -> np.ndarray:
        return self.patches.weights if self.normals is not None else self.patches.weights[:, None]

    def norm(self, patch_values: np.ndarray) -> float:
        """The dV_L-weighted RMS of patch values [their unit]."""
        w = self.patch_weights()
        total = float(np.sum(w)) * (1 if self.normals is not None else 3)
        return float(np.sqrt(np.sum(w * patch_values * patch_values) / max(total, 1e-300)))

    def conjugate_gradients(self, z: np.ndarray, residual: np.ndarray, tolerance: float,
                            max_iterations: int, diffusion=None):
        """CG on R* A R z = R* b from the patch unknowns z, given the point residual b - A R z; stops when the
        patch residual's weighted RMS is <= tolerance [m/s]. Returns (z, iterations, point residual), the
        point residual updated alongside (no extra pressure solve). diffusion: see `correction` (then the
        operator is C J P H^-1 S C^T, symmetric where P and H commute, i.e. away from the boundaries).
        `pressure_change` is then the pressure [m^2/s] of the velocity change S C^T R (z - z0) (P v =
        v - G phi), from the applies' own pressure solves: a start for the step's projection."""
        patches, w = self.patches, self.patch_weights()
        z, residual = z.copy(), residual.copy()
        self.pressure_change.set(0.0)
        r = patches.mean(residual)
        p, rr = r.copy(), float(np.sum(w * r * r))
        its = 0
        while (size := self.norm(r)) > tolerance and its < max_iterations:
            q_points = self.apply(patches.to_points(p), diffusion=diffusion,
                                  inner_rtol=self.inner_rtol(tolerance, size))
            q = patches.mean(q_points)
            curvature = float(np.sum(w * p * q))
            if curvature <= 0.0:         # p in the operator's null space (semi-definite): nothing more to gain
                break
            alpha = rr / curvature
            z += alpha * p
            self.pressure_change.axpy(alpha, self._phi)
            r -= alpha * q
            residual -= alpha * q_points
            rr, previous = float(np.sum(w * r * r)), rr
            its += 1
            if rr == 0.0:
                break
            p = r + (rr / previous) * p
        return z, its, residual

    def gmres(self, z: np.ndarray, residual: np.ndarray, tolerance: float, max_iterations: int,
              diffusion=None, restart: int = 40):
        """Restarted GMRES on R* A R z = R* b, same arguments and returns as `conjugate_gradients`. For the
        composite (refined) grid, whose projection is not symmetric (its divergence and gradient are not
        adjoint across the coarse-fine interfaces): CG took 13-185 iterations per step there on the Stokes
        cylinder (docs/fsi.md)."""
        patches, w = self.patches, self.patch_weights()
        precondition = self.preconditioner()               # right-preconditioned: the residual stays A's

        def dot(a, b):
            return float(np.sum(w * a * b))

        z, residual = z.copy(), residual.copy()
        self.pressure_change.set(0.0)
        scale = np.sqrt(max(float(np.sum(w)) * (1 if self.normals is not None else 3), 1e-300))   # RMS <-> L2
        its = 0
        while True:
            r = patches.mean(residual)
            beta = np.sqrt(dot(r, r))
            if self.norm(r) <= tolerance or its >= max_iterations or beta == 0.0:
                return z, its, residual
            basis, images = [r / beta], []                 # Arnoldi vectors (patches), A R M^-1 v (points)
            directions = []                                # M^-1 v (patches), kept for the update
            pressures = []                                 # each apply's pressure (PETSc Vecs)
            hessenberg = np.zeros((restart + 1, restart))
            givens = []
            g = np.zeros(restart + 1)
            g[0] = beta
            k = 0
            while k < restart and its < max_iterations:
                directions.append(precondition(basis[k]))
                q_points = self.apply(patches.to_points(directions[k]), diffusion=diffusion,
                                      inner_rtol=self.inner_rtol(tolerance, abs(g[k]) / scale))
                images.append(q_points)
                pressures.append(self._phi.copy())
                q = patches.mean(q_points)
                for i in range(k + 1):                     # modified Gram-Schmidt
                    hessenberg[i, k] = dot(q, basis[i])
                    q = q - hessenberg[i, k] * basis[i]
                hessenberg[k + 1, k] = np.sqrt(dot(q, q))
                for i, (c, s_) in enumerate(givens):       # apply the earlier rotations to the new column
                    hessenberg[i, k], hessenberg[i + 1, k] = (c * hessenberg[i, k] + s_ * hessenberg[i + 1, k],
                                                              -s_ * hessenberg[i, k] + c * hessenberg[i + 1, k])
                a, b = hessenberg[k, k], hessenberg[k + 1, k]
                rho = np.hypot(a, b)
                c, s_ = (a / rho, b / rho) if rho > 0 else (1.0, 0.0)
                givens.append((c, s_))
                hessenberg[k, k], hessenberg[k + 1, k] = rho, 0.0
                g[k], g[k + 1] = c * g[k], -s_ * g[k]
                its += 1
                k += 1
                if abs(g[k]) / scale <= tolerance or b == 0.0:
                    break
                basis.append(q / b)
            y = np.linalg.solve(np.triu(hessenberg[:k, :k]), g[:k]) if k else np.zeros(0)
            for j in range(k):
                z += y[j] * directions[j]
                residual -= y[j] * images[j]
                self.pressure_change.axpy(y[j], pressures[j])
            for v in pressures:
                v.destroy()

    def destroy(self) -> None:
        for v in self._vec + self._tmp + [self._rhs, self._phi, self.pressure_change]:
            v.destroy()
