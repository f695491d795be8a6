"""Discrete operators of the MAC grid as assembled PETSc matrices (this rank's rows, global columns).

gradient G_d (faces of d x cells), divergence D_d (cells x faces of d), pressure Poisson sum_d D_d G_d
(formed by PETSc's product, so the projection removes the divergence to solver tolerance by
construction), and the component Laplacians with their boundary conditions eliminated into a constant
vector. Assembly is vectorised over the owned box; every rule mirrors boundary.fill_ghosts.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .boundary import Boundaries
from .layout import Layout


def petsc_matrix(PETSc, comm, csr: sp.csr_matrix, row_sizes, col_sizes):
    """PETSc AIJ from this rank's rows (scipy CSR with global column numbers)."""
    csr = csr.tocsr()
    csr.sum_duplicates()
    csr.sort_indices()
    it = PETSc.IntType
    mat = PETSc.Mat().createAIJ(size=(row_sizes, col_sizes),
                                csr=(csr.indptr.astype(it), csr.indices.astype(it), csr.data), comm=comm)
    mat.assemble()
    return mat


def poisson_operator(D, G):
    """-sum_d D_d G_d as one PETSc matrix, formed by PETSc's product so it is exactly the projection's
    operator (D: the divergence the projection's right-hand side uses)."""
    A = None
    for d in range(3):
        DG = D[d].matMult(G[d])
        A = DG if A is None else (A.axpy(1.0, DG) or A)
    A.scale(-1.0)
    return A


def _shifted(idx, axis, delta):
    out = list(idx)
    out[axis] = idx[axis] + delta
    return out


def gradient_csr(lay: Layout, bounds: Boundaries, d: int, dx) -> sp.csr_matrix:
    """G_d: (owned faces of d) x (all cells), [1/m]. Faces with prescribed normal velocity get empty rows;
    outflow faces use p = 0 half a cell out."""
    lo, shape = lay.owned_face_box(d)
    idx = Layout.box_indices(lo, shape)
    rows = np.arange(int(np.prod(shape))).reshape(shape)
    n = lay.cells[d]
    i = np.broadcast_to(idx[d], shape)
    h = dx[d]
    r_all, c_all, v_all = [], [], []
    if bounds.periodic[d]:
        left = _shifted(idx, d, -1)
        left[d] = np.mod(left[d], n)
        r_all += [rows.ravel(), rows.ravel()]
        c_all += [Layout.ravel(idx, lay.cells).ravel(), Layout.ravel(left, lay.cells).ravel()]
        v_all += [np.full(rows.size, 1.0 / h), np.full(rows.size, -1.0 / h)]
    else:
        inner = (i > 0) & (i < n)
        right = list(idx)
        right[d] = np.clip(idx[d], 0, n - 1)
        left = _shifted(idx, d, -1)
        left[d] = np.clip(left[d], 0, n - 1)
        cr = Layout.ravel(right, lay.cells)
        cl = Layout.ravel(left, lay.cells)
        r_all += [rows[inner], rows[inner]]
        c_all += [cr[inner], cl[inner]]
        v_all += [np.full(inner.sum(), 1.0 / h), np.full(inner.sum(), -1.0 / h)]
        if bounds.bc[d][0].pressure_dirichlet:
            m = i == 0
            r_all.append(rows[m]); c_all.append(cr[m]); v_all.append(np.full(m.sum(), 2.0 / h))
        if bounds.bc[d][1].pressure_dirichlet:
            m = i == n
            r_all.append(rows[m]); c_all.append(cl[m]); v_all.append(np.full(m.sum(), -2.0 / h))
    r, c, v = (np.concatenate(x) for x in (r_all, c_all, v_all))
    return sp.csr_matrix((v, (r, c)), shape=(rows.size, lay.n_cells))


def divergence_csr(lay: Layout, bounds: Boundaries, d: int, dx) -> sp.csr_matrix:
    """D_d: (owned cells) x (all faces of d), [1/m]: (u_{i+1} - u_i) / h along d."""
    lo, shape = lay.owned_cell_box()
    idx = Layout.box_indices(lo, shape)
    rows = np.arange(int(np.prod(shape)))
    counts = lay.faces(d)
    right = _shifted(idx, d, 1)
    if bounds.periodic[d]:
        right[d] = np.mod(right[d], lay.cells[d])
    cr = Layout.ravel(right, counts).ravel()
    cl = Layout.ravel(idx, counts).ravel()
    h = dx[d]
    r = np.concatenate([rows, rows])
    c = np.concatenate([cr, cl])
    v = np.concatenate([np.full(rows.size, 1.0 / h), np.full(rows.size, -1.0 / h)])
    return sp.csr_matrix((v, (r, c)), shape=(rows.size, lay.n_faces(d)))


