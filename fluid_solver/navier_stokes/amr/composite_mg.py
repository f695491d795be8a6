"""Geometric multigrid for the composite Poisson operator (FAC-like levels as one PETSc PCMG).

Levels, finest first (mode 'all', the default): the whole hierarchy coarsened by 2 (base halved, every
level's boxes coarsened in place, `coarsen_all`) while the base can be halved on every axis, so each MG
level is about 8x smaller; then (and in mode 'finest' from the start) C_{k-1} = the hierarchy without
its levels above k-1 (the finest level's cells replaced by their parents) down to the base grid; then
the base grid halved (multigrid.coarsen_counts) while it can be. Every level's operator is rediscretised:
the flux form -M of CompositePoisson on that (truncated or coarsened) hierarchy. In flux form
M = V * Laplacian, so with R = P^T (which sums children) P^T M_fine P ~ M_coarse with no scaling.

Prolongation after `coarsen_all`: trilinear interpolation on the coarse composite grid
(`prolongation_general`). Prolongation C_{k-1} -> C_k: identity on the cells both share; a level-k cell takes the cell-centred
trilinear interpolation of its parent and the parent's neighbours on its side (3/4, 1/4 per axis; proper
nesting keeps those on level k-1; outside the domain the mirror rule of the pressure boundary). Below
the base it is multigrid.prolongation_1d's tensor product.

In parallel (`rank=`), every MG level's numbering is a LeafNumbering, contiguous per rank: coarsened
boxes keep their owner, the halved base is rebalanced, and each rank assembles only its rows. The base
is then coarsened with `coarsen_all` while it can be halved on every axis; the serial path also
semi-coarsens it (multigrid.prolongation_1d's tensor product).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import boxes as bx
from .cf_interp import mirror
from .composite_poisson import CompositePoisson
from .hierarchy import AMRHierarchy
from .leaves import LeafNumbering

# Recommended PETSc options (name -> value, no leading dash) for the pressure KSP of levels > 0, with the
# PCMG of `levels` + `configure_pcmg`. (Flexible) GMRES because the composite operator is nonsymmetric; one symmetric
# SOR sweep (Richardson) before and after the coarse correction on every level; LU on the coarsest level
# (with a constant null space, i.e. no outflow face, use "svd", or "redundant" + "mg_coarse_redundant_pc_type":
# "svd" in parallel, as linear_solvers.py does). Measured on the pipe-like body (benchmarks/pressure_solve.py
# --amr, docs/amr.md): 8-9 GMRES iterations and 1.5-1.8x the per-unknown time of PETSc CG + PCMG on a
# DMDA, against 10 iterations and ~1.8-2.3x for Chebyshev(2)/Jacobi. Set the KSP's options prefix before
# calling configure_pcmg (PCMG names its smoothers with the prefix it has when the levels are created).
DEFAULT_PRESSURE_OPTIONS = {
    "ksp_type": "fgmres",            # GMRES would apply the V-cycle once more per solve (composite_grid.py)
    "ksp_norm_type": "unpreconditioned",
    "mg_levels_ksp_type": "richardson",
    "mg_levels_pc_type": "sor",
    "mg_levels_ksp_max_it": "1",
    "mg_coarse_pc_type": "lu",
}


def truncated(h: AMRHierarchy, n_levels: int) -> AMRHierarchy:
    return AMRHierarchy(h.x0, h.x1, h.periodic, h.levels[:n_levels], h.nesting_width, h.n_ranks)


def _row_block(fine: LeafNumbering, rank):
    return (0, fine.n) if rank is None else tuple(int(v) for v in fine.rank_ranges[rank])


def prolongation(fine: LeafNumbering, coarse: LeafNumbering, dirichlet, rank=None) -> sp.csr_matrix:
    """(fine rows, all or `rank`'s) x coarse.n: coarse = fine hierarchy without its finest level k."""
    k = fine.h.n_levels - 1
    R, C, V = [], [], []
    n_c = fine.h.levels[k - 1].cells
    start, stop = _row_block(fine, rank)
    for l in range(fine.h.n_levels):                   # one vectorised pass per level
        idx, rows = fine.leaf_cells(l, rank)
        if rows.size == 0:
            continue
        if l < k:                                       # shared leaf: identity
            R.append(rows); C.append(coarse.lookup(l, idx)); V.append(np.ones(rows.size))
            continue
        parent = np.floor_divide(idx, 2)
        side = np.where(idx % 2 == 1, 1, -1)
        for o in np.argwhere(np.ones((2, 2, 2))):
            cells = parent + o * side
            w = np.prod(np.where(o == 1, 0.25, 0.75))
            cells, sign = mirror(cells, n_c, fine.h.periodic, dirichlet)
            num = coarse.lookup(k - 1, cells)
            if np.any(num < 0):
                raise ValueError("prolongation stencil leaves level k-1: hierarchy not properly nested")
            R.append(rows); C.append(num); V.append(w * sign)
    r, c, v = (np.concatenate(x) for x in (R, C, V))
    P = sp.csr_matrix((v, (r - start, c)), shape=(stop - start, coarse.n))
    P.sum_duplicates()
    return P


def coarsen_all(h: AMRHierarchy) -> AMRHierarchy | None:
    """The whole hierarchy coarsened by 2 (base halved, every level's boxes coarsened in place), or None
    when the base cannot be halved on every axis. Coarsened boxes are grown to even lo / odd hi (unions
    of refined coarse cells), made disjoint and clipped to the nesting region; a level that vanishes
    ends the hierarchy."""
    base = h.levels[0].cells
    if np.any(base % 2) or np.any(base < 4):
        return None
    lower, upper = h.x0, h.x1
    new = AMRHierarchy.from_boxes(lower, upper, base // 2, [], h.periodic, n_ranks=h.n_ranks)
    out = [new.levels[0]]
    for lev in h.levels[1:]:
        b = bx.coarsen(lev.boxes)
        b[:, 0] -= b[:, 0] % 2
        b[:, 1] += 1 - b[:, 1] % 2
        pieces, owners = [np.zeros((0, 2, 3), dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
        for box, r in zip(b, lev.ranks):                # loop over boxes; a piece keeps its box's owner
            part = bx.difference(box[None], np.concatenate(pieces))
            pieces.append(part)
            owners.append(np.full(part.shape[0], r))
        disjoint, owner = np.concatenate(pieces), np.concatenate(owners)
        coarse = out[-1]
        region = bx.refine(bx.nesting_region(coarse.boxes, coarse.domain, h.nesting_width, h.periodic))
        if disjoint.shape[0] == 0 or region.shape[0] == 0:
            break
        b, ia, _ = bx.intersect_all(disjoint, region)
        if b.shape[0] == 0:
            break
        dom = bx.refine(coarse.domain)[0]
        out.append(type(coarse)(len(out), coarse.dx / 2.0, dom, b, owner[ia]))
    new.levels = out
    new.check()
    return new


_DIAGONAL = np.array([[0, 0, 0], [1, 1, 1]], dtype=np.int64)


def pair_value_stencil(lv: LeafNumbering, level: int, idx):
    """As LeafNumbering.value_stencil, but a covered cell is the mean of two opposite children, (0,0,0) and
    (1,1,1), recursively: still exact for linear fields (their midpoint is the parent's centre) and rows
    sum to 1, with 2 instead of 8 entries per covered cell."""
    idx = np.asarray(idx, dtype=np.int64).reshape(-1, 3)
    num = lv.lookup(level, idx)
    leaf = num >= 0
    rows, cols, w = [np.nonzero(leaf)[0]], [num[leaf]], [np.ones(int(leaf.sum()))]
    missing = np.nonzero(~leaf)[0]
    if missing.size:
        if level + 1 >= lv.h.n_levels:
            raise ValueError(f"cells {idx[missing[:3]].tolist()} are not on level {level}")
        kids = (2 * idx[missing][:, None, :] + _DIAGONAL[None]).reshape(-1, 3)
        r, c, wk = pair_value_stencil(lv, level + 1, kids)
        rows.append(missing[r // 2]); cols.append(c); w.append(wk / 2.0)
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(w)


def prolongation_general(fine: LeafNumbering, coarse: LeafNumbering, dirichlet, rank=None,
                         covered: str = "mean") -> sp.csr_matrix:
    """(fine.n x coarse.n) trilinear interpolation from any coarser composite grid of the same domain:
    each fine leaf takes the 8 cells around its centre on the finest coarse level that holds all 8
    (mirror images outside the domain). A covered coarse cell in that stencil is the mean of its 8
    children (covered="mean", value_stencil) or of 2 opposite children (covered="pair",
    pair_value_stencil: fewer nonzeros, equally exact for linear fields)."""
    if covered not in ("mean", "pair"):
        raise ValueError(f"covered must be 'mean' or 'pair', not {covered!r}")
    stencil_of = coarse.value_stencil if covered == "mean" else (lambda j, c: pair_value_stencil(coarse, j, c))
    R, C, V = [], [], []
    x_all = fine.centres()
    start, stop = _row_block(fine, rank)
    pending = np.arange(start, stop)
    corners = np.argwhere(np.ones((2, 2, 2)))
    for j in range(coarse.h.n_levels - 1, -1, -1):
        if pending.size == 0:
            break
        lev = coarse.h.levels[j]
        x = x_all[pending]
        s = (x - coarse.h.x0) / lev.dx - 0.5
        lo = np.floor(s).astype(np.int64)
        t = s - lo
        # use level j where all 8 surrounding cells lie on it; otherwise a coarser level (at level 0 they
        # always do), so the interpolation stays trilinear (exact for linear fields) everywhere
        stencil = [mirror(lo + o, lev.cells, coarse.h.periodic, dirichlet) for o in corners]
        here = np.ones(pending.size, dtype=bool)
        for cells, _ in stencil:
            here &= coarse.in_level(j, cells)
        if not here.any():
            continue
        rows = pending[here]
        for o, (cells, sign) in zip(corners, stencil):
            w = np.prod(np.where(o == 1, t[here], 1 - t[here]), axis=1)
            r, c, v = stencil_of(j, cells[here])
            R.append(rows[r]); C.append(c); V.append(w[r] * sign[here][r] * v)
        pending = pending[~here]
    if pending.size:
        raise ValueError("fine cells outside the coarse composite grid")
    r, c, v = (np.concatenate(x) for x in (R, C, V))
    P = sp.csr_matrix((v, (r - start, c)), shape=(stop - start, coarse.n))
    P.sum_duplicates()
    return P


def levels(h: AMRHierarchy, bounds, max_coarse_cells: int = 512, mode: str = "all", rank: int | None = None,
           covered: str = "pair", min_coarse_cells: int = 64):
    """(operators -M, prolongations P_k (level k+1 <- level k), sizes (n_local, n_global)), finest first.

    mode 'all': coarsen the whole hierarchy while the base can be halved (each MG level ~8x smaller),
    then remove the finest level per MG level; 'finest': only remove the finest level per MG level.
    rank: assemble only that rank's rows (parallel: every level's numbering is contiguous per rank);
    in parallel the base is coarsened only as long as it can be halved on every axis.
    Serial: the base is then coarsened uniformly down to max_coarse_cells and, when the pressure has the
    constant null space, on to min_coarse_cells as long as every axis with more than one cell is halved.
    That coarse solve is then a dense SVD whose application costs n^2: 400 cells were a third of the V-cycle
    on the 2-level Stokes cylinder's 6 192 (pressure solve 8.0 -> 5.3 ms at 25 cells, same 9 iterations;
    KSP set-up 0.28 -> 0.07 s). A level halved along some axes only is anisotropic and smooths poorly, so it
    stays the exact one: the 1-level cylinder's 10 x 10 x 2 took 13 iterations as the coarsest level and 21
    with a 5 x 5 x 2 below it. (Without the null space the coarse LU is sparse and cheap: the pipe below
    took 8 iterations instead of 7 with a 64-cell level under its 512.)"""
    from ..multigrid import coarsen_counts, prolongation_1d
    parallel = h.n_ranks > 1
    if parallel and rank is None:
        raise ValueError("a hierarchy distributed over ranks needs rank=")
    fine = LeafNumbering(h)
    cp = CompositePoisson(fine, bounds)
    mats, Ps, sizes = [cp.matrix_csr(rank)], [], []
    dirichlet = cp.dirichlet

    def size(lv):
        lo, hi = _row_block(lv, rank)
        return hi - lo, lv.n

    def halve_whole_hierarchy(h, fine, keep_going):
        """Coarsen every level by 2 while `keep_going(h, fine)` and the hierarchy allows it."""
        while fine.n > max_coarse_cells and keep_going(h):
            hc = coarsen_all(h)
            if hc is None:
                break
            coarse = LeafNumbering(hc)
            Ps.append(prolongation_general(fine, coarse, dirichlet, rank, covered))
            mats.append(CompositePoisson(coarse, bounds).matrix_csr(rank))
            sizes.append(size(coarse))
            h, fine = hc, coarse
        return h, fine

    sizes.append(size(fine))
    h, fine = halve_whole_hierarchy(
        h, fine, lambda h: mode == "all" and h.n_levels > 1 or parallel and h.n_levels == 1)
    for n in range(h.n_levels - 1, 0, -1):               # composite levels
        coarse = LeafNumbering(truncated(h, n))
        Ps.append(prolongation(fine, coarse, dirichlet, rank))
        mats.append(CompositePoisson(coarse, bounds).matrix_csr(rank))
        sizes.append(size(coarse))
        fine, h = coarse, truncated(h, n)
    h, fine = halve_whole_hierarchy(h, fine, lambda h: parallel)   # the base, halved while possible
    cells = tuple(int(c) for c in h.levels[0].cells)     # serial: uniform (semi-)coarsening of the base
    smallest = min_coarse_cells if bounds.pressure_has_null_space else max_coarse_cells
    while not parallel and int(np.prod(cells)) > smallest:
        nxt = coarsen_counts(cells)
        if nxt is None:
            break
        if int(np.prod(cells)) <= max_coarse_cells and any(c > 1 and n == c for c, n in zip(cells, nxt)):
            break                                        # below max_coarse_cells: full halvings only
        P1 = [sp.identity(cells[a], format="csr") if nxt[a] == cells[a]
              else prolongation_1d(nxt[a], h.periodic[a], dirichlet[a]) for a in range(3)]
        Ps.append(sp.kron(P1[0], sp.kron(P1[1], P1[2]), format="csr"))
        hc = AMRHierarchy.from_boxes(h.x0, h.x1, nxt, [], h.periodic)
        mats.append(CompositePoisson(LeafNumbering(hc), bounds).matrix_csr())
        sizes.append((int(np.prod(nxt)),) * 2)
        cells = nxt
    for M in mats + Ps:              # no explicit zeros (trilinear weights 0, cancelled mirror terms)
        M.eliminate_zeros()
    return mats, Ps, sizes


def configure_pcmg(PETSc, ksp, mats, Ps, sizes=None, comm=None):
    """Put the levels into ksp's PC as PCMG (rediscretised operators, no Galerkin products). sizes:
    (n_local, n_global) per level, from `levels` (default: serial). Set ksp's options prefix *before*
    this call: PCMG names its level smoothers with the prefix the PC has when the levels are created,
    so `-<prefix>mg_levels_*` options given under a prefix set afterwards are silently ignored.
    Recommended options: DEFAULT_PRESSURE_OPTIONS."""
    from ..operators import petsc_matrix
    comm = PETSc.COMM_WORLD if comm is None else comm
    sizes = [(A.shape[0], A.shape[0]) for A in mats] if sizes is None else sizes
    pm = [petsc_matrix(PETSc, comm, A, n, n) for A, n in zip(mats, sizes)]
    ksp.setOperators(pm[0])
    pc = ksp.getPC()
    pc.setType("mg")
    n = len(pm)
    pc.setMGLevels(n)
    for i, P in enumerate(Ps):                # level n-1 is the finest
        pc.setMGInterpolation(n - 1 - i, petsc_matrix(PETSc, comm, P, sizes[i], sizes[i + 1]))
    for i, A in enumerate(pm[1:], start=1):
        level = n - 1 - i
        (pc.getMGCoarseSolve() if level == 0 else pc.getMGSmoother(level)).setOperators(A)
    return pm
