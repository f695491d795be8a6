"""Interpolation and spreading between Lagrangian points and staggered face velocities, as sparse matrices.

For a velocity component d on a box (see `grid.StaggeredBox`):

* interpolation J_d (n_points x n_faces, CSR): U_L = sum_f u_f delta_h(x_f - X_L) dV, i.e. the row of point
  L holds the tensor-product kernel weights phi(rx) phi(ry) phi(rz); a row sums to 1 when the whole support
  lies inside the domain (fewer near a non-periodic boundary, where the kernel leaves the domain);
* spreading S_d = J_d^T diag(dV_L) / dV (n_faces x n_points, CSR): f_f = sum_L F_L delta_h(x_f - X_L) dV_L
  with dV_L = dA_L h, so that sum_f f_f dV = sum_L F_L dV_L exactly (same condition as above).

The matrices are assembled for all points x stencil entries at once (no loop over points): per axis the
kernel gives (m, width) indices and weights, their outer product gives the (m, width^3) entries of each row,
which are written straight into CSR arrays (every row has the same number of slots, so indptr is known
before the zeros are dropped). Periodic axes wrap indices modulo the level's cell count. Only points whose
support can touch the box are assembled; the others get empty rows, so that in a rank-decomposed grid each
rank's J_d u_d is a partial sum that an MPI Allreduce completes (see grid.py for face ownership).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .grid import StaggeredBox
from .kernels import Kernel, get_kernel

# Points are assembled in chunks so that the (chunk, width^3) temporaries stay small (~50 MB for Peskin).
_CHUNK_POINTS = 65536


def _axis_stencil(kernel: Kernel, coordinate: np.ndarray, box: StaggeredBox, axis: int, component: int,
                  for_spreading: bool):
    """Local face indices, weights and validity (m, w) of one axis for component `component`."""
    stagger = 0.0 if axis == component else 0.5
    q = (coordinate - box.x0[axis]) / box.dx[axis] - stagger
    index, weight = kernel.stencil(q)
    n_axis = box.domain_cells[axis]
    if box.periodic[axis]:
        index = np.mod(index, n_axis)
        if for_spreading and axis == component and box.hi[axis] == n_axis - 1:
            # Face N duplicates face 0 in a periodic direction; spreading writes both copies.
            duplicate = np.where(index == 0, n_axis, -1)
            weight = np.concatenate([weight, np.where(duplicate >= 0, weight, 0.0)], axis=1)
            index = np.concatenate([index, duplicate], axis=1)
    local = index - box.lo[axis]
    extent = box.cells[axis] + (1 if axis == component else 0)
    valid = (local >= 0) & (local < extent)
    if not for_spreading and axis == component:
        # Interpolation reads only owned faces: the upper face of the box belongs to the next box (or is the
        # periodic copy of face 0) unless it is the non-periodic upper wall of the domain.
        upper_is_wall = (box.hi[axis] + 1 == n_axis) and not box.periodic[axis]
        if not upper_is_wall:
            valid &= local < box.cells[axis]
    return local, weight, valid


def _stencils(kernel: Kernel, points: np.ndarray, box: StaggeredBox, component: int, for_spreading: bool,
              layout: str = "box"):
    """The kernel stencils of the points (all assumed near the box) for component `component`:
    (weight, column, valid, first, n_faces): (m, slots) weights (zero where not valid), face columns of the
    layout, validity (the face exists in the box), (m, 3) the first stencil index per axis (which fixes
    column and valid), and the number of faces of the layout. layout "box": columns are the box's full face
    array; "owned": only the faces the box owns (the leading ones along the component's axis), for solvers
    that store every face once."""
    if layout == "owned":
        for_spreading = False
        shape = box.owned_face_shape(component)
    elif layout == "box":
        shape = box.face_shape(component)
    else:
        raise ValueError(f"unknown face layout {layout!r} (box | owned)")
    n_faces = int(np.prod(shape))
    m = points.shape[0]
    index_dtype = np.int32 if n_faces < 2**31 else np.int64
    weights, columns, valids, firsts = [], [], [], []
    for start in range(0, m, _CHUNK_POINTS):
        chunk = points[start:start + _CHUNK_POINTS]
        stencil = [_axis_stencil(kernel, chunk[:, a], box, a, component, for_spreading) for a in range(3)]
        (ix, wx, vx), (iy, wy, vy), (iz, wz, vz) = stencil
        c = chunk.shape[0]
        # tensor product in two steps (x-y plane, then z): one full-size temporary instead of three
        weight_xy = ((wx * vx)[:, :, None] * (wy * vy)[:, None, :]).reshape(c, -1)
        weights.append((weight_xy[:, :, None] * (wz * vz)[:, None, :]).reshape(c, -1))
        column_xy = (ix.astype(index_dtype)[:, :, None] * shape[1] + iy.astype(index_dtype)[:, None, :]).reshape(c, -1)
        columns.append((column_xy[:, :, None] * shape[2] + iz.astype(index_dtype)[:, None, :]).reshape(c, -1))
        valids.append(((vx[:, :, None] & vy[:, None, :]).reshape(c, -1)[:, :, None] & vz[:, None, :]).reshape(c, -1))
        firsts.append(np.stack([ix[:, 0], iy[:, 0], iz[:, 0]], axis=1))
    if not weights:
        slots = kernel.width ** 3
        return (np.zeros((0, slots)), np.zeros((0, slots), dtype=index_dtype), np.zeros((0, slots), dtype=bool),
                np.zeros((0, 3), dtype=np.int64), n_faces)
    return np.concatenate(weights), np.concatenate(columns), np.concatenate(valids), np.concatenate(firsts), n_faces


def _stencil_rows(weight: np.ndarray, column: np.ndarray, valid: np.ndarray, n_faces: int):
    """(CSR (m x n_faces) of the valid stencil slots, the flat slot index of each of its entries). Every
    valid slot is kept, also the rare weight that is exactly zero (a face at the edge of the support): an
    explicit zero, harmless in products, which keeps the sparsity a function of the stencils alone (so that
    `BoxOperators.moved` can refill the weights)."""
    m = weight.shape[0]
    counts = valid.sum(axis=1)
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    slots = np.flatnonzero(valid.ravel())
    index_dtype = column.dtype if slots.size < 2**31 else np.int64
    matrix = sp.csr_matrix((weight.ravel()[slots], column.ravel()[slots].astype(index_dtype, copy=False),
                            indptr.astype(index_dtype)), shape=(m, n_faces))
    return matrix, slots


def _wraps_onto_itself(box: StaggeredBox, kernel: Kernel) -> bool:
    """A stencil wider than a (periodic) axis of the level wraps onto the same face twice."""
    return bool(np.any(box.domain_cells < kernel.width))


def _assemble_rows(kernel: Kernel, points: np.ndarray, box: StaggeredBox, component: int,
                   for_spreading: bool, layout: str = "box") -> sp.csr_matrix:
    """CSR (len(points) x n_faces) of kernel weights for the given points (all assumed near the box), in
    the face layout of `_stencils`."""
    weight, column, valid, _, n_faces = _stencils(kernel, points, box, component, for_spreading, layout)
    matrix, _ = _stencil_rows(weight, column, valid, n_faces)
    if _wraps_onto_itself(box, kernel):
        matrix.sum_duplicates()
    return matrix


def _transpose(matrix: sp.csr_matrix):
    """(matrix^T as CSR, for each of its entries the index of the entry of `matrix` it came from)."""
    ids = sp.csr_matrix((np.arange(1, matrix.nnz + 1, dtype=np.float64), matrix.indices, matrix.indptr),
                        shape=matrix.shape)
    transposed = ids.T.tocsr()
    order = transposed.data.astype(np.int64) - 1
    transposed.data = matrix.data[order]
    return transposed, order


def points_near_box(points: np.ndarray, box: StaggeredBox, kernel: Kernel) -> np.ndarray:
    """Indices of the points whose kernel support can touch the box (periodic axes: always kept)."""
    margin = (kernel.half_support + 1.0) * box.dx
    lower = box.x0 + box.lo * box.dx - margin
    upper = box.x0 + (box.hi + 1) * box.dx + margin
    inside = np.ones(points.shape[0], dtype=bool)
    for a in range(3):
        if box.periodic[a] and box.cells[a] < box.domain_cells[a]:
            # wrap the coordinate into the period starting at the box's lower bound before testing
            period = box.domain_cells[a] * box.dx[a]
            shifted = lower[a] + np.mod(points[:, a] - lower[a], period)
            inside &= shifted <= upper[a]
        elif not box.periodic[a]:
            inside &= (points[:, a] >= lower[a]) & (points[:, a] <= upper[a])
    return np.flatnonzero(inside)


def _expand_rows(matrix: sp.csr_matrix, rows: np.ndarray, n_rows: int) -> sp.csr_matrix:
    """Place the rows of `matrix` at positions `rows` of an (n_rows x n_cols) CSR with empty other rows."""
    counts = np.zeros(n_rows, dtype=np.int64)
    counts[rows] = np.diff(matrix.indptr)
    indptr = np.zeros(n_rows + 1, dtype=matrix.indptr.dtype)
    np.cumsum(counts, out=indptr[1:])
    return sp.csr_matrix((matrix.data, matrix.indices, indptr), shape=(n_rows, matrix.shape[1]))


def _keep_columns(matrix: sp.csr_matrix, keep_column: np.ndarray):
    """(Copy of a CSR matrix without the entries in columns where keep_column is False, the kept-entry mask)."""
    keep = keep_column[matrix.indices]
    kept_before = np.concatenate([[0], np.cumsum(keep)])
    indptr = kept_before[matrix.indptr].astype(matrix.indptr.dtype)
    return sp.csr_matrix((matrix.data[keep], matrix.indices[keep], indptr), shape=matrix.shape), keep


def interpolation_operator(points: np.ndarray, box: StaggeredBox, component: int, kernel="roma3",
                           owned_only: bool = True) -> sp.csr_matrix:
    """J_d (n_points x n_faces): U_L = J_d @ u_d.ravel(). With owned_only=False the columns of faces the box
    shares with a neighbour (or the periodic copy of face 0) are included too (used to form S_d)."""
    kernel = get_kernel(kernel)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    near = points_near_box(points, box, kernel)
    rows = _assemble_rows(kernel, points[near], box, component, for_spreading=not owned_only)
    return _expand_rows(rows, near, points.shape[0])


def _remap_rows(matrix: sp.csr_matrix, flat: np.ndarray, to_unknown, n: int):
    """(matrix in the numbering of `to_unknown` (n columns, -1: dropped), each row's entries in increasing
    column order, the `flat` tag of each kept entry). One-to-one maps only: no entries merge."""
    coo = matrix.tocoo()                     # CSR order
    col = to_unknown(coo.col.astype(np.int64))
    keep = np.flatnonzero(col >= 0)
    taken = keep[np.lexsort((col[keep], coo.row[keep]))]
    indptr = np.zeros(matrix.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(coo.row[taken], minlength=matrix.shape[0]), out=indptr[1:])
    index_dtype = np.int32 if max(n, taken.size) < 2**31 else np.int64
    remapped = sp.csr_matrix((coo.data[taken], col[taken].astype(index_dtype), indptr.astype(index_dtype)),
                             shape=(matrix.shape[0], n))
    return remapped, flat[taken]


def _replace_rows(matrix: sp.csr_matrix, flat: np.ndarray, rows: np.ndarray, new: sp.csr_matrix,
                  new_flat: np.ndarray):
    """(matrix with its rows `rows` (increasing) replaced by the rows of `new`, the entries' flat tags);
    the values of the result are left for the caller to fill."""
    m = matrix.shape[0]
    lengths = np.diff(matrix.indptr)
    new_lengths = np.diff(new.indptr)
    out_lengths = lengths.copy()
    out_lengths[rows] = new_lengths
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(out_lengths, out=indptr[1:])
    kept_row = np.ones(m, dtype=bool)
    kept_row[rows] = False
    entry_row = np.repeat(np.arange(m), lengths)
    old = np.flatnonzero(kept_row[entry_row])
    r = entry_row[old]
    dest_old = indptr[r] + old - matrix.indptr[r]
    r_new = np.repeat(np.arange(rows.size), new_lengths)
    dest_new = indptr[rows[r_new]] + np.arange(new.nnz) - new.indptr[r_new]
    nnz = int(indptr[-1])
    index_dtype = np.int32 if max(matrix.shape[1], nnz) < 2**31 else np.int64
    indices = np.empty(nnz, dtype=index_dtype)
    indices[dest_old] = matrix.indices[old]
    indices[dest_new] = new.indices
    tags = np.empty(nnz, dtype=np.int64)
    tags[dest_old] = flat[old]
    tags[dest_new] = new_flat
    return sp.csr_matrix((np.zeros(nnz), indices, indptr.astype(index_dtype)), shape=matrix.shape), tags


@dataclass
class StencilPattern:
    """What `BoxOperators.moved` needs to update J and S for moved points: the points near the box
    (`near`, and each point's position in it or -1), per component the first stencil index per axis of
    each near point (which fixes its columns), for each entry of J[d] its slot in the (near points,
    width^3) weights of `_stencils` (`flat`), for each entry of S[d] the entry of J[d] it transposes
    (`order`), and the face maps of `remap_faces` (None: the layout's own numbering)."""

    near: np.ndarray
    near_position: np.ndarray
    layout: str
    firsts: tuple
    flat: tuple
    order: tuple
    face_maps: tuple | None = None


#: above this fraction of points whose stencil moved, `moved` declines and the caller builds anew (a large
#: displacement: a coupling iteration moves the points by far less than h); not tuned
_MAX_MOVED_STENCILS = 0.2


@dataclass
class BoxOperators:
    """Interpolation J[d] and spreading S[d] of the three velocity components on one box, for one set of
    Lagrangian point positions. `active` lists the points whose support touches the box; `shapes` are the
    face-array shapes the operators act on (see `build`, layout).

    lagrangian_volume: (m,) dV_L = dA_L h [m^3]
    pattern: how J and S follow from the stencils (None in the box layout on a box that shares faces with
    another, and where a stencil wraps onto the same face twice): lets `moved` update them
    """

    box: StaggeredBox
    kernel: Kernel
    positions: np.ndarray
    lagrangian_volume: np.ndarray
    J: tuple
    S: tuple
    active: np.ndarray
    shapes: tuple = None       # face-array shape of each component in the operators' layout
    pattern: StencilPattern | None = None

    @classmethod
    def build(cls, box: StaggeredBox, positions: np.ndarray, areas: np.ndarray, kernel="roma3",
              layout: str = "box", spreading: bool = True) -> "BoxOperators":
        """Assemble J_d and S_d for Lagrangian points at `positions` (m, 3) [m] with area weights `areas`
        (m,) [m^2]. layout "box": face arrays of the whole box (grid convention: n + 1 faces along d, shared
        and periodic-duplicate faces included, S writes all copies); "owned": face arrays of the faces the
        box owns only (grid.py), as a solver storing each face once per rank (PETSc vectors) holds them;
        then S_d is exactly J_d^T diag(dV_L) / dV. spreading=False leaves S out (None): for a caller that
        remaps J (remap_faces) and forms S from it, since the transpose over a large virtual box (a refined
        grid's whole finest level) costs an index array of its size."""
        kernel = get_kernel(kernel)
        positions = np.array(positions, dtype=np.float64).reshape(-1, 3)
        areas = np.asarray(areas, dtype=np.float64).reshape(-1)
        m = positions.shape[0]
        lagrangian_volume = areas * box.h
        near = points_near_box(positions, box, kernel)
        scale = lagrangian_volume / box.cell_volume
        wraps = _wraps_onto_itself(box, kernel)
        J, S, firsts, flats, orders = [], [], [], [], []
        with_pattern = not wraps
        for d in range(3):
            # one assembly over all faces of the box (duplicates included) serves both operators: J keeps
            # the owned columns only, S is the scaled transpose of the full one
            weight, column, valid, first, n_faces = _stencils(kernel, positions[near], box, d, True, layout)
            rows, flat = _stencil_rows(weight, column, valid, n_faces)
            if wraps:
                rows.sum_duplicates()
            every = _expand_rows(rows, near, m)
            upper_is_wall = (box.hi[d] + 1 == box.domain_cells[d]) and not box.periodic[d]
            owns_all = upper_is_wall or layout == "owned"
            with_pattern = with_pattern and owns_all       # then S_d is the scaled transpose of J_d
            J.append(every if owns_all else _keep_columns(every, box.owned_face_mask(d).ravel())[0])
            firsts.append(first)
            flats.append(flat)
            if not spreading:                       # remap_faces forms S from the remapped J
                S.append(None)
                orders.append(None)
                continue
            spread, order = _transpose(every)       # columns of S_d are points: scale them by dV_L / dV
            spread.data *= scale[spread.indices]
            S.append(spread)                        # S_d = J_d^T diag(dV_L) / dV over all faces of the box
            orders.append(order)
        active = near[np.diff(J[0].indptr)[near] + np.diff(J[1].indptr)[near] + np.diff(J[2].indptr)[near] > 0]
        shapes = tuple(box.face_shape(d) if layout == "box" else box.owned_face_shape(d) for d in range(3))
        pattern = None
        if with_pattern:
            position = np.full(m, -1, dtype=np.int64)
            position[near] = np.arange(near.size)
            pattern = StencilPattern(near, position, layout, tuple(firsts), tuple(flats), tuple(orders))
        return cls(box, kernel, positions, lagrangian_volume, tuple(J), tuple(S), active, shapes, pattern)

    def moved(self, positions: np.ndarray) -> "BoxOperators | None":
        """The operators for the points at `positions` (m, 3) [m], from these: the rows of the points whose
        stencil moved are assembled anew (and remapped), the others only get new weights; the same
        matrices `build` (+ `remap_faces`) would give, entry for entry. None when the set of points near the
        box changed, when many stencils moved, or without a pattern: then build anew."""
        p = self.pattern
        positions = np.array(positions, dtype=np.float64).reshape(-1, 3)
        if p is None or positions.shape != self.positions.shape:
            return None
        near = points_near_box(positions, self.box, self.kernel)
        if not np.array_equal(near, p.near):
            return None
        scale = self.lagrangian_volume / self.box.cell_volume
        stencils, changed = [], []
        for d in range(3):
            stencil = _stencils(self.kernel, positions[near], self.box, d, True, p.layout)
            moved = np.flatnonzero(np.any(stencil[3] != p.firsts[d], axis=1))
            if moved.size > _MAX_MOVED_STENCILS * max(near.size, 1):
                return None
            stencils.append(stencil)
            changed.append(moved)
        J, S, flats, orders = [], [], [], []
        for d in range(3):
            weight, column, valid, _, n_faces = stencils[d]
            Jd, flat, order = self.J[d], p.flat[d], p.order[d]
            moved = changed[d]
            if moved.size:
                rows, sub = _stencil_rows(weight[moved], column[moved], valid[moved], n_faces)
                width = weight.shape[1]
                sub = moved[sub // width] * width + sub % width       # slots in the weights of all near points
                if p.face_maps is not None:
                    rows, sub = _remap_rows(rows, sub, *p.face_maps[d])
                Jd, flat = _replace_rows(Jd, flat, near[moved], rows, sub)
            Jd = sp.csr_matrix((weight.ravel()[flat], Jd.indices, Jd.indptr), shape=Jd.shape)
            J.append(Jd)
            flats.append(flat)
            if self.S[d] is None:
                S.append(None)
                orders.append(None)
                continue
            if moved.size:
                Sd, order = _transpose(Jd)
            else:
                Sd = self.S[d]
                Sd = sp.csr_matrix((Jd.data[order], Sd.indices, Sd.indptr), shape=Sd.shape)
            Sd.data *= scale[Sd.indices]
            S.append(Sd)
            orders.append(order)
        firsts = tuple(s[3] for s in stencils)
        active = near[np.diff(J[0].indptr)[near] + np.diff(J[1].indptr)[near] + np.diff(J[2].indptr)[near] > 0]
        pattern = StencilPattern(near, p.near_position, p.layout, firsts, tuple(flats), tuple(orders), p.face_maps)
        return BoxOperators(self.box, self.kernel, positions, self.lagrangian_volume, tuple(J), tuple(S),
                            active, self.shapes, pattern)

    def interpolate(self, velocities) -> np.ndarray:
        """(m, 3) velocities at the points [m/s] from face arrays (u, v, w); partial sums on a decomposed grid."""
        return np.stack([self.J[d] @ np.ravel(velocities[d]) for d in range(3)], axis=1)

    def spread(self, point_values: np.ndarray) -> list[np.ndarray]:
        """Face arrays (f_u, f_v, f_w) of the Eulerian density of the Lagrangian quantity (m, 3)."""
        return [(self.S[d] @ point_values[:, d]).reshape(self.shapes[d]) for d in range(3)]


def remap_faces(operators: BoxOperators, face_maps) -> BoxOperators:
    """The operators in another face numbering: face_maps[d] = (to_unknown, n_unknowns) where
    to_unknown(raveled face indices of the box's layout) gives the solver's local unknown number, or -1 for
    faces it does not hold (another rank's, or not on this grid level); one-to-one. A refined
    Navier-Stokes grid passes its finest-level face unknowns here: the kernel support of every point lies
    on that level by the tagging rule, so only other ranks' faces are dropped. J_d keeps the mapped columns
    (each row in increasing column order), S_d is rebuilt as J_d^T diag(dV_L) / dV, and the face arrays
    become flat vectors of n_unknowns. The pattern follows, so `moved` works on the result."""
    scale = operators.lagrangian_volume / operators.box.cell_volume
    p = operators.pattern
    J, S, shapes, flats, orders = [], [], [], [], []
    for d in range(3):
        to_unknown, n = face_maps[d]
        flat = p.flat[d] if p is not None else np.zeros(operators.J[d].nnz, dtype=np.int64)
        Jn, flat = _remap_rows(operators.J[d], flat, to_unknown, n)
        spread, order = _transpose(Jn)
        spread.data *= scale[spread.indices]
        J.append(Jn)
        S.append(spread)
        shapes.append((n,))
        flats.append(flat)
        orders.append(order)
    pattern = None if p is None else StencilPattern(p.near, p.near_position, p.layout, p.firsts, tuple(flats),
                                                    tuple(orders), tuple(face_maps))
    return BoxOperators(operators.box, operators.kernel, operators.positions, operators.lagrangian_volume,
                        tuple(J), tuple(S), operators.active, tuple(shapes), pattern)
