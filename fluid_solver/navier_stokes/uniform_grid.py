"""The uniform staggered (MAC) grid: one of the two discretisations the projection stepper holds
(discretisation.py describes what both provide; composite_grid.py is the refined one).

Each rank owns a slab of cells along x (grid.py, layout.py); u, v, w live on the faces, p at the cell
centres. G, D and the Laplacians L_d are the MAC operators of operators.py, assembled once; the explicit
advection reads padded patch arrays whose ghost layers come from PETSc scatters (exchange.py) and the
boundary rules (boundary.py); the pressure Poisson -D G is solved by CG with geometric multigrid on the
slab hierarchy (multigrid.py) or GAMG.
"""
from __future__ import annotations

import logging

import numpy as np

from .advection import advection_term
from .discretisation import mpi_max
from .explicit_terms import ExplicitTermsCache
from .exchange import GhostExchange
from .grid import GHOSTS, Hierarchy, slab_bounds
from .initial_conditions import face_coordinates, initial_state, taylor_green
from .layout import Layout
from .linear_solvers import KrylovSolver, parse_options
from .operators import dirichlet_faces, divergence_csr, gradient_csr, laplacian_csr, petsc_matrix, poisson_operator
from .probes import interpolation_csr

log = logging.getLogger(__name__)
MAX_DENSE_COARSE_CELLS = 2048   # largest coarsest multigrid level solved densely (SVD)


