"""Ghost layers of the velocity components on this rank's slab, through PETSc scatters.

One `VecScatter` per component, built once, fetches the padded patch (GHOSTS layers) from the global
face vector: neighbours' faces across slab boundaries and periodic images in one go (serial periodic
wrap is the same code path). The physical boundary rules then overwrite the ghosts outside the domain.
The reverse scatter with ADD is what spreading needs: padded contributions go to the owning ranks.
"""
from __future__ import annotations

import numpy as np

from .boundary import Boundaries, fill_ghosts
from .grid import GHOSTS
from .layout import Layout


class GhostExchange:
    def __init__(self, PETSc, layout: Layout, bounds: Boundaries, face_vecs):
        self.PETSc, self.layout, self.bounds = PETSc, layout, bounds
        g = GHOSTS
        self.touches = [[layout.first, layout.last], [True, True], [True, True]]
        self.scatters, self.locals, self.shapes = [], [], []
        for d in range(3):
            src = layout.padded_source(d, g).astype(PETSc.IntType)
            shape = tuple(layout.patch_cells[a] + (1 if a == d else 0) + 2 * g for a in range(3))
            local = PETSc.Vec().createSeq(src.size, comm=PETSc.COMM_SELF)
            is_from = PETSc.IS().createGeneral(src, comm=PETSc.COMM_SELF)
            self.scatters.append(PETSc.Scatter().create(face_vecs[d], is_from, local, None))
            self.locals.append(local)
            self.shapes.append(shape)

    def padded_box(self, d: int):
        """(lo, shape) of the padded array of component d in global face indices (may reach outside)."""
        g = GHOSTS
        return (self.layout.xlo - g, -g, -g), self.shapes[d]

    def padded(self, vecs) -> list[np.ndarray]:
        """Copies of the three face Vecs on the padded patch, boundary rules applied to the ghosts."""
        out = []
        for d in range(3):
            self.scatters[d].scatter(vecs[d], self.locals[d], addv=False, mode=self.PETSc.ScatterMode.FORWARD)
            arr = self.locals[d].getArray(readonly=True).reshape(self.shapes[d]).copy()
            fill_ghosts(arr, d, self.bounds, self.touches, GHOSTS)
            out.append(arr)
        return out

    def add(self, padded, vecs) -> None:
        """vecs[d] += padded[d] summed over all ranks (entries outside a non-periodic domain discarded)."""
        for d in range(3):
            arr = np.array(padded[d], dtype=float, copy=True)
            lo, shape = self.padded_box(d)
            for a in range(3):
                if self.bounds.periodic[a]:
                    continue      # periodic ghosts are images of real faces: they add there
                idx = np.arange(lo[a], lo[a] + shape[a])
                outside = (idx < 0) | (idx > self.layout.faces(d)[a] - 1)
                if outside.any():
                    sl = [slice(None)] * 3
                    sl[a] = outside
                    arr[tuple(sl)] = 0.0
            self.locals[d].setArray(arr.ravel())
            self.scatters[d].scatter(self.locals[d], vecs[d], addv=self.PETSc.InsertMode.ADD_VALUES,
                                     mode=self.PETSc.ScatterMode.REVERSE)
