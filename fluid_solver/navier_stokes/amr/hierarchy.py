"""A properly nested hierarchy of levels of boxes (refinement ratio 2), built from tags, and the
distribution of its boxes over ranks.

Level 0 is the whole domain. Level l+1 is a set of disjoint boxes in level l+1's index space (level l's
refined by 2), each a union of refined level-l cells, lying at least `nesting_width` level-l cells inside
level l (except along the physical boundary). With width 1 the quadratic coarse-fine interpolation of the
composite operators only ever reads level l cells for a level l+1 interface.

Regridding from tags ("refine these cells of level l", l = 0..levels-1):
  1. fine to coarse: tags[l] |= coarsen(grow(tags[l+1], nesting_width + 1)), so the level that must hold
     level l+2 covers it with room for the nesting buffer;
  2. coarse to fine: tags[l] restricted to level l's nesting region, clustered by Berger-Rigoutsos,
     refined; boxes clipped to the nesting region (cluster boxes may bulge beyond the tags);
  3. every level's boxes chopped and assigned to ranks by cell count (`balance`).
There is no time subcycling: every level advances with the same dt, so balancing the cell count per level
balances every level-wise sweep, and the composite solve sees the sum.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np

from . import boxes as bx
from .clustering import berger_rigoutsos
from .tagging import buffer_tags, coarsen_tags, merge_tags


@dataclass
class AMRLevel:
    index: int
    dx: np.ndarray                   # m, (3,)
    domain: np.ndarray               # (2, 3) box of the level's whole index space
    boxes: np.ndarray                # (n, 2, 3) disjoint boxes
    ranks: np.ndarray = field(default=None)   # (n,) owning rank per box

    def __post_init__(self):
        if self.ranks is None:
            self.ranks = np.zeros(self.boxes.shape[0], dtype=np.int64)

    @property
    def cells(self) -> np.ndarray:
        return self.domain[1] - self.domain[0] + 1

    @property
    def n_cells(self) -> int:
        return int(bx.volume(self.boxes).sum())


@dataclass
class AMRHierarchy:
    x0: np.ndarray                   # m, lower corner
    x1: np.ndarray                   # m, upper corner
    periodic: tuple
    levels: list
    nesting_width: int = 1
    n_ranks: int = 1                 # ranks the boxes are distributed over (AMRLevel.ranks < n_ranks)

    @property
    def n_levels(self) -> int:
        return len(self.levels)

    def cell_counts(self) -> list:
        return [lev.n_cells for lev in self.levels]

    def rank_cells(self) -> np.ndarray:
        """(levels, n_ranks) cells per rank and level."""
        n_ranks = self.n_ranks
        out = np.zeros((self.n_levels, n_ranks), dtype=np.int64)
        for lev in self.levels:
            np.add.at(out[lev.index], lev.ranks, bx.volume(lev.boxes))
        return out

    def check(self) -> None:
        """Raise ValueError unless every level is properly nested in the one below."""
        for lo, hi in zip(self.levels[:-1], self.levels[1:]):
            bx.check_nesting(hi.boxes, lo.boxes, lo.domain, self.nesting_width, self.periodic)

    @classmethod
    def from_boxes(cls, lower, upper, base_cells, fine_boxes, periodic=(False,) * 3, n_ranks: int = 1,
                   nesting_width: int = 1, max_box_cells: int | None = None) -> "AMRHierarchy":
        """Hierarchy from explicit boxes: fine_boxes[k] are level k+1's boxes in level k+1 indices."""
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        base = np.asarray(base_cells, dtype=np.int64)
        dom0 = np.array([[0, 0, 0], base - 1], dtype=np.int64)
        levels = [AMRLevel(0, (upper - lower) / base, dom0, dom0[None].copy())]
        for k, b in enumerate(fine_boxes):
            dom = bx.refine(levels[-1].domain)[0]
            levels.append(AMRLevel(k + 1, levels[-1].dx / 2.0, dom, bx.as_boxes(b)))
        h = cls(lower, upper, tuple(bool(p) for p in periodic), levels, nesting_width, n_ranks)
        h.check()
        for lev in h.levels:
            lev.boxes, lev.ranks = balance(lev.boxes, n_ranks, aligned=lev.index > 0, max_box_cells=max_box_cells)
        return h