class UniformMAC(ExplicitTermsCache):
    """config: the fluid section with defaults; bounds: Boundaries; inlet: InletProfile or None."""
    #: the projection P = I - G (D G)^-1 D is symmetric (D = -G^T, uniform volumes): the IB projection
    #: uses CG (ib_projection.py)
    symmetric_projection = True

    velocity_defaults = None            # PETSc options of the (symmetric) Helmholtz solves: the defaults
    points = None                       # nothing to refine around: the grid never changes

    def __init__(self, config: dict, bounds, PETSc, comm, inlet=None):
        self.config, self.bounds, self.PETSc, self.comm = config, bounds, PETSc, comm
        mpi = comm.tompi4py()
        self.mpi, self.rank, self.size = mpi, mpi.Get_rank(), mpi.Get_size()
        self.grid = Hierarchy.uniform(config["domain"]["lower"], config["domain"]["upper"], config["base_cells"],
                                      self.size)
        self.x0, self.x1, self.dx = self.grid.x0, self.grid.x1, self.grid.base.dx
        cells = self.grid.base.domain_cells
        bounds_x = slab_bounds(cells[0], self.size)
        self.layout = lay = Layout(cells, bounds.periodic, (bounds_x[self.rank], bounds_x[self.rank + 1]),
                                   self.size, self.rank)
        # --- operators (assembled once) ---------------------------------------------------------------
        nc_own, nc_all = lay.n_owned_cells(), lay.n_cells
        self.G, self.D, self.L, self.L_bc, self.dir_mask, self.dir_val = [], [], [], [], [], []
        for d in range(3):
            nf_own, nf_all = lay.n_owned_faces(d), lay.n_faces(d)
            self.G.append(petsc_matrix(PETSc, comm, gradient_csr(lay, bounds, d, self.dx),
                                       (nf_own, nf_all), (nc_own, nc_all)))
            self.D.append(petsc_matrix(PETSc, comm, divergence_csr(lay, bounds, d, self.dx),
                                       (nc_own, nc_all), (nf_own, nf_all)))
            Lcsr, bvec = laplacian_csr(lay, bounds, d, self.dx)
            self.L.append(petsc_matrix(PETSc, comm, Lcsr, (nf_own, nf_all), (nf_own, nf_all)))
            mask, values = dirichlet_faces(lay, bounds, d)
            if d == 0 and inlet is not None:
                x, y, _ = self.face_coordinates(0)
                shape = self.face_shape(0)
                values, bvec = inlet.boundary_rows(x, y, self.x0[0], self.dx[0], values.reshape(shape),
                                                   bvec.reshape(shape))
                values, bvec = values.ravel(), bvec.ravel()
            self.L_bc.append(bvec)
            self.dir_mask.append(mask)
            self.dir_val.append(values)
        self.poisson = poisson_operator(self.D, self.G)
        self.D_proj = self.D          # uniform volumes: the per-volume divergence has a constant left null space
        self._setup_pressure_ksp(cells)
        self.exchange = GhostExchange(PETSc, lay, bounds, [G.createVecLeft() for G in self.G])

    def _setup_pressure_ksp(self, cells) -> None:
        PETSc, comm, lay = self.PETSc, self.comm, self.layout
        opts = self.config["linear_solvers"]
        self.pressure_ksp = KrylovSolver(PETSc, comm, "pressure", opts.get("pressure"),
                                         nullspace=self.bounds.pressure_has_null_space)
        interps = coarse_ops = None
        if self.pressure_ksp.wants_geometric_multigrid:
            from .multigrid import interpolations, rediscretised_operators
            levels = interpolations(PETSc, comm, self.bounds, cells, (lay.xlo, lay.xhi), self.size, self.rank)
            interps = [lev["P"] for lev in levels]
            if self.pressure_ksp.options.get("pc_mg_galerkin", "none") == "none":
                coarse_ops = rediscretised_operators(PETSc, comm, self.bounds, levels, self.x0, self.x1,
                                                     self.size, self.rank)
            user_keys = [k for k, _ in parse_options(opts.get("pressure") or "")]
            coarsest = int(np.prod(levels[-1]["cells"])) if levels else int(np.prod(cells))
            # The coarse solve is dense (SVD with the constant null space): a coarsest level that odd cell
            # counts left large would cost minutes to set up (measured: 14 min before step 1 on 30x30x25).
            too_coarse = self.bounds.pressure_has_null_space and coarsest > MAX_DENSE_COARSE_CELLS
            if (not interps or too_coarse) and "pc_type" not in user_keys:
                log.info("pressure: %s cells coarsen geometrically only to %d cells; using GAMG", cells, coarsest)
                self.pressure_ksp.options["pc_type"] = "gamg"
                interps = coarse_ops = None
        self.pressure_ksp.set_operator(self.poisson, interps, coarse_ops)

    # -- explicit terms ------------------------------------------------------------------------------------
    def _explicit_state(self, u) -> list:
        """What the explicit terms read: the padded patch arrays of u."""
        return self.padded_velocity(u)

    def _advection(self, state, scheme: str) -> list:
        """N(u^n) [m/s^2] on the owned faces of each component (flat arrays)."""
        nc = self.layout.patch_cells
        return [advection_term(state, d, nc, self.dx, GHOSTS, scheme)[self.owned_slice(d)].ravel()
                for d in range(3)]

    def _stability_limits(self, u, state, nu: float) -> dict:
        """Advective limit dt_cfl = 1 / max_cells(sum_d |u_d| / dx_d) [s] (cell-centred velocity) and the
        explicit-diffusion limit 1 / (2 nu sum 1/dx^2) [s] (informative: the viscous term is implicit)."""
        g, nc = GHOSTS, self.layout.patch_cells
        rate = np.zeros(nc)
        for d in range(3):
            s_lo = [slice(g, g + nc[a]) for a in range(3)]
            s_hi = list(s_lo)
            s_hi[d] = slice(g + 1, g + nc[d] + 1)
            rate += np.abs(0.5 * (state[d][tuple(s_lo)] + state[d][tuple(s_hi)])) / self.dx[d]
        inv = float(self.mpi.allreduce(float(rate.max(initial=0.0)), op=mpi_max()))
        dt_cfl = np.inf if inv == 0.0 else 1.0 / inv
        dt_diff = np.inf if nu == 0 else 1.0 / (2.0 * nu * float(np.sum(1.0 / self.dx ** 2)))
        return {"dt_cfl": dt_cfl, "dt_diffusion": dt_diff}

    # -- ghost exchange (exchange.py) ------------------------------------------------------------------
    def padded_velocity(self, vecs) -> list[np.ndarray]:
        """The three components [m/s] on this rank's patch with GHOSTS ghost layers, boundary rules applied."""
        return self.exchange.padded(vecs)

    def owned_slice(self, d: int) -> tuple:
        """Slice of a patch-interior face array of component d that this rank owns."""
        shape = self.layout.owned_face_box(d)[1]
        return tuple(slice(0, n) for n in shape)

    # -- face views (the immersed boundary, the forcing hooks) -------------------------------------------
    def face_shape(self, d: int) -> tuple:
        """Shape of this rank's face array of component d (the owned face box)."""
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

    def face_coordinates(self, d: int):
        """Broadcastable coordinate arrays [m] of the owned faces of component d."""
        return face_coordinates(self.layout, self.x0, self.dx, d)

    def immersed_box(self):
        """The `StaggeredBox` of this rank's slab of cells [xlo, xhi) x all y x all z (the immersed
        boundary's operators act on the owned faces of it)."""
        from ..immersed_boundary.grid import StaggeredBox
        lay = self.layout
        cells = np.asarray(lay.cells, dtype=np.int64)
        return StaggeredBox(self.x0, self.dx, [lay.xlo, 0, 0], [lay.xhi - 1, cells[1] - 1, cells[2] - 1], cells,
                            lay.periodic)

    def immersed_face_map(self):
        """None: the immersed boundary's owned-face layout is this grid's own numbering."""
        return None

    # -- initial conditions ------------------------------------------------------------------------------
    def taylor_green(self, t: float, U: float, k: float, nu: float):
        """Exact Taylor-Green velocity (owned faces, flat) and kinematic pressure (owned cells, flat) at t."""
        return taylor_green(self.layout, self.x0, self.dx, nu, t, U, k)

    def initial_state(self, spec: dict, nu: float):
        """(velocity per component (owned faces), kinematic pressure (owned cells), Taylor-Green (U, k) or
        None) of the case's `initial_condition`."""
        lay = self.layout
        return initial_state(spec, [lay.n_owned_faces(d) for d in range(3)], lay.n_owned_cells(),
                             self.x1[0] - self.x0[0], lambda t, U, k: self.taylor_green(t, U, k, nu))

    # -- diagnostics and output --------------------------------------------------------------------------
    def kinetic_energy(self, u, rho: float) -> float:
        """0.5 rho sum(u^2) dV [J] over the whole domain."""
        dv = float(np.prod(self.dx))
        s = sum(u[d].dot(u[d]) for d in range(3))
        return 0.5 * rho * s * dv

    def cell_counts(self) -> dict:
        n = int(np.prod(self.layout.cells))
        return {"levels": 0, "cells": n, "cells_uniform_equivalent": n}

    def probe_matrix(self, points: np.ndarray, d):
        """(points x unknowns) trilinear interpolation of component d (None: pressure), scipy CSR."""
        return interpolation_csr(points, self.x0, self.dx, self.layout.cells, self.layout.periodic, d)

    def gather_fields(self, u, p, rho: float):
        """Full face arrays of u, v, w [m/s] (shapes (nx+1, ny, nz) ...) and pressure [Pa] on rank 0
        (None elsewhere). Collective."""
        out = []
        for vec in list(u) + [p]:
            sc, seq = self.PETSc.Scatter.toZero(vec)
            sc.scatter(vec, seq, addv=False, mode=self.PETSc.ScatterMode.FORWARD)
            arr = seq.getArray(readonly=True).copy() if self.rank == 0 else None
            sc.destroy(); seq.destroy()
            out.append(arr)
        if self.rank != 0:
            return None
        faces = []
        for d in range(3):
            a = out[d].reshape(self.layout.faces(d))
            if self.bounds.periodic[d]:            # store the duplicate last face as the convention says
                a = np.concatenate([a, np.take(a, [0], axis=d)], axis=d)
            faces.append(a)
        return faces, rho * out[3].reshape(self.layout.cells)

    def field_writer(self, folder):
        """The XDMF/HDF5 writer of the fields (rank 0; None elsewhere)."""
        if self.rank != 0:
            return None
        from .fields import FieldWriter
        return FieldWriter(folder, self.x0, self.dx, self.layout.cells)

    def write_fields(self, writer, u, p, rho: float, t: float, steps: int) -> None:
        """Gather and write the fields (collective; `writer` is None off rank 0)."""
        gathered = self.gather_fields(u, p, rho)
        if writer is not None and gathered is not None:
            faces, pressure = gathered
            writer.write(t, steps, faces, pressure)

    # -- refinement: none ----------------------------------------------------------------------------------
    def regrid_due(self, steps: int, positions=None) -> bool:
        return False

    def regrid(self, u, points=None, half_support=None, move_state: bool = True):
        """The uniform grid never changes: None (nothing to move)."""
        return None

    def destroy(self) -> None:
        self.pressure_ksp.destroy()
