"""Moving data from an old hierarchy to a new one at a regrid, as sparse matrices (new x old).

Cell data (pressure, warm starts): a new leaf cell that was a leaf at the same level copies it; one that
was covered takes the mean of the old children (recursively); one that was coarser in the old hierarchy
takes its old ancestor's value (piecewise constant). Every rule preserves sum(V p) over a region
refined or coarsened, and constants.

Face data (MAC velocity): a face that was an unknown at the same level copies it; one whose region was
finer takes the mean of the 4 old child faces (recursively; the composite rule coarse face = mean of
fine faces); one whose region was coarser is prolonged from its parent cell P (divergence-preserving,
in the spirit of Toth & Roe 2002):
  * the 24 fine faces on P's boundary: the old fine face where the old hierarchy had one (P next to an
    old finer region), else the old coarse face value (constant across the face);
  * P's 12 interior fine faces x = W y from those 24 values y, with one constant 12 x 24 matrix W: the
    linear-along-the-normal guess x0 (mean of the two boundary faces in line) corrected by the
    minimum-norm change that gives all 8 children the same divergence (that of P). When the boundary
    values are constant per coarse face the guess already satisfies it and W y = x0.
Each new coarse cell gets the volume mean of its old children's divergence and each new fine cell its
old parent's, so a discretely divergence-free field stays divergence-free through a regrid (tested);
the regrid needs no extra projection.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .composite_mac import CompositeMAC
from .leaves import LeafNumbering


def _interior_face_weights() -> np.ndarray:
    """W (12 x 24) of P's interior fine faces from its boundary fine faces (flux units, unit areas).

    Face numbering inside P: along axis d, position q in {0, 1, 2} (0, 2 on P's boundary), tangential
    offsets (o1, o2) over the other two axes in increasing order; interior j = 4 d + 2 o1 + o2,
    boundary i = 8 d + 4 (q // 2) + 2 o1 + o2."""
    cells = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
    B, E = np.zeros((8, 12)), np.zeros((8, 24))
    for k, cell in enumerate(cells):
        for d in range(3):
            t1, t2 = [a for a in range(3) if a != d]
            o1, o2 = cell[t1], cell[t2]
            for q, sign in ((cell[d], -1.0), (cell[d] + 1, 1.0)):
                if q == 1:
                    B[k, 4 * d + 2 * o1 + o2] += sign
                else:
                    E[k, 8 * d + 4 * (q // 2) + 2 * o1 + o2] += sign
    s = E.sum(axis=0)                                  # outward sign of each boundary face for P
    K = np.full((8, 1), 1.0 / 8.0) @ s[None, :] - E     # B x must equal K y: equal divergences
    X0 = np.zeros((12, 24))
    for d in range(3):
        for o in range(4):
            X0[4 * d + o, 8 * d + o] = X0[4 * d + o, 8 * d + 4 + o] = 0.5
    Bp = np.linalg.pinv(B)
    return X0 - Bp @ (B @ X0) + Bp @ K


_W = _interior_face_weights()


def cell_transfer(old: LeafNumbering, new: LeafNumbering) -> sp.csr_matrix:
    """(new.n x old.n) matrix: p_new = T p_old."""
    R, C, V = [], [], []
    for l in range(new.h.n_levels):                    # one vectorised pass per level
        idx, rows = new.leaf_cells(l)
        # the finest old level holding the cell (or an ancestor of it); value_stencil averages the old
        # children where the old hierarchy was finer
        done = np.zeros(idx.shape[0], dtype=bool)
        lv_ = l
        while not done.all():
            todo = np.nonzero(~done)[0]
            q = np.floor_divide(idx[todo], 2 ** (l - lv_))
            ok = old.in_level(lv_, q) if lv_ < old.h.n_levels else np.zeros(todo.size, dtype=bool)
            if ok.any():
                r, c, w = old.value_stencil(lv_, q[ok])
                R.append(rows[todo[ok]][r]); C.append(c); V.append(w)
                done[todo[ok]] = True
            lv_ -= 1
            if lv_ < 0 and not done.all():
                raise ValueError("new cell outside the old level 0")
    r, c, v = (np.concatenate(x) for x in (R, C, V))
    return sp.csr_matrix((v, (r, c)), shape=(new.n, old.n))


def face_offsets(mac: CompositeMAC) -> np.ndarray:
    """Start of each component in the concatenated face vector (u, v, w)."""
    return np.concatenate([[0], np.cumsum([mac.n_faces(d) for d in range(3)])])


def _face_stencil(mac: CompositeMAC, l: int, d: int, f: np.ndarray):
    """Old face values of component d at level-l faces f (m, 3) as (query row, old unknown in the
    concatenated (u, v, w) vector, weight)."""
    f = mac._normalise(l, d, f) if l < mac.h.n_levels else f
    num = mac.lookup(l, d, f) if l < mac.h.n_levels else np.full(f.shape[0], -1)
    have = num >= 0
    R, C, V = [np.nonzero(have)[0]], [num[have] + face_offsets(mac)[d]], [np.ones(int(have.sum()))]
    miss = np.nonzero(~have)[0]
    if miss.size:
        fm = f[miss]
        finer = np.zeros(miss.size, dtype=bool)
        if l + 1 < mac.h.n_levels:
            lo, hi, at_lo, at_hi = mac._sides(l, d, fm)
            finer[~at_lo] |= mac.leaves.in_level(l + 1, 2 * lo[~at_lo])
            finer[~at_hi] |= mac.leaves.in_level(l + 1, 2 * hi[~at_hi])
        t1, t2 = [a for a in range(3) if a != d]
        k = np.nonzero(finer)[0]
        if k.size:                                      # mean of the 4 child faces
            for o1 in (0, 1):
                for o2 in (0, 1):
                    ff = 2 * fm[k]
                    ff[:, t1] += o1
                    ff[:, t2] += o2
                    r, c, w = _face_stencil(mac, l + 1, d, ff)
                    R.append(miss[k][r]); C.append(c); V.append(0.25 * w)
        k = np.nonzero(~finer)[0]
        if k.size:                                      # prolong from level l-1
            if l == 0:
                raise ValueError("level-0 face missing from the old hierarchy")
            g = fm[k]
            parent = np.floor_divide(g, 2)
            even = g[:, d] % 2 == 0
            pf = parent.copy()
            pf[even, d] = g[even, d] // 2               # coincident coarse face
            r, c, w = _face_stencil(mac, l - 1, d, pf[even])
            R.append(miss[k][even][r]); C.append(c); V.append(w)
            odd = np.nonzero(~even)[0]
            if odd.size:                                # interior face of P: W times P's boundary faces
                P = parent[odd]
                j = 4 * d + 2 * (g[odd, t1] % 2) + (g[odd, t2] % 2)
                for e in range(3):
                    u1, u2 = [a for a in range(3) if a != e]
                    for q in (0, 1):
                        for o1 in (0, 1):
                            for o2 in (0, 1):
                                ff = 2 * P
                                ff[:, e] += 2 * q
                                ff[:, u1] += o1
                                ff[:, u2] += o2
                                w_i = _W[j, 8 * e + 4 * q + 2 * o1 + o2]
                                nz = np.nonzero(np.abs(w_i) > 1e-14)[0]
                                if nz.size == 0:
                                    continue
                                r, c, w = _face_stencil(mac, l, e, ff[nz])
                                R.append(miss[k][odd][nz][r]); C.append(c); V.append(w_i[nz][r] * w)
    return np.concatenate(R), np.concatenate(C), np.concatenate(V)


def face_transfer(old: CompositeMAC, new: CompositeMAC) -> sp.csr_matrix:
    """Matrix T with u_new = T u_old on the concatenated (u, v, w) face vectors (`face_offsets`): the
    interior faces of newly refined cells mix components, so T is one block matrix."""
    R, C, V = [], [], []
    off = face_offsets(new)
    for d in range(3):
        fc = new.faces[d]
        for l in range(new.h.n_levels):
            rows = np.nonzero(fc["level"] == l)[0]
            if rows.size:
                r, c, w = _face_stencil(old, l, d, fc["idx"][rows])
                R.append(off[d] + rows[r]); C.append(c); V.append(w)
    r, c, v = (np.concatenate(x) for x in (R, C, V))
    T = sp.csr_matrix((v, (r, c)), shape=(off[-1], face_offsets(old)[-1]))
    T.sum_duplicates()
    T.eliminate_zeros()
    return T
