"""Incompressible Navier-Stokes: the SBDF2 fractional-step projection stepper (library API).

    solver = NavierStokesSolver(config)          # config = the case's `fluid` section (SI units)
    info = solver.step(dt)                       # advance by dt [s]; returns solver statistics

One stepper for both grids: it holds a discretisation (discretisation.py: the uniform MAC grid or the
composite AMR grid, chosen by `refinement.levels`) and the time discretisation
(fluid_solver/time_discretisation.py: variable-step SBDF2, SBDF1 first). Per step, with the coefficients
a0, a1, a2, b0, b1 of that object:

    a0 u* - nu L u* = -(a1 u^n + a2 u^{n-1}) + b0 N(u^n) + b1 N(u^{n-1}) - G p^n   (incremental)
    [optional body forcing modifies u* here: the immersed-boundary hook; then the inlet zone]
    -D G phi = -a0 D u*,   u^{n+1} = u* - G phi / a0,   p^{n+1} = p^n + phi  (or phi: Chorin)

p is the kinematic pressure [m^2/s^2] inside; reported pressures are rho p [Pa]. N is the explicit
advection, L the implicit Laplacian, G and D the gradient and divergence, all the discretisation's
(assembled once, again after a regrid); the Helmholtz operators once per distinct a0.
"""
from __future__ import annotations

import copy
import logging
import time as _time
import warnings

import numpy as np

from ..time_discretisation import TimeDiscretisation
from .advection import SCHEMES
from .boundary import Boundaries
from .discretisation import make_discretisation, mpi_max
from .inlet import InletProfile
from .linear_solvers import KrylovSolver, init_petsc

log = logging.getLogger(__name__)


class UnstableStepError(RuntimeError):
    """The time step cannot be taken stably (non-finite velocity or CFL far above the limit)."""


def _config_defaults(config: dict) -> dict:
    """The fluid section with the case schema's defaults filled in, so a library caller's partial section
    means what the same section means in a case file (the defaults live only in the schemas)."""
    from coupler.case import fill_defaults, solver_schema

    return fill_defaults(solver_schema("fluid", "navier_stokes"), copy.deepcopy(dict(config)))


