"""Values of a composite face field anywhere on a level, and the face operators built from them.

`FaceValues.matrix(l, d, f)` expresses the value of velocity component d at level-l face indices f (m, 3)
as an affine function W u_d + c of the face unknowns (composite_mac.CompositeMAC numbering):

* a face unknown of level l: itself;
* a face inside level l that is not an unknown because level l+1 covers a side: the mean of the 4 level-l+1
  faces on it (the restriction the composite divergence uses, so a coarse-fine face has one value);
* a face outside level l (a ghost beyond a coarse-fine interface): interpolated from level l-1, with the
  4-point cubic (-1, 9, 9, -1)/16 along the normal axis where the fine face lies between two coarse faces
  (identity where it coincides with one) and the 3-point quadratic at xi = -1/4 or +1/4 along the two
  tangential axes (the fine cell-centre offsets). Interpolation error O(h^3), so a Laplacian built on these
  ghosts has O(h) truncation error on the interface faces only (cf. composite_poisson);
* outside the domain: the boundary rule of boundary.fill_ghosts (odd mirror about the wall value for
  Dirichlet components, even mirror or boundary-face value for Neumann ones), which brings the constant c.

Covered coarse stencil points resolve to fine unknowns and ghosts outside level l-1 to level l-2, so the
recursion ends on unknowns; every call is vectorised over its query set.

Built on it (rows = this rank's face unknowns of component d, columns = all face unknowns of a component):

* `neighbour_matrix(d, c, offsets)`: the values of component c at level-l face offsets from each face of d,
  stacked block by block, which the composite advection reads (advection on faces of all levels at once);
* `cell_average(d)`: cell-centred u_d on the leaf cells (mean of the two faces along d).

The viscous operator and the advective fluxes built on these values are made conservative across levels
by amr/composite_fluxes.py (refluxing, stretched interface control volumes).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .cf_interp import quadratic_weights

_CUBIC_MID = np.array([-1.0, 9.0, 9.0, -1.0]) / 16.0
_PAD = 16          # ghost indices reach at most a few cells beyond a level's index space


class FaceValues:
    def __init__(self, mac, bounds):
        """mac: CompositeMAC; bounds: navier_stokes.boundary.Boundaries."""
        self.mac = mac
        self.h = mac.h
        self.leaves = mac.leaves
        self.bounds = bounds
        self.periodic = tuple(bounds.periodic)
        # (kind, value) per component d, axis, side
        self.rule = [[[bounds.bc[a][s].component(d, a) if not self.periodic[a] else ("periodic", 0.0)
                       for s in (0, 1)] for a in range(3)] for d in range(3)]

    # -- the recursion ---------------------------------------------------------------------------------
    def _entries(self, l: int, d: int, f: np.ndarray, depth: int = 0, dedupe: bool = True):
        """(rows, cols, weights, const) with value(f[q]) = sum_{rows == q} w u_d[col] + const[q]."""
        if depth > 64:
            raise RuntimeError("composite face values: recursion did not end (hierarchy not nested?)")
        f = np.array(f, dtype=np.int64).reshape(-1, 3)
        m = f.shape[0]
        if dedupe and m > 256:
            # neighbour queries and coarse stencils repeat the same faces many times: solve each once
            # (measured: 3x less set-up time on the seed spool's 6.4e5 cells)
            span = self.h.levels[l].cells.astype(np.int64) + 2 * _PAD + 1
            key = ((f[:, 0] + _PAD) * span[1] + (f[:, 1] + _PAD)) * span[2] + (f[:, 2] + _PAD)
            _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
            if first.size < 0.8 * m:
                r, c, w, k = self._entries(l, d, f[first], depth, dedupe=False)
                W = sp.csr_matrix((w, (r, c)), shape=(first.size, self.mac.n_faces(d)))
                W = W[inverse].tocoo()
                return W.row.astype(np.int64), W.col.astype(np.int64), W.data, k[inverse]
        const = np.zeros(m)
        R, C, W = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0)]
        if m == 0:
            return R[0], C[0], W[0], const
        n = self.h.levels[l].cells
        todo = np.ones(m, dtype=bool)
        # 1. outside the domain: boundary rules (one axis per pass; the recursion handles the others)
        for a in range(3):
            if self.periodic[a]:
                f[:, a] = np.mod(f[:, a], n[a])
                continue
            top = n[a] if a == d else n[a] - 1            # last face (a == d) or cell index along a
            for side in (0, 1):
                out = todo & ((f[:, a] < 0) if side == 0 else (f[:, a] > top))
                if not out.any():
                    continue
                kind, value = self.rule[d][a][side]
                q = np.nonzero(out)[0]
                g = f[q].copy()
                bnd = 0 if side == 0 else top
                if a == d:
                    if kind == "dirichlet":          # odd mirror about the boundary face
                        g[:, a] = 2 * bnd - g[:, a]
                        sign, add = -1.0, 2.0 * value
                    else:                             # boundary-face value (zero gradient)
                        g[:, a] = bnd
                        sign, add = 1.0, 0.0
                else:                                 # mirror about the wall half a cell out
                    g[:, a] = (-1 - g[:, a]) if side == 0 else (2 * n[a] - 1 - g[:, a])
                    sign, add = (-1.0, 2.0 * value) if kind == "dirichlet" else (1.0, 0.0)
                r, c, w, k = self._entries(l, d, g, depth + 1)
                R.append(q[r]); C.append(c); W.append(sign * w)
                const[q] += add + sign * k
                todo[q] = False
        rest = np.nonzero(todo)[0]
        if rest.size == 0:
            return np.concatenate(R), np.concatenate(C), np.concatenate(W), const
        f = f[rest]
        # 2. unknowns of this level
        num = self.mac.lookup(l, d, f)
        known = num >= 0
        R.append(rest[known]); C.append(num[known]); W.append(np.ones(int(known.sum())))
        miss = np.nonzero(~known)[0]
        if miss.size:
            fm = f[miss]
            lo, hi = fm.copy(), fm.copy()
            lo[:, d] -= 1
            if self.periodic[d]:
                lo[:, d] = np.mod(lo[:, d], n[d])
            in_lo = (lo[:, d] >= 0) & (lo[:, d] < n[d])
            in_hi = (hi[:, d] >= 0) & (hi[:, d] < n[d])
            lv = self.leaves
            covered = np.zeros(miss.size, dtype=bool)
            inside = np.zeros(miss.size, dtype=bool)
            for side_cells, ok in ((lo, in_lo), (hi, in_hi)):
                if not ok.any():
                    continue
                inside[ok] |= lv.in_level(l, side_cells[ok])
                if l + 1 < self.h.n_levels:
                    covered[ok] |= lv.in_level(l + 1, 2 * side_cells[ok])
            # 3. covered: mean of the 4 finer faces on it
            cov = np.nonzero(covered)[0]
            if cov.size:
                t1, t2 = [a for a in range(3) if a != d]
                kids = []
                for o1 in (0, 1):
                    for o2 in (0, 1):
                        k = 2 * fm[cov]
                        k[:, t1] += o1
                        k[:, t2] += o2
                        kids.append(k)
                r, c, w, k = self._entries(l + 1, d, np.concatenate(kids), depth + 1)
                q = rest[miss[cov]]
                R.append(q[r % cov.size]); C.append(c); W.append(0.25 * w)
                np.add.at(const, q[np.arange(4 * cov.size) % cov.size], 0.25 * k)
            # 4. outside this level: interpolate from the coarser level
            ghost = np.nonzero(~covered & ~inside)[0]
            if ghost.size:
                if l == 0:
                    raise ValueError(f"faces {fm[ghost[:3]].tolist()} of component {d} are not on the base level")
                r, c, w, k = self._coarse_interpolation(l, d, fm[ghost], depth)
                q = rest[miss[ghost]]
                R.append(q[r]); C.append(c); W.append(w)
                const[q] += k
            bad = ~covered & inside
            if bad.any():
                raise ValueError(f"faces {fm[bad][:3].tolist()} of component {d} on level {l} are inside the "
                                 "level but neither unknowns nor covered")
        return np.concatenate(R), np.concatenate(C), np.concatenate(W), const

    def _coarse_interpolation(self, l: int, d: int, f: np.ndarray, depth: int):
        """Entries of level-l faces f (outside level l) interpolated from level l-1 (see module docstring)."""
        m = f.shape[0]
        # normal axis: coincident (1 point) or midway (4-point cubic), as up to 4 (offset, weight) columns
        even = f[:, d] % 2 == 0
        base = f[:, d] // 2
        n_off = np.stack([base - 1, base, base + 1, base + 2], axis=1)
        n_w = np.where(even[:, None], np.array([0.0, 1.0, 0.0, 0.0])[None], _CUBIC_MID[None])
        n_off = np.where(even[:, None], base[:, None] + np.array([0, 0, 0, 0])[None], n_off)
        t1, t2 = [a for a in range(3) if a != d]
        ct1, ct2 = f[:, t1] // 2, f[:, t2] // 2
        w1 = quadratic_weights(np.where(f[:, t1] % 2 == 1, 0.25, -0.25))
        w2 = quadratic_weights(np.where(f[:, t2] % 2 == 1, 0.25, -0.25))
        rows, pts, wts = [], [], []
        for i in range(4):
            for j, o1 in enumerate((-1, 0, 1)):
                for k, o2 in enumerate((-1, 0, 1)):
                    w = n_w[:, i] * w1[:, j] * w2[:, k]
                    keep = w != 0.0
                    g = np.empty((int(keep.sum()), 3), dtype=np.int64)
                    g[:, d] = n_off[keep, i]
                    g[:, t1] = ct1[keep] + o1
                    g[:, t2] = ct2[keep] + o2
                    rows.append(np.nonzero(keep)[0]); pts.append(g); wts.append(w[keep])
        rows, pts, wts = np.concatenate(rows), np.concatenate(pts), np.concatenate(wts)
        r, c, w, k = self._entries(l - 1, d, pts, depth + 1)
        const = np.zeros(m)
        np.add.at(const, rows, wts * k)
        return rows[r], c, wts[r] * w, const

    def matrix(self, l: int, d: int, f) -> tuple[sp.csr_matrix, np.ndarray]:
        """(W (m x face unknowns of d), c (m,)): value of u_d at level-l faces f = W u_d + c."""
        f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
        r, c, w, k = self._entries(l, d, f)
        W = sp.csr_matrix((w, (r, c)), shape=(f.shape[0], self.mac.n_faces(d)))
        W.sum_duplicates()
        W.eliminate_zeros()
        return W, k

    # -- operators ---------------------------------------------------------------------------------------
    def owned(self, d: int, rank: int | None):
        """(first row, level (k,), face index (k, 3)) of the face unknowns of d owned by rank (None: all)."""
        fc = self.mac.faces[d]
        lo, hi = (0, self.mac.n_faces(d)) if rank is None else self.mac.face_range(d, rank)
        return lo, fc["level"][lo:hi], fc["idx"][lo:hi]

    def by_level(self, levels, build):
        """Stack per-level blocks: build(l, sel) -> (csr rows for sel, const) in the row order of `levels`."""
        n_rows = levels.size
        blocks, consts = [], np.zeros(n_rows)
        order = []
        for l in np.unique(levels):
            sel = np.nonzero(levels == l)[0]
            W, k = build(int(l), sel)
            blocks.append(W)
            consts[sel] = k
            order.append(sel)
        if not blocks:
            return None, consts
        W = sp.vstack(blocks, format="csr")
        perm = np.concatenate(order)
        inv = np.empty_like(perm)
        inv[perm] = np.arange(perm.size)
        return W[inv], consts

    def neighbour_matrix(self, d: int, c: int, offsets, rank: int | None = None):
        """(W, k) stacking, for each offset (3,) in `offsets`, the values of component c at face index
        f + offset (level of f) for every owned face f of component d: rows block j = offset j."""
        start, levels, idx = self.owned(d, rank)
        offsets = np.asarray(offsets, dtype=np.int64).reshape(-1, 3)
        n = levels.size
        # one query per level for all offsets at once: neighbouring faces' stencils overlap, so the
        # recursion's de-duplication solves each face once (measured: the advection matrices of the Stokes
        # cylinder in 0.20 s instead of 0.40 s on 1 level, 0.16 s instead of 0.46 s on 2)
        blocks, rows, consts = [], [], np.zeros(offsets.shape[0] * n)
        for l in np.unique(levels):
            sel = np.nonzero(levels == l)[0]
            W, k = self.matrix(int(l), c, (idx[sel][None, :, :] + offsets[:, None, :]).reshape(-1, 3))
            at = (np.arange(offsets.shape[0])[:, None] * n + sel[None, :]).ravel()    # offset-major rows
            blocks.append(W); rows.append(at)
            consts[at] = k
        if not blocks:
            return sp.csr_matrix((0, self.mac.n_faces(c))), consts
        perm = np.concatenate(rows)
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(perm.size)
        return sp.vstack(blocks, format="csr")[inverse], consts

    def cell_average(self, d: int, rank: int | None = None):
        """(A (owned leaf cells x faces of d), k): cell-centred u_d = mean of the cell's two faces along d."""
        lv = self.leaves
        parts, consts, rows = [], [], []
        start = 0 if rank is None else int(lv.rank_ranges[rank][0])
        for l in range(self.h.n_levels):
            idx, num = lv.leaf_cells(l, rank)
            if num.size == 0:
                continue
            hi = idx.copy()
            hi[:, d] += 1
            W0, k0 = self.matrix(l, d, idx)
            W1, k1 = self.matrix(l, d, hi)
            parts.append(0.5 * (W0 + W1)); consts.append(0.5 * (k0 + k1)); rows.append(num - start)
        n_own = (lv.n if rank is None else int(lv.rank_ranges[rank][1] - lv.rank_ranges[rank][0]))
        if not parts:
            return sp.csr_matrix((n_own, self.mac.n_faces(d))), np.zeros(n_own)
        W = sp.vstack(parts, format="csr")
        perm = np.concatenate(rows)
        inv = np.empty_like(perm)
        inv[perm] = np.arange(perm.size)
        return W[inv], np.concatenate(consts)[inv]


#: offsets of the advection stencil (advection.advection_term): u_d at f + s e_e, s = -2, -1, 1, 2
SELF_OFFSETS = [tuple(s if a == e else 0 for a in range(3)) for e in range(3) for s in (-2, -1, 1, 2)]


def cross_offsets(d: int, e: int):
    """Face offsets of u_e around a face of d for the advecting velocity on its control volume's faces
    normal to e: (e + 1, d - 1), (e + 1, d), (e, d - 1), (e, d) -> the + and - edges' two values each."""
    out = []
    for de in (1, 0):
        for dd in (-1, 0):
            o = [0, 0, 0]
            o[e] += de
            o[d] += dd
            out.append(tuple(o))
    return out
