"""The composite grid of a structured AMR hierarchy: the refined discretisation the projection stepper
holds (discretisation.py describes what both provide; uniform_grid.py is the uniform one).

The step itself is the stepper's (solver.py: SBDF2, implicit viscous predictor, incremental projection);
this module supplies its operators on the composite grid of `amr/` (docs/amr.md):

* unknowns: pressure on the leaf cells (LeafNumbering), face velocities per component (CompositeMAC; at a
  coarse-fine interface the fine faces are the unknowns, the coarse face is their mean);
* projection: G from CompositeMAC, the flux-form divergence D_proj (sum of outward A u), Poisson
  -sum_d D_proj,d G_d (= -M of CompositePoisson), so u - G phi / a0 is discretely divergence-free on the
  composite grid; preconditioner: the composite multigrid (amr/composite_mg.py) under GMRES (M is not
  symmetric);
* viscous predictor and advection: per-level stencils whose neighbours come from
  amr/composite_faces.FaceValues (coarse-fine ghosts by cubic/quadratic interpolation, covered faces by
  restriction); the Barton/TVD face reconstruction is the uniform grid's, vectorised over all faces of
  all levels at once (advection.face_value);
* one dt for all levels (no subcycling, as IBAMR and incflo);
* `regrid`: a new hierarchy around the Lagrangian points (and the case's static `regions`, and the
  vorticity), with the conservative cell transfer and the divergence-preserving face transfer
  (amr/transfer.py) to move the stepper's state, and every operator and KSP rebuilt: only then.

Each rank owns the boxes `balance` gave it (cell-count balanced); vectors and matrices are distributed by
that ownership (rank-major numbering), so results do not depend on the rank count beyond solver tolerance.
"""
from __future__ import annotations

import logging
from typing import Callable, NamedTuple

import numpy as np
import scipy.sparse as sp

from .advection import face_value
from .amr import boxes as bx
from .amr.composite_faces import SELF_OFFSETS, FaceValues, cross_offsets
from .amr.composite_fluxes import InterfaceFluxes
from .amr.composite_fluxes import laplacian as conservative_laplacian
from .amr.composite_mac import CompositeMAC
from .amr.composite_mg import DEFAULT_PRESSURE_OPTIONS
from .amr.composite_poisson import CompositePoisson
from .amr.hierarchy import AMRHierarchy, build_hierarchy
from .amr.leaves import LeafNumbering
from .amr.regrid import RefinementConfig
from .amr.tagging import merge_tags, surface_tags
from .discretisation import mpi_max
from .explicit_terms import ExplicitTermsCache
from .initial_conditions import initial_state
from .linear_solvers import KrylovSolver
from .operators import petsc_matrix, poisson_operator
from .schema import viscous_layer_fraction

log = logging.getLogger(__name__)

#: composite operators are nonsymmetric (coarse-fine ghosts): right-preconditioned GMRES, so the residual
#: norm is the unpreconditioned one as on the uniform grid. Flexible GMRES: it keeps each M^-1 v_k, so the
#: solution needs no further V-cycle, where GMRES applies M^-1 once more to the combined basis vector at
#: the end of every solve (11 V-cycles instead of 12 for a 1e-10 solve of 11 iterations; the IB projection's
#: inner solves take 2-7). Measured on the seed spool late in the pluck: 2.79 s per step against 3.37 s,
#: with the same iterations (docs/fsi.md)
#: smoother: one SOR sweep (amr/composite_mg.DEFAULT_PRESSURE_OPTIONS, measured 1.6-1.8x the uniform DMDA
#: multigrid per unknown, docs/amr.md)
#: the Krylov method and smoother are composite_mg's recommendation (one place to change them); the coarse
#: solve is linear_solvers' (redundant LU across the ranks), not its serial LU
PRESSURE_DEFAULTS = " ".join([f"-{key} {DEFAULT_PRESSURE_OPTIONS[key]}" for key in (
    "ksp_type", "ksp_norm_type", "mg_levels_ksp_type", "mg_levels_pc_type", "mg_levels_ksp_max_it")]
    + ["-ksp_pc_side right -pc_type mg -ksp_rtol 1e-10"])
VELOCITY_DEFAULTS = "-ksp_type gmres -ksp_pc_side right -pc_type jacobi -ksp_rtol 1e-10 -ksp_atol 1e-12"


def _unit(a: int) -> np.ndarray:
    e = np.zeros(3, dtype=np.int64)
    e[a] = 1
    return e


