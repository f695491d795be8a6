"""Tagging cells of a level for refinement.

Tags are a sparse set: an (m, 3) int64 array of unique cell indices of one level's index space, so that a
level whose index space would not fit in memory (level 2 of a large base grid) is never allocated densely.

`tag_near_points`: cells whose centre lies within `radius` [m] of any Lagrangian point, in the max norm
(default: the regularised delta kernels are tensor products, so their support is a cube) or the Euclidean
norm. In the max norm the cells near one point are an index box, and the union of the points' boxes is
painted on a dense difference array over their bounding box (counts at the 8 corners, 3 prefix sums); otherwise
(or when that bounding box is very large) candidates come from a sparse separable dilation of the points'
own cells and the exact test is a cKDTree query. `surface_radius` gives the radius that puts the whole
kernel support of every point, plus `buffer_cells`, on the finest level.
"""
from __future__ import annotations

from itertools import product

import numpy as np
from scipy.spatial import cKDTree


def _unique_rows(idx: np.ndarray) -> np.ndarray:
    """Unique index triples in C order (lexicographic). Raveled to one int64 key first: np.unique on
    rows (axis=0) sorts structured views and is ~10x slower."""
    if idx.shape[0] == 0:
        return idx.reshape(0, 3)
    if idx.min() < 0 or idx.max() >= 2 ** 20:
        return np.unique(idx, axis=0)
    m = int(idx.max()) + 1
    keys = np.unique((idx[:, 0] * m + idx[:, 1]) * m + idx[:, 2])
    return np.stack([keys // (m * m), (keys // m) % m, keys % m], axis=1)


def surface_radius(finest_dx, half_support: float, buffer_cells: int) -> float:
    """Tag radius [m] (max norm) around each Lagrangian point for the level below the finest.

    A kernel of half-width `half_support` (in finest spacings: 1.5 roma3, 2 peskin4) touches faces up to
    that distance from the point; the cells owning those faces have centres up to half a cell further
    out. `buffer_cells` finest cells are added so the body can move between regrids without leaving
    the finest level."""
    h = float(np.max(finest_dx))
    return (half_support + 0.5 + buffer_cells) * h


def periodic_point_images(pts, x0, length, radius, periodic):
    """The points plus their images one period away along periodic axes, for points within `radius` of
    a periodic face (the only ones whose images can reach a cell of the domain)."""
    for a in range(3):
        if not periodic[a]:
            continue
        near_lo = pts[:, a] - x0[a] <= radius
        near_hi = x0[a] + length[a] - pts[:, a] <= radius
        up, down = pts[near_lo].copy(), pts[near_hi].copy()
        up[:, a] += length[a]
        down[:, a] -= length[a]
        pts = np.concatenate([pts, up, down])
    return pts


#: the largest bounding box (cells) painted densely by `tag_near_points` (int64 counts: 32 MB per array, a
#: few of them at once); larger ones take the sparse path
DENSE_TAG_BOX_CELLS = 4_000_000


def tag_near_points(points, x0, dx, cells, radius: float, norm: str = "max", periodic=(False,) * 3) -> np.ndarray:
    """Unique (m, 3) cell indices of the level (spacing dx [m], index space 0..cells-1, lower corner x0 [m])
    whose centre is within `radius` [m] of any point of `points` (N, 3) [m] or of its periodic images, in
    C (lexicographic) order. norm: 'max' or 'euclidean'."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    x0, dx = np.asarray(x0, float), np.asarray(dx, float)
    cells = np.asarray(cells, dtype=np.int64)
    if pts.shape[0] == 0:
        return np.zeros((0, 3), dtype=np.int64)
    pts = periodic_point_images(pts, x0, cells * dx, radius, periodic)
    if norm == "max":
        painted = _painted_boxes(pts, x0, dx, cells, radius)
        if painted is not None:
            return painted
    return _near_points_sparse(pts, x0, dx, cells, radius, norm)


def _painted_boxes(pts, x0, dx, cells, radius: float) -> np.ndarray | None:
    """The max-norm tags as the union of the points' index boxes (cells whose centre x0 + (i + 1/2) dx
    lies in [p - r, p + r] per axis), or None when their bounding box exceeds DENSE_TAG_BOX_CELLS. Measured
    on the 2-level Stokes cylinder's surface tags (252 points, both levels): 0.9 ms per regrid check
    against 16 ms for the sparse path, whose sorts dominate (both beside another job)."""
    r = radius * (1.0 + 1e-12)                     # the sparse path's cKDTree bound
    lo = np.maximum(np.ceil((pts - r - x0) / dx - 0.5).astype(np.int64), 0)
    hi = np.minimum(np.floor((pts + r - x0) / dx - 0.5).astype(np.int64), cells - 1)
    inside = np.all(lo <= hi, axis=1)
    lo, hi = lo[inside], hi[inside]
    if lo.shape[0] == 0:
        return np.zeros((0, 3), dtype=np.int64)
    origin = lo.min(axis=0)
    shape = hi.max(axis=0) - origin + 1
    if int(np.prod(shape)) > DENSE_TAG_BOX_CELLS:
        return None
    ends = (lo - origin, hi - origin + 1)          # each box as [start, stop) in the difference array
    size = tuple(int(n) for n in shape + 1)
    signed = {1: [], -1: []}                       # +1 at corners with an even number of stops, else -1
    for corner in product((0, 1), repeat=3):
        at = tuple(ends[c][:, a] for a, c in enumerate(corner))
        signed[-1 if sum(corner) % 2 else 1].append(np.ravel_multi_index(at, size))
    n = int(np.prod(size))
    difference = (np.bincount(np.concatenate(signed[1]), minlength=n)
                  - np.bincount(np.concatenate(signed[-1]), minlength=n)).reshape(size)
    covered = difference.cumsum(axis=0).cumsum(axis=1).cumsum(axis=2)[:-1, :-1, :-1] > 0
    return np.argwhere(covered).astype(np.int64) + origin


def _near_points_sparse(pts, x0, dx, cells, radius: float, norm: str) -> np.ndarray:
    """`tag_near_points` by a sparse dilation of the points' own cells and a cKDTree test (points with
    their periodic images already)."""
    p = {"max": np.inf, "euclidean": 2}[norm]
    own = np.floor((pts - x0) / dx).astype(np.int64)
    # cells whose centre is within radius along axis a differ from the point's cell by at most reach[a]
    reach = np.ceil(radius / dx + 0.5).astype(np.int64)
    cand = _unique_rows(own)
    for a in range(3):                       # separable dilation of the sparse set
        offs = np.arange(-reach[a], reach[a] + 1)
        grown = np.repeat(cand, offs.size, axis=0)
        grown[:, a] += np.tile(offs, cand.shape[0])
        grown = grown[(grown[:, a] >= 0) & (grown[:, a] < cells[a])]
        cand = _unique_rows(grown)
    if cand.shape[0] == 0:
        return cand
    centres = x0 + (cand + 0.5) * dx
    dist, _ = cKDTree(pts).query(centres, k=1, p=p, distance_upper_bound=radius * (1 + 1e-12))
    return cand[np.isfinite(dist)]


def surface_tags(points, x0, base_dx, base_cells, levels: int, half_support: float, buffer_cells: int,
                 norm: str = "max", periodic=(False,) * 3) -> list:
    """Tags for `levels` refinement levels around Lagrangian points: tags[l] are level-l cells whose
    children must exist because a child centre lies within surface_radius(h_{l+1}) of a point. A child
    centre is at most h_{l+1}/2 per axis from its parent's centre, so level l tags with that much more
    radius (sqrt(3) h_{l+1}/2 in the Euclidean norm). Coarser levels thereby tag bands that are twice as
    wide in metres as the next finer one: a gradual transition, like IBAMR's per-level tagging."""
    base_dx = np.asarray(base_dx, float)
    base_cells = np.asarray(base_cells, dtype=np.int64)
    out = []
    for l in range(levels):
        dx, child = base_dx / 2 ** l, base_dx / 2 ** (l + 1)
        slack = 0.5 * float(np.max(child)) * (1.0 if norm == "max" else np.sqrt(3.0))
        r = surface_radius(child, half_support, buffer_cells) + slack
        out.append(tag_near_points(points, x0, dx, base_cells * 2 ** l, r, norm, periodic))
    return out


