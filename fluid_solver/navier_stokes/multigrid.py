"""Geometric multigrid hierarchy for the cell-centred pressure Poisson problem (PETSc PCMG).

Each coarser level halves the cell count along every axis that has an even number (> 2) of cells
(semi-coarsening otherwise, so quasi-2D grids with one cell in z coarsen in x and y only). Prolongation
is the tensor product of 1D cell-centred linear interpolation: a fine cell takes 3/4 of its parent and
1/4 of the parent's neighbour on its side. At a domain face the missing neighbour is the ghost of the
pressure boundary rule: the periodic image, the mirror (dp/dn = 0: weight folds onto the parent) or the
odd mirror (p = 0 at outflow faces: -1/4). Coarse operators are Galerkin products R A P with R = P^T,
formed by PETSc, so the coarse levels see the same boundary conditions as the fine one.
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
    """PETSc prolongation matrices, finest first: [(P, coarse_cells), ...], rows on this rank's slab."""
    out = []
    fine = tuple(cells)
    lo, hi = fine_x_range          # owned fine cells along x: [lo, hi)
    while int(np.prod(fine)) > max_coarse_cells and len(out) < max_levels - 1:
        coarse = coarsen_counts(fine)
        if coarse is None:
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
        # coarse ownership: an even split (any contiguous split is valid for the Galerkin product)
        cb = slab_bounds(coarse[0], n_ranks) if coarse[0] >= n_ranks else None
        if cb is None:
            break
        n_coarse_local = int((cb[rank + 1] - cb[rank]) * coarse[1] * coarse[2])
        from .operators import petsc_matrix
        mat = petsc_matrix(PETSc, comm, P, (P.shape[0], int(np.prod(fine))), (n_coarse_local, int(np.prod(coarse))))
        out.append((mat, coarse))
        fine = coarse
        lo, hi = int(cb[rank]), int(cb[rank + 1])
    return out
