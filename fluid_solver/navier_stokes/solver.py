"""Incompressible Navier-Stokes on a staggered grid: SBDF2 fractional-step projection (library API).

    solver = NavierStokesSolver(config)          # config = the case's `fluid` section (SI units)
    info = solver.step(dt)                       # advance by dt [s]; returns solver statistics

Per step (Wang & Ruuth 2008 SBDF2 coefficients, variable step w = dt_n / dt_{n-1}; SBDF1 first):

    a0 u* - nu L u* = -(a1 u^n + a2 u^{n-1}) + (1+w) N(u^n) - w N(u^{n-1}) - G p^n   (incremental)
    [optional body forcing modifies u* here: the immersed-boundary hook]
    -D G phi = -a0 D u*,   u^{n+1} = u* - G phi / a0,   p^{n+1} = p^n + phi  (or phi: Chorin)

p is the kinematic pressure [m^2/s^2] inside; reported pressures are rho p [Pa]. N is the explicit
advection (advection.py), L the implicit Laplacian, G and D the MAC gradient and divergence
(operators.py). All are assembled once; the Helmholtz operators once per distinct a0.
"""
from __future__ import annotations

import copy
import logging
import time as _time
import warnings

import numpy as np

from .advection import SCHEMES, advection_term
from .boundary import Boundaries
from .exchange import GhostExchange
from .initial_conditions import face_coordinates, initial_state, taylor_green
from .grid import GHOSTS, Hierarchy, slab_bounds
from .layout import Layout
from .linear_solvers import KrylovSolver, init_petsc, parse_options
from .operators import dirichlet_faces, divergence_csr, gradient_csr, laplacian_csr, petsc_matrix, poisson_operator

log = logging.getLogger(__name__)
MAX_DENSE_COARSE_CELLS = 2048   # largest coarsest multigrid level solved densely (SVD)


class UnstableStepError(RuntimeError):
    """The time step cannot be taken stably (non-finite velocity or CFL far above the limit)."""


def _config_defaults(config: dict) -> dict:
    """The fluid section with the case schema's defaults filled in, so a library caller's partial section
    means what the same section means in a case file (the defaults live only in the schemas)."""
    from coupler.case import fill_defaults, solver_schema

    return fill_defaults(solver_schema("fluid", "navier_stokes"), copy.deepcopy(dict(config)))