def region_tags(regions, x0, base_dx, base_cells, levels: int) -> list:
    """Tags per level (l < levels) of the cells whose centres lie in the static `regions`
    [{lower: [m, m, m], upper: [m, m, m]}]."""
    out = []
    for l in range(levels):
        dx = np.asarray(base_dx) / 2 ** l
        n = np.asarray(base_cells) * 2 ** l
        parts = [np.zeros((0, 3), dtype=np.int64)]
        for r in regions or []:
            lo = np.ceil((np.asarray(r["lower"], float) - x0) / dx - 0.5).astype(np.int64)
            hi = np.floor((np.asarray(r["upper"], float) - x0) / dx - 0.5).astype(np.int64)
            lo, hi = np.maximum(lo, 0), np.minimum(hi, n - 1)
            if np.all(hi >= lo):
                parts.append(bx.cells_of(np.array([lo, hi])[None]))
        out.append(merge_tags(*parts))
    return out


class GridTransfer(NamedTuple):
    """What a regrid gives the stepper to move its state: faces([3 owned arrays]) -> [3 owned arrays] and
    cells(owned array) -> owned array, from the old grid's numbering to the new one's; both None when the
    state is not moved (before the first step: the stepper sets the initial condition again)."""
    faces: Callable | None
    cells: Callable | None