class NavierStokesSolver:
    """The projection stepper. `comm` is the fluid group's mpi4py communicator (None: serial / PETSc's
    world); points: (N, 3) [m] to refine around from the start (refined grids only)."""

    def __init__(self, config: dict, comm=None, body_forcing=None, momentum_source=None, points=None):
        """config: the fluid section (keys of schema.py, SI units). body_forcing(solver, u_star, dt, a0):
        optional hook called after the viscous predictor with the three PETSc Vecs of u* [m/s] (owned faces),
        which it may modify in place before the projection: the immersed boundary sets u* to the body
        velocity there (direct forcing). A volume force belongs in the predictor instead:
        momentum_source(solver, t) -> three arrays (or one 3-vector) of acceleration [m/s^2] on the owned
        faces at time t, added to the right-hand side of the implicit viscous step; `body_force` in the
        config is the constant case."""
        cfg = _config_defaults(config)
        self.config = cfg
        if cfg["advection"] not in SCHEMES:
            raise ValueError(f"advection: unknown scheme {cfg['advection']!r} (one of {SCHEMES})")
        if cfg["projection"] not in ("incremental", "non_incremental"):
            raise ValueError("projection must be 'incremental' or 'non_incremental'")
        self.time = TimeDiscretisation(cfg["time_scheme"])
        self.PETSc = PETSc = init_petsc(comm)
        self.comm = PETSc.COMM_WORLD if comm is None else PETSc.Comm(comm)
        self.mpi = self.comm.tompi4py()
        self.rank, self.size = self.mpi.Get_rank(), self.mpi.Get_size()

        self.rho = float(cfg["density"])                  # kg/m^3
        self.nu = float(cfg["viscosity"]) / self.rho      # m^2/s
        self.bounds = Boundaries(cfg["boundaries"])
        self.inlet = InletProfile.from_config(cfg)
        self.scheme = cfg["advection"]
        self.body_forcing = body_forcing
        self.momentum_source = momentum_source
        if momentum_source is None and cfg.get("body_force") is not None:
            g = np.asarray(cfg["body_force"], dtype=float)
            if g.shape != (3,):
                raise ValueError("body_force must be a 3-vector [m/s^2]")
            if np.any(g != 0.0):
                self.momentum_source = lambda solver, t, g=g: g

        self.discretisation = make_discretisation(cfg, self.bounds, PETSc, self.comm, inlet=self.inlet,
                                                  points=points)
        self._helmholtz = {}                 # a0 -> list of 3 KrylovSolver
        self._helmholtz_used = {}            # a0 -> last step that used it

        # --- state ----------------------------------------------------------------------------------
        self._allocate_vectors()
        self.u_prev = None        # numpy, owned faces, u^{n-1}
        self.N_prev = None        # numpy, owned faces, N(u^{n-1})
        self.dt_prev = None
        self.t = 0.0
        self.steps = 0
        self.last_coefficients = None   # the BDFCoefficients the last step used
        # ((steps, t, dt), phi) of the last step's pressure solve: a coupling iteration takes the step again
        # from the same state, and the previous try's phi is the better guess (see step)
        self._pressure_guess = None
        # a start for the step's pressure solve from the forcing hook (immersed_forcing.py): ("absolute",
        # phi) or ("increment", phi change from the last try's solution); consumed by the step
        self.forcing_pressure = None
        self.last_info: dict = {}
        self.regrids = 0
        self.last_regrid: dict = {}
        self._cfl_warned = False
        # wall time per phase [s]; *_solve are the PETSc KSP solves inside diffusion / pressure
        self.timers = {"advection": 0.0, "diffusion": 0.0, "forcing": 0.0, "pressure": 0.0,
                       "velocity_solve": 0.0, "pressure_solve": 0.0, "total": 0.0}
        self._set_initial_condition(cfg["initial_condition"])
        from .probes import Probes
        self.probes = Probes(self, cfg["probes"])

    def _allocate_vectors(self) -> None:
        """The state and work vectors in the layout of G (again after a regrid)."""
        G = self.discretisation.G
        self.u = [G[d].createVecLeft() for d in range(3)]          # m/s on the faces of component d
        self.p = G[0].createVecRight()                              # kinematic pressure, m^2/s^2
        self.phi = self.p.duplicate()
        self._rhs_p = self.p.duplicate()
        self._div = self.p.duplicate()
        self._ustar = [v.duplicate() for v in self.u]
        self._rhs_u = [v.duplicate() for v in self.u]
        self._tmp_f = [v.duplicate() for v in self.u]

    def _destroy_vectors(self) -> None:
        for v in list(self.u) + [self.p, self.phi, self._rhs_p, self._div] + self._ustar + self._rhs_u + self._tmp_f:
            v.destroy()

    def _impose_boundary_values(self) -> None:
        """The prescribed faces (Dirichlet: walls, inflow, the inlet profile) take their values exactly."""
        disc = self.discretisation
        for d in range(3):
            a = self.u[d].getArray()
            a[disc.dir_mask[d]] = disc.dir_val[d][disc.dir_mask[d]]

    def _set_initial_condition(self, ic: dict):
        vel, p, self.tg = self.discretisation.initial_state(ic, self.nu)
        disc = self.discretisation
        for d in range(3):
            arr = vel[d].copy()
            arr[disc.dir_mask[d]] = disc.dir_val[d][disc.dir_mask[d]]
            self.u[d].setArray(arr)
        # only the incremental scheme uses p^n; Chorin's pressure is computed afresh every step
        self.p.setArray(p if self.config["projection"] == "incremental" else np.zeros_like(p))

    # -- physics on the discretisation ------------------------------------------------------------------
    def taylor_green(self, t: float, U: float, k: float):
        """Exact Taylor-Green velocity (owned faces, flat) and kinematic pressure (owned cells, flat) at t."""
        return self.discretisation.taylor_green(t, U, k, self.nu)

    def divergence(self, vecs=None) -> np.ndarray:
        """Discrete divergence [1/s] on the owned cells."""
        vecs = self.u if vecs is None else vecs
        self._div.set(0.0)
        for d in range(3):
            self.discretisation.D[d].multAdd(vecs[d], self._div, self._div)
        return self._div.getArray(readonly=True).copy()

    def max_divergence(self) -> float:
        local = np.max(np.abs(self.divergence()), initial=0.0)
        return float(self.mpi.allreduce(local, op=mpi_max()))

    def kinetic_energy(self) -> float:
        """0.5 rho sum(u^2) dV [J] over the whole domain."""
        return self.discretisation.kinetic_energy(self.u, self.rho)

    def stability_limits(self, state=None) -> dict:
        """Advective limit dt_cfl [s] (CFL 1) and the explicit-diffusion limit [s] (informative: the viscous
        term is implicit). state: the discretisation's explicit state of u (None: taken now)."""
        disc = self.discretisation
        state = disc.explicit_state(self.u) if state is None else state
        return disc.stability_limits(self.u, state, self.nu)

    # -- Helmholtz solvers -------------------------------------------------------------------------------
    def helmholtz_solvers(self, a0: float):
        """The three `KrylovSolver`s of the viscous predictor's operators H_d = I - (nu/a0) L_d (a0 [1/s],
        the BDF coefficient passed to the body_forcing hook), with their boundary rows: Dirichlet faces are
        identity rows. `solvers[d].solve(rhs, x)` solves H_d x = rhs on the owned faces of component d;
        the IB uses it to diffuse its forcing increments implicitly. Same objects the step uses: built on
        first use of a0 and kept while in use (a fixed dt needs one for the SBDF1 start and one for SBDF2,
        variable steps one per distinct step ratio)."""
        key = float(np.float64(a0))
        self._helmholtz_used[key] = self.steps
        # drop operators unused for two steps (the SBDF1 start once SBDF2 runs): memory at large grids
        for old in [k for k, used in self._helmholtz_used.items() if used < self.steps - 1 and k in self._helmholtz]:
            for ks in self._helmholtz.pop(old):
                ks.matrix.destroy()
                ks.destroy()
            del self._helmholtz_used[old]
        if key not in self._helmholtz:
            disc = self.discretisation
            solvers = []
            c = self.nu / a0
            for d in range(3):
                H = disc.L[d].duplicate(copy=True)
                H.scale(-c)
                H.shift(1.0)               # Dirichlet rows of L are empty but for a zero diagonal: -> 1
                ks = KrylovSolver(self.PETSc, self.comm, "velocity",
                                  self.config["linear_solvers"].get("velocity"), defaults=disc.velocity_defaults)
                ks.set_operator(H)
                solvers.append(ks)
            self._helmholtz[key] = solvers
        return self._helmholtz[key]

    def _destroy_helmholtz(self) -> None:
        for solvers in self._helmholtz.values():
            for k in solvers:
                k.matrix.destroy()
                k.destroy()
        self._helmholtz.clear()
        self._helmholtz_used.clear()

    # -- the time step -----------------------------------------------------------------------------------
    def step(self, dt: float) -> dict:
        """Advance u, p from t to t + dt [s]; returns iteration counts, residuals, CFL and divergence."""
        disc = self.discretisation
        t_start = _time.perf_counter()
        dt = float(dt)
        t0 = _time.perf_counter()
        state = disc.explicit_state(self.u)
        limits = disc.stability_limits(self.u, state, self.nu)
        cfl = dt / limits["dt_cfl"]
        if self.steps == 0:
            log.info("fluid: dt %.4g s; advective limit (CFL 1) %.4g s, explicit-diffusion limit %.4g s "
                     "(viscous term implicit: informative)", dt, limits["dt_cfl"], limits["dt_diffusion"])
        if cfl > self.config["max_cfl"]:
            msg = (f"fluid step {self.steps + 1}: CFL {cfl:.3g} exceeds max_cfl {self.config['max_cfl']} "
                   f"(dt {dt:.3g} s, advective limit {limits['dt_cfl']:.3g} s)")
            if cfl > 4.0 * self.config["max_cfl"]:
                raise UnstableStepError(msg + "; reduce time.dt")
            if not self._cfl_warned:           # once per solver; every step is in the log
                warnings.warn(msg + " (further steps are logged only)", RuntimeWarning)
                self._cfl_warned = True
            log.warning(msg)
        c = self.time.coefficients(dt, None if self.N_prev is None else self.dt_prev)
        a0 = c.a0
        incremental = self.config["projection"] == "incremental"

        # explicit advection of u^n
        N_now = disc.advection(state, self.scheme)
        t1 = _time.perf_counter()
        self.timers["advection"] += t1 - t0

        # implicit viscous predictor
        helm = self.helmholtz_solvers(a0)
        u_now = [self.u[d].getArray(readonly=True).copy() for d in range(3)]
        source = None if self.momentum_source is None else self.momentum_source(self, self.t + dt)
        its_u = []
        for d in range(3):
            rhs = -c.a1 * u_now[d] + c.b0 * N_now[d]
            if not c.first:
                rhs += -c.a2 * self.u_prev[d] + c.b1 * self.N_prev[d]
            if source is not None:
                rhs += source[d]
            if incremental:
                disc.G[d].mult(self.p, self._tmp_f[d])
                rhs -= self._tmp_f[d].getArray(readonly=True)
            rhs = rhs / a0 + (self.nu / a0) * disc.L_bc[d]
            rhs[disc.dir_mask[d]] = disc.dir_val[d][disc.dir_mask[d]]
            self._rhs_u[d].setArray(rhs)
            self._ustar[d].setArray(u_now[d])           # warm start from u^n
            t_solve = helm[d].time_s
            its_u.append(helm[d].solve(self._rhs_u[d], self._ustar[d], warm_start=True, reuse=True))
            self.timers["velocity_solve"] += helm[d].time_s - t_solve
        t2 = _time.perf_counter()
        self.timers["diffusion"] += t2 - t1

        if self.body_forcing is not None:       # immersed-boundary hook: may modify u* in place
            self.body_forcing(self, self._ustar, dt, a0)
        if self.inlet is not None:              # the entrance zone behind the inflow (inlet.py)
            self.inlet.force_zone([disc.face_array(self._ustar[d], d) for d in range(3)],
                                  [disc.face_coordinates(d) for d in range(3)],
                                  [np.asarray(disc.dir_mask[d], dtype=bool).reshape(disc.face_shape(d)) for d in range(3)])
        t_forced = _time.perf_counter()
        self.timers["forcing"] += t_forced - t2
        t2 = t_forced

        # projection
        self._rhs_p.set(0.0)
        for d in range(3):
            disc.D_proj[d].multAdd(self._ustar[d], self._rhs_p, self._rhs_p)
        self._rhs_p.scale(-a0)
        # warm start from the previous pressure (Chorin) or the previous increment (incremental), kept only
        # when its residual beats the zero guess: increments that decay (start-up, steady state) make the
        # previous one a bad guess. Measured: 8.5 -> 7.2 CG+MG iterations (Taylor-Green 64^2), 10 -> 9.2
        # (cavity 32^2). A step taken again from the same state (a coupling iteration) starts from the last
        # try's solution instead: its right-hand side differs only by the change of the IB force. (Its result
        # then depends on that try by less than the solve's tolerance; the first try of a step, the one a
        # restart repeats, does not.)
        # The IB projection's hook gives a better start still: the pressure of its own applies (their sum
        # with the Krylov coefficients), to within their inner tolerances. Measured on the seed spool's
        # coupled run: the first try's solve 11 -> 5 multigrid iterations (0.40 -> 0.25 s), the step's
        # pressure solve 0.30 -> 0.17 s per coupling iteration.
        attempt = (self.steps, self.t, dt)
        guess = self._pressure_guess
        hint, self.forcing_pressure = self.forcing_pressure, None
        same_attempt = guess is not None and guess[0] == attempt and guess[1].size == self.phi.getLocalSize()
        if hint is not None and hint[1].size != self.phi.getLocalSize():
            hint = None
        if hint is not None and hint[0] == "absolute":
            self.phi.setArray(hint[1])
        elif same_attempt:
            self.phi.setArray(guess[1] if hint is None else guess[1] + hint[1])
        elif not incremental:
            self.phi.copy(self.p)
        ksp = disc.pressure_ksp
        t_solve = ksp.time_s
        its_p = ksp.solve(self._rhs_p, self.phi, warm_start="if_better")
        self._pressure_guess = (attempt, self.phi.getArray(readonly=True).copy())
        self.timers["pressure_solve"] += ksp.time_s - t_solve
        for d in range(3):
            disc.G[d].mult(self.phi, self._tmp_f[d])
            self._ustar[d].axpy(-1.0 / a0, self._tmp_f[d])
            self._ustar[d].copy(self.u[d])
        if incremental:
            self.p.axpy(1.0, self.phi)
        else:
            self.phi.copy(self.p)
        t3 = _time.perf_counter()
        self.timers["pressure"] += t3 - t2

        self.u_prev, self.N_prev, self.dt_prev = u_now, N_now, dt
        self.last_coefficients = c
        self.t += dt
        self.steps += 1
        umax = max(self.u[d].norm(self.PETSc.NormType.INFINITY) for d in range(3))
        if not np.isfinite(umax):
            raise UnstableStepError(f"fluid step {self.steps}: non-finite velocity (dt {dt:.3g} s, CFL was {cfl:.3g})")
        self.last_info = {
            "pressure_iterations": its_p, "pressure_residual": ksp.residual,
            "pressure_warm_start": ksp.warm_started,
            "velocity_iterations": its_u, "velocity_residuals": [h.residual for h in helm],
            "cfl": cfl, "dt_cfl": limits["dt_cfl"], "dt_diffusion": limits["dt_diffusion"],
        }
        log.info("fluid step %d t=%.6g: CFL %.3g, pressure its %d (res %.2e), velocity its %s",
                 self.steps, self.t, cfl, its_p, ksp.residual, its_u)
        self.timers["total"] += _time.perf_counter() - t_start
        return self.last_info

    # -- refinement --------------------------------------------------------------------------------------
    def regrid(self, points=None, half_support=None) -> bool:
        """Let the discretisation build a new grid around `points` (N, 3) [m] (None: keep the current ones;
        half_support: the IB kernel's half-width in finest cells) and move the state onto it: the transfer
        of the composite grid, then a projection if the divergence grew. Returns False (and changes
        nothing) when the grid comes out the same; the uniform grid never changes."""
        div_before = self.max_divergence() if self.steps else None
        state = self.get_state() if self.steps else None
        transfer = self.discretisation.regrid(self.u, points, half_support, move_state=state is not None)
        if transfer is None:
            return False
        self._new_grid_vectors()
        if state is None:
            # before the first step the state is the initial condition: set it on the new grid exactly
            self._set_initial_condition(self.config["initial_condition"])
            self._after_regrid({"initial": True, "divergence_after": self.max_divergence()})
            return True
        moved = dict(state)
        moved["u"] = transfer.faces(state["u"])
        moved["p"] = transfer.cells(state["p"])
        moved["phi"] = transfer.cells(state["phi"])
        for key in ("u_prev", "N_prev"):
            if state[key] is not None:
                moved[key] = transfer.faces(state[key])
        self.set_state(moved)
        self._impose_boundary_values()
        div_after = self.max_divergence()
        projected = False
        if div_after > max(10.0 * div_before, 1e-12 * self._velocity_scale()):
            self.project_velocity()
            projected = True
        self._after_regrid({"divergence_before": div_before, "divergence_transferred": div_after,
                            "projected": projected, "divergence_after": self.max_divergence()})
        return True

    def _new_grid_vectors(self) -> None:
        """Vectors and Helmholtz solvers for the discretisation's new grid (its old ones are gone)."""
        self._destroy_helmholtz()
        self._destroy_vectors()
        self._allocate_vectors()

    def _after_regrid(self, info: dict) -> None:
        from .probes import Probes
        self.probes = Probes(self, self.config["probes"])
        self.regrids += 1
        counts = self.discretisation.cell_counts()
        self.last_regrid = {**info, **counts}
        if self.rank == 0:
            log.info("fluid regrid %d at step %d: %d leaf cells (%s per level), divergence after %.2e%s",
                     self.regrids, self.steps, counts["cells"], counts["cells_per_level"],
                     info["divergence_after"], " (projected)" if info.get("projected") else "")

    def _velocity_scale(self) -> float:
        umax = max(self.u[d].norm(self.PETSc.NormType.INFINITY) for d in range(3))
        return max(float(umax) / float(np.min(self.discretisation.finest_dx)), 1e-300)

    def project_velocity(self) -> int:
        """Remove the divergence of u (a pure projection: p unchanged); returns iterations."""
        disc = self.discretisation
        rhs = self.p.duplicate()
        phi = self.p.duplicate()
        rhs.set(0.0)
        for d in range(3):
            disc.D_proj[d].multAdd(self.u[d], rhs, rhs)
        rhs.scale(-1.0)
        its = disc.pressure_ksp.solve(rhs, phi)
        tmp = [v.duplicate() for v in self.u]
        for d in range(3):
            disc.G[d].mult(phi, tmp[d])
            self.u[d].axpy(-1.0, tmp[d])
            tmp[d].destroy()
        rhs.destroy(); phi.destroy()
        return its

    # -- state save / restore (coupling iterations) ---------------------------------------------------
    def get_state(self) -> dict:
        return {
            "u": [v.getArray(readonly=True).copy() for v in self.u],
            "p": self.p.getArray(readonly=True).copy(),
            "phi": self.phi.getArray(readonly=True).copy(),     # the warm start: part of the state
            "u_prev": None if self.u_prev is None else [a.copy() for a in self.u_prev],
            "N_prev": None if self.N_prev is None else [a.copy() for a in self.N_prev],
            "dt_prev": self.dt_prev, "t": self.t, "steps": self.steps,
        }

    def set_state(self, s: dict) -> None:
        for d in range(3):
            self.u[d].setArray(s["u"][d])
        self.p.setArray(s["p"])
        self.phi.setArray(s["phi"])
        self.u_prev = None if s["u_prev"] is None else [a.copy() for a in s["u_prev"]]
        self.N_prev = None if s["N_prev"] is None else [a.copy() for a in s["N_prev"]]
        self.dt_prev, self.t, self.steps = s["dt_prev"], s["t"], s["steps"]

    # -- checkpoint / restart (this rank's part, flat arrays) ---------------------------------------------
    def checkpoint(self) -> dict[str, np.ndarray]:
        s = self.get_state()
        out = {f"u{d}": s["u"][d] for d in range(3)}
        out.update(p=s["p"], phi=s["phi"], t=np.array(s["t"]), steps=np.array(s["steps"]))
        for key in ("u_prev", "N_prev"):
            if s[key] is not None:
                out.update({f"{key}{d}": s[key][d] for d in range(3)})
        if s["dt_prev"] is not None:
            out["dt_prev"] = np.array(s["dt_prev"])
        if self.discretisation.points is not None:
            out["amr_points"] = self.discretisation.points
        if hasattr(self.discretisation, "boxes_state"):
            out.update(self.discretisation.boxes_state())     # the grid as it is, not as the points give it
        return out

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        def triple(key):
            return [np.array(arrays[f"{key}{d}"]) for d in range(3)] if f"{key}0" in arrays else None

        if "amr_boxes1" in arrays:
            points = np.array(arrays["amr_points"]) if "amr_points" in arrays else None
            self.discretisation.adopt_boxes(arrays, points)
            self._new_grid_vectors()
            self._after_regrid({"initial": True, "divergence_after": 0.0})     # the state follows
        elif "amr_points" in arrays:          # a checkpoint from before the boxes were saved
            self.regrid(np.array(arrays["amr_points"]))
        self.set_state({
            "u": triple("u"), "p": np.array(arrays["p"]), "phi": np.array(arrays["phi"]),
            "u_prev": triple("u_prev"), "N_prev": triple("N_prev"),
            "dt_prev": float(arrays["dt_prev"]) if "dt_prev" in arrays else None,
            "t": float(arrays["t"]), "steps": int(arrays["steps"])})

    def destroy(self) -> None:
        self.discretisation.destroy()
        self._destroy_helmholtz()
