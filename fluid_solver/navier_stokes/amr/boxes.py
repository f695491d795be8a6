"""Integer index boxes and their algebra, vectorised over arrays of boxes.

A set of boxes is an int64 array of shape (n, 2, 3): boxes[:, 0] = lo, boxes[:, 1] = hi, both inclusive
cell indices of one level's index space (the same convention as `grid.Patch`). A box is empty when any
hi < lo. Refinement ratio is 2 everywhere (issue 7): level l+1 cell i covers level l cell i // 2.

Everything here is exact integer arithmetic; loops run over boxes (few), never over cells.
"""
from __future__ import annotations

import numpy as np

RATIO = 2


def as_boxes(boxes) -> np.ndarray:
    """(n, 2, 3) int64 array from a box, a list of (lo, hi) pairs or an array."""
    b = np.asarray(boxes, dtype=np.int64)
    if b.ndim == 2:
        b = b[None]
    if b.size == 0:
        return np.zeros((0, 2, 3), dtype=np.int64)
    if b.shape[1:] != (2, 3):
        raise ValueError(f"boxes must have shape (n, 2, 3), got {b.shape}")
    return b


def shape(boxes) -> np.ndarray:
    """(n, 3) cells per axis (0 for empty boxes)."""
    b = as_boxes(boxes)
    return np.maximum(b[:, 1] - b[:, 0] + 1, 0)


def volume(boxes) -> np.ndarray:
    """(n,) number of cells of each box."""
    return np.prod(shape(boxes), axis=1)


def nonempty(boxes) -> np.ndarray:
    return np.all(as_boxes(boxes)[:, 1] >= as_boxes(boxes)[:, 0], axis=1)


def refine(boxes, ratio: int = RATIO) -> np.ndarray:
    """The same region in the next finer index space."""
    b = as_boxes(boxes)
    return np.stack([b[:, 0] * ratio, (b[:, 1] + 1) * ratio - 1], axis=1)


def coarsen(boxes, ratio: int = RATIO) -> np.ndarray:
    """Smallest coarse box covering each box (floor division also for negative indices)."""
    b = as_boxes(boxes)
    return np.stack([np.floor_divide(b[:, 0], ratio), np.floor_divide(b[:, 1], ratio)], axis=1)


def grow(boxes, n) -> np.ndarray:
    """Grow by n cells on every side (n an int or (3,) per axis; negative shrinks)."""
    b = as_boxes(boxes)
    n = np.broadcast_to(np.asarray(n, dtype=np.int64), (3,))
    return np.stack([b[:, 0] - n, b[:, 1] + n], axis=1)


def intersect(a, b) -> np.ndarray:
    """Pairwise intersection, broadcast: a (n, 2, 3) with b (n, 2, 3) or one box; may be empty."""
    a, b = as_boxes(a), as_boxes(b)
    return np.stack([np.maximum(a[:, 0], b[:, 0]), np.minimum(a[:, 1], b[:, 1])], axis=1)


def intersect_all(a, b):
    """All non-empty intersections between any box of a and any box of b.

    Returns (boxes (m, 2, 3), ia (m,), ib (m,)): box k is a[ia[k]] & b[ib[k]].
    """
    a, b = as_boxes(a), as_boxes(b)
    lo = np.maximum(a[:, None, 0], b[None, :, 0])
    hi = np.minimum(a[:, None, 1], b[None, :, 1])
    hit = np.all(hi >= lo, axis=2)
    ia, ib = np.nonzero(hit)
    return np.stack([lo[ia, ib], hi[ia, ib]], axis=1), ia, ib


def clip(boxes, domain) -> np.ndarray:
    """Non-empty parts of boxes inside the domain box."""
    c = intersect(as_boxes(boxes), as_boxes(domain))
    return c[nonempty(c)]


def difference(boxes, cutters) -> np.ndarray:
    """Disjoint boxes covering (union of `boxes`) minus (union of `cutters`).

    `boxes` must be mutually disjoint (the pieces of different boxes are then disjoint too). Each cutter
    splits every piece it meets into at most 6 slabs, vectorised over the pieces: along axis 0 the part
    below and above the cutter, then along axis 1 within the cutter's axis-0 range, and so on; what is
    left is inside the cutter and dropped.
    """
    pieces = as_boxes(boxes)
    pieces = pieces[nonempty(pieces)]
    cutters = as_boxes(cutters)
    if pieces.shape[0] and cutters.shape[0]:
        # only cutters that meet some piece can split it: filter them in one vectorised test, so the
        # loop below runs over the few relevant cutters, not over a whole level's boxes
        _, _, ic = intersect_all(pieces, cutters)
        cutters = cutters[np.unique(ic)]
    for c in cutters:
        if pieces.shape[0] == 0:
            break
        lo, hi = pieces[:, 0].copy(), pieces[:, 1].copy()
        meets = np.all((lo <= c[1]) & (hi >= c[0]), axis=1)
        out = [pieces[~meets]]
        lo, hi = lo[meets], hi[meets]
        for a in range(3):
            below_hi = hi.copy()
            below_hi[:, a] = np.minimum(hi[:, a], c[0, a] - 1)
            above_lo = lo.copy()
            above_lo[:, a] = np.maximum(lo[:, a], c[1, a] + 1)
            below = np.stack([lo, below_hi], axis=1)
            above = np.stack([above_lo, hi], axis=1)
            out += [below[nonempty(below)], above[nonempty(above)]]
            lo[:, a] = np.maximum(lo[:, a], c[0, a])
            hi[:, a] = np.minimum(hi[:, a], c[1, a])
        pieces = np.concatenate(out, axis=0) if out else pieces[:0]
    return pieces