def dirichlet_faces(lay: Layout, bounds: Boundaries, d: int):
    """(mask, values [m/s]) over the owned faces of d: faces whose normal velocity is prescribed."""
    lo, shape = lay.owned_face_box(d)
    mask = np.zeros(shape, dtype=bool)
    values = np.zeros(shape)
    if not bounds.periodic[d]:
        i = np.arange(lo[d], lo[d] + shape[d])
        for side, face in ((0, 0), (1, lay.cells[d])):
            kind, val = bounds.bc[d][side].component(d, d)
            if kind == "dirichlet":
                s = [slice(None)] * 3
                s[d] = i == face
                mask[tuple(s)] = True
                values[tuple(s)] = val
    return mask.ravel(), values.ravel()


def laplacian_csr(lay: Layout, bounds: Boundaries, d: int, dx):
    """Laplacian of component d with its boundary conditions: (L, b) with L u + b the discrete
    Laplacian [1/s per (m^2/s)] on owned non-Dirichlet faces (rows of Dirichlet faces are empty and the
    Dirichlet faces' columns are eliminated into b, which keeps L symmetric)."""
    lo, shape = lay.owned_face_box(d)
    idx = Layout.box_indices(lo, shape)
    nrow = int(np.prod(shape))
    rows = np.arange(nrow).reshape(shape)
    counts = lay.faces(d)
    dmask, dval = dirichlet_faces(lay, bounds, d)
    dmask = dmask.reshape(shape)
    live = ~dmask
    diag = np.zeros(shape)
    bvec = np.zeros(shape)
    r_all, c_all, v_all = [], [], []
    for e in range(3):
        h2 = dx[e] ** 2
        n_e = counts[e]                      # points along e (faces if e == d)
        for step, side in ((-1, 0), (1, 1)):
            nb = _shifted(idx, e, step)
            q = np.broadcast_to(nb[e], shape)
            diag -= 1.0 / h2
            if bounds.periodic[e]:
                nb[e] = np.mod(nb[e], lay.cells[e])
                inside = np.ones(shape, dtype=bool)
            else:
                inside = (q >= 0) & (q < n_e)
                nb[e] = np.clip(nb[e], 0, n_e - 1)
            cols = Layout.ravel(nb, counts)
            # neighbour outside the domain: ghost value from the boundary rule
            outside = live & ~inside
            kind, val = bounds.bc[e][side].component(d, e) if not bounds.periodic[e] else ("periodic", 0.0)
            if e != d:
                if kind == "dirichlet":
                    diag[outside] -= 1.0 / h2
                    bvec[outside] += 2.0 * val / h2
                else:
                    diag[outside] += 1.0 / h2
            else:
                diag[outside] += 1.0 / h2   # outflow face: ghost = boundary face (zero gradient)
            # neighbour inside: a Dirichlet boundary face of d is eliminated into b
            nb_dir = np.zeros(shape, dtype=bool)
            if e == d and not bounds.periodic[d]:
                for s2, face in ((0, 0), (1, lay.cells[d])):
                    k2, v2 = bounds.bc[d][s2].component(d, d)
                    if k2 == "dirichlet":
                        hit = live & inside & (q == face)
                        nb_dir |= hit
                        bvec[hit] += v2 / h2
            keep = live & inside & ~nb_dir
            r_all.append(rows[keep]); c_all.append(cols[keep]); v_all.append(np.full(keep.sum(), 1.0 / h2))
    diag[dmask] = 0.0
    # every row keeps its diagonal entry (explicit zero on Dirichlet rows) so that I - c L can be formed
    # in place by scale + shift without new nonzeros
    r_all.append(rows.ravel()); c_all.append(Layout.ravel(idx, counts).ravel()); v_all.append(diag.ravel())
    r, c, v = (np.concatenate(x) for x in (r_all, c_all, v_all))
    L = sp.csr_matrix((v, (r, c)), shape=(nrow, lay.n_faces(d)))
    return L, bvec.ravel()
