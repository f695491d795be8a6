"""Numbering of the leaf cells of a hierarchy (cells not covered by a finer level) in one global vector.

Leaf boxes of level l are the level's boxes minus the refined-coarsened level l+1 boxes. The numbering
runs over ranks, then levels, then leaf boxes, each box in C order (last axis fastest), so that every
rank owns one contiguous block: PETSc's row ownership. Lookups from (level, cell index) to the global
number use the sorted raveled cell keys of each level (np.searchsorted): memory proportional to the
number of leaf cells, never to a level's whole index space.

`value_stencil` expresses the value of *any* cell of a level's boxes as a linear combination of leaf
unknowns: the leaf itself, or the mean of its 8 children (recursively) when a finer level covers it.
That is the restriction the composite operators use for covered coarse cells.
"""
from __future__ import annotations

import numpy as np

from . import boxes as bx
from .hierarchy import AMRHierarchy

_CHILD = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.int64)


class LeafNumbering:
    def __init__(self, h: AMRHierarchy):
        self.h = h
        self.n_ranks = n_ranks = h.n_ranks
        pieces = []                              # (rank, level, box)
        for lev in h.levels:
            finer = bx.coarsen(h.levels[lev.index + 1].boxes) if lev.index + 1 < h.n_levels else None
            for b, r in zip(lev.boxes, lev.ranks):
                leaf = b[None] if finer is None else bx.difference(b[None], finer)
                pieces += [(int(r), lev.index, p) for p in leaf]
        pieces.sort(key=lambda t: (t[0], t[1]))   # stable: box order kept within (rank, level)
        self.boxes = np.array([p[2] for p in pieces], dtype=np.int64).reshape(-1, 2, 3)
        self.box_level = np.array([p[1] for p in pieces], dtype=np.int64)
        self.box_rank = np.array([p[0] for p in pieces], dtype=np.int64)
        sizes = bx.volume(self.boxes)
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.n = int(self.offsets[-1])
        self.rank_ranges = np.array([[self.offsets[np.searchsorted(self.box_rank, r, "left")],
                                      self.offsets[np.searchsorted(self.box_rank, r, "right")]]
                                     for r in range(n_ranks)], dtype=np.int64)
        self._keys, self._nums = [], []
        for lev in h.levels:
            sel = np.nonzero(self.box_level == lev.index)[0]
            cells = [bx.cells_of(self.boxes[i]) for i in sel]
            nums = [np.arange(self.offsets[i], self.offsets[i + 1]) for i in sel]
            cells = np.concatenate(cells) if cells else np.zeros((0, 3), dtype=np.int64)
            nums = np.concatenate(nums) if nums else np.zeros(0, dtype=np.int64)
            keys = self.ravel(lev.index, cells)
            order = np.argsort(keys)
            self._keys.append(keys[order])
            self._nums.append(nums[order])

    # -- geometry of the numbering ------------------------------------------------------------------------
    def ravel(self, level: int, idx) -> np.ndarray:
        n = self.h.levels[level].cells
        idx = np.asarray(idx, dtype=np.int64).reshape(-1, 3)
        return (idx[:, 0] * n[1] + idx[:, 1]) * n[2] + idx[:, 2]

    def volumes(self) -> np.ndarray:
        """(n,) cell volume [m^3] of every unknown."""
        v = np.array([np.prod(self.h.levels[l].dx) for l in self.box_level])
        return np.repeat(v, bx.volume(self.boxes))

    def centres(self) -> np.ndarray:
        """(n, 3) cell-centre coordinates [m] in numbering order."""
        out = [self.h.x0 + (bx.cells_of(b) + 0.5) * self.h.levels[l].dx for b, l in zip(self.boxes, self.box_level)]
        return np.concatenate(out) if out else np.zeros((0, 3))

    def level_of(self) -> np.ndarray:
        return np.repeat(self.box_level, bx.volume(self.boxes))

    def owned_boxes(self, rank: int) -> np.ndarray:
        return np.nonzero(self.box_rank == rank)[0]

    def leaf_cells(self, level: int, rank: int | None = None):
        """(idx (m, 3), numbers (m,)) of the level's leaf cells (of one rank's boxes, or all), so that
        operators vectorise over a whole level instead of looping over (possibly thousands of) boxes."""
        sel = np.nonzero((self.box_level == level) & ((self.box_rank == rank) if rank is not None else True))[0]
        if sel.size == 0:
            return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
        idx = np.concatenate([bx.cells_of(self.boxes[i]) for i in sel])
        num = np.concatenate([np.arange(self.offsets[i], self.offsets[i + 1]) for i in sel])
        return idx, num

    # -- lookups -----------------------------------------------------------------------------------------
    def lookup(self, level: int, idx) -> np.ndarray:
        """Global numbers of leaf cells idx (m, 3) of a level, -1 where the cell is not a leaf there."""
        keys, nums = self._keys[level], self._nums[level]
        idx = np.asarray(idx, dtype=np.int64).reshape(-1, 3)
        if keys.size == 0:
            return np.full(idx.shape[0], -1, dtype=np.int64)
        valid = np.all((idx >= 0) & (idx < self.h.levels[level].cells), axis=1)   # no aliasing via ravel
        q = self.ravel(level, idx)
        pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
        return np.where(valid & (keys[pos] == q), nums[pos], -1)

    def in_level(self, level: int, idx) -> np.ndarray:
        """(m,) bool: cells inside the boxes of a level (leaf or covered). A level is a union of refined
        cells of the one below, so a covered cell is one whose first child is on the next level; by
        key lookups this is O(m log n) instead of a loop over the level's boxes."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1, 3)
        out = self.lookup(level, idx) >= 0
        if level + 1 < self.h.n_levels and not out.all():
            rest = np.nonzero(~out)[0]
            out[rest] = self.in_level(level + 1, 2 * idx[rest])
        return out

    def value_stencil(self, level: int, idx):
        """Cell values as combinations of unknowns: (query row (k,), unknown (k,), weight (k,)) such that
        value(idx[q]) = sum over entries with row q of weight * unknown. Covered cells take the mean of
        their children (the restriction); every idx must lie in the level's boxes."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1, 3)
        num = self.lookup(level, idx)
        leaf = num >= 0
        rows, cols, w = [np.nonzero(leaf)[0]], [num[leaf]], [np.ones(int(leaf.sum()))]
        missing = np.nonzero(~leaf)[0]
        if missing.size:
            if level + 1 >= self.h.n_levels:
                raise ValueError(f"cells {idx[missing[:3]].tolist()} are not on level {level}")
            kids = (2 * idx[missing][:, None, :] + _CHILD[None]).reshape(-1, 3)
            r, c, wk = self.value_stencil(level + 1, kids)
            rows.append(missing[r // 8]); cols.append(c); w.append(wk / 8.0)
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