def complement(boxes, domain) -> np.ndarray:
    """Disjoint boxes covering the domain box minus the union of `boxes`."""
    return difference(as_boxes(domain), boxes)


def union_volume(boxes) -> int:
    """Cells in the union (boxes may overlap): the volume of a disjoint decomposition."""
    b = as_boxes(boxes)
    total, disjoint = 0, np.zeros((0, 2, 3), dtype=np.int64)
    for box in b:
        new = difference(box[None], disjoint)
        total += int(volume(new).sum())
        disjoint = np.concatenate([disjoint, new])
    return total


def are_disjoint(boxes) -> bool:
    b = as_boxes(boxes)
    if b.shape[0] < 2:
        return True
    _, ia, ib = intersect_all(b, b)
    return bool(np.all(ia == ib))


def covers(outer, inner) -> bool:
    """True when every cell of the union of `inner` lies in the union of `outer`."""
    inner = as_boxes(inner)
    for box in inner:
        if difference(box[None], outer).shape[0]:
            return False
    return True


def contains_points(boxes, idx) -> np.ndarray:
    """(m,) bool: index triples idx (m, 3) lying in any of the boxes (loop over boxes, vectorised over idx)."""
    idx = np.asarray(idx, dtype=np.int64).reshape(-1, 3)
    inside = np.zeros(idx.shape[0], dtype=bool)
    for box in as_boxes(boxes):
        inside |= np.all((idx >= box[0]) & (idx <= box[1]), axis=1)
    return inside


def cells_of(box) -> np.ndarray:
    """(volume, 3) index triples of one box in C order (last axis fastest), as the solver numbers cells."""
    box = as_boxes(box)[0]
    axes = [np.arange(box[0, a], box[1, a] + 1) for a in range(3)]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


# -- proper nesting --------------------------------------------------------------------------------------
def periodic_images(boxes, domain, periodic) -> np.ndarray:
    """The boxes and their copies shifted by one domain length along every periodic axis (and their
    combinations): what a box near a periodic face sees across it."""
    b, dom = as_boxes(boxes), as_boxes(domain)[0]
    n = dom[1] - dom[0] + 1
    axes = [(-1, 0, 1) if periodic[a] else (0,) for a in range(3)]
    shifts = np.array([[i, j, k] for i in axes[0] for j in axes[1] for k in axes[2]], dtype=np.int64) * n
    return (b[None] + shifts[:, None, None, :]).reshape(-1, 2, 3)


def nesting_region(coarse_boxes, domain, width: int = 1, periodic=(False,) * 3) -> np.ndarray:
    """Disjoint coarse boxes where a finer level may lie: the coarse level's cells at least `width` coarse
    cells away from the coarse level's boundary, except where that boundary is the physical domain
    boundary (a fine level may touch the domain). Across a periodic face the coarse level continues
    with its periodic images, so a fine level may touch it where the coarse level wraps around."""
    domain = as_boxes(domain)
    ext = domain.copy()
    for a in range(3):
        if periodic[a]:
            ext[0, 0, a] -= width
            ext[0, 1, a] += width
    images = clip(periodic_images(coarse_boxes, domain, periodic), ext)
    outside = difference(ext, images)                 # cells near the domain not on the coarse level
    base = clip(coarse_boxes, domain)
    if outside.shape[0] == 0:
        return base
    forbidden = clip(grow(outside, width), domain)
    return difference(base, forbidden)


def check_nesting(fine_boxes, coarse_boxes, coarse_domain, width: int = 1, periodic=(False,) * 3) -> None:
    """Raise ValueError unless coarsen(fine) lies in the coarse level's nesting region (`width` coarse
    cells, periodic images included), the fine boxes are aligned to coarse cells and disjoint."""
    fine = as_boxes(fine_boxes)
    if fine.shape[0] == 0:
        return
    if np.any(fine[:, 0] % RATIO) or np.any((fine[:, 1] + 1) % RATIO):
        raise ValueError("fine boxes must be unions of refined coarse cells (even lo, odd hi)")
    if not are_disjoint(fine):
        raise ValueError("boxes of one level overlap")
    region = nesting_region(coarse_boxes, coarse_domain, width, periodic)
    if not covers(region, coarsen(fine)):
        raise ValueError(f"fine level not properly nested ({width} coarse cell(s)) in the coarse level")


def enforce_nesting(fine_boxes, coarse_boxes, coarse_domain, width: int = 1, periodic=(False,) * 3) -> np.ndarray:
    """Clip fine boxes (fine index space) to the refined nesting region: disjoint, properly nested boxes."""
    region = refine(nesting_region(coarse_boxes, coarse_domain, width, periodic))
    fine = as_boxes(fine_boxes)
    if fine.shape[0] == 0 or region.shape[0] == 0:
        return np.zeros((0, 2, 3), dtype=np.int64)
    clipped, _, _ = intersect_all(fine, region)
    return clipped