class CompositeGrid(ExplicitTermsCache):
    """config: the fluid section with defaults; bounds: Boundaries; points: (N, 3) Lagrangian points [m]
    to refine around (None: only the static `refinement.regions` and the vorticity); `regrid` moves the
    refinement later."""
    #: the projection is not symmetric (divergence and gradient are not adjoint across coarse-fine
    #: interfaces): the IB projection uses GMRES (ib_projection.py)
    symmetric_projection = False

    velocity_defaults = VELOCITY_DEFAULTS      # the composite Helmholtz operators are nonsymmetric

    def __init__(self, config: dict, bounds, PETSc, comm, points=None):
        self.config, self.bounds, self.PETSc, self.comm = config, bounds, PETSc, comm
        mpi = comm.tompi4py()
        self.mpi, self.rank, self.size = mpi, mpi.Get_rank(), mpi.Get_size()
        self.points = None if points is None else np.asarray(points, dtype=float).reshape(-1, 3)
        self.half_support = 1.5          # IB kernel half-width in finest cells (roma3); `regrid` may set it
        self.refinement = RefinementConfig.from_case(config["refinement"])
        self.vorticity_fraction = viscous_layer_fraction(config)
        self.x0 = np.asarray(config["domain"]["lower"], float)
        self.x1 = np.asarray(config["domain"]["upper"], float)
        self.hierarchy = self._make_hierarchy()
        self.dx = self.hierarchy.levels[0].dx           # base spacing [m]
        self._assemble()

    # -- hierarchy ---------------------------------------------------------------------------------------
    def _make_hierarchy(self, tags=None):
        """The hierarchy from `tags` (default: `_tags()`, the points and regions)."""
        ref = self.refinement
        base = np.asarray(self.config["base_cells"], dtype=np.int64)
        periodic = tuple(self.bounds.periodic)
        tags = self._tags() if tags is None else tags
        if ref.levels == 0 or not any(t.shape[0] for t in tags):
            return AMRHierarchy.from_boxes(self.x0, self.x1, base, [], periodic, n_ranks=self.size)
        return build_hierarchy(self.x0, self.x1, base, tags, ref.efficiency, periodic, self.size,
                               max_box_size=ref.max_box_size, min_box_size=ref.min_box_size)

    def _tags(self, u=None) -> list:
        """Per level l < levels, the level-l cells to refine: around the points, the regions and (with u,
        the current velocity Vecs) the vorticity."""
        ref = self.refinement
        base = np.asarray(self.config["base_cells"], dtype=np.int64)
        base_dx = (self.x1 - self.x0) / base
        periodic = tuple(self.bounds.periodic)
        tags = region_tags(ref.regions, self.x0, base_dx, base, ref.levels)
        if self.points is not None and self.points.size:
            near = surface_tags(self.points, self.x0, base_dx, base, ref.levels, self.half_support,
                                ref.buffer_cells, periodic=periodic)
            tags = [merge_tags(a, b) for a, b in zip(tags, near)]
        if self.follows_vorticity and u is not None:
            tags = [merge_tags(a, b) for a, b in zip(tags, self._vorticity_tags(ref, u))]
        return tags

    def covers(self, tags) -> bool:
        """Whether the current hierarchy refines every tagged cell (tags[l]: level-l cells whose children
        must exist). Levels are unions of refined parents, so one child per tagged cell decides."""
        levels = self.hierarchy.levels
        for l, t in enumerate(tags):
            if t.shape[0] == 0:
                continue
            if l + 1 >= len(levels) or not bx.contains_points(levels[l + 1].boxes, 2 * t).all():
                return False
        return True

    def boxes_state(self) -> dict[str, np.ndarray]:
        """The hierarchy's boxes and owners per refined level, for a checkpoint: a grid that followed the
        vorticity cannot be rebuilt from the points alone (`adopt_boxes`)."""
        out = {}
        for lev in self.hierarchy.levels[1:]:
            out[f"amr_boxes{lev.index}"] = np.asarray(lev.boxes, dtype=np.int64)
            out[f"amr_ranks{lev.index}"] = np.asarray(lev.ranks, dtype=np.int64)
        return out

    def adopt_boxes(self, arrays: dict, points=None) -> None:
        """Rebuild on the boxes and owners of `boxes_state` (a restart, before the state is set); points:
        the Lagrangian points the refinement was made around [m]."""
        if points is not None:
            self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        base = np.asarray(self.config["base_cells"], dtype=np.int64)
        periodic = tuple(self.bounds.periodic)
        fine = []
        while f"amr_boxes{len(fine) + 1}" in arrays:
            fine.append(np.asarray(arrays[f"amr_boxes{len(fine) + 1}"], dtype=np.int64))
        h = AMRHierarchy.from_boxes(self.x0, self.x1, base, fine, periodic, n_ranks=self.size)
        for lev in h.levels[1:]:     # the saved order and owners, not a new balance (a restart has the same ranks)
            lev.boxes = bx.as_boxes(fine[lev.index - 1])
            lev.ranks = np.asarray(arrays[f"amr_ranks{lev.index}"], dtype=np.int64)
        self.destroy()
        self.hierarchy = h
        self._assemble()

    @property
    def follows_vorticity(self) -> bool:
        """Whether regrids tag by the vorticity (an absolute threshold or a fraction of the largest)."""
        return self.refinement.vorticity_threshold is not None or self.vorticity_fraction is not None

    def _vorticity_tags(self, ref, u) -> list:
        """Tags per level where |curl u| of the current field exceeds refinement.vorticity_threshold [1/s]
        or vorticity_fraction of its largest value on the grid: a leaf of level L < levels tags itself, a
        finest-level leaf tags its parent (so it stays refined); build_hierarchy adds the coarser levels'
        tags that nesting needs. A tagged coarse leaf is refined by one level per regrid, so a band reaches
        the finest level after `levels` regrids."""
        from .amr.output import vorticity_magnitude
        velocity = self._all(self.cell_velocity(u).ravel()).reshape(-1, 3)
        omega = vorticity_magnitude(self.leaves, velocity)
        hot = np.zeros(omega.shape, dtype=bool)
        if ref.vorticity_threshold is not None:
            hot |= omega > ref.vorticity_threshold
        peak = float(omega.max()) if omega.size else 0.0
        if self.vorticity_fraction is not None and peak > 0.0:
            hot |= omega > self.vorticity_fraction * peak
        level = self.leaves.level_of()
        centres = self.leaves.centres()

        def cells(L, sel):           # level-L indices of the leaves sel (by their centres)
            return np.floor((centres[sel] - self.x0) / self.hierarchy.levels[L].dx).astype(np.int64)

        out = []
        for l in range(ref.levels):
            parts = [np.zeros((0, 3), dtype=np.int64)]
            if l < self.hierarchy.n_levels and (hot & (level == l)).any():
                parts.append(cells(l, hot & (level == l)))
            if l + 1 == ref.levels and l + 1 < self.hierarchy.n_levels and (hot & (level == l + 1)).any():
                parts.append(cells(l + 1, hot & (level == l + 1)) // 2)
            out.append(merge_tags(*parts))
        return out

    @property
    def finest_dx(self) -> np.ndarray:
        """(3,) grid spacing of the finest level [m]."""
        return self.hierarchy.levels[-1].dx

    def _rank_arg(self):
        return self.rank if self.size > 1 else None

    def _assemble(self) -> None:
        """Every operator and KSP of the current hierarchy (start-up and after each regrid)."""
        self.forget_explicit_terms()
        PETSc, comm, r = self.PETSc, self.comm, self._rank_arg()
        h = self.hierarchy
        self.leaves = lv = LeafNumbering(h)
        self.cp = CompositePoisson(lv, self.bounds)
        self.mac = mac = CompositeMAC(self.cp)
        self.face_values = fv = FaceValues(mac, self.bounds)
        c_lo, c_hi = (int(x) for x in lv.rank_ranges[self.rank])
        self.cell_range = (c_lo, c_hi)
        nc_own, nc_all = c_hi - c_lo, lv.n
        self.volumes = lv.volumes()[c_lo:c_hi]
        dxs = np.stack([lev.dx for lev in h.levels])
        self.face_range = [mac.face_range(d, self.rank) for d in range(3)]
        self.G, self.D, self.D_proj, self.L, self.L_bc, self.dir_mask, self.dir_val = [], [], [], [], [], [], []
        self._adv, self._cell_avg, self.face_dx = [], [], []
        self.interface_fluxes, self._reflux = [], []
        for d in range(3):
            f_lo, f_hi = self.face_range[d]
            nf_own, nf_all = f_hi - f_lo, mac.n_faces(d)
            fsz, csz = (nf_own, nf_all), (nc_own, nc_all)
            self.G.append(petsc_matrix(PETSc, comm, mac.gradient_csr(d, r if r is not None else 0), fsz, csz))
            Dflux = mac.divergence_flux_csr(d, r if r is not None else 0)
            self.D_proj.append(petsc_matrix(PETSc, comm, Dflux, csz, fsz))
            self.D.append(petsc_matrix(PETSc, comm, sp.diags(1.0 / self.volumes) @ Dflux, csz, fsz))
            fluxes = InterfaceFluxes(fv, d, r)
            self.interface_fluxes.append(fluxes)
            Lcsr, b = conservative_laplacian(fv, fluxes, d, r)
            self.L.append(petsc_matrix(PETSc, comm, Lcsr, fsz, fsz))
            reflux = {}
            for key, (rows, R, covered) in fluxes.reflux.items():
                n_rows = int(self.mpi.allreduce(rows.size))
                M = petsc_matrix(PETSc, comm, R, (rows.size, n_rows), fsz)
                reflux[key] = (rows, M, covered, M.createVecLeft())
            self._reflux.append((reflux, self.L[-1].createVecRight()))
            self.L_bc.append(b)
            level = mac.faces[d]["level"][f_lo:f_hi]
            self.face_dx.append(dxs[level])
            mask = mac.prescribed_faces(d)[f_lo:f_hi]
            values = np.zeros(nf_own)
            idx = mac.faces[d]["idx"][f_lo:f_hi]
            if not self.bounds.periodic[d]:
                top = h.levels[0].cells[d] * 2 ** level
                for side, at in ((0, idx[:, d] == 0), (1, idx[:, d] == top)):
                    kind, val = self.bounds.bc[d][side].component(d, d)
                    if kind == "dirichlet":
                        values[at] = val
            self.dir_mask.append(mask)
            self.dir_val.append(values)
            # advection: u_d at the 12 offsets, and u_e (e != d) at 4 offsets each
            blocks = {}
            for c in range(3):
                # u_d also at +-4 along d: the coarse-spacing flux of the stretched interface CVs
                offs = SELF_OFFSETS + [tuple(4 * _unit(d)), tuple(-4 * _unit(d))] if c == d else cross_offsets(d, c)
                W, k = fv.neighbour_matrix(d, c, offs, r)
                n_c = mac.n_faces(c)
                lo_c, hi_c = self.face_range[c]
                M = petsc_matrix(PETSc, comm, W, (len(offs) * nf_own, len(offs) * nf_all), (hi_c - lo_c, n_c))
                blocks[c] = (M, k.reshape(len(offs), nf_own), M.createVecLeft())
            self._adv.append(blocks)
            A, k = fv.cell_average(d, r)
            M = petsc_matrix(PETSc, comm, A, csz, fsz)
            self._cell_avg.append((M, k, M.createVecLeft()))
        self.cell_dx = np.repeat(dxs[lv.box_level], bx.volume(lv.boxes), axis=0)[c_lo:c_hi]
        self.poisson = poisson_operator(self.D_proj, self.G)     # flux form: -M of CompositePoisson
        self._setup_pressure_ksp(self.poisson)

    def _setup_pressure_ksp(self, A) -> None:
        PETSc, comm = self.PETSc, self.comm
        opts = self.config["linear_solvers"]
        self.pressure_ksp = KrylovSolver(PETSc, comm, "pressure", opts.get("pressure"),
                                         nullspace=self.bounds.pressure_has_null_space, defaults=PRESSURE_DEFAULTS)
        interps = coarse = None
        if self.pressure_ksp.wants_geometric_multigrid:
            from .amr.composite_mg import levels
            mats, Ps, sizes = levels(self.hierarchy, self.bounds, rank=self._rank_arg())
            if len(mats) < 2:
                self.pressure_ksp.options["pc_type"] = "gamg"
            else:
                interps = [petsc_matrix(PETSc, comm, P, sizes[i], sizes[i + 1]) for i, P in enumerate(Ps)]
                coarse = [petsc_matrix(PETSc, comm, M, n, n) for M, n in zip(mats[1:], sizes[1:])]
                self.pressure_ksp.options.setdefault("pc_mg_galerkin", "none")
        self.pressure_ksp.set_operator(A, interps, coarse)

    # -- explicit terms ----------------------------------------------------------------------------------
    def _explicit_state(self, u):
        """What the explicit terms read: the face Vecs u and copies of their owned values."""
        return u, [u[d].getArray(readonly=True).copy() for d in range(3)]

    def _gathered(self, d: int, c: int, u):
        M, k, out = self._adv[d][c]
        M.mult(u[c], out)
        return out.getArray(readonly=True).reshape(k.shape) + k

    def _advection(self, state, scheme: str) -> list:
        """N_d = -div(u_d u) on every face unknown of every level: the uniform grid's fluxes, with the
        neighbours from FaceValues (see module docstring)."""
        u, values = state
        N = []
        for d in range(3):
            ud = values[d]
            Y = self._gathered(d, d, u)
            flux = {}
            for e in range(3):
                m2, m1, p1, p2 = Y[4 * e: 4 * e + 4]
                if e == d:
                    vel_p, vel_m = 0.5 * (ud + p1), 0.5 * (m1 + ud)
                else:
                    Z = self._gathered(d, e, u)
                    vel_p, vel_m = 0.5 * (Z[0] + Z[1]), 0.5 * (Z[2] + Z[3])
                flux[(e, 1)] = vel_p * face_value(m1, ud, p1, p2, vel_p, scheme)
                flux[(e, -1)] = vel_m * face_value(m2, m1, ud, p1, vel_m, scheme)
            self._conservative_fluxes(d, ud, Y, flux, scheme)
            Nd = np.zeros_like(ud)
            length = self.interface_fluxes[d].length
            for e in range(3):
                Nd -= (flux[(e, 1)] - flux[(e, -1)]) / (self.face_dx[d][:, e] * (length if e == d else 1.0))
            N.append(Nd)
        return N

    def _conservative_fluxes(self, d: int, ud, Y, flux, scheme: str) -> None:
        """Stretched interface CVs take the coarse-spacing flux on their coarse side; coarse CV faces on an
        interface take the overlap-weighted fine fluxes (amr/composite_fluxes.py). In place on `flux`."""
        fl = self.interface_fluxes[d]
        m2, p2, p4, m4 = Y[4 * d], Y[4 * d + 3], Y[12], Y[13]
        rows = fl.stretch[-1]
        if rows.size:
            vel = 0.5 * (m2[rows] + ud[rows])
            flux[(d, -1)][rows] = vel * face_value(m4[rows], m2[rows], ud[rows], p2[rows], vel, scheme)
        rows = fl.stretch[1]
        if rows.size:
            vel = 0.5 * (ud[rows] + p2[rows])
            flux[(d, 1)][rows] = vel * face_value(m2[rows], ud[rows], p2[rows], p4[rows], vel, scheme)
        reflux, vec = self._reflux[d]
        for (e, s_c), (rows, M, covered, out) in reflux.items():
            vec.setArray(flux[(e, -s_c)])            # fine fluxes on the other side of the interface
            M.mult(vec, out)
            own = flux[(e, s_c)]
            own[rows] = out.getArray(readonly=True) + (1.0 - covered) * own[rows]

    def cell_velocity(self, u) -> np.ndarray:
        """(owned leaf cells, 3) cell-centred velocity [m/s] of the face Vecs u."""
        out = []
        for d in range(3):
            M, k, vec = self._cell_avg[d]
            M.mult(u[d], vec)
            out.append(vec.getArray(readonly=True) + k)
        return np.stack(out, axis=1)

    def _stability_limits(self, u, state, nu: float) -> dict:
        """Advective limit dt_cfl = 1 / max_leaves(sum_d |u_d| / dx_d) [s] (cell-centred velocity, each
        leaf's own spacing) and the explicit-diffusion limit of the finest level [s] (informative)."""
        rate = np.sum(np.abs(self.cell_velocity(u)) / self.cell_dx, axis=1)
        inv = float(self.mpi.allreduce(float(rate.max(initial=0.0)), op=mpi_max()))
        dt_cfl = np.inf if inv == 0.0 else 1.0 / inv
        finest = self.finest_dx
        dt_diff = np.inf if nu == 0 else 1.0 / (2.0 * nu * float(np.sum(1.0 / finest ** 2)))
        return {"dt_cfl": dt_cfl, "dt_diffusion": dt_diff}

    # -- face views, initial conditions ------------------------------------------------------------------
    def face_shape(self, d: int) -> tuple:
        """(owned face unknowns of component d,): the face arrays are flat on the composite grid."""
        return (self.face_range[d][1] - self.face_range[d][0],)

    def face_coordinates(self, d: int):
        """(x, y, z) [m] of the owned face unknowns of component d (flat arrays)."""
        lo, hi = self.face_range[d]
        xyz = self.mac.face_centres(d)[lo:hi]
        return xyz[:, 0], xyz[:, 1], xyz[:, 2]

    def face_array(self, vec, d: int) -> np.ndarray:
        """Writable numpy view of a face Vec of component d (flat)."""
        return vec.getArray()

    def cell_centres(self) -> np.ndarray:
        lo, hi = self.cell_range
        return self.leaves.centres()[lo:hi]

    def taylor_green(self, t: float, U: float, k: float, nu: float):
        """Exact Taylor-Green velocity (owned faces) and kinematic pressure (owned leaves) at t."""
        decay = np.exp(-2.0 * nu * k * k * t)
        x, y, _ = self.face_coordinates(0)
        u = -U * np.cos(k * (x - self.x0[0])) * np.sin(k * (y - self.x0[1])) * decay
        x, y, _ = self.face_coordinates(1)
        v = U * np.sin(k * (x - self.x0[0])) * np.cos(k * (y - self.x0[1])) * decay
        c = self.cell_centres()
        p = -0.25 * U * U * (np.cos(2 * k * (c[:, 0] - self.x0[0])) + np.cos(2 * k * (c[:, 1] - self.x0[1]))) * decay ** 2
        return [u, v, np.zeros(self.face_shape(2)[0])], p

    def initial_state(self, spec: dict, nu: float):
        """(velocity per component, kinematic pressure, Taylor-Green (U, k) or None) of `initial_condition`."""
        faces = [self.face_shape(d)[0] for d in range(3)]
        cells = self.cell_range[1] - self.cell_range[0]
        return initial_state(spec, faces, cells, self.x1[0] - self.x0[0],
                             lambda t, U, k: self.taylor_green(t, U, k, nu))

    # -- diagnostics -------------------------------------------------------------------------------------
    def face_volumes(self, d: int) -> np.ndarray:
        """(owned faces,) control-volume volume [m^3] of each face unknown of component d (the level's cell
        volume; 1.5 x on the stretched interface faces, amr/composite_fluxes.py)."""
        return np.prod(self.face_dx[d], axis=1) * self.interface_fluxes[d].length

    def kinetic_energy(self, u, rho: float) -> float:
        """0.5 rho sum_faces u^2 V_f [J] (V_f = the cell volume of the face's level)."""
        local = sum(float(np.sum(u[d].getArray(readonly=True) ** 2 * self.face_volumes(d))) for d in range(3))
        from mpi4py import MPI
        return 0.5 * rho * float(self.mpi.allreduce(local, op=MPI.SUM))

    def cell_counts(self) -> dict:
        """{levels, cells (leaf cells), cells_per_level, cells_uniform_equivalent (at the finest spacing)}."""
        h = self.hierarchy
        finest = h.levels[-1].cells
        return {"levels": h.n_levels - 1, "cells": int(self.leaves.n), "cells_per_level": h.cell_counts(),
                "cells_uniform_equivalent": int(np.prod(finest)), "boxes_per_level": [int(l.boxes.shape[0]) for l in h.levels]}

    # -- the immersed boundary on the finest level ----------------------------------------------------------
    def immersed_box(self):
        """The finest level's whole index space as one `StaggeredBox` (never allocated: the IB operators are
        remapped onto the finest face unknowns by `immersed_face_map`)."""
        from ..immersed_boundary.grid import StaggeredBox
        lev = self.hierarchy.levels[-1]
        return StaggeredBox(self.x0, lev.dx, [0, 0, 0], lev.cells - 1, lev.cells, self.bounds.periodic)

    def immersed_face_map(self):
        """Per component (to_unknown, n_owned) for immersed_boundary.operators.remap_faces: raveled face
        index of the finest level (owned-face layout of `immersed_box`) -> this rank's face unknown or -1."""
        l = self.hierarchy.n_levels - 1
        maps = []
        for d in range(3):
            counts = self.mac.level_face_counts(l, d)
            lo, hi = self.face_range[d]

            def to_unknown(raveled, d=d, counts=counts, lo=lo, hi=hi):
                idx = np.stack(np.unravel_index(raveled, tuple(int(c) for c in counts)), axis=1)
                num = self.mac.lookup(l, d, idx)
                return np.where((num >= lo) & (num < hi), num - lo, -1)
            maps.append((to_unknown, hi - lo))
        return maps

    # -- probes ------------------------------------------------------------------------------------------
    def probe_matrix(self, points: np.ndarray, d) -> sp.csr_matrix:
        """(points x unknowns) interpolation of component d (None: pressure) on the finest level holding
        each point: trilinear over that level's values (FaceValues for faces; leaf/covered/parent value
        for cells)."""
        from .probes import interpolation_csr
        h = self.hierarchy
        n_cols = self.mac.n_faces(d) if d is not None else self.leaves.n
        out = sp.lil_matrix((points.shape[0], n_cols))
        for i, x in enumerate(points):
            level = 0
            for l in range(h.n_levels - 1, -1, -1):
                cell = np.floor((x - self.x0) / h.levels[l].dx).astype(np.int64)
                cell = np.clip(cell, 0, h.levels[l].cells - 1)
                if self.leaves.in_level(l, cell[None])[0]:
                    level = l
                    break
            lev = h.levels[level]
            row = interpolation_csr(x[None], self.x0, lev.dx, tuple(int(c) for c in lev.cells), self.bounds.periodic, d)
            counts = list(lev.cells)
            if d is not None and not self.bounds.periodic[d]:
                counts[d] += 1
            cols = row.indices
            idx = np.stack(np.unravel_index(cols, counts), axis=1)
            if d is not None:
                W, _ = self.face_values.matrix(level, d, idx)
            else:
                W = self._cell_value_matrix(level, idx)
            out[i] = sp.csr_matrix(row.data[None]) @ W
        return out.tocsr()

    def _cell_value_matrix(self, l: int, idx) -> sp.csr_matrix:
        lv = self.leaves
        inside = lv.in_level(l, idx)
        R, C, W = [], [], []
        if inside.any():
            r, c, w = lv.value_stencil(l, idx[inside])
            R.append(np.nonzero(inside)[0][r]); C.append(c); W.append(w)
        if (~inside).any():
            sub = self._cell_value_matrix(l - 1, idx[~inside] // 2).tocoo()
            R.append(np.nonzero(~inside)[0][sub.row]); C.append(sub.col); W.append(sub.data)
        return sp.csr_matrix((np.concatenate(W), (np.concatenate(R), np.concatenate(C))), shape=(idx.shape[0], lv.n))

    # -- output ------------------------------------------------------------------------------------------
    def gather_leaf_fields(self, u, p, rho: float):
        """(cell velocity (leaves, 3) [m/s], pressure (leaves,) [Pa]) of all leaf cells on rank 0 (None
        elsewhere). Collective."""
        vel = self.cell_velocity(u)
        p = p.getArray(readonly=True).copy()
        if self.size > 1:
            vel_all = self.mpi.gather(vel, root=0)
            p_all = self.mpi.gather(p, root=0)
            if self.rank != 0:
                return None
            vel, p = np.concatenate(vel_all), np.concatenate(p_all)
        return vel, rho * p

    def field_writer(self, folder):
        """The per-output HDF5 + XDMF writer of the leaf fields (rank 0; None elsewhere)."""
        if self.rank != 0:
            return None
        from .amr.output import AMRFieldWriter
        return AMRFieldWriter(folder, self.hierarchy, self.leaves, self.mac)

    def write_fields(self, writer, u, p, rho: float, t: float, steps: int) -> None:
        """Gather and write the leaf fields on the current hierarchy (collective; `writer` None off rank 0)."""
        gathered = self.gather_leaf_fields(u, p, rho)
        if writer is not None and gathered is not None:
            from .amr.output import vorticity_magnitude
            velocity, pressure = gathered
            writer.set_grid(self.hierarchy, self.leaves, self.mac)
            writer.write(t, steps, {"velocity": velocity, "pressure": pressure,
                                    "vorticity_magnitude": vorticity_magnitude(self.leaves, velocity)})

    # -- regridding --------------------------------------------------------------------------------------
    def _all(self, vec_or_array) -> np.ndarray:
        """The whole (all ranks) vector from this rank's part (rank-major numbering)."""
        a = np.asarray(vec_or_array.getArray(readonly=True) if hasattr(vec_or_array, "getArray") else vec_or_array)
        if self.size == 1:
            return np.array(a, dtype=float)
        return np.concatenate(self.mpi.allgather(np.array(a, dtype=float)))

    def moved_past_buffer(self, positions) -> bool:
        """A surface point (positions (N, 3) [m]) moved regrid_fraction * buffer_cells finest cells since
        the last regrid."""
        if self.points is None or positions is None or self.points.shape != positions.shape:
            return False
        h = float(np.min(self.finest_dx))
        limit = self.refinement.regrid_fraction * self.refinement.buffer_cells * h
        return bool(np.max(np.abs(positions - self.points)) > limit)

    def regrid_due(self, steps: int, positions=None) -> bool:
        """Whether to regrid before step steps + 1: every regrid_interval steps around a body (positions:
        its surface points now [m]) or when it moved past the buffer; without a body only when the
        vorticity criterion can move the refinement (the regions stay)."""
        ref = self.refinement
        if steps == 0:
            return False
        if positions is None:
            return self.follows_vorticity and steps % ref.regrid_interval == 0
        return steps % ref.regrid_interval == 0 or self.moved_past_buffer(positions)

    def regrid(self, u, points=None, half_support=None, move_state: bool = True):
        """A new hierarchy around `points` (N, 3) [m] (None: keep the current points; half_support: the
        IB kernel's half-width in finest cells, None: keep), the current velocity u (face Vecs, for the
        vorticity criterion). None when the boxes come out the same (nothing changes); otherwise every
        operator and KSP is rebuilt on the new grid and the `GridTransfer` from the old numbering is
        returned (without maps when not move_state)."""
        from .amr.transfer import cell_transfer, face_offsets, face_transfer
        if points is not None:
            self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        if half_support is not None:
            self.half_support = float(half_support)
        tags = self._tags(u)
        if self.hierarchy.n_levels > 1 and self.covers(tags):
            # the refined region still holds every tag: no rebuild (a hysteresis: a vorticity band that
            # changes with the phase of an oscillation does not rebuild the grid at every regrid)
            return None
        new_h = self._make_hierarchy(tags=tags)
        old_h = self.hierarchy
        if (new_h.n_levels == old_h.n_levels and all(
                a.boxes.shape == b.boxes.shape and np.array_equal(a.boxes, b.boxes) and np.array_equal(a.ranks, b.ranks)
                for a, b in zip(new_h.levels, old_h.levels))):
            return None
        if not move_state:
            # (transferring the initial condition instead of setting it again would prolong through every
            # new level at once: the stencil of a face three levels up has ~24^3 entries, which exhausted
            # the memory at 6e5 cells)
            self.destroy()
            self.hierarchy = new_h
            self._assemble()
            return GridTransfer(None, None)
        old_mac, old_leaves = self.mac, self.leaves
        new_leaves = LeafNumbering(new_h)
        new_mac = CompositeMAC(CompositePoisson(new_leaves, self.bounds))
        Tf = face_transfer(old_mac, new_mac)
        Tc = cell_transfer(old_leaves, new_leaves)
        off_new = face_offsets(new_mac)
        lo_c, hi_c = (int(x) for x in new_leaves.rank_ranges[self.rank])

        def faces(arrays):
            full = np.concatenate([self._all(a) for a in arrays])
            moved = Tf @ full
            out = []
            for d in range(3):
                lo, hi = new_mac.face_range(d, self.rank)
                out.append(moved[off_new[d] + lo: off_new[d] + hi].copy())
            return out

        def cells(array):
            return (Tc @ self._all(array))[lo_c:hi_c].copy()

        self.destroy()
        self.hierarchy = new_h
        self._assemble()
        return GridTransfer(faces, cells)

    def destroy(self) -> None:
        """Every PETSc object of the current hierarchy."""
        self.pressure_ksp.destroy()
        for mats in (self.G, self.D, self.D_proj, self.L):
            for m in mats:
                m.destroy()
        for blocks in self._adv:
            for M, _, v in blocks.values():
                M.destroy(); v.destroy()
        for M, _, v in self._cell_avg:
            M.destroy(); v.destroy()
        for reflux, vec in self._reflux:
            vec.destroy()
            for _, M, _, out in reflux.values():
                M.destroy(); out.destroy()
        self.poisson.destroy()
