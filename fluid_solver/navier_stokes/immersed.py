"""The Navier-Stokes fluid with the immersed boundary: the coupled participant of `solver: navier_stokes`
when the structure has interface nodes and the case has `fluid.immersed_boundary`.

Per coupling iteration (a pure function of the state saved by `begin_step` and the kinematics):

    restore the fluid state (velocity, pressure, SBDF2 history)
    body.move(kinematics)          # Lagrangian points; J, S rebuilt only when a point moved
    solver.step(dt)                # the body_forcing hook runs multi-direct forcing on u* (dt_f = 1/a0)
    loads = -rho sum F_L dV_L  (mapped to the beam nodes)  +  rho d/dt (fluid inside the body)

The internal-fluid inertia is differentiated with the *same* BDF formula the fluid uses for its own time
derivative (SBDF1 on the first step, variable-step SBDF2 after): the forcing F_L is the a0-weighted deficit
of that formula, so using another difference (e.g. backward Euler) would leave an O(dt) mismatch between
the two terms that shows up as spurious damping. Loads are identical on every fluid rank (F_L is
all-reduced inside the forcing), rank 0's are the ones the coupler receives.

This module is also the registry's schema/check module for `navier_stokes` (plain data at import time).
"""
from __future__ import annotations

import copy
import logging

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS, AddedMassUnsupported, InterfaceDescription, SolverContext

from .participant import NavierStokesParticipant
from .schema import SCHEMA as _NS_SCHEMA
from .schema import check as _ns_check
from ..immersed_boundary.case_setup import IMMERSED_BOUNDARY_PROPERTIES

log = logging.getLogger(__name__)

SCHEMA = copy.deepcopy(_NS_SCHEMA)
SCHEMA["properties"]["immersed_boundary"] = {
    "type": "object", "additionalProperties": False,
    "description": "immersed body: the beam's pipe surface forced by multi-direct forcing; loads (force and "
                   "moment per beam node, with the internal-fluid inertia) go back to the structure",
    "properties": copy.deepcopy(IMMERSED_BOUNDARY_PROPERTIES),
}
SCHEMA["properties"]["inlet_profile"] = {
    "type": "object", "additionalProperties": False, "required": ["x_end", "max_velocity", "walls"],
    "description": "parabolic channel profile u = 4 U_max (y - y0)(y1 - y)/(y1 - y0)^2, v = w = 0, imposed by "
                   "direct forcing on the faces with x < x_end every step (an entrance zone behind an x_min "
                   "inflow of the same mean velocity 2 U_max / 3): the NS inflow itself is uniform",
    "properties": {
        "x_end": {"type": "number", "description": "faces with x < x_end [m] are forced to the profile"},
        "max_velocity": {"type": "number", "description": "centre-line velocity U_max [m/s]"},
        "walls": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
                  "description": "y0, y1 [m] of the channel walls (the profile vanishes there)"},
    },
}


def check(case) -> None:
    """The Navier-Stokes checks, plus: an immersed body needs a grid that resolves it at least coarsely."""
    from coupler.case import CaseInputError

    _ns_check(case)
    fluid = case["fluid"]
    inlet = fluid.get("inlet_profile")
    if inlet is not None and (fluid.get("refinement") or {}).get("levels", 0) > 0:
        raise CaseInputError("inlet_profile is implemented on uniform grids only (refinement.levels: 0)",
                             ("fluid", "inlet_profile"))
    if inlet is not None:
        face = (fluid.get("boundaries") or {}).get("x_min", "wall")
        velocity = face.get("velocity") if isinstance(face, dict) and face.get("type") == "inflow" else None
        mean = 2.0 * inlet["max_velocity"] / 3.0
        if velocity is None or abs(velocity[0] - mean) > 1e-9 * max(abs(mean), 1e-300) or any(velocity[1:]):
            raise CaseInputError(f"inlet_profile needs x_min: {{type: inflow, velocity: [{mean:.6g}, 0, 0]}} "
                                 "(the profile's mean velocity, so the zone conserves the flux)",
                                 ("fluid", "boundaries", "x_min"))
    ib = fluid.get("immersed_boundary")
    if ib is None:
        return
    structure = case["structure"]
    diameter = (structure.get("section") or {}).get("outer_diameter")
    if diameter is not None:
        from ..immersed_boundary.case_setup import finest_spacing

        h = finest_spacing(fluid)
        coating = (structure.get("section") or {}).get("coating") or {}
        outer = float(diameter) + 2.0 * float(coating.get("thickness", 0.0))
        # below ~3 cells per diameter the retracted points (0.3 h each side) and the 3-cell kernels of
        # opposite sides overlap completely: the body is not represented at all
        if outer / h < 3.0:
            raise CaseInputError(f"the grid spacing h = {h:.4g} m gives only {outer / h:.2f} cells per pipe "
                                 f"diameter ({outer:.4g} m); the immersed boundary needs at least 3",
                                 ("fluid", "base_cells"))


