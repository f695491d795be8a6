"""Global numbering of cells and faces and this rank's share of it (a slab of cells along x).

Cells are numbered in C order over (nx, ny, nz); the faces of component d over `face_counts`
(periodic axes store n faces, others n + 1). A rank owning cells i in [xlo, xhi) along x owns the cells
and the faces with the same x indices, plus the last x face of u on the last rank of a non-periodic x
axis. These are contiguous blocks in rank order: PETSc's parallel layout.
"""
from __future__ import annotations

import numpy as np

from .grid import face_counts


class Layout:
    def __init__(self, cells, periodic, x_range, n_ranks: int, rank: int):
        self.cells = tuple(int(c) for c in cells)
        self.periodic = tuple(bool(p) for p in periodic)
        self.xlo, self.xhi = int(x_range[0]), int(x_range[1])      # owned cells [xlo, xhi)
        self.rank, self.n_ranks = rank, n_ranks
        self.first = self.xlo == 0
        self.last = self.xhi == self.cells[0]

    # -- counts -------------------------------------------------------------------------------------
    @property
    def n_cells(self) -> int:
        return int(np.prod(self.cells))

    @property
    def patch_cells(self) -> tuple:
        return (self.xhi - self.xlo, self.cells[1], self.cells[2])

    def faces(self, d: int) -> tuple:
        return face_counts(self.cells, self.periodic, d)

    def n_faces(self, d: int) -> int:
        return int(np.prod(self.faces(d)))

    def owned_face_box(self, d: int):
        """(lo, shape) of the owned faces of component d in global face indices."""
        nx = self.xhi - self.xlo
        if d == 0 and self.last and not self.periodic[0]:
            nx += 1
        shape = (nx,) + self.faces(d)[1:]
        return (self.xlo, 0, 0), shape

    def owned_cell_box(self):
        return (self.xlo, 0, 0), self.patch_cells

    def n_owned_faces(self, d: int) -> int:
        return int(np.prod(self.owned_face_box(d)[1]))

    def n_owned_cells(self) -> int:
        return int(np.prod(self.patch_cells))

    # -- index grids ---------------------------------------------------------------------------------
    @staticmethod
    def box_indices(lo, shape):
        """Three index arrays (broadcastable, global indices) of a box."""
        return np.ix_(*[np.arange(l, l + s) for l, s in zip(lo, shape)])

    @staticmethod
    def ravel(idx, counts):
        """C-order global number of index arrays `idx` (already in range) on a grid of `counts`."""
        i, j, k = np.broadcast_arrays(*idx)
        return (i * counts[1] + j) * counts[2] + k

    def padded_source(self, d: int, g: int) -> np.ndarray:
        """Global numbers (component d's face vector, or the cell vector for d = None) to fetch into a
        patch array padded with g ghost layers: periodic axes wrap, other axes clip (the clipped ghosts
        are overwritten by the boundary rules)."""
        counts = self.cells if d is None else self.faces(d)
        axes = []
        for a in range(3):
            n_local = self.patch_cells[a] + (1 if (d == a) else 0)
            lo = self.xlo if a == 0 else 0
            q = np.arange(lo - g, lo + n_local + g)
            if self.periodic[a]:
                q = np.mod(q, self.cells[a])
            else:
                q = np.clip(q, 0, counts[a] - 1)
            axes.append(q)
        return self.ravel(np.ix_(*axes), counts).ravel()
