"""The piece of staggered (MAC) grid an immersed-boundary operator acts on.

Grid convention shared with the Navier-Stokes solver: level spacing dx (3,) [m], domain lower corner x0 (3,)
[m]; cell (i, j, k) has centre x0 + (i + 1/2, j + 1/2, k + 1/2) dx. Velocity component d lives on the faces
normal to axis d, at x0_d + i dx_d along d and at cell centres along the other axes. A box is the inclusive
cell-index range lo..hi of one level; its face array for component d has (hi - lo + 1) cells along the
other axes and (hi_d - lo_d + 2) faces along d (no ghosts), flattened in numpy C order.

Face ownership (what makes a rank-decomposed grid sum correctly): two boxes that touch share the face
plane between them, and in a periodic direction face N is the same face as face 0. Each face is *owned* by
exactly one box: a box owns its faces lo_d..hi_d along d, plus face hi_d + 1 only when that face is the
non-periodic upper domain boundary. Interpolation sums over owned faces only (so a sum over ranks counts
every face once); spreading writes every face of the box, duplicates included (so every copy holds the
same value).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StaggeredBox:
    """One box of a uniform level.

    x0: (3,) lower corner of the level's domain [m]
    dx: (3,) cell size [m]
    lo, hi: (3,) inclusive cell-index range of the box
    domain_cells: (3,) number of cells of the whole level (needed for periodic wrap and face ownership)
    periodic: (3,) whether each axis is periodic
    """

    x0: np.ndarray
    dx: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    domain_cells: np.ndarray
    periodic: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "x0", np.asarray(self.x0, dtype=np.float64).reshape(3))
        object.__setattr__(self, "dx", np.asarray(self.dx, dtype=np.float64).reshape(3))
        object.__setattr__(self, "lo", np.asarray(self.lo, dtype=np.int64).reshape(3))
        object.__setattr__(self, "hi", np.asarray(self.hi, dtype=np.int64).reshape(3))
        object.__setattr__(self, "domain_cells", np.asarray(self.domain_cells, dtype=np.int64).reshape(3))
        object.__setattr__(self, "periodic", np.asarray(self.periodic, dtype=bool).reshape(3))
        if np.any(self.lo < 0) or np.any(self.hi >= self.domain_cells) or np.any(self.hi < self.lo):
            raise ValueError(f"box lo={self.lo} hi={self.hi} is not inside the level of {self.domain_cells} cells")

    @classmethod
    def uniform(cls, lower, upper, cells, periodic=(False, False, False)) -> "StaggeredBox":
        """The whole of a uniform grid of `cells` (3,) cells spanning [lower, upper] [m] as one box."""
        lower = np.asarray(lower, dtype=np.float64)
        cells = np.asarray(cells, dtype=np.int64)
        dx = (np.asarray(upper, dtype=np.float64) - lower) / cells
        return cls(lower, dx, np.zeros(3, dtype=np.int64), cells - 1, cells, periodic)

    @property
    def cells(self) -> np.ndarray:
        """(3,) cells of the box."""
        return self.hi - self.lo + 1

    def face_shape(self, component: int) -> tuple[int, int, int]:
        """Shape of the face array of velocity component `component` on this box."""
        shape = self.cells.copy()
        shape[component] += 1
        return tuple(int(s) for s in shape)

    def owned_face_shape(self, component: int) -> tuple[int, int, int]:
        """Shape of the array of the faces of `component` this box owns (the leading ones along the axis):
        n cells along the axis, plus one at the non-periodic upper domain boundary."""
        shape = self.cells.copy()
        d = component
        if self.hi[d] + 1 == self.domain_cells[d] and not self.periodic[d]:
            shape[d] += 1
        return tuple(int(s) for s in shape)

    @property
    def cell_volume(self) -> float:
        """Eulerian cell volume dV [m^3]."""
        return float(np.prod(self.dx))

    @property
    def h(self) -> float:
        """The grid spacing used for the Lagrangian volume dV_L = dA_L h [m]: (dx dy dz)^(1/3), which is dx on
        a cubic grid (Uhlmann 2005 uses dV_L = dA_L h on uniform cubic grids)."""
        return float(np.cbrt(self.cell_volume))

    def face_coordinates(self, component: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """1-D coordinates [m] of the faces of `component` along x, y, z (for tests and field set-up)."""
        axes = []
        for a in range(3):
            n = self.cells[a] + (1 if a == component else 0)
            stagger = 0.0 if a == component else 0.5
            axes.append(self.x0[a] + (self.lo[a] + np.arange(n) + stagger) * self.dx[a])
        return tuple(axes)

    def owned_face_mask(self, component: int) -> np.ndarray:
        """(shape) bool: faces this box owns (see module docstring)."""
        mask = np.ones(self.face_shape(component), dtype=bool)
        d = component
        upper_is_wall = (self.hi[d] + 1 == self.domain_cells[d]) and not self.periodic[d]
        if not upper_is_wall:
            index = [slice(None)] * 3
            index[d] = -1
            mask[tuple(index)] = False
        return mask
