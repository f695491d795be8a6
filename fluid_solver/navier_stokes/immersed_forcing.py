"""The immersed boundary's body-forcing hook of the projection stepper.

    solver.body_forcing = ImmersedForcing(body, method="projection", force_spacing=1.5 * h)

The stepper calls it after the viscous predictor with the three Vecs of u* (owned faces) and the BDF
coefficient a0 of the step; the force it adds is the f of the discrete momentum equation
a0 u^{n+1} + ... = f. The body (ImmersedBody, layout "owned") must sit on the discretisation's
`immersed_box()` / `immersed_face_map()`; the caller moves it (`body.move`) before the step and asks for its
loads after. The prescribed faces (the discretisation's `dir_mask`: walls, inflow) are left alone.

Two methods (docs/fsi.md):
- "projection" (the default): the IB projection (ib_projection.py). The force is solved together with the
  stepper's projection that follows, so u^{n+1} meets the constraint at the points (to `rtol` of the
  points' velocity scale, patch by patch) and is divergence free. Costs one pressure solve per CG iteration
  plus one; warm-started from the previous step's force.
- "direct": multi-direct forcing of u* (N_f iterations, forcing time step 1/a0) before the projection,
  which then takes part of the forcing away again: the slip after the step grows with nu dt / h^2.
"""
from __future__ import annotations

import logging

import numpy as np

from ..immersed_boundary.forcing import ForcingResult
from .ib_projection import PRESSURE_RTOL_FACTOR, ConstrainedProjection

log = logging.getLogger(__name__)

VISCOUS_FORCING = ("explicit", "implicit")
FORCING_METHODS = ("projection", "direct")
#: the IB projection's tolerance outside an implicit coupling. In one, the participant takes 1e-2 x the
#: coupling's load limit: the fluid's response jumps by ~the tolerance where the Krylov count changes, and
#: with 1e-3 against a force limit of 1e-4 Aitken stalled on the still-water cantilever (docs/fsi.md)
PROJECTION_RTOL = 1.0e-3
#: nu / (a0 h^2) below which the IB projection leaves the viscous operator out of the force's field
DIFFUSION_NUMBER_NEGLIGIBLE = 1.0e-4