def _bdf_coefficients(first: bool, dt: float, dt_prev):
    """(a0, a1, a2) of the fluid's time derivative a0 y^{n+1} + a1 y^n + a2 y^{n-1} (solver.py)."""
    if first:
        return 1.0 / dt, -1.0 / dt, 0.0
    w = dt / dt_prev
    return (1.0 + 2.0 * w) / ((1.0 + w) * dt), -(1.0 + w) / dt, w * w / ((1.0 + w) * dt)


class ImmersedNavierStokesParticipant(NavierStokesParticipant):
    """`NavierStokesParticipant` plus the immersed body (see module docstring)."""

    def __init__(self, config: dict, comm=None, results_dir=None, fields_interval: int = 0, case_dir="."):
        super().__init__(config, comm=comm, results_dir=results_dir, fields_interval=fields_interval)
        self.config = config
        self.case_dir = case_dir
        self.results_dir = results_dir
        self.body = None
        self.interface = None
        self._kin_now = None        # committed kinematics at t_n (the start of the step)
        self._kin_prev = None       # at t_{n-1}
        self._kin_trial = None      # of the last solve
        self._saved_kin = None
        self.slip = []              # per committed step: max slip after the forcing [m/s]
        self._added_mass = None     # the impulsive-projection operator, built on first use
        self.viscous_forcing = (config.get("immersed_boundary") or {}).get("viscous_forcing", "explicit")
        self.inlet = config.get("inlet_profile")
        if self.inlet is not None:
            self._install_inlet_profile()
            self.solver.body_forcing = self._forcing_hook

    # -- FluidSolver -------------------------------------------------------------------------------------
    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        if interface.n_nodes == 0 or self.config.get("immersed_boundary") is None:
            super().initialize(interface, kinematics)
            return
        from ..immersed_boundary.case_setup import body_for_case
        from ..immersed_boundary.hooks import box_of_layout

        s = self.solver
        self.n_nodes = interface.n_nodes
        self.interface = interface
        box = s.immersed_box() if self.refined else box_of_layout(s.x0, s.dx, s.layout)
        self.body = body_for_case(self.config, interface, box, self.case_dir, comm=s.mpi, layout="owned")
        s.body_forcing = self._forcing_hook
        self._kin_now = np.array(kinematics, dtype=np.float64).reshape(-1, 12)
        if self.refined:                       # refine around the body before the first step
            s.half_support = self.body.kernel.half_support
            self._regrid(self._kin_now)
        self.body.move(self._kin_now)
        if s.rank == 0:
            log.info("navier_stokes: immersed body of %d Lagrangian points on %d beam nodes (%s, N_f = %d, %s)",
                     self.body.surface.area.size, self.n_nodes, self.body.kernel.name, self.body.forcing_iterations,
                     self.body.constraint)
        self._write_fields()

    # -- the added-mass operator (added_mass.py) -----------------------------------------------------------
    def added_mass_loads(self, accelerations: np.ndarray) -> np.ndarray:
        """Loads for interface accelerations from rest with the body where `initialize` put it: the
        impulsive projection with the immersed boundary (see added_mass.py)."""
        if self.body is None:
            raise AddedMassUnsupported("the navier_stokes added-mass operator needs an immersed body: "
                                       "fluid.immersed_boundary and a structure with interface nodes")
        if self._added_mass is None:
            from .added_mass import ImpulsiveAddedMass
            from ..immersed_boundary.case_setup import finest_spacing, immersed_boundary_config

            ib = immersed_boundary_config(self.config)
            self.body.move(self._kin_now)
            self._added_mass = ImpulsiveAddedMass(self.solver, self.body, self._kin_now, ib["operator_rtol"],
                                                  ib["operator_max_iterations"],
                                                  ib["operator_force_spacing"] * finest_spacing(self.config))
        return self._added_mass.loads(accelerations)

    def added_mass_statistics(self) -> dict:
        op = self._added_mass
        s = self.solver
        cells = s.cell_counts()["cells"] if self.refined else int(np.prod(s.layout.cells))
        if op is None:
            return {"cells": cells, "solves": 0, "wall_time_s": 0.0}
        its = np.asarray(op.iterations, dtype=float)
        return {"cells": cells, "solves": int(op.solves), "right_hand_sides": int(its.size),
                "cgls_iterations_mean": float(its.mean()) if its.size else 0.0,
                "pressure_iterations_mean": op.pressure_iterations / max(op.solves, 1),
                "lagrangian_points": int(self.body.surface.area.size), "constraint": self.body.constraint,
                "wall_time_s": round(op.wall_time_s, 3)}

    def _forcing_hook(self, solver, u_star, dt, a0) -> None:
        """Multi-direct forcing of u* (owned faces) with the forcing time step 1/a0, each iteration's
        velocity increment diffused by the predictor's own Helmholtz operator H = I - (nu/a0) L: u* then
        solves H u* = rhs + f/a0 with the IB force f inside the implicit viscous step. Adding f/a0 after
        the viscous solve instead (plain direct forcing) lets the step's diffusion cross the body
        unconstrained: an O(nu dt / h^2) splitting error, measured as C_a +46 % at D/h = 32, 50 steps per
        period (docs/fsi.md)."""
        shapes = [solver.face_shape(d) for d in range(3)]
        arrays = [np.asarray(u_star[d].getArray(readonly=True)).reshape(shapes[d]).copy() for d in range(3)]
        frozen = [np.asarray(solver.dir_mask[d], dtype=bool).reshape(shapes[d]) for d in range(3)]
        update = None
        if self.body is not None and self.viscous_forcing == "implicit" and solver.nu > 0.0:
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
        if self.body is not None:
            result = self.body.force(arrays, 1.0 / a0, frozen=frozen, velocity_update=update)
            arrays = result.velocities
        if self.inlet is not None:
            self._force_inlet(solver, arrays, frozen)
        for d in range(3):
            u_star[d].setArray(arrays[d].ravel())
        if update is not None:
            for v in rhs + out:
                v.destroy()

    def _profile(self, y):
        u_max = float(self.inlet["max_velocity"])
        y0, y1 = (float(v) for v in self.inlet["walls"])
        return 4.0 * u_max * (y - y0) * (y1 - y) / (y1 - y0) ** 2

    def _install_inlet_profile(self) -> None:
        """Put the parabolic profile on the x_min inflow faces themselves: their Dirichlet values and the
        matching boundary vector of the implicit Laplacian (the neighbouring faces' eliminated column).
        Without it the uniform inflow face and a forced parabolic zone disagree cell by cell, and the
        projection spreads the mismatch through the channel (measured: 0.5 m/s off the parabola at
        x = 0.05 m). The explicit advection still fills its ghosts from the uniform value: the zone
        x < x_end, forced every step, absorbs that. TODO(NS engineer): a profile option for `inflow`."""
        s = self.solver
        shape = tuple(int(n) for n in s.layout.owned_face_box(0)[1])
        x, y, _ = s.face_coordinates(0)
        x = np.broadcast_to(x, shape)
        profile = np.broadcast_to(self._profile(y), shape)
        mean = 2.0 * float(self.inlet["max_velocity"]) / 3.0
        tol = 1e-9 * s.dx[0]
        inflow = np.abs(x - s.x0[0]) < tol
        values = np.array(s.dir_val[0], dtype=float).reshape(shape)
        values[inflow] = profile[inflow]
        s.dir_val[0] = values.ravel()
        neighbour = np.abs(x - (s.x0[0] + s.dx[0])) < tol
        b = np.array(s.L_bc[0], dtype=float).reshape(shape)
        b[neighbour] += (profile[neighbour] - mean) / s.dx[0] ** 2
        s.L_bc[0] = b.ravel()
        u = s.face_array(s.u[0], 0)
        u[inflow] = profile[inflow]

    def _force_inlet(self, solver, arrays, frozen) -> None:
        """Set the faces of the entrance zone x < x_end to the parabolic profile (u) and to 0 (v, w)."""
        x_end, u_max = float(self.inlet["x_end"]), float(self.inlet["max_velocity"])
        y0, y1 = (float(v) for v in self.inlet["walls"])
        for d in range(3):
            x, y, _ = solver.face_coordinates(d)
            zone = np.broadcast_to(x < x_end, arrays[d].shape) & ~frozen[d]
            target = 0.0
            if d == 0:
                yy = np.broadcast_to(y, arrays[d].shape)
                target = (4.0 * u_max * (yy - y0) * (y1 - yy) / (y1 - y0) ** 2)[zone]
            arrays[d][zone] = target

    def _regrid(self, kinematics) -> bool:
        """Refine around the body at `kinematics` (n, 12); on a new hierarchy, point the body's operators at
        the new finest-level faces (rebuilt on its next move)."""
        from ..immersed_boundary.kinematics import surface_motion
        positions, _ = surface_motion(self.body.surface, self.interface, kinematics)
        changed = self.solver.regrid(positions) or self.body.face_map is None
        if changed:
            self.body.box = self.solver.immersed_box()      # the finest level (its spacing: dV_L = dA_L h)
            self.body.face_map = self.solver.immersed_face_map()
            self.body.operators = None
        return changed

    def _moved_past_buffer(self) -> bool:
        """A surface point moved regrid_fraction * buffer_cells finest cells since the last regrid."""
        s = self.solver
        if s._points is None or self.body.positions is None or s._points.shape != self.body.positions.shape:
            return False
        h = float(np.min(s.hierarchy.levels[-1].dx))
        limit = s.refinement.regrid_fraction * s.refinement.buffer_cells * h
        return bool(np.max(np.abs(self.body.positions - s._points)) > limit)

    def begin_step(self, t: float, dt: float) -> None:
        # regrid only here, between steps: a coupling iteration stays a pure function of the saved state
        s = self.solver
        if self.refined and self.body is not None and s.steps > 0 and (
                s.steps % s.refinement.regrid_interval == 0 or self._moved_past_buffer()):
            if self._regrid(self._kin_now):
                self.body.move(self._kin_now)
        super().begin_step(t, dt)
        self._kin_trial = None

    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        if self.body is None:
            return super().solve(kinematics)
        s = self.solver
        if self._stepped:                     # a coupling iteration: start again from the saved state
            s.set_state(self._saved)
        kin = np.array(kinematics, dtype=np.float64).reshape(-1, 12)
        first = self._saved["N_prev"] is None or s.config["time_scheme"] == "sbdf1" or self._kin_prev is None
        a0, a1, a2 = _bdf_coefficients(first, self.dt, self._saved["dt_prev"])
        self.body.move(kin)
        s.step(self.dt)
        self._stepped = True
        self._kin_trial = kin
        rates = a0 * kin + a1 * self._kin_now + (0.0 if first else a2 * self._kin_prev)
        acceleration = np.concatenate([rates[:, KINEMATICS_FIELDS["velocity"]],
                                       rates[:, KINEMATICS_FIELDS["angular_velocity"]]], axis=1)
        return self.body.loads(s.rho, self._kin_now, kin, self.dt, acceleration=acceleration)

    def commit(self) -> dict[str, np.ndarray]:
        rows = super().commit()
        if self.body is not None:
            self._kin_prev, self._kin_now = self._kin_now, self._kin_trial
            result = self.body.last_result
            slip = result.slip[-1] if result is not None else 0.0
            self.slip.append(slip)
            rows["fluid/immersed_boundary/slip"] = np.asarray(float(slip))
            rows["fluid/immersed_boundary/operator_builds"] = np.asarray(float(self.body.operator_builds))
        return rows

    def checkpoint(self) -> dict[str, np.ndarray]:
        out = super().checkpoint()
        if self.body is not None:
            out.update(ib_kin_now=self._kin_now, ib_slip=np.asarray(self.slip, dtype=float),
                       ib_operator_builds=np.array(self.body.operator_builds))
            if self._kin_prev is not None:
                out["ib_kin_prev"] = self._kin_prev
        return out

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        super().restart(arrays)
        if self.body is not None and self.refined:
            self.body.face_map = self.solver.immersed_face_map()
            self.body.operators = None
        if self.body is not None:
            self._kin_now = np.array(arrays["ib_kin_now"])
            self._kin_prev = np.array(arrays["ib_kin_prev"]) if "ib_kin_prev" in arrays else None
            self.slip = [float(x) for x in arrays["ib_slip"]]
            self.body.move(self._kin_now)          # where the uninterrupted run's body is after its commit
            self.body.operator_builds = int(arrays["ib_operator_builds"])

    def finalize(self, status: str) -> dict:
        summary = super().finalize(status)
        if self.body is not None:
            slip = np.asarray(self.slip, dtype=float)
            summary["fluid_solver"]["immersed_boundary"] = {
                "points": int(self.body.surface.area.size), "operator_builds": int(self.body.operator_builds),
                "slip_max_m_s": float(slip.max()) if slip.size else 0.0}
        return summary

    # -- fields: the Lagrangian points next to the grid fields --------------------------------------------
    def _write_fields(self) -> None:
        super()._write_fields()
        if (self.body is None or self.fields_interval <= 0 or self.results_dir is None
                or self.solver.rank != 0 or self.body.positions is None):
            return
        from pathlib import Path

        from ..immersed_boundary.output import write_body_vtu
        folder = Path(self.results_dir) / "fluid"
        folder.mkdir(parents=True, exist_ok=True)
        write_body_vtu(folder / f"body_{self.solver.steps:06d}.vtu", self.body, self.solver.rho)


def build(context: SolverContext) -> ImmersedNavierStokesParticipant:
    case = context.case
    return ImmersedNavierStokesParticipant(case["fluid"], comm=context.comm, results_dir=context.results_dir,
                                           fields_interval=case.get("output", {}).get("fields_interval", 0),
                                           case_dir=context.case_dir)
