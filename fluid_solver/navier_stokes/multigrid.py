"""Geometric multigrid hierarchy for the cell-centred pressure Poisson problem (PETSc PCMG).

Each coarser level halves the cell count along every axis that has an even number (> 2) of cells
(semi-coarsening otherwise, so quasi-2D grids with one cell in z coarsen in x and y only). Prolongation
is the tensor product of 1D cell-centred linear interpolation: a fine cell takes 3/4 of its parent and
1/4 of the parent's neighbour on its side. At a domain face the missing neighbour is the ghost of the
pressure boundary rule: the periodic image, the mirror (dp/dn = 0: weight folds onto the parent) or the
odd mirror (p = 0 at outflow faces: -1/4).

Coarse operators are rediscretised by default: the same MAC operator -sum_d D_d G_d assembled on the
coarse grid (so a 7-point stencil on every level, with the same boundary conditions), scaled by the
cumulative number of fine cells per coarse cell because the restriction is R = P^T (each column of P sums
to that number: P^T A_h P ~ 8 A_2h for full coarsening). Galerkin products P^T A P are available
(`-pc_mg_galerkin both`) but cell-centred linear P makes them 64-125-point stencils, whose coarse levels
cost more than the fine one.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .boundary import Boundaries
from .grid import slab_bounds


def prolongation_1d(n_coarse: int, periodic: bool, dirichlet=(False, False)) -> sp.csr_matrix:
    """(2 n_coarse x n_coarse) cell-centred linear interpolation along one axis."""
    nf = 2 * n_coarse
    i = np.arange(nf)
    parent = i // 2
    side = np.where(i % 2 == 0, -1, 1)
    nb = parent + side
    rows = [i, i]
    cols = [parent, nb]
    vals = [np.full(nf, 0.75), np.full(nf, 0.25)]
    if periodic:
        cols[1] = np.mod(nb, n_coarse)
    else:
        lo, hi = nb < 0, nb >= n_coarse
        # fold the ghost neighbour onto the parent: +1/4 (mirror, dp/dn = 0) or -1/4 (p = 0 at the face)
        vals[1] = np.where(lo, -0.25 if dirichlet[0] else 0.25, np.where(hi, -0.25 if dirichlet[1] else 0.25, 0.25))
        cols[1] = np.where(lo | hi, parent, nb)
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(nf, n_coarse))


def coarsen_counts(cells, min_cells: int = 4):
    """Axis-wise next coarser cell counts, or None when no axis can be halved."""
    nxt = tuple(c // 2 if (c % 2 == 0 and c >= min_cells) else c for c in cells)
    return None if nxt == tuple(cells) else nxt


def interpolations(PETSc, comm, bounds: Boundaries, cells, fine_x_range, n_ranks: int, rank: int,
                   max_coarse_cells: int = 512, max_levels: int = 10):
    """Coarse levels, finest first: [{"P": PETSc prolongation (fine rows on this rank), "cells": coarse
    cell counts, "x_range": this rank's coarse cells along x, "ratio": fine cells per coarse cell}]."""
    from .operators import petsc_matrix
    out = []
    fine = tuple(cells)
    lo, hi = fine_x_range          # owned fine cells along x: [lo, hi)
    while int(np.prod(fine)) > max_coarse_cells and len(out) < max_levels - 1:
        coarse = coarsen_counts(fine)
        if coarse is None or coarse[0] < n_ranks:
            break
        mats = []
        for a in range(3):
            if coarse[a] == fine[a]:
                mats.append(sp.identity(fine[a], format="csr"))
            else:
                dirichlet = tuple(bounds.bc[a][s].pressure_dirichlet for s in (0, 1))
                mats.append(prolongation_1d(coarse[a], bounds.periodic[a], dirichlet))
        Px = mats[0][lo:hi]                                    # this rank's fine rows
        P = sp.kron(Px, sp.kron(mats[1], mats[2], format="csr"), format="csr")
        cb = slab_bounds(coarse[0], n_ranks)                   # coarse slabs: the same split rule
        n_coarse_local = int((cb[rank + 1] - cb[rank]) * coarse[1] * coarse[2])
        mat = petsc_matrix(PETSc, comm, P, (P.shape[0], int(np.prod(fine))), (n_coarse_local, int(np.prod(coarse))))
        out.append({"P": mat, "cells": coarse, "x_range": (int(cb[rank]), int(cb[rank + 1])),
                    "ratio": int(np.prod(fine)) // int(np.prod(coarse))})
        fine = coarse
        lo, hi = int(cb[rank]), int(cb[rank + 1])
    return out


def rediscretised_operators(PETSc, comm, bounds: Boundaries, levels, lower, upper, n_ranks: int, rank: int):
    """Coarse Poisson operators (finest coarse level first) to pair with `interpolations(...)`."""
    from .layout import Layout
    from .operators import divergence_csr, gradient_csr, petsc_matrix
    ops = []
    scale = 1.0
    for lev in levels:
        scale *= lev["ratio"]
        cells = lev["cells"]
        dx = (np.asarray(upper, float) - np.asarray(lower, float)) / np.asarray(cells, float)
        lay = Layout(cells, bounds.periodic, lev["x_range"], n_ranks, rank)
        nc_own, nc_all = lay.n_owned_cells(), lay.n_cells
        A = None
        for d in range(3):
            nf_own, nf_all = lay.n_owned_faces(d), lay.n_faces(d)
            G = petsc_matrix(PETSc, comm, gradient_csr(lay, bounds, d, dx), (nf_own, nf_all), (nc_own, nc_all))
            D = petsc_matrix(PETSc, comm, divergence_csr(lay, bounds, d, dx), (nc_own, nc_all), (nf_own, nf_all))
            DG = D.matMult(G)
            A = DG if A is None else (A.axpy(1.0, DG) or A)
        A.scale(-scale)
        ops.append(A)
    return ops
