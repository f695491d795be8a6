"""Patch hierarchy of the staggered (MAC) grid and its distribution over the fluid ranks.

The grid is a hierarchy of levels, each a set of patches (integer cell-index boxes). A uniform grid is one
level with one patch; in parallel the base level is cut into slabs along x, one patch per rank. Slabs along
the slowest C-order axis make every rank's cells and faces a contiguous block of the global (C-order)
numbering, which is exactly PETSc's row ownership, so no application ordering is needed.

Geometry (shared with the immersed-boundary library): lower corner `x0` [m], spacing `dx` [m]; cell
(i, j, k) has centre x0 + (i + 1/2, j + 1/2, k + 1/2) dx; component d lives on the faces normal to axis d
at x0[d] + i dx[d].
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: ghost layers around a patch: Barton's scheme reads two cells upwind of a face
GHOSTS = 2


@dataclass(frozen=True)
class Patch:
    """Inclusive cell-index box [lo, hi] on a level."""

    lo: tuple
    hi: tuple

    @property
    def shape(self) -> tuple:
        return tuple(int(h - l + 1) for l, h in zip(self.lo, self.hi))

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))


@dataclass
class Level:
    """One refinement level: spacing [m] and the patches that cover it (this rank's patch first)."""

    dx: np.ndarray
    domain_cells: tuple          # cells of the whole level's index space
    patches: list = field(default_factory=list)


@dataclass
class Hierarchy:
    """The grid: lower corner x0 [m], upper corner [m], levels (index 0 = base)."""

    x0: np.ndarray
    x1: np.ndarray
    levels: list

    @classmethod
    def uniform(cls, lower, upper, cells, n_ranks: int = 1) -> "Hierarchy":
        """One level; cells split into `n_ranks` slabs along x (one patch per rank)."""
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        cells = tuple(int(c) for c in cells)
        if any(c < 1 for c in cells):
            raise ValueError(f"base_cells must be positive, got {cells}")
        if cells[0] < n_ranks:
            raise ValueError(f"{cells[0]} cells along x cannot be shared by {n_ranks} fluid ranks")
        dx = (upper - lower) / np.asarray(cells, dtype=float)
        bounds = slab_bounds(cells[0], n_ranks)
        patches = [Patch((int(a), 0, 0), (int(b) - 1, cells[1] - 1, cells[2] - 1))
                   for a, b in zip(bounds[:-1], bounds[1:])]
        return cls(lower, upper, [Level(dx, cells, patches)])

    @property
    def base(self) -> Level:
        return self.levels[0]


def slab_bounds(n: int, parts: int) -> np.ndarray:
    """Cut n cells into `parts` contiguous slabs as evenly as possible (PETSc's split): bounds (parts+1,)."""
    sizes = np.full(parts, n // parts)
    sizes[: n % parts] += 1
    return np.concatenate([[0], np.cumsum(sizes)])


def face_counts(cells, periodic, d: int) -> tuple:
    """Number of distinct faces of component d per axis: one more than cells along d unless periodic
    (then face n is face 0 and is not stored twice in solver vectors)."""
    n = list(cells)
    if not periodic[d]:
        n[d] += 1
    return tuple(n)


def cell_centres(x0, dx, lo, shape, axis: int) -> np.ndarray:
    """Cell-centre coordinates [m] along one axis of a box."""
    return x0[axis] + (np.arange(lo[axis], lo[axis] + shape[axis]) + 0.5) * dx[axis]


def face_positions(x0, dx, lo, shape, axis: int) -> np.ndarray:
    """Face coordinates [m] along the face-normal axis of a box with shape[axis] + 1 faces."""
    return x0[axis] + np.arange(lo[axis], lo[axis] + shape[axis] + 1) * dx[axis]
