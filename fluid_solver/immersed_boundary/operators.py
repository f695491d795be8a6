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


def _assemble_rows(kernel: Kernel, points: np.ndarray, box: StaggeredBox, component: int,
                   for_spreading: bool, layout: str = "box") -> sp.csr_matrix:
    """CSR (len(points) x n_faces) of kernel weights for the given points (all assumed near the box).
    layout "box": columns are the box's full face array; "owned": only the faces the box owns (which are
    the leading ones along the component's axis), for solvers that store every face once."""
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
    data_parts, col_parts, count_parts = [], [], []
    for start in range(0, m, _CHUNK_POINTS):
        chunk = points[start:start + _CHUNK_POINTS]
        (ix, wx, vx), (iy, wy, vy), (iz, wz, vz) = (
            _axis_stencil(kernel, chunk[:, a], box, a, component, for_spreading) for a in range(3))
        c = chunk.shape[0]
        # tensor product in two steps (x-y plane, then z): one full-size temporary instead of three
        weight_xy = ((wx * vx)[:, :, None] * (wy * vy)[:, None, :]).reshape(c, -1)
        weight = (weight_xy[:, :, None] * (wz * vz)[:, None, :]).reshape(c, -1)
        column_xy = (ix.astype(index_dtype)[:, :, None] * shape[1] + iy.astype(index_dtype)[:, None, :]).reshape(c, -1)
        column = (column_xy[:, :, None] * shape[2] + iz.astype(index_dtype)[:, None, :]).reshape(c, -1)
        if vx.all() and vy.all() and vz.all():
            # whole stencils inside the box (the common case): keep every slot; the rare weights that are
            # exactly zero (a face at the edge of the support) stay as explicit zeros, harmless in products
            data_parts.append(weight.ravel())
            col_parts.append(column.ravel())
            count_parts.append(np.full(c, weight.shape[1], dtype=np.int64))
        else:
            keep = weight != 0.0
            data_parts.append(weight[keep])
            col_parts.append(column[keep])
            count_parts.append(keep.sum(axis=1))
    counts = np.concatenate(count_parts) if count_parts else np.zeros(0, dtype=np.int64)
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    data = np.concatenate(data_parts) if data_parts else np.zeros(0)
    cols = np.concatenate(col_parts) if col_parts else np.zeros(0, dtype=np.int64)
    if data.size >= 2**31:
        index_dtype = np.int64
    matrix = sp.csr_matrix((data, cols.astype(index_dtype, copy=False), indptr.astype(index_dtype)),
                           shape=(m, n_faces))
    if np.any(box.domain_cells < kernel.width):
        matrix.sum_duplicates()   # a stencil wider than a periodic axis wraps onto the same face twice
    return matrix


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


def _keep_columns(matrix: sp.csr_matrix, keep_column: np.ndarray) -> sp.csr_matrix:
    """Copy of a CSR matrix without the entries in columns where keep_column is False."""
    keep = keep_column[matrix.indices]
    kept_before = np.concatenate([[0], np.cumsum(keep)])
    indptr = kept_before[matrix.indptr].astype(matrix.indptr.dtype)
    return sp.csr_matrix((matrix.data[keep], matrix.indices[keep], indptr), shape=matrix.shape)


def interpolation_operator(points: np.ndarray, box: StaggeredBox, component: int, kernel="roma3",
                           owned_only: bool = True) -> sp.csr_matrix:
    """J_d (n_points x n_faces): U_L = J_d @ u_d.ravel(). With owned_only=False the columns of faces the box
    shares with a neighbour (or the periodic copy of face 0) are included too (used to form S_d)."""
    kernel = get_kernel(kernel)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    near = points_near_box(points, box, kernel)
    rows = _assemble_rows(kernel, points[near], box, component, for_spreading=not owned_only)
    return _expand_rows(rows, near, points.shape[0])


@dataclass
class BoxOperators:
    """Interpolation J[d] and spreading S[d] of the three velocity components on one box, for one set of
    Lagrangian point positions. `active` lists the points whose support touches the box; `shapes` are the
    face-array shapes the operators act on (see `build`, layout).

    lagrangian_volume: (m,) dV_L = dA_L h [m^3]
    """

    box: StaggeredBox
    kernel: Kernel
    positions: np.ndarray
    lagrangian_volume: np.ndarray
    J: tuple
    S: tuple
    active: np.ndarray
    shapes: tuple = None       # face-array shape of each component in the operators' layout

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
        J, S = [], []
        for d in range(3):
            # one assembly over all faces of the box (duplicates included) serves both operators: J keeps
            # the owned columns only, S is the scaled transpose of the full one
            every = _expand_rows(_assemble_rows(kernel, positions[near], box, d, True, layout), near, m)
            upper_is_wall = (box.hi[d] + 1 == box.domain_cells[d]) and not box.periodic[d]
            owns_all = upper_is_wall or layout == "owned"
            J.append(every if owns_all else _keep_columns(every, box.owned_face_mask(d).ravel()))
            if not spreading:                       # remap_faces forms S from the remapped J
                S.append(None)
                continue
            spread = every.T.tocsr()                # columns of S_d are points: scale them by dV_L / dV
            spread.data *= scale[spread.indices]
            S.append(spread)                        # S_d = J_d^T diag(dV_L) / dV over all faces of the box
        active = near[np.diff(J[0].indptr)[near] + np.diff(J[1].indptr)[near] + np.diff(J[2].indptr)[near] > 0]
        shapes = tuple(box.face_shape(d) if layout == "box" else box.owned_face_shape(d) for d in range(3))
        return cls(box, kernel, positions, lagrangian_volume, tuple(J), tuple(S), active, shapes)

    def interpolate(self, velocities) -> np.ndarray:
        """(m, 3) velocities at the points [m/s] from face arrays (u, v, w); partial sums on a decomposed grid."""
        return np.stack([self.J[d] @ np.ravel(velocities[d]) for d in range(3)], axis=1)

    def spread(self, point_values: np.ndarray) -> list[np.ndarray]:
        """Face arrays (f_u, f_v, f_w) of the Eulerian density of the Lagrangian quantity (m, 3)."""
        return [(self.S[d] @ point_values[:, d]).reshape(self.shapes[d]) for d in range(3)]


def remap_faces(operators: BoxOperators, face_maps) -> BoxOperators:
    """The operators in another face numbering: face_maps[d] = (to_unknown, n_unknowns) where
    to_unknown(raveled face indices of the box's layout) gives the solver's local unknown number, or -1 for
    faces it does not hold (another rank's, or not on this grid level). A refined Navier-Stokes grid passes
    its finest-level face unknowns here: the kernel support of every point lies on that level by the
    tagging rule, so only other ranks' faces are dropped. J_d keeps the mapped columns, S_d is rebuilt as
    J_d^T diag(dV_L) / dV, and the face arrays become flat vectors of n_unknowns."""
    scale = operators.lagrangian_volume / operators.box.cell_volume
    J, S, shapes = [], [], []
    for d in range(3):
        to_unknown, n = face_maps[d]
        Jd = operators.J[d].tocoo()
        col = to_unknown(Jd.col.astype(np.int64))
        keep = col >= 0
        Jn = sp.csr_matrix((Jd.data[keep], (Jd.row[keep], col[keep])), shape=(Jd.shape[0], n))
        spread = Jn.T.tocsr()
        spread.data *= scale[spread.indices]
        J.append(Jn)
        S.append(spread)
        shapes.append((n,))
    return BoxOperators(operators.box, operators.kernel, operators.positions, operators.lagrangian_volume,
                        tuple(J), tuple(S), operators.active, tuple(shapes))
