"""The Navier-Stokes fluid as a coupled participant (`fluid.solver: navier_stokes`).

Wraps `NavierStokesSolver`: `begin_step` saves the state (velocity, pressure, the previous step's
velocity and advection for SBDF2), every `solve` restores it and takes the step, `commit` keeps it and
returns the probe rows. This class is the flow without a body: the immersed boundary is added by
`immersed.ImmersedNavierStokesParticipant` when the case has `fluid.immersed_boundary`. Without that key a
structure with interface nodes gets zero loads (logged at start-up).
"""
from __future__ import annotations

import logging

import numpy as np

from coupler.solver_api import LOADS_WIDTH, FluidSolver, InterfaceDescription, SolverContext

log = logging.getLogger(__name__)


class NavierStokesParticipant(FluidSolver):
    def __init__(self, config: dict, comm=None, results_dir=None, fields_interval: int = 0):
        from .solver import make_solver

        self.solver = make_solver(config, comm=comm)
        self.refined = getattr(self.solver, "supports_refinement", False)
        self.fields_interval = int(fields_interval)
        self.writer = None
        if results_dir is not None and self.fields_interval > 0 and self.solver.rank == 0:
            from pathlib import Path

            if self.refined:
                from .amr.output import AMRFieldWriter
                s = self.solver
                self.writer = AMRFieldWriter(Path(results_dir) / "fluid", s.hierarchy, s.leaves, s.mac)
            else:
                from .fields import FieldWriter
                self.writer = FieldWriter(Path(results_dir) / "fluid", self.solver.x0, self.solver.dx,
                                          self.solver.layout.cells)
        self.n_nodes = 0
        self.dt = None
        self._saved = None
        self._stepped = False
        self._pressure_iterations = []

    # -- FluidSolver -------------------------------------------------------------------------------------
    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        self.n_nodes = interface.n_nodes
        if self.n_nodes > 0 and self.solver.rank == 0:
            log.warning("navier_stokes: no fluid.immersed_boundary in the case; the %d interface nodes "
                        "receive zero fluid loads", self.n_nodes)
        self._write_fields()      # the initial state

    def begin_step(self, t: float, dt: float) -> None:
        s = self.solver
        # refined flow without a body: the vorticity criterion moves the refinement (regions stay)
        if (self.refined and s.refinement.vorticity_threshold is not None and s._points is None
                and s.steps > 0 and s.steps % s.refinement.regrid_interval == 0):
            s.regrid()
        self.dt = float(dt)
        self._saved = self.solver.get_state()
        self._stepped = False

    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        if self._stepped:                     # a coupling iteration: start again from the saved state
            self.solver.set_state(self._saved)
        self.solver.step(self.dt)
        self._stepped = True
        return np.zeros((self.n_nodes, LOADS_WIDTH))

    def commit(self) -> dict[str, np.ndarray]:
        info = self.solver.last_info
        self._pressure_iterations.append(info.get("pressure_iterations", 0))
        rows = {"fluid/cfl": np.asarray(info.get("cfl", 0.0)),
                "fluid/pressure_iterations": np.asarray(float(info.get("pressure_iterations", 0)))}
        for name, (vel, p) in self.solver.probes.sample().items():
            rows[f"fluid/probes/{name}/velocity"] = np.asarray(vel, dtype=float)
            rows[f"fluid/probes/{name}/pressure"] = np.asarray(p, dtype=float)
        if self.fields_interval > 0 and self.solver.steps % self.fields_interval == 0:
            self._write_fields()
        return rows

    def finalize(self, status: str) -> dict:
        s = self.solver
        # the final fields are a collective gather: only after a clean run (after a failure the other
        # fluid ranks may not be here, and waiting for them would hang the shutdown)
        if status == "completed" and self.fields_interval > 0 and s.steps % self.fields_interval != 0:
            self._write_fields()
        its = np.asarray(self._pressure_iterations, dtype=float)
        if self.refined:
            grid = s.cell_counts()
            grid["regrids"] = s.regrids
        else:
            n = int(np.prod(s.layout.cells))
            grid = {"levels": 0, "cells": n, "cells_uniform_equivalent": n}
        return {"fluid_solver": {
            "steps": s.steps, "cells": grid["cells"], "ranks": s.size,
            "pressure_iterations_mean": float(its.mean()) if its.size else 0.0,
            "time_s": {k: round(v, 3) for k, v in s.timers.items()},
        }, **grid}              # summary.json: fluid {levels, cells, cells_uniform_equivalent, ...}

    # -- checkpoint / restart (this rank's part) --------------------------------------------------------
    def checkpoint(self) -> dict[str, np.ndarray]:
        s = self.solver.get_state()
        out = {f"u{d}": s["u"][d] for d in range(3)}
        out.update(p=s["p"], phi=s["phi"], t=np.array(s["t"]), steps=np.array(s["steps"]),
                   pressure_iterations=np.asarray(self._pressure_iterations, dtype=float))
        for key in ("u_prev", "N_prev"):
            if s[key] is not None:
                out.update({f"{key}{d}": s[key][d] for d in range(3)})
        if s["dt_prev"] is not None:
            out["dt_prev"] = np.array(s["dt_prev"])
        if self.refined and self.solver._points is not None:
            out["amr_points"] = self.solver._points      # the hierarchy is rebuilt from them (deterministic)
        return out

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        def triple(key):
            return [np.array(arrays[f"{key}{d}"]) for d in range(3)] if f"{key}0" in arrays else None

        if self.refined and "amr_points" in arrays:
            self.solver.regrid(np.array(arrays["amr_points"]))
        self.solver.set_state({
            "u": triple("u"), "p": np.array(arrays["p"]), "phi": np.array(arrays["phi"]),
            "u_prev": triple("u_prev"), "N_prev": triple("N_prev"),
            "dt_prev": float(arrays["dt_prev"]) if "dt_prev" in arrays else None,
            "t": float(arrays["t"]), "steps": int(arrays["steps"])})
        self._pressure_iterations = [int(i) for i in arrays["pressure_iterations"]]
        self._saved, self._stepped = None, False

    # -- fields ------------------------------------------------------------------------------------------
    def _write_fields(self) -> None:
        if self.fields_interval <= 0:
            return
        if self.refined:
            s = self.solver
            gathered = s.gather_leaf_fields()      # collective
            if self.writer is not None and gathered is not None:
                from .amr.output import vorticity_magnitude
                velocity, pressure = gathered
                self.writer.set_grid(s.hierarchy, s.leaves, s.mac)
                self.writer.write(s.t, s.steps, {"velocity": velocity, "pressure": pressure,
                                                 "vorticity_magnitude": vorticity_magnitude(s.leaves, velocity)})
            return
        gathered = self.solver.gather_fields()    # collective
        if self.writer is not None and gathered is not None:
            faces, pressure = gathered
            self.writer.write(self.solver.t, self.solver.steps, faces, pressure)


def build(context: SolverContext) -> NavierStokesParticipant:
    case = context.case
    return NavierStokesParticipant(case["fluid"], comm=context.comm, results_dir=context.results_dir,
                                   fields_interval=case.get("output", {}).get("fields_interval", 0))
