"""Composite-grid Poisson operator on the leaf cells of a hierarchy, in flux (finite-volume) form.

Row c of M is sum over the faces of leaf cell c of A_f * dp/dn (outward), so M = V * Laplacian with V
the cell volumes, and the discrete divergence theorem holds on the composite grid:

    sum_c (M p)_c = sum over domain-boundary faces of A_f dp/dn

because every interior face flux enters the two cells it separates with opposite signs. Faces:
  * same-level leaf neighbours: (p_nb - p_c) / h, the 7-point stencil;
  * a domain face: dp/dn = 0 (no entry) or p = 0 on the face (outflow): (0 - p_c) / (h/2), exactly the
    uniform solver's gradient_csr rule;
  * a coarse-fine face: the flux is computed on the fine side, (g - p_f) / h_f with the quadratic ghost
    g of cf_interp.py; the fine cell's row adds it, and the coarse cell's row subtracts the sum of the
    4 fine fluxes through that coarse face (area-weighted: the mean), evaluated with the same fine-side
    stencils, so both rows can be assembled by the rank that owns them and still cancel exactly; a
    coarse flux of its own is never formed there.

M is not symmetric (the ghost reads coarse cells that do not read the fine cell back): solve with GMRES
(or BiCGStab) + AMG. Constants are in its null space (every stencil reproduces constants), and with no
p = 0 face 1^T M = 0 as well, so PETSc's constant null space is exact for both sides of the flux form.
`matrix_csr` returns -M (positive on the diagonal, like the uniform solver's -sum D G).
Assembly is vectorised per leaf box and face direction (COO), rank's boxes only for the PETSc matrix.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .cf_interp import NORMAL_WEIGHTS, coarse_tangential_stencil, mirror
from .leaves import LeafNumbering


class CompositePoisson:
    def __init__(self, leaves: LeafNumbering, bounds):
        """bounds: navier_stokes.boundary.Boundaries (periodic axes, p = 0 on outflow faces)."""
        self.leaves = leaves
        self.h = leaves.h
        self.periodic = tuple(bounds.periodic)
        self.dirichlet = tuple((bounds.bc[a][0].pressure_dirichlet, bounds.bc[a][1].pressure_dirichlet)
                               for a in range(3))
        self.has_null_space = not any(any(s) for s in self.dirichlet)

    # -- assembly ---------------------------------------------------------------------------------------
    def _entries(self, l: int, idx, me):
        """COO entries of the rows `me` (numbers of the level-l leaf cells idx (m, 3)); all leaf boxes of
        a level and rank go through in one call, so small boxes cost no per-box overhead."""
        lv = self.leaves
        lev = self.h.levels[l]
        n, dx = lev.cells, lev.dx
        R, C, V = [], [], []
        for d in range(3):
            area, hd = np.prod(dx) / dx[d], dx[d]
            for side, s in ((0, -1), (1, 1)):
                nb = idx.copy()
                nb[:, d] += s
                if self.periodic[d]:
                    nb[:, d] = np.mod(nb[:, d], n[d])
                    out = np.zeros(idx.shape[0], dtype=bool)
                else:
                    out = (nb[:, d] < 0) | (nb[:, d] >= n[d])
                if self.dirichlet[d][side] and out.any():
                    R.append(me[out]); C.append(me[out]); V.append(np.full(out.sum(), -2.0 * area / hd))
                inside = np.nonzero(~out)[0]
                num = lv.lookup(l, nb[inside])
                same = num >= 0
                k = inside[same]
                R += [me[k], me[k]]; C += [me[k], num[same]]
                V += [np.full(k.size, -area / hd), np.full(k.size, area / hd)]
                cand = inside[~same]
                if cand.size == 0:
                    continue
                covered = lv.in_level(l, nb[cand])
                scale = area / hd
                cf = cand[~covered]                            # fine side: the neighbour is on level l-1
                if cf.size:
                    if l == 0:
                        raise ValueError("level 0 cell without a neighbour on level 0")
                    r, c, v = self.fine_flux(l, idx[cf], nb[cf], d, s)
                    R.append(me[cf][r]); C.append(c); V.append(scale * v)
                cc = cand[covered]                             # coarse side: minus the 4 fine fluxes
                if cc.size:
                    r, c, v, owner = self._fine_fluxes_into(l, idx[cc], nb[cc], d, s)
                    fdx = self.h.levels[l + 1].dx            # fine face area / fine spacing
                    R.append(me[cc][owner[r]]); C.append(c); V.append(-(np.prod(fdx) / fdx[d] ** 2) * v)
        return np.concatenate(R), np.concatenate(C), np.concatenate(V)

    def _fine_fluxes_into(self, l: int, cidx, nb, d: int, s: int):
        """The fine fluxes through the coarse face on side s (axis d) of level-l cells cidx whose neighbour
        nb is covered: the 4 children of nb touching the face, each with its fine-side stencil, exactly as
        the fine cell's own row computes it (so each rank assembles only its own rows and the two sides
        still cancel). Returns (query row over 4m, unknown, weight of h_f dp/dn_fine, owner (4m,) -> m)."""
        m = cidx.shape[0]
        t1, t2 = [a for a in range(3) if a != d]
        kids = np.repeat(2 * nb, 4, axis=0)
        kids[:, d] += 0 if s == 1 else 1                   # the children on the face's side
        kids[:, t1] += np.tile([0, 0, 1, 1], m)
        kids[:, t2] += np.tile([0, 1, 0, 1], m)
        across = kids.copy()
        across[:, d] -= s                                  # fine index of the coarse cell's side
        r, c, v = self.fine_flux(l + 1, kids, across, d, -s)
        return r, c, v, np.repeat(np.arange(m), 4)

    def fine_flux(self, l: int, fidx, nb, d: int, s: int):
        """(query row, unknown, weight): h * dp/dn = g - p_f for the fine cells fidx (m, 3) whose
        neighbour nb across side s of axis d lies on level l-1."""
        lv = self.leaves
        wf, wf2, wc = NORMAL_WEIGHTS
        rows, cols, vals = [], [], []
        r, c, v = lv.value_stencil(l, fidx)
        rows.append(r); cols.append(c); vals.append((wf - 1.0) * v)
        f2 = fidx.copy()
        f2[:, d] -= s
        r, c, v = lv.value_stencil(l, f2)
        rows.append(r); cols.append(c); vals.append(wf2 * v)
        coarse = np.floor_divide(nb, 2)
        qr, cells, w = coarse_tangential_stencil(fidx, coarse, d)
        cells, sign = mirror(cells, self.h.levels[l - 1].cells, self.periodic, self.dirichlet)
        r, c, v = lv.value_stencil(l - 1, cells)
        rows.append(qr[r]); cols.append(c); vals.append(wc * w[r] * sign[r] * v)
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)

    def flux_form_csr(self, rank: int | None = None) -> sp.csr_matrix:
        """M (rows of `rank`'s leaf boxes, or all rows), global columns, [m]: (M p)_c = V_c (lap p)_c."""
        lv = self.leaves
        parts = []
        for l in range(self.h.n_levels):
            idx, me = lv.leaf_cells(l, rank)
            if me.size:
                parts.append(self._entries(l, idx, me))
        if parts:
            r, c, v = (np.concatenate(x) for x in zip(*parts))
        else:
            r = c = np.zeros(0, dtype=np.int64); v = np.zeros(0)
        start = 0 if rank is None else lv.rank_ranges[rank, 0]
        n_rows = lv.n if rank is None else int(lv.rank_ranges[rank, 1] - start)
        M = sp.csr_matrix((v, (r - start, c)), shape=(n_rows, lv.n))
        M.sum_duplicates()
        M.eliminate_zeros()
        return M

    def matrix_csr(self, rank: int | None = None) -> sp.csr_matrix:
        """-M: the solver's operator (positive diagonal), as -sum_d D_d G_d is in the uniform solver."""
        return -self.flux_form_csr(rank)

    def petsc_matrix(self, PETSc, comm):
        """-M as a PETSc AIJ on comm: each rank assembles its contiguous block of leaf rows (all columns).
        The numbering must have been made for comm's size."""
        from ..operators import petsc_matrix
        rank, size = comm.getRank(), comm.getSize()
        if size != self.leaves.n_ranks:
            raise ValueError(f"leaf numbering for {self.leaves.n_ranks} ranks used on a communicator of {size}")
        lo, hi = self.leaves.rank_ranges[rank]
        n_local = int(hi - lo)
        return petsc_matrix(PETSc, comm, self.matrix_csr(rank), (n_local, self.leaves.n), (n_local, self.leaves.n))

    def laplacian(self, p: np.ndarray) -> np.ndarray:
        """Composite Laplacian [1/m^2 * p]: M p / V."""
        return (self.flux_form_csr() @ p) / self.leaves.volumes()