def build_hierarchy(lower, upper, base_cells, tags, efficiency: float = 0.7, periodic=(False,) * 3,
                    n_ranks: int = 1, nesting_width: int = 1, max_box_size: int | None = None,
                    min_box_size: int = 2) -> AMRHierarchy:
    """Regrid from tags: tags[l] (m, 3) are the cells of level l to cover by level l+1 (l < len(tags))."""
    tags = [np.asarray(t, dtype=np.int64).reshape(-1, 3) for t in tags]
    base = np.asarray(base_cells, dtype=np.int64)
    doms = [np.array([[0, 0, 0], base * 2 ** l - 1], dtype=np.int64) for l in range(len(tags) + 1)]
    for l in range(len(tags) - 2, -1, -1):                     # 1. fine to coarse
        grown = buffer_tags(tags[l + 1], nesting_width + 1, doms[l + 1][1] + 1, periodic)
        tags[l] = merge_tags(tags[l], coarsen_tags(grown))
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    levels = [AMRLevel(0, (upper - lower) / base, doms[0], doms[0][None].copy())]
    for l, t in enumerate(tags):                                # 2. coarse to fine
        coarse = levels[-1]
        region = bx.nesting_region(coarse.boxes, coarse.domain, nesting_width, periodic) if l > 0 \
            else coarse.boxes
        t = t[bx.contains_points(region, t)]
        if t.shape[0] == 0:
            break
        cl = berger_rigoutsos(t, efficiency, min_box_size, max_box_size)
        fine = bx.enforce_nesting(bx.refine(cl), coarse.boxes, coarse.domain, nesting_width, periodic) \
            if l > 0 else bx.refine(cl)
        levels.append(AMRLevel(l + 1, coarse.dx / 2.0, doms[l + 1], fine))
    h = AMRHierarchy(lower, upper, tuple(bool(p) for p in periodic), levels, nesting_width, n_ranks)
    h.check()
    for lev in h.levels:                                        # 3. distribution
        lev.boxes, lev.ranks = balance(lev.boxes, n_ranks, aligned=lev.index > 0)
    return h


def chop(boxes, max_cells: int, aligned: bool) -> np.ndarray:
    """Split boxes larger than max_cells in halves along their longest axis until none is; aligned:
    cut at even offsets so the pieces stay unions of refined coarse cells."""
    out, todo = [], list(bx.as_boxes(boxes))
    step = 2 if aligned else 1
    while todo:
        b = todo.pop()
        n = b[1] - b[0] + 1
        a = int(np.argmax(n))
        k = (n[a] // 2) // step * step
        if np.prod(n) <= max_cells or k < step or k >= n[a]:
            out.append(b)
            continue
        left, right = b.copy(), b.copy()
        left[1, a] = b[0, a] + k - 1
        right[0, a] = b[0, a] + k
        todo += [left, right]
    return np.array(out, dtype=np.int64).reshape(-1, 2, 3)


def balance(boxes, n_ranks: int, aligned: bool = True, max_box_cells: int | None = None, chop_factor: float = 0.5):
    """(boxes, ranks): boxes chopped to at most chop_factor * (cells / n_ranks) cells (or max_box_cells),
    then assigned largest first to the least loaded rank (LPT greedy: makespan <= 4/3 of optimal)."""
    b = bx.as_boxes(boxes)
    if b.shape[0] == 0:
        return b, np.zeros(0, dtype=np.int64)
    total = int(bx.volume(b).sum())
    limit = max_box_cells
    if n_ranks > 1:
        target = max(1, int(np.ceil(chop_factor * total / n_ranks)))
        limit = target if limit is None else min(limit, target)
    if limit is not None:
        b = chop(b, limit, aligned)
    vol = bx.volume(b)
    order = np.argsort(-vol, kind="stable")
    heap = [(0, r) for r in range(n_ranks)]
    ranks = np.zeros(b.shape[0], dtype=np.int64)
    for i in order:                              # loop over boxes
        load, r = heapq.heappop(heap)
        ranks[i] = r
        heapq.heappush(heap, (load + int(vol[i]), r))
    # boxes grouped by rank (stable inside a rank): each rank's boxes are contiguous in the numbering
    perm = np.lexsort((np.arange(b.shape[0]), ranks))
    return b[perm], ranks[perm]
