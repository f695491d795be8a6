"""Point probes: velocity [m/s] and pressure [Pa] interpolated (trilinearly) at fixed points.

Each probed quantity is a PETSc matrix (rows = probes, owned by rank 0; columns = the global face or cell
vector), built once, so sampling is one parallel mat-vec per quantity and works on any rank count.
"""
from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp

from .operators import petsc_matrix


def _axis_weights(x, x0, h, n_points, staggered: bool, periodic: bool, n_cells: int):
    """Index pairs and weights along one axis for the points x [m]; staggered = samples on faces."""
    s = (x - x0) / h - (0.0 if staggered else 0.5)
    i0 = np.floor(s).astype(np.int64)
    t = s - i0
    i1 = i0 + 1
    if periodic:
        i0, i1 = np.mod(i0, n_cells), np.mod(i1, n_cells)
    else:                                   # clamp: constant extrapolation near the boundary
        lo_out, hi_out = i0 < 0, i1 > n_points - 1
        i0 = np.clip(i0, 0, n_points - 1)
        i1 = np.clip(i1, 0, n_points - 1)
        t = np.where(lo_out, 1.0, np.where(hi_out, 0.0, t))
    return (i0, i1), (1.0 - t, t)


def interpolation_csr(points, x0, dx, cells, periodic, d) -> sp.csr_matrix:
    """(n_points x n_global) trilinear interpolation of component d (d = None: cell-centred)."""
    counts = list(cells)
    if d is not None and not periodic[d]:
        counts[d] += 1
    idx, wts = [], []
    for a in range(3):
        i, w = _axis_weights(points[:, a], x0[a], dx[a], counts[a], d == a, periodic[a], cells[a])
        idx.append(i)
        wts.append(w)
    rows, cols, vals = [], [], []
    for c in itertools.product((0, 1), repeat=3):
        gi = (idx[0][c[0]] * counts[1] + idx[1][c[1]]) * counts[2] + idx[2][c[2]]
        rows.append(np.arange(len(points)))
        cols.append(gi)
        vals.append(wts[0][c[0]] * wts[1][c[1]] * wts[2][c[2]])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(len(points), int(np.prod(counts))))


class Probes:
    def __init__(self, solver, spec: list):
        self.solver = solver
        self.names = [p["name"] for p in spec]
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"fluid.probes: duplicate names {self.names}")
        self.points = np.array([p["point"] for p in spec], dtype=float).reshape(-1, 3)
        grid = solver.discretisation
        lo, hi = grid.x0, grid.x1
        bad = [n for n, x in zip(self.names, self.points) if np.any(x < lo) or np.any(x > hi)]
        if bad:
            raise ValueError(f"fluid.probes {bad} lie outside the domain {lo.tolist()} .. {hi.tolist()}")
        self.mats = []
        if not self.names:
            return
        PETSc = solver.PETSc
        n_rows = len(self.names) if solver.rank == 0 else 0
        for d in (0, 1, 2, None):
            csr = grid.probe_matrix(self.points, d)
            if solver.rank != 0:
                csr = csr[:0]
            vec = solver.u[d] if d is not None else solver.p
            n_loc, n_glob = vec.getLocalSize(), vec.getSize()
            mat = petsc_matrix(PETSc, solver.comm, csr, (n_rows, len(self.names)), (n_loc, n_glob))
            self.mats.append((mat, mat.createVecLeft()))

    def sample(self) -> dict:
        """{name: (velocity (3,) [m/s], pressure [Pa])} on rank 0 ({} elsewhere and without probes)."""
        if not self.names:
            return {}
        vals = []
        for (mat, out), vec in zip(self.mats, list(self.solver.u) + [self.solver.p]):
            mat.mult(vec, out)
            vals.append(out.getArray(readonly=True).copy())
        if self.solver.rank != 0:
            return {}
        vel = np.stack(vals[:3], axis=1)
        pres = self.solver.rho * vals[3]
        return {n: (vel[i], float(pres[i])) for i, n in enumerate(self.names)}
