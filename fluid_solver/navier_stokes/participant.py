"""The Navier-Stokes fluid as a coupled participant (`fluid.solver: navier_stokes`), with an optional
immersed body.

Wraps the projection stepper (solver.py, on either discretisation): `begin_step` saves its state
(velocity, pressure, the SBDF2 history), every `solve` restores it and takes the step, `commit` keeps it
and returns the probe rows. With `fluid.immersed_boundary` and a structure with interface nodes the beam's
pipe surface is an immersed body; per coupling iteration (a pure function of the saved state and the
kinematics):

    restore the fluid state (velocity, pressure, SBDF2 history)
    body.move(kinematics)          # Lagrangian points; J, S rebuilt only when a point moved
    solver.step(dt)                # the body_forcing hook runs multi-direct forcing on u* (dt_f = 1/a0)
    loads = -rho sum F_L dV_L  (mapped to the beam nodes)  +  rho d/dt (fluid inside the body)

The internal-fluid inertia is differentiated with the coefficients the step used (the stepper's
`last_coefficients`: SBDF1 on the first step, variable-step SBDF2 after): the forcing F_L is the
a0-weighted deficit of that formula, so using another difference (e.g. backward Euler) would leave an
O(dt) mismatch between the two terms that shows up as spurious damping. Loads are identical on every fluid
rank (F_L is all-reduced inside the forcing), rank 0's are the ones the coupler receives. On a refined
grid the refinement follows the body: a regrid between steps (never inside a coupling iteration) every
`refinement.regrid_interval` steps or when a point has moved past the buffer. A regrid rebuilds the grid,
its operators and solvers (set-up work like the first step's): it is announced first (`announce_setup`), so
that the coupler's watchdog allows the step's first solve the first-reply time.

Without an immersed body a structure with interface nodes gets zero loads (logged at start-up). The
schema and the semantic checks of the section are in schema.py.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from coupler.solver_api import (KINEMATICS_FIELDS, LOADS_WIDTH, AddedMassUnsupported, FluidSolver,
                                InterfaceDescription, SolverContext)

log = logging.getLogger(__name__)


class NavierStokesParticipant(FluidSolver):
    def __init__(self, config: dict, comm=None, results_dir=None, fields_interval: int = 0, case_dir=".",
                 coupling_rtol: float | None = None, announce_setup=None):
        """coupling_rtol: the tightest relative load limit of an implicit coupling (None: not coupled
        implicitly), which sets the IB projection's default tolerance (projection_rtol); announce_setup(what):
        called before set-up work (`SolverContext.announce_setup`; None: nobody)."""
        from .solver import NavierStokesSolver

        self.config = config
        self.announce_setup = announce_setup or (lambda what: None)
        self.case_dir = case_dir
        self.coupling_rtol = coupling_rtol
        self.results_dir = results_dir
        self.solver = NavierStokesSolver(config, comm=comm)
        self.fields_interval = int(fields_interval)
        self.writer = None
        if results_dir is not None and self.fields_interval > 0:
            self.writer = self.solver.discretisation.field_writer(Path(results_dir) / "fluid")
        self.n_nodes = 0
        self.dt = None
        self._saved = None
        self._stepped = False
        self._pressure_iterations = []
        # the immersed body (initialize), its committed kinematics at t_n and t_{n-1}, the last solve's
        self.body = None
        self.interface = None
        self._kin_now = None
        self._kin_prev = None
        self._kin_trial = None
        self.slip = []              # per committed step: max slip after the forcing [m/s]
        self._added_mass = None     # the impulsive-projection operator, built on first use
        self.layer = None           # the thin viscous layer's wall-shear correction (no_slip projection)
        self.lagrangian_force = None  # the point forces the last solve's loads map
        self.forcing = None         # the stepper's immersed-boundary hook (immersed_forcing.py)
        self._projection_iterations = []

    # -- FluidSolver -------------------------------------------------------------------------------------
    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        self.n_nodes = interface.n_nodes
        self.interface = interface
        s = self.solver
        if self.n_nodes > 0 and self.config.get("immersed_boundary") is None:
            if s.rank == 0:
                log.warning("navier_stokes: no fluid.immersed_boundary in the case; the %d interface nodes "
                            "receive zero fluid loads", self.n_nodes)
        elif self.n_nodes > 0:
            self._add_body(interface, kinematics)
        self._write_fields()      # the initial state

    def _add_body(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        from ..immersed_boundary.case_setup import body_for_case, finest_spacing, immersed_boundary_config
        from .immersed_forcing import PROJECTION_RTOL, ImmersedForcing

        s = self.solver
        grid = s.discretisation
        ib = immersed_boundary_config(self.config)
        rtol = ib["projection_rtol"]
        if rtol is None:
            rtol = PROJECTION_RTOL if self.coupling_rtol is None else min(PROJECTION_RTOL, 1e-2 * self.coupling_rtol)
        self.body = body_for_case(self.config, interface, grid.immersed_box(), self.case_dir, comm=s.mpi,
                                  layout="owned")
        self.forcing = ImmersedForcing(self.body, ib["viscous_forcing"], method=ib["forcing"],
                                       force_spacing=ib["operator_force_spacing"] * finest_spacing(self.config),
                                       rtol=rtol, max_iterations=ib["projection_max_iterations"],
                                       deflation=ib["projection_deflation"],
                                       local_radius=ib["projection_local_radius"],
                                       announce_setup=self.announce_setup)
        s.body_forcing = self.forcing
        self.layer = self._layer_correction(ib, finest_spacing(self.config))
        self._kin_now = np.array(kinematics, dtype=np.float64).reshape(-1, 12)
        self._follow_body(self._kin_now)            # a refined grid refines around it before the first step
        self.body.place_on(grid.immersed_box(), grid.immersed_face_map())
        self.body.move(self._kin_now)
        if s.rank == 0:
            method = ("IB projection" if self.forcing.method == "projection"
                      else f"direct forcing, N_f = {self.body.forcing_iterations}")
            log.info("navier_stokes: immersed body of %d Lagrangian points on %d beam nodes (%s, %s, %s)",
                     self.body.surface.area.size, self.n_nodes, self.body.kernel.name, method, self.body.constraint)

    def _layer_correction(self, ib: dict, spacing: float):
        """The wall-shear correction of a thin viscous layer (immersed_boundary/layer_correction.py) for a
        no-slip body under the IB projection (the model's constraint), or None."""
        from ..immersed_boundary.kernels import get_kernel
        from ..immersed_boundary.layer_correction import LayerCorrection, layer_coefficient

        choice = ib["layer_correction"]
        if choice == "none" or ib["constraint"] != "no_slip" or ib["forcing"] != "projection":
            return None
        coefficient = (layer_coefficient(get_kernel(ib["kernel"]).function, ib["retraction"])
                       if choice == "auto" else float(choice))
        if self.solver.rank == 0:
            log.info("navier_stokes: thin-layer wall-shear correction a = %.4f (%s), tau = a h^2/nu = %.3g s",
                     coefficient, ib["kernel"] if choice == "auto" else "set", coefficient * spacing**2 / self.solver.nu)
        return LayerCorrection(coefficient, spacing, self.solver.nu)

    def _follow_body(self, kinematics) -> bool:
        """Regrid around the body at `kinematics` (n, 12); on a new grid, put the body on its finest faces
        (operators rebuilt on its next move). False on a grid that did not change (always on a uniform one)."""
        from ..immersed_boundary.kinematics import surface_motion
        positions, _ = surface_motion(self.body.surface, self.interface, kinematics)
        changed = self.solver.regrid(positions, half_support=self.body.kernel.half_support)
        if changed:
            grid = self.solver.discretisation
            self.body.place_on(grid.immersed_box(), grid.immersed_face_map())
            self._added_mass = None            # its operators belong to the old grid
        return changed

    def begin_step(self, t: float, dt: float) -> None:
        # regrid only here, between steps: a coupling iteration stays a pure function of the saved state
        s = self.solver
        positions = None if self.body is None else self.body.positions
        if s.discretisation.regrid_due(s.steps, positions):
            self.announce_setup(f"regrid before step {s.steps + 1}")
            if self.body is None:
                s.regrid()                     # the vorticity criterion moves the refinement (regions stay)
            elif self._follow_body(self._kin_now):
                self.body.move(self._kin_now)
        if self.dt is None and self.body is not None:
            self._report_stokes_layer(float(dt))
        self.dt = float(dt)
        self._saved = s.get_state()
        self._stepped = False
        self._kin_trial = None

    def _report_stokes_layer(self, dt: float) -> None:
        """Say at start up to which frequency a no-slip body's Stokes layer delta = sqrt(nu / (pi f)) is
        resolved, and warn when the time step resolves frequencies above it (20 steps per period), naming the
        settings that help: more levels, or no_penetration. With the layer correction (the default) the
        limit is one finest cell, delta >= h, i.e. f <= nu / (pi h^2): above it the correction's expansion
        in (h/delta)^2 fails. Without it, two cells, f <= nu / (4 pi h^2). The figures are the Stokes
        cylinder's in an unbounded fluid (docs/fsi.md "The damping of a thin Stokes layer")."""
        from ..immersed_boundary.case_setup import finest_spacing

        s = self.solver
        if s.rank != 0 or self.body.constraint != "no_slip" or s.nu <= 0.0:
            return
        h = finest_spacing(self.config)
        cells = 1.0 if self.layer is not None else 2.0
        f_res = s.nu / (np.pi * (cells * h) ** 2)
        f_dt = 1.0 / (20.0 * dt)
        formula = "nu/(pi h^2)" if cells == 1.0 else "nu/(4 pi h^2)"
        message = (f"navier_stokes: the no-slip body's Stokes layer sqrt(nu/(pi f)) is resolved (at least "
                   f"{cells:g} finest cell(s), h = {h:.4g} m) up to f = {formula} = {f_res:.4g} Hz")
        if f_dt <= f_res:
            log.info("%s; the time step resolves up to %.4g Hz (20 steps per period)", message, f_dt)
            return
        if self.layer is not None:
            error = ("with the layer correction the Stokes cylinder's damping is within 5 % down to 0.9 h at "
                     "D/h 8-20; thinner layers are beyond the correction's expansion in (h/delta)^2 and untested")
        else:
            error = ("without the layer correction the damping comes out low: -7 % at 1.6 h, -11 % at 1.3 h, "
                     "-19 % at 0.9 h, as a second-order grid's layer")
        h_dt = np.sqrt(s.nu / (np.pi * f_dt)) / cells
        more = int(np.ceil(np.log2(h / h_dt)))
        log.warning("%s, but the time step resolves motions up to %.4g Hz (20 steps per period): above %.4g Hz "
                    "the viscous layer is thinner than %g h (%s; docs/fsi.md). For a frequency f, refine near "
                    "the body to h <= sqrt(nu/(pi f))%s (fluid.refinement.levels; at %.4g Hz h <= %.3g m, %d "
                    "more level(s)), or use fluid.immersed_boundary.constraint: no_penetration (the "
                    "high-Stokes-number limit: potential-flow added mass, no viscous damping)", message, f_dt,
                    f_res, cells, error, "" if cells == 1.0 else "/2", f_dt, h_dt, more)

    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        s = self.solver
        if self._stepped:                     # a coupling iteration: start again from the saved state
            s.set_state(self._saved)
        if self.body is None:
            s.step(self.dt)
            self._stepped = True
            return np.zeros((self.n_nodes, LOADS_WIDTH))
        kin = np.array(kinematics, dtype=np.float64).reshape(-1, 12)
        started, timers = time.perf_counter(), dict(s.timers)
        self.body.move(kin)
        s.step(self.dt)
        self.forcing.step_taken(s)
        if self.forcing.method == "projection":       # the iteration log: where a coupling iteration's time goes
            log.info("fluid step %d: IB projection %d Krylov iterations, wall %.2f s (forcing %.2f s, pressure "
                     "solve %.2f s, advection %.2f s)", s.steps, self.forcing.last_iterations,
                     time.perf_counter() - started, s.timers["forcing"] - timers["forcing"],
                     s.timers["pressure_solve"] - timers["pressure_solve"],
                     s.timers["advection"] - timers["advection"])
        self._stepped = True
        self._kin_trial = kin
        rates = s.last_coefficients.derivative(kin, self._kin_now, self._kin_prev)
        acceleration = np.concatenate([rates[:, KINEMATICS_FIELDS["velocity"]],
                                       rates[:, KINEMATICS_FIELDS["angular_velocity"]]], axis=1)
        forces = self.body.last_result.lagrangian_force
        if self.layer is not None:
            forces = self.layer.correct(forces, self.body.interface_map.point_normals(kin), s.last_coefficients)
        self.lagrangian_force = forces         # (m, 3) [m/s^2]: what the loads map, corrected or not
        return self.body.loads(s.rho, self._kin_now, kin, self.dt, acceleration=acceleration,
                               lagrangian_force=forces)

    def commit(self) -> dict[str, np.ndarray]:
        s = self.solver
        info = s.last_info
        self._pressure_iterations.append(info.get("pressure_iterations", 0))
        rows = {"fluid/cfl": np.asarray(info.get("cfl", 0.0)),
                "fluid/pressure_iterations": np.asarray(float(info.get("pressure_iterations", 0)))}
        for name, (vel, p) in s.probes.sample().items():
            rows[f"fluid/probes/{name}/velocity"] = np.asarray(vel, dtype=float)
            rows[f"fluid/probes/{name}/pressure"] = np.asarray(p, dtype=float)
        if self.body is not None:
            self._kin_prev, self._kin_now = self._kin_now, self._kin_trial
            if self.layer is not None:
                self.layer.commit()
            result = self.body.last_result
            slip = result.slip[-1] if result is not None else 0.0
            self.slip.append(slip)
            rows["fluid/immersed_boundary/slip"] = np.asarray(float(slip))
            rows["fluid/immersed_boundary/operator_builds"] = np.asarray(float(self.body.operator_builds))
            if self.forcing.method == "projection":
                self._projection_iterations.append(self.forcing.last_iterations)
                rows["fluid/immersed_boundary/projection_iterations"] = np.asarray(float(self.forcing.last_iterations))
                rows["fluid/immersed_boundary/constraint_residual"] = np.asarray(float(self.forcing.last_residual))
        if self.fields_interval > 0 and s.steps % self.fields_interval == 0:
            self._write_fields()
        return rows

    def finalize(self, status: str) -> dict:
        s = self.solver
        # the final fields are a collective gather: only after a clean run (after a failure the other
        # fluid ranks may not be here, and waiting for them would hang the shutdown)
        if status == "completed" and self.fields_interval > 0 and s.steps % self.fields_interval != 0:
            self._write_fields()
        its = np.asarray(self._pressure_iterations, dtype=float)
        grid = {**s.discretisation.cell_counts(), "regrids": s.regrids}
        summary = {"fluid_solver": {
            "steps": s.steps, "cells": grid["cells"], "ranks": s.size,
            "pressure_iterations_mean": float(its.mean()) if its.size else 0.0,
            "time_s": {k: round(v, 3) for k, v in s.timers.items()},
        }, **grid}              # summary.json: fluid {levels, cells, cells_uniform_equivalent, ...}
        if self.body is not None:
            slip = np.asarray(self.slip, dtype=float)
            summary["fluid_solver"]["immersed_boundary"] = {
                "points": int(self.body.surface.area.size), "operator_builds": int(self.body.operator_builds),
                "slip_max_m_s": float(slip.max()) if slip.size else 0.0, "forcing": self.forcing.method}
            if self._projection_iterations:
                summary["fluid_solver"]["immersed_boundary"]["projection_iterations_mean"] = float(
                    np.mean(self._projection_iterations))
        return summary

    # -- the added-mass operator (added_mass.py) -----------------------------------------------------------
    def added_mass_loads(self, accelerations: np.ndarray) -> np.ndarray:
        """Loads for interface accelerations from rest with the body where `initialize` put it: the
        impulsive projection with the immersed boundary (see added_mass.py)."""
        if self.body is None:
            raise AddedMassUnsupported("the navier_stokes added-mass operator needs an immersed body: "
                                       "fluid.immersed_boundary and a structure with interface nodes")
        if self._added_mass is None:
            from ..immersed_boundary.case_setup import finest_spacing, immersed_boundary_config
            from .added_mass import ImpulsiveAddedMass

            ib = immersed_boundary_config(self.config)
            self.body.move(self._kin_now)
            self._added_mass = ImpulsiveAddedMass(self.solver, self.body, self._kin_now, ib["operator_rtol"],
                                                  ib["operator_max_iterations"],
                                                  ib["operator_force_spacing"] * finest_spacing(self.config),
                                                  deflation=ib["projection_deflation"],
                                                  local_radius=ib["projection_local_radius"],
                                                  reference_positions=self.body.rest_positions())
            if self.forcing is not None and self.forcing.method == "projection":
                self.forcing.offer_preconditioner(self.solver, self._added_mass.projection)
        return self._added_mass.loads(accelerations)

    def acceleration_per_velocity(self) -> float:
        """a0 [1/s] of this step: the immersed body's accelerations are a0 v^{n+1} + a1 v^n + a2 v^{n-1}
        with the stepper's own coefficients (after a solve, the ones it used)."""
        s = self.solver
        if self._stepped:
            return float(s.last_coefficients.a0)
        return float(s.time.coefficients(self.dt, None if s.N_prev is None else s.dt_prev).a0)

    def added_mass_statistics(self) -> dict:
        op = self._added_mass
        cells = self.solver.discretisation.cell_counts()["cells"]
        if op is None:
            return {"cells": cells, "solves": 0, "wall_time_s": 0.0}
        its = np.asarray(op.iterations, dtype=float)
        return {"cells": cells, "solves": int(op.solves), "right_hand_sides": int(its.size),
                "krylov_iterations_mean": float(its.mean()) if its.size else 0.0,
                "pressure_iterations_mean": op.pressure_iterations / max(op.solves, 1),
                "lagrangian_points": int(self.body.surface.area.size), "constraint": self.body.constraint,
                "wall_time_s": round(op.wall_time_s, 3)}

    # -- checkpoint / restart (this rank's part) --------------------------------------------------------
    def checkpoint(self) -> dict[str, np.ndarray]:
        out = self.solver.checkpoint()
        out["pressure_iterations"] = np.asarray(self._pressure_iterations, dtype=float)
        if self.body is not None:
            out.update(ib_kin_now=self._kin_now, ib_slip=np.asarray(self.slip, dtype=float),
                       ib_operator_builds=np.array(self.body.operator_builds))
            if self._kin_prev is not None:
                out["ib_kin_prev"] = self._kin_prev
            warm = self.forcing.warm_start(self.solver.steps)      # what the next step starts from
            if warm is not None:
                out["ib_projection_start"] = warm
            out["ib_projection_iterations"] = np.asarray(self._projection_iterations, dtype=float)
            out.update(self.forcing.preconditioner_state())
            if self.layer is not None:
                out.update(self.layer.state())
        return out

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        self.solver.restart(arrays)
        self._pressure_iterations = [int(i) for i in arrays["pressure_iterations"]]
        self._saved, self._stepped = None, False
        if self.body is not None:
            grid = self.solver.discretisation
            self.body.place_on(grid.immersed_box(), grid.immersed_face_map())
            self._kin_now = np.array(arrays["ib_kin_now"])
            self._kin_prev = np.array(arrays["ib_kin_prev"]) if "ib_kin_prev" in arrays else None
            self.slip = [float(x) for x in arrays["ib_slip"]]
            self.body.move(self._kin_now)          # where the uninterrupted run's body is after its commit
            self.body.operator_builds = int(arrays["ib_operator_builds"])
            if "ib_projection_start" in arrays:
                self.forcing.solutions = {self.solver.steps - 1: np.array(arrays["ib_projection_start"])}
            self._projection_iterations = [int(i) for i in arrays.get("ib_projection_iterations", [])]
            self.forcing.restore_preconditioner(arrays, self.solver.regrids)
            if self.layer is not None:
                self.layer.restore(arrays)

    # -- fields: the grid fields and the Lagrangian points -----------------------------------------------
    def _write_fields(self) -> None:
        if self.fields_interval <= 0:
            return
        s = self.solver
        s.discretisation.write_fields(self.writer, s.u, s.p, s.rho, s.t, s.steps)     # collective
        if self.body is None or self.results_dir is None or s.rank != 0 or self.body.positions is None:
            return
        from ..immersed_boundary.output import write_body_vtu
        folder = Path(self.results_dir) / "fluid"
        folder.mkdir(parents=True, exist_ok=True)
        write_body_vtu(folder / f"body_{s.steps:06d}.vtu", self.body, s.rho)


def implicit_load_tolerance(case: dict) -> float | None:
    """The tightest relative force/moment limit of the case's implicit coupling (None: explicit coupling or no
    relative load limit)."""
    coupling = case.get("coupling") or {}
    if coupling.get("scheme") != "implicit":
        return None
    limits = [m["relative"] for m in coupling.get("convergence", [])
              if m.get("data") in ("force", "moment") and m.get("relative") is not None]
    return min(limits) if limits else None


def build(context: SolverContext) -> NavierStokesParticipant:
    case = context.case
    return NavierStokesParticipant(case["fluid"], comm=context.comm, results_dir=context.results_dir,
                                   fields_interval=case.get("output", {}).get("fields_interval", 0),
                                   case_dir=context.case_dir, coupling_rtol=implicit_load_tolerance(case),
                                   # a context of the caller's own (tests, scripts) may not announce anything
                                   announce_setup=getattr(context, "announce_setup", None))
