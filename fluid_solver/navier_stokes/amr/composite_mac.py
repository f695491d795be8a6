"""Composite MAC face unknowns, gradient and divergence, such that D G is the composite Poisson operator.

Face unknowns of component d (faces normal to axis d) on level l: the faces of level-l leaf cells whose
two neighbours are not covered by level l+1. At a coarse-fine interface the unknowns are the fine faces;
the coarse face there is not stored: its velocity is the mean of its 4 fine faces (`coarse_face_matrix`),
which is what the composite divergence of the coarse cell uses. So the flux through a coarse-fine face
is the same number seen from both sides, and a field with D u = 0 is discretely divergence-free on the
composite grid.

Gradient rows (G p on a face, [1/m] * p): same-level faces (p_hi - p_lo)/h; domain faces as the uniform
solver's gradient_csr (empty row where the normal velocity is prescribed, (0 - p)/(h/2) on outflow);
coarse-fine faces the fine-side difference with the quadratic ghost (composite_poisson.fine_flux). With
D_flux = sum of outward A_f u_f per cell, D_flux G equals the flux form M of CompositePoisson (tested),
so the projection u - G phi with -D_flux G phi = -D_flux u removes the composite divergence to solver
tolerance, as in the uniform solver.

Face numbering per component: ranks, then levels, then C order of the face index (face i along d lies
between cells i-1 and i; a periodic axis stores faces 0..n-1). A face shared by two leaf boxes belongs to
the rank of the first box in the leaf numbering.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import boxes as bx
from .composite_poisson import CompositePoisson


class CompositeMAC:
    def __init__(self, poisson: CompositePoisson):
        self.cp = poisson
        self.leaves = lv = poisson.leaves
        self.h = lv.h
        self.faces = []        # per d: dict(level (k,), idx (k, 3), rank (k,))
        self._keys = []        # per d, per level: sorted face keys and numbers
        for d in range(3):
            grown = lv.boxes.copy()
            grown[:, 1, d] += 1                                # faces lo..hi+1 along d
            sizes = bx.volume(grown)
            idx = np.concatenate([bx.cells_of(b) for b in grown])
            lev = np.repeat(lv.box_level, sizes)
            rank = np.repeat(lv.box_rank, sizes)
            keep = np.zeros(idx.shape[0], dtype=bool)
            for l in range(self.h.n_levels):                 # one vectorised test per level
                m = np.nonzero(lev == l)[0]
                idx[m] = self._normalise(l, d, idx[m])
                keep[m] = self._is_unknown(l, d, idx[m])
            lev, idx, rank = lev[keep], idx[keep], rank[keep]
            key = self._ravel(lev, d, idx)
            # first occurrence wins (box order = leaf numbering order), then order by rank, level, key
            _, first = np.unique(np.stack([lev, key], axis=1), axis=0, return_index=True)
            first = np.sort(first)
            lev, idx, rank, key = lev[first], idx[first], rank[first], key[first]
            order = np.lexsort((key, lev, rank))
            lev, idx, rank, key = lev[order], idx[order], rank[order], key[order]
            self.faces.append({"level": lev, "idx": idx, "rank": rank})
            per_level = []
            for l in range(self.h.n_levels):
                sel = np.nonzero(lev == l)[0]
                o = np.argsort(key[sel])
                per_level.append((key[sel][o], sel[o]))
            self._keys.append(per_level)

    # -- face index helpers ----------------------------------------------------------------------------
    def n_faces(self, d: int) -> int:
        return int(self.faces[d]["level"].size)

    def face_range(self, d: int, rank: int) -> tuple:
        """[lo, hi) of the faces of component d owned by `rank` (a contiguous block)."""
        r = self.faces[d]["rank"]
        return int(np.searchsorted(r, rank, "left")), int(np.searchsorted(r, rank, "right"))

    def level_face_counts(self, l, d):
        """(3,) faces of component d along each axis of level l's whole index space (n + 1 along d unless
        periodic)."""
        n = self.h.levels[l].cells.copy()
        if not self.cp.periodic[d]:
            n[d] += 1
        return n

    def _ravel(self, lev, d, idx):
        lev = np.broadcast_to(lev, idx.shape[:1])
        out = np.empty(idx.shape[0], dtype=np.int64)
        for l in np.unique(lev):
            n = self.level_face_counts(int(l), d)
            m = lev == l
            out[m] = (idx[m, 0] * n[1] + idx[m, 1]) * n[2] + idx[m, 2]
        return out

    def _normalise(self, l, d, f):
        f = f.copy()
        if self.cp.periodic[d]:
            f[:, d] = np.mod(f[:, d], self.h.levels[l].cells[d])
        return f

    def _sides(self, l, d, f):
        """Cells below and above faces f (m, 3), wrapped on periodic axes, and masks of the domain faces."""
        n = self.h.levels[l].cells
        lo, hi = f.copy(), f.copy()
        lo[:, d] -= 1
        if self.cp.periodic[d]:
            lo[:, d] = np.mod(lo[:, d], n[d])
            return lo, hi, np.zeros(f.shape[0], bool), np.zeros(f.shape[0], bool)
        return lo, hi, f[:, d] == 0, f[:, d] == n[d]

    def _covered(self, l, idx):
        if l + 1 >= self.h.n_levels:
            return np.zeros(idx.shape[0], dtype=bool)
        return self.leaves.in_level(l + 1, 2 * idx)

    def _is_unknown(self, l, d, f):
        lo, hi, at_lo, at_hi = self._sides(l, d, f)
        cov = np.zeros(f.shape[0], dtype=bool)
        cov[~at_lo] |= self._covered(l, lo[~at_lo])
        cov[~at_hi] |= self._covered(l, hi[~at_hi])
        return ~cov

    def lookup(self, l: int, d: int, f) -> np.ndarray:
        """Face numbers of component d for level-l faces f (m, 3), -1 where not an unknown."""
        f = self._normalise(l, d, np.asarray(f, dtype=np.int64).reshape(-1, 3))
        keys, nums = self._keys[d][l]
        q = self._ravel(l, d, f)
        if keys.size == 0:
            return np.full(q.size, -1)
        pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
        return np.where(keys[pos] == q, nums[pos], -1)

    def face_centres(self, d: int) -> np.ndarray:
        """(k, 3) coordinates [m] of the face unknowns of component d."""
        fc = self.faces[d]
        dx = np.stack([self.h.levels[l].dx for l in range(self.h.n_levels)])[fc["level"]]
        off = np.full(3, 0.5)
        off[d] = 0.0
        return self.h.x0 + (fc["idx"] + off) * dx

    def face_areas(self, d: int) -> np.ndarray:
        dx = np.stack([self.h.levels[l].dx for l in range(self.h.n_levels)])[self.faces[d]["level"]]
        return np.prod(dx, axis=1) / dx[:, d]

    # -- operators ---------------------------------------------------------------------------------------
    def gradient_csr(self, d: int, rank: int | None = None) -> sp.csr_matrix:
        """G_d: (face unknowns of d, or those `rank` owns) x (leaf cells), [1/m]."""
        lv, fc = self.leaves, self.faces[d]
        lo_r, hi_r = (0, self.n_faces(d)) if rank is None else self.face_range(d, rank)
        R, C, V = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)], [np.zeros(0)]
        for l in range(self.h.n_levels):
            rows = lo_r + np.nonzero(fc["level"][lo_r:hi_r] == l)[0]
            if rows.size == 0:
                continue
            f = fc["idx"][rows]
            hd = self.h.levels[l].dx[d]
            lo, hi, at_lo, at_hi = self._sides(l, d, f)
            inner = ~(at_lo | at_hi)
            n_lo = np.full(rows.size, -1)
            n_hi = np.full(rows.size, -1)
            n_lo[inner] = lv.lookup(l, lo[inner])
            n_hi[inner] = lv.lookup(l, hi[inner])
            both = inner & (n_lo >= 0) & (n_hi >= 0)
            R += [rows[both]] * 2; C += [n_hi[both], n_lo[both]]
            V += [np.full(both.sum(), 1.0 / hd), np.full(both.sum(), -1.0 / hd)]
            if self.cp.dirichlet[d][0] and at_lo.any():
                n_in = lv.lookup(l, hi[at_lo])
                R.append(rows[at_lo]); C.append(n_in); V.append(np.full(at_lo.sum(), 2.0 / hd))
            if self.cp.dirichlet[d][1] and at_hi.any():
                n_in = lv.lookup(l, lo[at_hi])
                R.append(rows[at_hi]); C.append(n_in); V.append(np.full(at_hi.sum(), -2.0 / hd))
            # coarse-fine faces: one side is a level-l leaf, the other lies on level l-1
            for s, fine, n_f, other in ((1, lo, n_lo, hi), (-1, hi, n_hi, lo)):
                m = inner & (n_f >= 0) & ~both
                if not m.any():
                    continue
                m[m] = ~lv.in_level(l, other[m])
                if not m.any():
                    continue
                r, c, v = self.cp.fine_flux(l, fine[m], other[m], d, s)
                R.append(rows[m][r]); C.append(c); V.append(s * v / hd)
        r, c, v = (np.concatenate(x) for x in (R, C, V))
        G = sp.csr_matrix((v, (r - lo_r, c)), shape=(hi_r - lo_r, lv.n))
        G.sum_duplicates()
        return G

    def divergence_flux_csr(self, d: int, rank: int | None = None) -> sp.csr_matrix:
        """(leaf cells, or those `rank` owns) x (face unknowns of d), [m^2]: outward sum of A_f u_f; a
        coarse face covered on the other side is the sum of its 4 fine faces (its area times their mean)."""
        lv = self.leaves
        start, stop = (0, lv.n) if rank is None else lv.rank_ranges[rank]
        R, C, V = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)], [np.zeros(0)]
        for l in range(self.h.n_levels):               # one vectorised pass per level
            idx, me = lv.leaf_cells(l, rank)
            if me.size == 0:
                continue
            dx = self.h.levels[l].dx
            area = np.prod(dx) / dx[d]
            for s, shift in ((-1.0, 0), (1.0, 1)):
                f = idx.copy()
                f[:, d] += shift
                num = self.lookup(l, d, f)
                ok = num >= 0
                R.append(me[ok]); C.append(num[ok]); V.append(np.full(ok.sum(), s * area))
                miss = np.nonzero(~ok)[0]
                if miss.size == 0:
                    continue
                t1, t2 = [a for a in range(3) if a != d]
                for o1 in (0, 1):
                    for o2 in (0, 1):
                        ff = 2 * f[miss]
                        ff[:, t1] += o1
                        ff[:, t2] += o2
                        nf = self.lookup(l + 1, d, ff)
                        if np.any(nf < 0):
                            raise ValueError("fine faces of a covered coarse face are not unknowns")
                        R.append(me[miss]); C.append(nf); V.append(np.full(miss.size, s * area / 4.0))
        r, c, v = (np.concatenate(x) for x in (R, C, V))
        D = sp.csr_matrix((v, (r - start, c)), shape=(int(stop - start), self.n_faces(d)))
        D.sum_duplicates()
        return D

    def divergence_csr(self, d: int) -> sp.csr_matrix:
        """Composite divergence per volume [1/m]: D_flux / V."""
        return sp.diags(1.0 / self.leaves.volumes()) @ self.divergence_flux_csr(d)

    def prescribed_faces(self, d: int) -> np.ndarray:
        """(k,) bool: domain faces of component d whose normal velocity is prescribed (empty G rows)."""
        fc = self.faces[d]
        mask = np.zeros(self.n_faces(d), dtype=bool)
        if self.cp.periodic[d]:
            return mask
        for l in range(self.h.n_levels):
            sel = fc["level"] == l
            n = self.h.levels[l].cells[d]
            for side, face in ((0, 0), (1, n)):
                if not self.cp.dirichlet[d][side]:
                    mask |= sel & (fc["idx"][:, d] == face)
        return mask
