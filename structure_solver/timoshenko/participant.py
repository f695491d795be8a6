"""The `timoshenko` structure as a coupled-run participant: `build(context) -> StructureSolver`.

Per step: f(t1) = W (static loads) + external loads (t0, t1] + fluid loads (n, 6) scattered to the node DOFs;
`solve` advances the saved state with the chosen integrator (a pure function of saved state and loads);
`commit` makes the last solve the state. Kinematics are total (static state included): displacement,
rotation, velocity, angular velocity of every node, global axes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from coupler.solver_api import InterfaceDescription, SolverContext, StructureSolver
from structure_solver.timoshenko.integrators import make_integrator
from structure_solver.timoshenko.loads import ExternalLoad, LoadSet
from structure_solver.timoshenko.model import Beam, resolve_structure


class TimoshenkoStructure(StructureSolver):
    def __init__(self, context: SolverContext):
        self.context = context
        self.config = resolve_structure(context.case)
        self.beam = Beam.from_case(context.case)
        options = self.config[self.config["integrator"]] if self.config["integrator"] != "newmark" else {}
        self.integrator = make_integrator(self.beam, self.config["integrator"], options)
        self.load_set = LoadSet([ExternalLoad(p.spec, p.node) for p in self.beam.loads], self.beam.ndof)
        u0 = self.beam.static_displacement
        self.state = self.integrator.initial_state(u0, np.zeros_like(u0), self.beam.W)
        self._saved = None
        self._trial = None
        self._step_loads = None
        self._steps = 0
        self._field_files: list[tuple[float, str]] = []
        output = context.case.get("output", {}) or {}
        self.fields_interval = int(output.get("fields_interval", 0) or 0)
        self.results_dir = Path(context.results_dir) if context.results_dir is not None else None
        if self.config["modes"] > 0 and context.rank == 0 and self.results_dir is not None:
            self._write_modes()

    # -- start-up ---------------------------------------------------------------------------------------
    def _write_modes(self) -> None:
        from structure_solver.timoshenko.modes import compute_modes, modes_summary, write_modes_json

        modes = compute_modes(self.beam, int(self.config["modes"]))
        write_modes_json(self.results_dir / "modes.json", modes_summary(self.beam, modes))

    def interface(self) -> InterfaceDescription:
        b, s = self.beam, self.beam.section
        return InterfaceDescription(
            coordinates=b.nodes.copy(), node_ids=np.arange(b.n_nodes, dtype=np.int64),
            tributary_lengths=b.tributary_lengths, outer_diameters=np.full(b.n_nodes, s.coated_diameter),
            elements=b.elements.copy(), mass_per_length=b.node_mass_per_length(),
            extra={"section": "circle", "steel_outer_diameter": s.outer_diameter,
                   "inner_diameter": s.inner_diameter, "coating_thickness": s.coating_thickness})

    def kinematics(self, state) -> np.ndarray:
        """(n, 12) displacement, rotation, velocity, angular velocity of a state."""
        return np.hstack([state.u.reshape(-1, 6), state.v.reshape(-1, 6)])

    def initial_kinematics(self) -> np.ndarray:
        return self.kinematics(self.state)

    # -- one step -------------------------------------------------------------------------------------------
    def begin_step(self, t: float, dt: float) -> None:
        self._saved = self.state
        self._t0, self._dt = float(t), float(dt)
        self._step_loads = self.load_set.evaluate(self._t0, self._t0 + self._dt)
        self._trial = None

    def solve(self, loads: np.ndarray) -> np.ndarray:
        if self._saved is None:
            raise RuntimeError("solve() before begin_step()")
        loads = np.asarray(loads, dtype=float).reshape(self.beam.n_nodes, 6)
        if not np.all(np.isfinite(loads)):
            raise FloatingPointError("structure: the fluid loads contain NaN or infinity")
        f1 = self.beam.W + self._step_loads[0] + loads.ravel()
        trial = self.integrator.step(self._saved, self._dt, f1)
        if not np.all(np.isfinite(trial.u)):
            raise FloatingPointError(f"structure: displacement became NaN/infinite at t = {trial.t:g} s")
        self._trial = trial
        return self.kinematics(trial)

    def linear_response(self, loads: np.ndarray) -> np.ndarray:
        """The fluid loads enter f1 node by node, so d kinematics = the integrator's load response."""
        if self._saved is None:
            raise RuntimeError("linear_response() before begin_step()")
        n = self.beam.n_nodes
        df = np.asarray(loads, dtype=float).reshape(-1, 6 * n).T            # (ndof, m)
        du, dv = self.integrator.load_response(self._dt, df)
        return np.concatenate([du.T.reshape(-1, n, 6), dv.T.reshape(-1, n, 6)], axis=2)

    def commit(self) -> dict[str, np.ndarray]:
        if self._trial is None:
            raise RuntimeError("commit() without a solve() in this step")
        self.state, self._saved, self._steps = self._trial, None, self._steps + 1
        u = self.state.u.reshape(-1, 6)
        rows = {f"probes/{name}/displacement": u[node, :3].copy() for name, node in self.beam.probes.items()}
        rows.update({f"loads/{name}": f.copy() for name, f in self._step_loads[1].items()})
        if self._steps == 1:             # written once: the state the probe displacements include
            u0 = self.beam.static_displacement.reshape(-1, 6)
            rows.update({f"static/probes/{name}/displacement": u0[node, :3].copy()
                         for name, node in self.beam.probes.items()})
        rows["structure/energy"] = np.array(self.beam.energy(self.state.u, self.state.v))
        if (self.fields_interval > 0 and self._steps % self.fields_interval == 0 and self.context.rank == 0
                and self.results_dir is not None):
            self._write_fields()
        return rows

    def _write_fields(self) -> None:
        """structure/beam_<step>.vtu plus the ParaView collection structure/beam.pvd (rewritten each time, so
        it always lists the files written so far, with their physical times)."""
        from structure_solver.timoshenko.modes import write_vtu

        folder = self.results_dir / "structure"
        folder.mkdir(parents=True, exist_ok=True)
        u, v = self.state.u.reshape(-1, 6), self.state.v.reshape(-1, 6)
        name = f"beam_{self._steps:06d}.vtu"
        write_vtu(folder / name, self.beam.nodes, self.beam.elements,
                  {"displacement": u[:, :3].copy(), "rotation": u[:, 3:].copy(), "velocity": v[:, :3].copy()})
        self._field_files.append((self.state.t, name))
        entries = "\n".join(f'    <DataSet timestep="{t:.9g}" part="0" file="{f}"/>' for t, f in self._field_files)
        (folder / "beam.pvd").write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                                         f"  <Collection>\n{entries}\n  </Collection>\n</VTKFile>\n")

    # -- checkpoint / restart ---------------------------------------------------------------------------
    def checkpoint(self) -> dict[str, np.ndarray]:
        """The committed state as plain arrays (for a restart file); call between steps."""
        s = self.state
        out = {"t": np.array(s.t), "steps": np.array(self._steps), "u": s.u, "v": s.v, "a": s.a, "f": s.f}
        if s.modal is not None:
            out.update(eta=s.modal[0], eta_dot=s.modal[1], substep=np.array(s.modal[2]))
        return {k: np.array(v, copy=True) for k, v in out.items()}

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        """Continue from `checkpoint()` output: the run then proceeds bit for bit as the uninterrupted one."""
        from structure_solver.timoshenko.integrators import State

        modal = None
        if "eta" in arrays:
            modal = (np.array(arrays["eta"]), np.array(arrays["eta_dot"]), float(arrays["substep"]))
        self.state = State(float(arrays["t"]), np.array(arrays["u"]), np.array(arrays["v"]), np.array(arrays["a"]),
                           np.array(arrays["f"]), modal)
        self._steps = int(arrays["steps"])
        self._saved = self._trial = None

    # -- wet modal analysis (structure_solver/wet_modes.py) ------------------------------------------------
    def wet_modes_start(self, subspace: int) -> dict[str, np.ndarray]:
        """Every beam node is an interface node and its 6 DOFs are (displacement, rotation): a DOF vector is
        an interface shape reshaped, and nodal loads (force, moment) are DOF force vectors."""
        from structure_solver.wet_modes import WetModalSubspace

        n = self.beam.n_nodes
        self._wet = WetModalSubspace(self.beam.K, self.beam.M,
                                     to_interface=lambda X: np.ascontiguousarray(X.T).reshape(-1, n, 6),
                                     from_interface=lambda L: np.asarray(L).reshape(-1, 6 * n).T,
                                     subspace=subspace)
        return self._wet.start()

    def wet_modes_step(self, loads: np.ndarray, count: int) -> dict[str, np.ndarray]:
        return self._wet.step(loads, count)

    def finalize(self, status: str) -> dict:
        return {"nodes": int(self.beam.n_nodes), "elements": int(self.beam.elements.shape[0]),
                "integrator": self.config["integrator"], "steps": self._steps}


def build(context: SolverContext) -> TimoshenkoStructure:
    return TimoshenkoStructure(context)