class ImmersedForcing:
    """method: "projection" | "direct"; viscous_forcing: "explicit" (the force's velocity change is added to
    u* after the viscous solve) or "implicit" (it goes through the predictor's own Helmholtz operator: H^-1
    in the projection's field, each forcing iteration's increment with "direct"); the case default is
    "implicit", this constructor's "explicit"; force_spacing [m], rtol, max_iterations ("projection" only):
    the force patches' side, the constraint's tolerance relative to the points' velocity scale and the
    Krylov iterations per step (force_spacing None: 1.5 h of the body's box); deflation: GMRES (a refined
    grid) deflates the body's breathing modes (ib_deflation.py); local_radius: GMRES's preconditioner also
    takes the local patch operator of that many lattice cubes (0: none; with the deflation, the two-level
    preconditioner of ib_local_operator.py); announce_setup(what): called before a projection and its
    preconditioner are made inside a solve (minutes on the seed spool: the coupler's watchdog must know)."""

    def __init__(self, body, viscous_forcing: str = "explicit", method: str = "projection",
                 force_spacing: float | None = None, rtol: float = PROJECTION_RTOL, max_iterations: int = 200,
                 deflation: bool = True, local_radius: int = 0, announce_setup=None):
        if viscous_forcing not in VISCOUS_FORCING:
            raise ValueError(f"viscous_forcing must be one of {VISCOUS_FORCING}, not {viscous_forcing!r}")
        if method not in FORCING_METHODS:
            raise ValueError(f"forcing method must be one of {FORCING_METHODS}, not {method!r}")
        self.body = body
        self.viscous_forcing = viscous_forcing
        self.method = method
        if force_spacing is None:                  # 1.5 h of the body's grid, the case default
            force_spacing = 1.5 * float(np.min(body.box.dx))
        if method == "projection" and force_spacing <= 0:
            raise ValueError("the IB projection needs force patches (force_spacing > 0): with one unknown per "
                             "point its Schur complement is singular (ib_projection.py)")
        self.force_spacing, self.rtol, self.max_iterations = float(force_spacing), float(rtol), int(max_iterations)
        self.deflation = bool(deflation)
        self.local_radius = int(local_radius)
        self.announce_setup = announce_setup or (lambda what: None)
        self._restored_preconditioner = None     # (arrays, regrids) of a checkpoint, for the next projection made
        self._offered_preconditioner = None      # (grid, patch index, deflation, local) of `offer_preconditioner`
        self._projection = None
        self._projection_grid = None
        # F_L of the last call per step index (solver.steps at the call): the step's last coupling iteration
        # (see warm_start), and the step before it
        self.solutions: dict[int, np.ndarray] = {}
        # the last try of a step: its key, u* and (after `step_taken`) the velocity it ended with
        self._last_try: dict | None = None
        self.last_iterations = 0
        self.last_residual = 0.0
        self._warned = False

    def __call__(self, solver, u_star, dt, a0) -> None:
        if self.method == "direct":
            self._direct(solver, u_star, a0)
        else:
            self._project(solver, u_star, a0)

    # -- the IB projection ------------------------------------------------------------------------------
    @staticmethod
    def _grid_key(solver) -> tuple:
        """What identifies the solver's current grid: a composite grid regrids in place."""
        return id(solver.discretisation), solver.regrids

    def projection_for(self, solver) -> ConstrainedProjection:
        """The constrained projection on the solver's current grid (made again after a regrid)."""
        grid = self._grid_key(solver)
        if self._projection is None or self._projection_grid != grid:
            if self._projection is not None:
                self._projection.destroy()
            # patches of the points at rest, whatever the body's position when (re)built: a restarted run and
            # a regrid keep the uninterrupted run's patches
            self._projection = ConstrainedProjection(solver, self.body, self.force_spacing, self.rtol,
                                                     reference_positions=self.body.rest_positions())
            self._projection_grid = grid
            if (self.deflation or self.local_radius > 0) and self._projection.solve == self._projection.gmres:
                self.announce_setup(f"the IB projection's preconditioner before step {solver.steps + 1}")
                self._precondition(self._projection)
        self._projection.refresh()
        return self._projection

    def offer_preconditioner(self, solver, projection) -> None:
        """Let the next projection made on the solver's current grid take the deflation and local operator
        of `projection` (the added-mass operator's, made just before the first step) instead of making its
        own: the same Schur complement C J P S C^T (neither has the viscous H^-1 in it) on the same patches,
        made at the body's points at the start rather than at the first coupling iteration's. Saves the
        (2 local_radius + 1)^3 probes and the beam nodes' pressure solves once more (~70-100 s of the
        seed spool's start). Not taken when the patches differ or the grid changed in between."""
        self._offered_preconditioner = (self._grid_key(solver), projection.patches.index.copy(),
                                        projection.deflation, projection.local)

    def _adopt_offered(self, projection) -> bool:
        """Take the offered preconditioner if it was made on this projection's grid and patches and has the
        parts this forcing would make (see offer_preconditioner)."""
        offered, self._offered_preconditioner = self._offered_preconditioner, None
        if offered is None:
            return False
        grid, index, deflation, local = offered
        if (grid != self._projection_grid or not np.array_equal(index, projection.patches.index)
                or (deflation is not None) != self.deflation or (local is not None) != (self.local_radius > 0)):
            return False
        projection.deflation, projection.local = deflation, local
        return True

    def _precondition(self, projection) -> None:
        """Set the projection's GMRES preconditioner: the breathing-mode deflation (one pressure solve per
        beam node) and the local patch operator ((2 local_radius + 1)^3 probes), made with its operator at
        the body's points now, or a checkpoint's after a restart (made on this very grid), so a restarted
        run continues bit for bit (a checkpoint of an older fsi without some part: that part is made), or
        the one offered by the added-mass operator (offer_preconditioner)."""
        from .ib_deflation import BreathingDeflation
        from .ib_local_operator import LocalPatchOperator, build_local_operator

        restored, self._restored_preconditioner = self._restored_preconditioner, None
        arrays = restored[0] if restored is not None and restored[1] == self._projection_grid[1] else {}
        if not arrays and self._adopt_offered(projection):
            return
        interface_map = self.body.interface_map
        if self.deflation:
            if "ib_deflation_coarse" in arrays and ("ib_deflation_image" in arrays or self.local_radius == 0):
                projection.deflation = BreathingDeflation.restored(
                    projection, interface_map, arrays["ib_deflation_coarse"],
                    float(arrays["ib_deflation_reference"]), arrays.get("ib_deflation_image"),
                    translations=self.local_radius > 0)
            else:
                projection.deflation = BreathingDeflation.build(projection, interface_map,
                                                                translations=self.local_radius > 0)
        if self.local_radius > 0:
            saved = {k[len("ib_local_"):]: v for k, v in arrays.items() if k.startswith("ib_local_")}
            if saved:
                projection.local = LocalPatchOperator.from_state(saved)
            else:
                projection.local = build_local_operator(projection, self.local_radius, self.body.comm)

    def preconditioner_state(self) -> dict[str, np.ndarray]:
        """The current projection's preconditioner for a checkpoint: the deflation's T, lam and A U
        (ib_deflation_*) and the local operator's matrix (ib_local_*); {} when there is none."""
        projection = self._projection
        out = {}
        if projection is None:
            return out
        if projection.deflation is not None:
            d = projection.deflation
            out.update(ib_deflation_coarse=d.coarse, ib_deflation_reference=np.array(d.reference))
            if d.image is not None:                  # single precision holds it exactly (BreathingDeflation.build)
                out["ib_deflation_image"] = d.image.astype(np.float32)
        if projection.local is not None:
            out.update({f"ib_local_{k}": v for k, v in projection.local.state().items()})
        return out

    def restore_preconditioner(self, arrays: dict, regrids: int) -> None:
        """A checkpoint's preconditioner (the arrays of `preconditioner_state`), restored after the solver's
        restart (its grid rebuilt, `regrids` its regrid count then): the next projection made uses them if
        no regrid came in between."""
        kept = {k: np.array(v) for k, v in arrays.items() if k.startswith(("ib_deflation_", "ib_local_"))}
        self._restored_preconditioner = (kept, int(regrids))

    def warm_start(self, steps: int) -> np.ndarray | None:
        """F_L [m/s^2] at the points (the constrained components) that a step taken from `steps` steps
        done starts from: the previous coupling iteration's of this step, else the step before it, if known.
        A coupling iteration then depends on the one before it, by less than the projection's tolerance
        (1e-2 of the coupling's load limit, participant.py): the points move little between iterations, so
        the first residual is about C (U_k - U_k-1) and a few Krylov iterations remain (the seed spool:
        docs/fsi.md). The first iteration of a step starts from the step before, so a restart from a
        checkpoint continues bit for bit. (Extrapolating the two steps before it doubled the CG iterations
        on the Stokes cylinder, 7.1 -> 15.5 per step at 25 steps per period: the weakly determined patch
        components differ from step to step and do not extrapolate.)"""
        same_step = self.solutions.get(steps)
        return same_step if same_step is not None else self.solutions.get(steps - 1)

    def _project(self, solver, u_star, a0) -> None:
        projection = self.projection_for(solver)
        patches = projection.patches
        shape = (patches.index.size,) if projection.normals is not None else (patches.index.size, 3)
        previous = self.warm_start(solver.steps)
        if previous is not None and previous.shape == shape:
            start = patches.mean(previous / a0)              # stored as F_L [m/s^2]: the step's a0 may differ
        else:
            start = np.zeros((patches.count,) + shape[1:])
        h = float(np.min(self.body.box.dx))
        # below nu dt/h^2 ~ 1e-4 one step's diffusion changes the force's field by less than the projection's
        # tolerance: H^-1 = I to that accuracy, and its three solves per iteration are skipped (the seed
        # spool in water: 1.4e-5)
        diffusion = (solver.helmholtz_solvers(a0) if self.viscous_forcing == "implicit"
                     and solver.nu / (a0 * h * h) > DIFFUSION_NUMBER_NEGLIGIBLE else None)
        target = projection.constrain(self.body.velocities)
        attempt = (solver.steps, solver.t, a0, self._projection_grid, diffusion is None)
        u_star_now = [u_star[d].getArray(readonly=True).copy() for d in range(3)]
        interpolated = self._start_from_last_try(solver, projection, attempt, u_star_now)
        start_pressure = None
        # the start's and the result's viscous solves to the inner pressure solves' tolerance, not the
        # Helmholtz KSP's own 1e-10: an error there is an error of the constraint residual (the start) or
        # of the velocity change (the result), both held to rtol only (the 2-level Stokes cylinder: 18 ->
        # 8 iterations for each of these solves)
        inner = PRESSURE_RTOL_FACTOR * self.rtol
        target_scale = projection.norm(patches.mean(target))        # the points' velocity scale [m/s]
        if interpolated is None:
            # the start's pressure solve to the velocity error an apply of coefficient 1 may leave
            # (ConstrainedProjection.inner_rtol), PRESSURE_RTOL_FACTOR tol, with the points' velocities as
            # the scale (the solve's scale is at least theirs): its right-hand side nearly cancels (see
            # ConstrainedProjection.project; the seed spool: 8 -> 5 multigrid iterations)
            start_tolerance = PRESSURE_RTOL_FACTOR * self.rtol * target_scale
            interpolated = projection.apply(patches.to_points(start), base=u_star, diffusion=diffusion,
                                            inner_rtol=inner, velocity_tolerance=start_tolerance)
            start_pressure = projection.last_pressure.getArray(readonly=True).copy()
        residual = target - interpolated                   # C U - C J P (u* + S C^T x0)
        scale = max(target_scale, projection.norm(patches.mean(interpolated)))
        z, its, residual = projection.solve(start, residual, self.rtol * scale, self.max_iterations,
                                            diffusion=diffusion)
        self.last_iterations = its
        left = projection.norm(patches.mean(residual))
        self.last_residual = left / max(scale, 1e-300)      # relative; the committed one goes to history.h5
        if left > self.rtol * scale and not self._warned:
            log.warning("immersed boundary: the IB projection's constraint residual is %.2e of the points' "
                        "velocity scale after %d Krylov iterations (fluid.immersed_boundary.projection_rtol %g); "
                        "raise projection_max_iterations", left / max(scale, 1e-300), its, self.rtol)
            self._warned = True
        # the step's projection starts from the pressure the applies found (the stepper's pressure is a0
        # times theirs): the start's plus the correction's, or the last try's plus the correction's
        change = a0 * projection.pressure_change.getArray(readonly=True)
        solver.forcing_pressure = (("absolute", a0 * start_pressure + change) if start_pressure is not None
                                   else ("increment", change))
        x = patches.to_points(z)
        field = projection.correction(x, diffusion, inner_rtol=inner)
        for d in range(3):
            u_star[d].setArray(u_star[d].getArray(readonly=True) + field[d])
        force = a0 * projection.to_force(x)                   # F_L [m/s^2]
        self.solutions = {k: v for k, v in self.solutions.items() if k == solver.steps - 1}
        self.solutions[solver.steps] = a0 * x
        self._last_try = {"attempt": attempt, "u_star": u_star_now, "velocity": None}
        slip = [float(np.max(np.abs(target - interpolated), initial=0.0)),
                float(np.max(np.abs(residual), initial=0.0))]
        self.body.last_result = ForcingResult(None, [a0 * f.reshape(solver.discretisation.face_shape(d))
                                                     for d, f in enumerate(field)], force, slip)

    def step_taken(self, solver) -> None:
        """Tell the hook the step it forced is done (the caller, after solver.step): it keeps u^{n+1} for a
        coupling iteration that takes the same step again (see _start_from_last_try)."""
        last = self._last_try
        if last is not None and last["attempt"][0] == solver.steps - 1:
            last["velocity"] = [solver.u[d].getArray(readonly=True).copy() for d in range(3)]

    def _start_from_last_try(self, solver, projection, attempt, u_star_now) -> np.ndarray | None:
        """C J P (u* + S C^T x0) without a pressure solve, when this is the same step taken again (same
        state, u* equal bit for bit) and x0 is the last try's solution (warm_start): the last try ended
        with u^{n+1} = P (u* + S C^T x0) (the stepper's own projection), so C J u^{n+1} is it, with the
        points' current C and J. It differs from the exact start by what the points' move since that try
        changes S C^T x0: a start off by that, which vanishes as the coupling converges (then the points
        stop moving). None: no such try (the first of a step, an inflow's entrance zone after the hook)."""
        last = self._last_try
        if (last is None or last["velocity"] is None or last["attempt"] != attempt or solver.inlet is not None
                or not all(np.array_equal(a, b) for a, b in zip(last["u_star"], u_star_now))):
            return None
        return projection.interpolate(last["velocity"])

    # -- multi-direct forcing ---------------------------------------------------------------------------
    def _direct(self, solver, u_star, a0) -> None:
        """Multi-direct forcing of u* with the forcing time step 1/a0. Implicit: each iteration's velocity
        increment is diffused by H = I - (nu/a0) L, so u* solves H u* = rhs + f/a0 with the IB force f
        inside the implicit viscous step. Adding f/a0 after the viscous solve instead (plain direct
        forcing) lets the step's diffusion cross the body unconstrained: an O(nu dt / h^2) splitting
        error, measured as C_a +46 % at D/h = 32, 50 steps per period (docs/fsi.md)."""
        grid = solver.discretisation
        shapes = [grid.face_shape(d) for d in range(3)]
        arrays = [np.asarray(u_star[d].getArray(readonly=True)).reshape(shapes[d]).copy() for d in range(3)]
        frozen = [np.asarray(grid.dir_mask[d], dtype=bool).reshape(shapes[d]) for d in range(3)]
        update = None
        if self.viscous_forcing == "implicit" and solver.nu > 0.0:
            helmholtz = solver.helmholtz_solvers(a0)
            rhs = [v.duplicate() for v in u_star]
            out = [v.duplicate() for v in u_star]

            def update(increments):
                result = []
                for d in range(3):
                    rhs[d].setArray(increments[d].ravel())
                    out[d].set(0.0)
                    helmholtz[d].solve(rhs[d], out[d], warm_start=False)
                    result.append(out[d].getArray(readonly=True).reshape(shapes[d]).copy())
                return result
        result = self.body.force(arrays, 1.0 / a0, frozen=frozen, velocity_update=update)
        for d in range(3):
            u_star[d].setArray(result.velocities[d].ravel())
        if update is not None:
            for v in rhs + out:
                v.destroy()
