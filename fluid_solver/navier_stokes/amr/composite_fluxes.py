"""Momentum fluxes that are conservative across coarse-fine interfaces (refluxing for the staggered grid).

Per velocity component d every face unknown owns a control volume (CV): the staggered box of its level,
[f_d - 1/2, f_d + 1/2] h along d and one cell across. Advection and diffusion are flux differences over the
CV faces. Within a level two neighbouring CVs share a face and compute its flux from the same values, so
they conserve momentum exactly. At a coarse-fine interface the CVs of the two levels do not line up, so:

* every CV face of a fine unknown that lies on an interface takes its flux from the fine side (with the
  interpolated coarse-fine ghosts of composite_faces.FaceValues), and the coarse CV faces on the same plane
  take the overlap-weighted sum of those fine fluxes (refluxing). The weights are overlap area / coarse
  area, and each fine flux is shared out by its overlaps, so the momentum that leaves one side enters the
  other exactly.
* Normal to a d-interface (the fine face unknowns on it), the fine CVs would leave a gap of h/2 before the
  coarse CV, which ends at the coarse cell centre. So these CVs are stretched to that centre,
  [f_d - 1, f_d + 1/2] h (coarse side below; mirrored above), volume 1.5 h A. Their flux there uses the
  coarse spacing (the fine values at f, f -/+ 2, f -/+ 4, which coincide with coarse faces), and the 4 fine
  fluxes make up the coarse CV's flux. Tangential faces of a stretched CV span its 1.5 h; their overlaps
  with coarse CVs are counted with that extent.

Total momentum sum_f V_f u_f (V_f the CV volume, stretched ones 1.5 h^3) is then changed only by boundary
fluxes (tested: periodic domain, round-off). Where a coarse CV face is only partly covered by fine CV faces
(never for the hierarchies balance() builds, but possible at re-entrant corners), the uncovered fraction
keeps the coarse flux.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

UNKNOWN, COVERED, GHOST, OUTSIDE = 0, 1, 2, 3


def classify(fv, l: int, d: int, f: np.ndarray) -> np.ndarray:
    """Codes of level-l faces f (m, 3) of component d: UNKNOWN, COVERED (a finer level covers a side),
    GHOST (outside level l) or OUTSIDE (beyond a non-periodic domain face)."""
    f = np.array(f, dtype=np.int64).reshape(-1, 3)
    n = fv.h.levels[l].cells
    code = np.full(f.shape[0], UNKNOWN)
    out = np.zeros(f.shape[0], dtype=bool)
    for a in range(3):
        if fv.periodic[a]:
            f[:, a] = np.mod(f[:, a], n[a])
        else:
            top = n[a] if a == d else n[a] - 1
            out |= (f[:, a] < 0) | (f[:, a] > top)
    code[out] = OUTSIDE
    rest = np.nonzero(~out)[0]
    num = fv.mac.lookup(l, d, f[rest])
    miss = rest[num < 0]
    if miss.size:
        fm = f[miss]
        lo = fm.copy()
        lo[:, d] -= 1
        if fv.periodic[d]:
            lo[:, d] = np.mod(lo[:, d], n[d])
        covered = np.zeros(miss.size, dtype=bool)
        for cells in (lo, fm):
            ok = (cells[:, d] >= 0) & (cells[:, d] < n[d])
            if l + 1 < fv.h.n_levels and ok.any():
                covered[ok] |= fv.leaves.in_level(l + 1, 2 * cells[ok])
        code[miss] = np.where(covered, COVERED, GHOST)
    return code


def _unit(a: int) -> np.ndarray:
    e = np.zeros(3, dtype=np.int64)
    e[a] = 1
    return e


class InterfaceFluxes:
    """The refluxing data of component d for this rank's face unknowns (rank None: all).

    stretch[s]: local rows of fine faces on a d-interface whose coarse side is s (-1 below, +1 above);
    stretched_all[s]: the same as a mask over all faces of d (every rank's);
    length: (owned,) CV length along d in units of h_d (1, or 1.5 where stretched);
    reflux[(e, s)]: (local coarse rows, R, covered) for the CV faces on side s along e of coarse unknowns
        on an interface: new flux = R @ (fine fluxes on side -s, a vector over all faces of d) + (1 - covered)
        x own flux.
    """

    def __init__(self, fv, d: int, rank: int | None = None):
        self.fv, self.d = fv, d
        mac = fv.mac
        self.n_faces = mac.n_faces(d)
        fc = mac.faces[d]
        start, levels, idx = fv.owned(d, rank)
        self.start, n_own = start, levels.size
        codes_all = self._neighbour_codes(fc["level"], fc["idx"])       # global: fine faces of any rank
        own = slice(start, start + n_own)
        self.stretch = {s: np.nonzero((codes_all[(d, s)][own] == GHOST) & (levels > 0))[0] for s in (-1, 1)}
        self.length = np.ones(n_own)
        for s in (-1, 1):
            self.length[self.stretch[s]] = 1.5
        # over all faces of d (any rank): the coarse rows' fine partners may be stretched
        self.stretched_all = stretched_all = {s: (codes_all[(d, s)] == GHOST) & (fc["level"] > 0) for s in (-1, 1)}
        self.reflux = {}
        self.unmatched = 0.0          # fine flux weight that found no coarse CV (diagnostic; 0 when tiled)
        for e in range(3):
            for s_f in (-1, 1):
                fine = np.nonzero((codes_all[(e, s_f)] == GHOST) & (fc["level"] > 0))[0]
                rows, cols, w = self._overlaps(e, s_f, fine, fc, stretched_all)
                s_c = -s_f
                coarse_rows_global = np.nonzero(codes_all[(e, s_c)] == COVERED)[0]
                mine = coarse_rows_global[(coarse_rows_global >= start) & (coarse_rows_global < start + n_own)]
                keep = np.isin(rows, coarse_rows_global)
                self.unmatched += float(w[~keep].sum())
                rows, cols, w = rows[keep], cols[keep], w[keep]
                sel = (rows >= start) & (rows < start + n_own)
                local = np.searchsorted(mine, rows[sel])
                R = sp.csr_matrix((w[sel], (local, cols[sel])), shape=(mine.size, self.n_faces))
                R.sum_duplicates()
                covered = np.asarray(R.sum(axis=1)).ravel()
                self.reflux[(e, s_c)] = (mine - start, R, covered)

    def _neighbour_codes(self, levels, idx) -> dict:
        out = {}
        for e in range(3):
            for s in (-1, 1):
                code = np.empty(levels.size, dtype=np.int64)
                for l in np.unique(levels):
                    sel = np.nonzero(levels == l)[0]
                    code[sel] = classify(self.fv, int(l), self.d, idx[sel] + s * _unit(e))
                out[(e, s)] = code
        return out

    def _overlaps(self, e: int, s_f: int, fine: np.ndarray, fc, stretched_all):
        """(coarse face number, fine face number, weight) of the fine CV faces on side s_f along e."""
        d, mac, h = self.d, self.fv.mac, self.fv.h
        R, C, W = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0)]
        levels = fc["level"][fine]
        for l in np.unique(levels):
            sel = fine[levels == l]
            g = fc["idx"][sel]
            n_c = h.levels[int(l) - 1].cells
            if e == d:                          # the stretched CV's far face: 4 fine fluxes per coarse one
                F = g // 2
                F[:, d] = g[:, d] // 2 + s_f
                cands = [(F, np.full(sel.size, 0.25))]
            else:
                t = 3 - d - e
                a = g[:, d] - 0.5 - 0.5 * stretched_all[-1][sel]
                b = g[:, d] + 0.5 + 0.5 * stretched_all[1][sel]
                cands = []
                for k in (-1, 0, 1):
                    F = np.empty_like(g)
                    F[:, e] = (g[:, e] + 1) // 2 if s_f == 1 else g[:, e] // 2 - 1
                    F[:, t] = g[:, t] // 2
                    F[:, d] = g[:, d] // 2 + k
                    ov = np.clip(np.minimum(b, 2 * F[:, d] + 1) - np.maximum(a, 2 * F[:, d] - 1), 0.0, None)
                    cands.append((F, ov / 4.0))
            for F, w in cands:
                F = F.copy()
                for ax in range(3):
                    if self.fv.periodic[ax]:
                        F[:, ax] = np.mod(F[:, ax], n_c[ax])
                num = mac.lookup(int(l) - 1, d, F)
                ok = (num >= 0) & (w > 0)
                self.unmatched += float(w[(num < 0) & (w > 0)].sum())
                R.append(num[ok]); C.append(sel[ok]); W.append(w[ok])
        return np.concatenate(R), np.concatenate(C), np.concatenate(W)


def laplacian(fv, fluxes: InterfaceFluxes, d: int, rank: int | None = None):
    """(L, b): the conservative composite Laplacian of component d on this rank's faces: sum over e of the
    difference of the gradient fluxes on the CV faces, divided by the CV length (refluxed and stretched as
    in InterfaceFluxes), rows of prescribed faces empty with an explicit zero diagonal."""
    mac = fv.mac
    h = fv.h
    dx = np.stack([lev.dx for lev in h.levels])
    start, levels, idx = fv.owned(d, rank)
    n_own = levels.size
    n_all = mac.n_faces(d)

    def gradient_flux(lv, ix, e, s, spacing=1):
        """s * (V(f + s spacing e) - u_f) / (spacing h_e) for faces (lv, ix): (W rows, const)."""
        off = np.zeros(3, dtype=np.int64)
        off[e] = s * spacing

        def build(l, sel):
            Wn, kn = fv.matrix(l, d, ix[sel] + off)
            Wf, kf = fv.matrix(l, d, ix[sel])
            scale = s / (spacing * dx[l, e])
            return scale * (Wn - Wf), scale * (kn - kf)
        W, k = fv.by_level(lv, build)
        return (sp.csr_matrix((0, n_all)) if W is None else W), k

    # the gradient fluxes of every owned face: the faces' own values once and their six neighbours in one
    # query (the recursion shares their stencils; measured on the Stokes cylinder: a regrid's three
    # Laplacians in 0.21 s instead of 0.28 s on 1 level, 0.23 s instead of 0.33 s on 2)
    steps = [(e, s) for e in range(3) for s in (1, -1)]
    neighbours, k_neighbours = fv.neighbour_matrix(d, d, [tuple(s * _unit(e)) for e, s in steps], rank)
    own, k_own = fv.by_level(levels, lambda l, sel: fv.matrix(l, d, idx[sel]))
    own = sp.csr_matrix((0, n_all)) if own is None else own

    def face_gradient_flux(e, s):
        """gradient_flux(levels, idx, e, s) from the shared values."""
        j = steps.index((e, s))
        block = slice(j * n_own, (j + 1) * n_own)
        scale = s / dx[levels, e]
        return sp.diags(scale) @ (neighbours[block] - own), scale * (k_neighbours[block] - k_own)

    fc = mac.faces[d]
    L = sp.csr_matrix((n_own, n_all))
    b = np.zeros(n_own)
    for e in range(3):
        length = dx[levels, e] * (fluxes.length if e == d else 1.0)
        for s in (1, -1):
            W, k = face_gradient_flux(e, s)
            if e == d:                                      # stretched CVs: the coarse-spacing gradient
                rows = fluxes.stretch[s]
                if rows.size:
                    Ws, ks = gradient_flux(levels[rows], idx[rows], e, s, spacing=2)
                    W = _replace_rows(W, rows, Ws)
                    k[rows] = ks
            rows, R, covered = fluxes.reflux[(e, s)]
            if rows.size:
                fine = np.unique(R.indices)
                Wf, kf = gradient_flux(fc["level"][fine], fc["idx"][fine], e, -s)
                # fine faces that are stretched along d use the coarse-spacing gradient (e == d only)
                if e == d:
                    st = fluxes.stretched_all[-s][fine]
                    if st.any():
                        Ws, ks = gradient_flux(fc["level"][fine[st]], fc["idx"][fine[st]], e, -s, spacing=2)
                        Wf = _replace_rows(Wf, np.nonzero(st)[0], Ws)
                        kf[st] = ks
                Rc = R[:, fine]
                keep = sp.diags(1.0 - covered)
                W = _replace_rows(W, rows, Rc @ Wf + keep @ W[rows])
                k[rows] = Rc @ kf + (1.0 - covered) * k[rows]
            L = L + sp.diags(s / length) @ W
            b += s * k / length
    L = L.tocsr()
    prescribed = mac.prescribed_faces(d)[start:start + n_own]
    keep = np.repeat(~prescribed, np.diff(L.indptr))
    L = sp.csr_matrix((L.data * keep, L.indices, L.indptr), shape=L.shape)
    L.eliminate_zeros()
    Lc = L.tocoo()
    rows = np.arange(n_own)
    L = sp.coo_matrix((np.concatenate([Lc.data, np.zeros(n_own)]),
                       (np.concatenate([Lc.row, rows]), np.concatenate([Lc.col, start + rows]))),
                      shape=L.shape).tocsr()
    L.sort_indices()
    b[prescribed] = 0.0
    return L, b


def _replace_rows(W: sp.csr_matrix, rows: np.ndarray, new: sp.csr_matrix) -> sp.csr_matrix:
    """W with rows `rows` replaced by the rows of `new` (same order)."""
    keep = np.ones(W.shape[0])
    keep[rows] = 0.0
    place = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(W.shape[0], rows.size))
    return (sp.diags(keep) @ W + place @ new).tocsr()
