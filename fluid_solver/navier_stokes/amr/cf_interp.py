"""Quadratic coarse-fine interpolation of cell-centred ghost values (the composite Poisson's interface).

A fine cell f on level l whose face on side s of axis d is a coarse-fine face needs the ghost value g
half a fine cell beyond that face (at the centre of the missing fine neighbour). In units of the fine
spacing h along d, with the face at 0: fine cells at -1/2 (f) and -3/2 (f2, one further in), coarse
cell C across the face centred at +1 (2h wide). The ghost is the quadratic through these three, at +1/2:

    g = 2/3 p_f - 1/5 p_f2 + 8/15 c~,

where c~ is the coarse value at the fine cell's tangential position: the tensor product of 1D quadratics
through C-1, C, C+1 in each tangential axis, at xi = -1/4 or +1/4 coarse spacings (the fine cell is
the lower or upper child). Both steps are exact for quadratics, so the ghost error is O(h^3) and the
fine flux (g - p_f)/h is O(h^2): the truncation error is O(h) on the interface cells only, which keeps
the solution error O(h^2) (Johansen & Colella 1998; Martin & Cartwright's quadratic CF interpolation
in Chombo does the same with a one-sided tangential stencil where a neighbour is missing).

Coarse cells covered by level l are represented by the mean of their children (`value_stencil`); with
proper nesting (width 1) all nine coarse cells lie on level l-1. Outside the domain the tangential
neighbours are mirror images: the same cell (dp/dn = 0) or minus it (p = 0 on the face; the ghost is
then O(h^2), only where the interface meets an outflow face).
"""
from __future__ import annotations

import numpy as np

#: normal direction: weights of (p_f, p_f2, c~)
NORMAL_WEIGHTS = (2.0 / 3.0, -1.0 / 5.0, 8.0 / 15.0)


def quadratic_weights(xi: np.ndarray) -> np.ndarray:
    """(m, 3) Lagrange weights of nodes -1, 0, +1 at positions xi (m,)."""
    xi = np.asarray(xi, dtype=float)[:, None]
    return np.concatenate([xi * (xi - 1) / 2, 1 - xi ** 2, xi * (xi + 1) / 2], axis=1)


def mirror(idx: np.ndarray, n, periodic, dirichlet):
    """Map coarse indices (m, 3) into the domain: periodic wrap, or mirror across the face with sign
    +1 (Neumann) / -1 (p = 0). Returns (indices, sign (m,))."""
    idx = idx.copy()
    sign = np.ones(idx.shape[0])
    for a in range(3):
        if periodic[a]:
            idx[:, a] = np.mod(idx[:, a], n[a])
            continue
        lo, hi = idx[:, a] < 0, idx[:, a] >= n[a]
        idx[lo, a] = -1 - idx[lo, a]
        idx[hi, a] = 2 * n[a] - 1 - idx[hi, a]
        sign[lo] *= -1.0 if dirichlet[a][0] else 1.0
        sign[hi] *= -1.0 if dirichlet[a][1] else 1.0
    return idx, sign


def coarse_tangential_stencil(fine_idx: np.ndarray, coarse_idx: np.ndarray, d: int):
    """For fine cells (m, 3) and their coarse cells across the face C (m, 3): (query row (9m,), coarse
    cells (9m, 3), weight (9m,)) of c~ = sum_k w_k p(C + offset_k)."""
    m = fine_idx.shape[0]
    t1, t2 = [a for a in range(3) if a != d]
    xi1 = np.where(fine_idx[:, t1] % 2 == 1, 0.25, -0.25)
    xi2 = np.where(fine_idx[:, t2] % 2 == 1, 0.25, -0.25)
    w1, w2 = quadratic_weights(xi1), quadratic_weights(xi2)
    rows, cells, weights = [], [], []
    for o1 in (-1, 0, 1):
        for o2 in (-1, 0, 1):
            c = coarse_idx.copy()
            c[:, t1] += o1
            c[:, t2] += o2
            rows.append(np.arange(m))
            cells.append(c)
            weights.append(w1[:, o1 + 1] * w2[:, o2 + 1])
    return np.concatenate(rows), np.concatenate(cells), np.concatenate(weights)
