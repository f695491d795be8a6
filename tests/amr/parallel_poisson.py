"""Assemble the composite Poisson matrix on however many ranks mpiexec gives, solve, save on rank 0.

    mpiexec -n 2 python tests/amr/parallel_poisson.py OUT.npz

Saves the solution and A x for a fixed x, both keyed by (level, cell index) so that runs with different
rank counts (different numberings) can be compared.
"""
import sys

import numpy as np
from mpi4py import MPI

import conftest  # noqa: F401  (PETSC_DIR)
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import build_hierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.amr.tagging import surface_tags
from fluid_solver.navier_stokes.boundary import Boundaries
from fluid_solver.navier_stokes.linear_solvers import init_petsc


def main(out):
    comm = MPI.COMM_WORLD
    PETSc = init_petsc(comm)
    base, lower, upper = np.array([24, 16, 2]), np.zeros(3), np.array([1.5, 1.0, 0.125])
    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    pts = np.stack([0.6 + 0.2 * np.cos(t), 0.5 + 0.2 * np.sin(t), np.full(t.size, 0.06)], axis=1)
    tags = surface_tags(pts, lower, (upper - lower) / base, base, 2, 1.5, 1)
    h = build_hierarchy(lower, upper, base, tags, efficiency=0.7, periodic=(False, False, True),
                        n_ranks=comm.size)
    lv = LeafNumbering(h)
    cp = CompositePoisson(lv, Boundaries({"x_max": "outflow", "z_min": "periodic", "z_max": "periodic"}))
    A = cp.petsc_matrix(PETSc, PETSc.Comm(comm))
    lo, hi = lv.rank_ranges[comm.rank]
    x = lv.centres()
    rhs = lv.volumes() * np.cos(3 * x[:, 0]) * np.sin(2 * x[:, 1] + 0.3)
    b = A.createVecLeft()
    b.setArray(rhs[lo:hi])
    probe = A.createVecRight()
    probe.setArray(np.sin(7 * x[lo:hi, 0] + 3 * x[lo:hi, 1]))
    Ap = A.createVecLeft()
    A.mult(probe, Ap)
    ksp = PETSc.KSP().create(comm=PETSc.Comm(comm))
    ksp.setOperators(A)
    ksp.setType("gmres")
    ksp.getPC().setType("gamg")
    ksp.setTolerances(rtol=1e-12)
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    sol = b.duplicate()
    ksp.solve(b, sol)
    gathered = [comm.gather(v.getArray(readonly=True).copy(), root=0) for v in (sol, Ap)]
    if comm.rank == 0:
        level = lv.level_of()
        cell_key = np.zeros(lv.n, dtype=np.int64)          # raveled cell index within its level
        for l in range(h.n_levels):
            m = level == l
            cell_key[m] = lv.ravel(l, np.floor((x[m] - h.x0) / h.levels[l].dx).astype(np.int64))
        order = np.lexsort((cell_key, level))
        np.savez(out, solution=np.concatenate(gathered[0])[order], Ax=np.concatenate(gathered[1])[order],
                 iterations=ksp.getIterationNumber(), reason=ksp.getConvergedReason(),
                 counts=np.array(h.cell_counts()), rank_cells=h.rank_cells())


if __name__ == "__main__":
    main(sys.argv[1])