def tag_vorticity(vorticity_magnitude, threshold: float, offset=(0, 0, 0)) -> np.ndarray:
    """Cells of a cell-centred array (one box, its lower index `offset`) with |omega| > threshold [1/s]."""
    idx = np.argwhere(np.asarray(vorticity_magnitude) > threshold).astype(np.int64)
    return idx + np.asarray(offset, dtype=np.int64)


def buffer_tags(tags, n: int, cells, periodic=(False,) * 3) -> np.ndarray:
    """Grow a tag set by n cells in every direction (a cube: max norm), clipped to the index space or
    wrapped around periodic axes."""
    tags = np.asarray(tags, dtype=np.int64).reshape(-1, 3)
    cells = np.asarray(cells, dtype=np.int64)
    out = _unique_rows(tags)
    for a in range(3):
        offs = np.arange(-n, n + 1)
        grown = np.repeat(out, offs.size, axis=0)
        grown[:, a] += np.tile(offs, out.shape[0])
        if periodic[a]:
            grown[:, a] = np.mod(grown[:, a], cells[a])
        else:
            grown = grown[(grown[:, a] >= 0) & (grown[:, a] < cells[a])]
        out = _unique_rows(grown)
    return out


def coarsen_tags(tags, ratio: int = 2) -> np.ndarray:
    """The coarse cells containing fine tagged cells."""
    return _unique_rows(np.floor_divide(np.asarray(tags, dtype=np.int64).reshape(-1, 3), ratio))


def merge_tags(*sets) -> np.ndarray:
    parts = [np.asarray(s, dtype=np.int64).reshape(-1, 3) for s in sets]
    return _unique_rows(np.concatenate(parts, axis=0))