class NavierStokesSolver:
    """The fluid core. `comm` is the fluid group's mpi4py communicator (None: serial / PETSc's world)."""

    supports_refinement = False         # the uniform grid; amr_solver.AMRNavierStokesSolver refines
    velocity_defaults = None            # PETSc options replacing DEFAULT_OPTIONS["velocity"] (None: keep)

    def __init__(self, config: dict, comm=None, body_forcing=None, momentum_source=None):
        """config: the fluid section (keys of schema.py, SI units). body_forcing(solver, u_star, dt, a0):
        optional hook called after the viscous predictor with the three PETSc Vecs of u* [m/s] (owned faces),
        which it may modify in place before the projection: the immersed boundary sets u* to the body
        velocity there (direct forcing). A volume force belongs in the predictor instead:
        momentum_source(solver, t) -> three arrays (or one 3-vector) of acceleration [m/s^2] on the owned
        faces at time t, added to the right-hand side of the implicit viscous step; `body_force` in the
        config is the constant case."""
        cfg = _config_defaults(config)
        self.config = cfg
        levels = int(cfg["refinement"].get("levels", 0))
        if levels != 0 and not self.supports_refinement:
            raise ValueError("refinement levels > 0 need AMRNavierStokesSolver (navier_stokes.make_solver)")
        if cfg["advection"] not in SCHEMES:
            raise ValueError(f"advection: unknown scheme {cfg['advection']!r} (one of {SCHEMES})")
        if cfg["projection"] not in ("incremental", "non_incremental"):
            raise ValueError("projection must be 'incremental' or 'non_incremental'")
        if cfg["time_scheme"] not in ("sbdf1", "sbdf2"):
            raise ValueError("time_scheme must be 'sbdf1' or 'sbdf2'")
        self.PETSc = PETSc = init_petsc(comm)
        self.comm = PETSc.COMM_WORLD if comm is None else PETSc.Comm(comm)
        self.mpi = self.comm.tompi4py()
        self.rank, self.size = self.mpi.Get_rank(), self.mpi.Get_size()

        self.rho = float(cfg["density"])                  # kg/m^3
        self.nu = float(cfg["viscosity"]) / self.rho      # m^2/s
        self.bounds = Boundaries(cfg["boundaries"])
        self.scheme = cfg["advection"]
        self.body_forcing = body_forcing
        self.momentum_source = momentum_source
        if momentum_source is None and cfg.get("body_force") is not None:
            g = np.asarray(cfg["body_force"], dtype=float)
            if g.shape != (3,):
                raise ValueError("body_force must be a 3-vector [m/s^2]")
            if np.any(g != 0.0):
                self.momentum_source = lambda solver, t, g=g: g

        self._build_discretisation()
        self._helmholtz = {}                 # a0 -> list of 3 KrylovSolver
        self._helmholtz_used = {}            # a0 -> last step that used it

        # --- state ----------------------------------------------------------------------------------
        self._allocate_vectors()
        self.u_prev = None        # numpy, owned faces, u^{n-1}
        self.N_prev = None        # numpy, owned faces, N(u^{n-1})
        self.dt_prev = None
        self.t = 0.0
        self.steps = 0
        self.last_info: dict = {}
        self._cfl_warned = False
        # wall time per phase [s]; *_solve are the PETSc KSP solves inside diffusion / pressure
        self.timers = {"advection": 0.0, "diffusion": 0.0, "forcing": 0.0, "pressure": 0.0,
                       "velocity_solve": 0.0, "pressure_solve": 0.0, "total": 0.0}
        self._after_state_allocated()
        self._set_initial_condition(cfg["initial_condition"])
        from .probes import Probes
        self.probes = Probes(self, cfg["probes"])

    # -- the discretisation (the AMR solver overrides these) -----------------------------------------------
    def _build_discretisation(self) -> None:
        """Grid, layout, operators G, D, L (+ boundary vectors) and the pressure KSP of the uniform grid."""
        cfg, PETSc = self.config, self.PETSc
        self.grid = Hierarchy.uniform(cfg["domain"]["lower"], cfg["domain"]["upper"], cfg["base_cells"], self.size)
        self.x0, self.dx = self.grid.x0, self.grid.base.dx
        cells = self.grid.base.domain_cells
        bounds_x = slab_bounds(cells[0], self.size)
        self.layout = lay = Layout(cells, self.bounds.periodic, (bounds_x[self.rank], bounds_x[self.rank + 1]),
                                   self.size, self.rank)
        self.patch = self.grid.base.patches[self.rank]
        # --- operators (assembled once) ---------------------------------------------------------------
        nc_own, nc_all = lay.n_owned_cells(), lay.n_cells
        self.G, self.D, self.L, self.L_bc, self.dir_mask, self.dir_val = [], [], [], [], [], []
        for d in range(3):
            nf_own, nf_all = lay.n_owned_faces(d), lay.n_faces(d)
            self.G.append(petsc_matrix(PETSc, self.comm, gradient_csr(lay, self.bounds, d, self.dx),
                                       (nf_own, nf_all), (nc_own, nc_all)))
            self.D.append(petsc_matrix(PETSc, self.comm, divergence_csr(lay, self.bounds, d, self.dx),
                                       (nc_own, nc_all), (nf_own, nf_all)))
            Lcsr, bvec = laplacian_csr(lay, self.bounds, d, self.dx)
            nf_own, nf_all = lay.n_owned_faces(d), lay.n_faces(d)
            self.L.append(petsc_matrix(PETSc, self.comm, Lcsr, (nf_own, nf_all), (nf_own, nf_all)))
            self.L_bc.append(bvec)
            m, v = dirichlet_faces(lay, self.bounds, d)
            self.dir_mask.append(m)
            self.dir_val.append(v)
        A = self.poisson = poisson_operator(self.D, self.G)
        self.D_proj = self.D          # uniform volumes: the per-volume divergence has a constant left null space
        opts = cfg["linear_solvers"]
        self.pressure_ksp = KrylovSolver(PETSc, self.comm, "pressure", opts.get("pressure"),
                                         nullspace=self.bounds.pressure_has_null_space)
        interps = coarse_ops = None
        if self.pressure_ksp.wants_geometric_multigrid:
            from .multigrid import interpolations, rediscretised_operators
            levels = interpolations(PETSc, self.comm, self.bounds, cells, (lay.xlo, lay.xhi), self.size, self.rank)
            interps = [lev["P"] for lev in levels]
            if self.pressure_ksp.options.get("pc_mg_galerkin", "none") == "none":
                coarse_ops = rediscretised_operators(PETSc, self.comm, self.bounds, levels, self.grid.x0,
                                                     self.grid.x1, self.size, self.rank)
            user_keys = [k for k, _ in parse_options(opts.get("pressure") or "")]
            coarsest = int(np.prod(levels[-1]["cells"])) if levels else int(np.prod(cells))
            # The coarse solve is dense (SVD with the constant null space): a coarsest level that odd cell
            # counts left large would cost minutes to set up (measured: 14 min before step 1 on 30x30x25).
            too_coarse = self.bounds.pressure_has_null_space and coarsest > MAX_DENSE_COARSE_CELLS
            if (not interps or too_coarse) and "pc_type" not in user_keys:
                log.info("pressure: %s cells coarsen geometrically only to %d cells; using GAMG", cells, coarsest)
                self.pressure_ksp.options["pc_type"] = "gamg"
                interps = coarse_ops = None
        self.pressure_ksp.set_operator(A, interps, coarse_ops)

    def _allocate_vectors(self) -> None:
        """The state and work vectors in the layout of G (again after a regrid on a refined grid)."""
        self.u = [self.G[d].createVecLeft() for d in range(3)]     # m/s on the faces of component d
        self.p = self.G[0].createVecRight()                         # kinematic pressure, m^2/s^2
        self.phi = self.p.duplicate()
        self._rhs_p = self.p.duplicate()
        self._div = self.p.duplicate()
        self._ustar = [v.duplicate() for v in self.u]
        self._rhs_u = [v.duplicate() for v in self.u]
        self._tmp_f = [v.duplicate() for v in self.u]

    def _after_state_allocated(self) -> None:
        self.exchange = GhostExchange(self.PETSc, self.layout, self.bounds, self.u)

    def _explicit_state(self):
        """What the explicit terms read: the padded patch arrays."""
        return self.padded_velocity()

    def advection(self, state) -> list:
        """N(u^n) [m/s^2] on the owned faces of each component (flat arrays)."""
        nc = self.layout.patch_cells
        return [advection_term(state, d, nc, self.dx, GHOSTS, self.scheme)[self.owned_slice(d)].ravel()
                for d in range(3)]

    # -- ghost exchange (exchange.py) ------------------------------------------------------------------
    def padded_velocity(self, vecs=None) -> list[np.ndarray]:
        """The three components [m/s] on this rank's patch with GHOSTS ghost layers, boundary rules applied."""
        return self.exchange.padded(self.u if vecs is None else vecs)

    def owned_slice(self, d: int) -> tuple:
        """Slice of a patch-interior face array of component d that this rank owns."""
        shape = self.layout.owned_face_box(d)[1]
        return tuple(slice(0, n) for n in shape)

    # -- views for the immersed-boundary library ----------------------------------------------------------
    def face_shape(self, d: int) -> tuple:
        """Shape of this rank's face array of component d (owned face box; flat on a refined grid)."""
        return tuple(int(n) for n in self.layout.owned_face_box(d)[1])

    def owned_face_box(self, d: int):
        """(lo, shape) of this rank's faces of component d in global face indices: face (i, j, k) sits at
        x0 + (i, j + 1/2, k + 1/2) dx for d = 0 (and likewise). On a periodic axis d the last face (= face 0)
        is not stored, so shape[d] = n there."""
        return self.layout.owned_face_box(d)

    def face_array(self, vec, d: int) -> np.ndarray:
        """Writable numpy view (owned face box shape, C order) of a face Vec of component d, e.g. of u*
        inside the body_forcing hook (petsc4py getArray shares the Vec's memory: writes go straight in)."""
        return vec.getArray().reshape(self.layout.owned_face_box(d)[1])

    def padded_face_box(self, d: int):
        """(lo, shape) in global face indices of the padded (GHOSTS layers) local array of component d, as
        returned by `padded_velocity`: interpolation stencils of points in this rank's slab fit inside."""
        return self.exchange.padded_box(d)

    def add_to_owned(self, padded, vecs) -> None:
        """Add padded local face arrays (e.g. a force spread by the immersed boundary onto the padded
        box) into global face Vecs: ghost entries go to the ranks that own those faces (periodic images
        wrap); entries outside a non-periodic domain are discarded. Collective."""
        self.exchange.add(padded, vecs)

    # -- coordinates and initial conditions (initial_conditions.py) -------------------------------------
    def face_coordinates(self, d: int):
        """Broadcastable coordinate arrays [m] of the owned faces of component d."""
        return face_coordinates(self.layout, self.x0, self.dx, d)

    def taylor_green(self, t: float, U: float, k: float):
        """Exact Taylor-Green velocity (owned faces, flat) and kinematic pressure (owned cells, flat) at t."""
        return taylor_green(self.layout, self.x0, self.dx, self.nu, t, U, k)

    def _set_initial_condition(self, ic: dict):
        vel, p, self.tg = initial_state(ic, self.layout, self.x0, self.grid.x1, self.dx, self.nu)
        for d in range(3):
            arr = vel[d].copy()
            arr[self.dir_mask[d]] = self.dir_val[d][self.dir_mask[d]]
            self.u[d].setArray(arr)
        # only the incremental scheme uses p^n; Chorin's pressure is computed afresh every step
        self.p.setArray(p if self.config["projection"] == "incremental" else np.zeros_like(p))

    # -- diagnostics -------------------------------------------------------------------------------------
    def divergence(self, vecs=None) -> np.ndarray:
        """Discrete divergence [1/s] on the owned cells."""
        vecs = self.u if vecs is None else vecs
        self._div.set(0.0)
        for d in range(3):
            self.D[d].multAdd(vecs[d], self._div, self._div)
        return self._div.getArray(readonly=True).copy()

    def max_divergence(self) -> float:
        local = np.max(np.abs(self.divergence()), initial=0.0)
        return float(self.mpi.allreduce(local, op=_mpi_max()))

    def kinetic_energy(self) -> float:
        """0.5 rho sum(u^2) dV [J] over the whole domain."""
        dv = float(np.prod(self.dx))
        s = sum(self.u[d].dot(self.u[d]) for d in range(3))
        return 0.5 * self.rho * s * dv

    def stability_limits(self, padded=None) -> dict:
        """Advective limit dt_cfl = 1 / max_cells(sum_d |u_d| / dx_d) [s] (cell-centred velocity) and the
        explicit-diffusion limit 1 / (2 nu sum 1/dx^2) [s] (informative: the viscous term is implicit)."""
        padded = self.padded_velocity() if padded is None else padded
        g, nc = GHOSTS, self.layout.patch_cells
        rate = np.zeros(nc)
        for d in range(3):
            s_lo = [slice(g, g + nc[a]) for a in range(3)]
            s_hi = list(s_lo)
            s_hi[d] = slice(g + 1, g + nc[d] + 1)
            rate += np.abs(0.5 * (padded[d][tuple(s_lo)] + padded[d][tuple(s_hi)])) / self.dx[d]
        inv = float(self.mpi.allreduce(float(rate.max(initial=0.0)), op=_mpi_max()))
        dt_cfl = np.inf if inv == 0.0 else 1.0 / inv
        dt_diff = np.inf if self.nu == 0 else 1.0 / (2.0 * self.nu * float(np.sum(1.0 / self.dx ** 2)))
        return {"dt_cfl": dt_cfl, "dt_diffusion": dt_diff}

    # -- Helmholtz solvers -------------------------------------------------------------------------------
    def helmholtz_solvers(self, a0: float):
        """The three `KrylovSolver`s of the viscous predictor's operators H_d = I - (nu/a0) L_d (a0 [1/s],
        the BDF coefficient passed to the body_forcing hook), with their boundary rows: Dirichlet faces are
        identity rows. `solvers[d].solve(rhs, x)` solves H_d x = rhs on the owned faces of component d;
        the IB uses it to diffuse its forcing increments implicitly. Same objects the step uses (set up once)."""
        return self._helmholtz_solvers(a0)

    def _helmholtz_solvers(self, a0: float):
        """The three KSPs of I - (nu/a0) L_d, built on first use of a0 and kept while in use: a fixed dt
        needs one for the SBDF1 start and one for SBDF2, variable steps one per distinct step ratio."""
        key = float(np.float64(a0))
        self._helmholtz_used[key] = self.steps
        # drop operators unused for two steps (the SBDF1 start once SBDF2 runs): memory at large grids
        for old in [k for k, used in self._helmholtz_used.items() if used < self.steps - 1 and k in self._helmholtz]:
            for ks in self._helmholtz.pop(old):
                ks.matrix.destroy()
                ks.destroy()
            del self._helmholtz_used[old]
        if key not in self._helmholtz:
            solvers = []
            c = self.nu / a0
            for d in range(3):
                H = self.L[d].duplicate(copy=True)
                H.scale(-c)
                H.shift(1.0)               # Dirichlet rows of L are empty but for a zero diagonal: -> 1
                ks = KrylovSolver(self.PETSc, self.comm, "velocity",
                                  self.config["linear_solvers"].get("velocity"), defaults=self.velocity_defaults)
                ks.set_operator(H)
                solvers.append(ks)
            self._helmholtz[key] = solvers
        return self._helmholtz[key]

    # -- the time step -----------------------------------------------------------------------------------
    def step(self, dt: float) -> dict:
        """Advance u, p from t to t + dt [s]; returns iteration counts, residuals, CFL and divergence."""
        t_start = _time.perf_counter()
        dt = float(dt)
        t0 = _time.perf_counter()
        state = self._explicit_state()
        limits = self.stability_limits(state)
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
        first = self.N_prev is None or self.config["time_scheme"] == "sbdf1"
        if first:
            a0, a1, a2, b0, b1 = 1.0 / dt, -1.0 / dt, 0.0, 1.0, 0.0
        else:
            w = dt / self.dt_prev
            a0 = (1.0 + 2.0 * w) / ((1.0 + w) * dt)
            a1 = -(1.0 + w) / dt
            a2 = w * w / ((1.0 + w) * dt)
            b0, b1 = 1.0 + w, -w
        incremental = self.config["projection"] == "incremental"

        # explicit advection of u^n
        N_now = self.advection(state)
        t1 = _time.perf_counter()
        self.timers["advection"] += t1 - t0

        # implicit viscous predictor
        helm = self._helmholtz_solvers(a0)
        u_now = [self.u[d].getArray(readonly=True).copy() for d in range(3)]
        source = None if self.momentum_source is None else self.momentum_source(self, self.t + dt)
        its_u = []
        for d in range(3):
            rhs = -a1 * u_now[d] + b0 * N_now[d]
            if not first:
                rhs += -a2 * self.u_prev[d] + b1 * self.N_prev[d]
            if source is not None:
                rhs += source[d]
            if incremental:
                self.G[d].mult(self.p, self._tmp_f[d])
                rhs -= self._tmp_f[d].getArray(readonly=True)
            rhs = rhs / a0 + (self.nu / a0) * self.L_bc[d]
            rhs[self.dir_mask[d]] = self.dir_val[d][self.dir_mask[d]]
            self._rhs_u[d].setArray(rhs)
            self._ustar[d].setArray(u_now[d])           # warm start from u^n
            t_solve = helm[d].time_s
            its_u.append(helm[d].solve(self._rhs_u[d], self._ustar[d], warm_start=True))
            self.timers["velocity_solve"] += helm[d].time_s - t_solve
        t2 = _time.perf_counter()
        self.timers["diffusion"] += t2 - t1

        if self.body_forcing is not None:       # immersed-boundary hook: may modify u* in place
            self.body_forcing(self, self._ustar, dt, a0)
            t_forced = _time.perf_counter()
            self.timers["forcing"] += t_forced - t2
            t2 = t_forced

        # projection
        self._rhs_p.set(0.0)
        for d in range(3):
            self.D_proj[d].multAdd(self._ustar[d], self._rhs_p, self._rhs_p)
        self._rhs_p.scale(-a0)
        if not incremental:
            self.phi.copy(self.p)
        # warm start from the previous pressure (Chorin) or the previous increment (incremental), kept only
        # when its residual beats the zero guess: increments that decay (start-up, steady state) make the
        # previous one a bad guess. Measured: 8.5 -> 7.2 CG+MG iterations (Taylor-Green 64^2), 10 -> 9.2
        # (cavity 32^2).
        t_solve = self.pressure_ksp.time_s
        its_p = self.pressure_ksp.solve(self._rhs_p, self.phi, warm_start="if_better")
        self.timers["pressure_solve"] += self.pressure_ksp.time_s - t_solve
        for d in range(3):
            self.G[d].mult(self.phi, self._tmp_f[d])
            self._ustar[d].axpy(-1.0 / a0, self._tmp_f[d])
            self._ustar[d].copy(self.u[d])
        if incremental:
            self.p.axpy(1.0, self.phi)
        else:
            self.phi.copy(self.p)
        t3 = _time.perf_counter()
        self.timers["pressure"] += t3 - t2

        self.u_prev, self.N_prev, self.dt_prev = u_now, N_now, dt
        self.t += dt
        self.steps += 1
        umax = max(self.u[d].norm(self.PETSc.NormType.INFINITY) for d in range(3))
        if not np.isfinite(umax):
            raise UnstableStepError(f"fluid step {self.steps}: non-finite velocity (dt {dt:.3g} s, CFL was {cfl:.3g})")
        self.last_info = {
            "pressure_iterations": its_p, "pressure_residual": self.pressure_ksp.residual,
            "pressure_warm_start": self.pressure_ksp.warm_started,
            "velocity_iterations": its_u, "velocity_residuals": [h.residual for h in helm],
            "cfl": cfl, "dt_cfl": limits["dt_cfl"], "dt_diffusion": limits["dt_diffusion"],
        }
        log.info("fluid step %d t=%.6g: CFL %.3g, pressure its %d (res %.2e), velocity its %s",
                 self.steps, self.t, cfl, its_p, self.pressure_ksp.residual, its_u)
        self.timers["total"] += _time.perf_counter() - t_start
        return self.last_info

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

    # -- gathered fields (root rank) -----------------------------------------------------------------------
    def gather_fields(self):
        """Full face arrays of u, v, w [m/s] (shapes (nx+1, ny, nz) ...) and pressure [Pa] on rank 0
        (None elsewhere)."""
        out = []
        for d, vec in enumerate(list(self.u) + [self.p]):
            sc, seq = self.PETSc.Scatter.toZero(vec)
            sc.scatter(vec, seq, addv=False, mode=self.PETSc.ScatterMode.FORWARD)
            arr = seq.getArray(readonly=True).copy() if self.rank == 0 else None
            sc.destroy(); seq.destroy()
            out.append(arr)
        if self.rank != 0:
            return None
        cells = self.layout.cells
        faces = []
        for d in range(3):
            a = out[d].reshape(self.layout.faces(d))
            if self.bounds.periodic[d]:            # store the duplicate last face as the convention says
                a = np.concatenate([a, np.take(a, [0], axis=d)], axis=d)
            faces.append(a)
        return faces, self.rho * out[3].reshape(cells)

    def destroy(self) -> None:
        self.pressure_ksp.destroy()
        for solvers in self._helmholtz.values():
            for k in solvers:
                k.destroy()


def make_solver(config: dict, comm=None, body_forcing=None, momentum_source=None, points=None):
    """The uniform solver, or the AMR one when `refinement.levels` > 0 (points: (N, 3) [m] to refine
    around, e.g. the immersed surface)."""
    if int((config.get("refinement") or {}).get("levels", 0)) > 0:
        from .amr_solver import AMRNavierStokesSolver
        return AMRNavierStokesSolver(config, comm=comm, body_forcing=body_forcing,
                                     momentum_source=momentum_source, points=points)
    return NavierStokesSolver(config, comm=comm, body_forcing=body_forcing, momentum_source=momentum_source)


def _mpi_max():
    from mpi4py import MPI
    return MPI.MAX
