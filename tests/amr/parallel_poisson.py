"""Assemble the composite Poisson matrix on however many ranks mpiexec gives, solve, save on rank 0.

    mpiexec -n 2 python tests/amr/parallel_poisson.py OUT.npz [amg|mg]

Saves the solution and A x for a fixed x, both keyed by (level, cell index) so that runs with different
rank counts (different numberings) can be compared.
"""
import sys

import numpy as np
from mpi4py import MPI

from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import build_hierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.amr.tagging import surface_tags
from fluid_solver.navier_stokes.boundary import Boundaries
from fluid_solver.navier_stokes.linear_solvers import init_petsc


def cp_bounds():
    return Boundaries({"x_max": "outflow", "z_min": "periodic", "z_max": "periodic"})


def main(out, kind="amg"):
    comm = MPI.COMM_WORLD
    PETSc = init_petsc(comm)
    if kind == "amg":
        base, lower, upper = np.array([24, 16, 2]), np.zeros(3), np.array([1.5, 1.0, 0.125])
        t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
        pts = np.stack([0.6 + 0.2 * np.cos(t), 0.5 + 0.2 * np.sin(t), np.full(t.size, 0.06)], axis=1)
    else:                                  # 3D: a sphere, so the composite MG can coarsen everything
        base, lower, upper = np.array([16, 16, 8]), np.zeros(3), np.array([1.0, 1.0, 0.5])
        th, ph = np.meshgrid(np.linspace(0, np.pi, 24), np.linspace(0, 2 * np.pi, 48, endpoint=False))
        pts = np.stack([0.45 + 0.15 * np.sin(th) * np.cos(ph), 0.5 + 0.15 * np.sin(th) * np.sin(ph),
                        0.25 + 0.15 * np.cos(th)], axis=1).reshape(-1, 3)
    tags = surface_tags(pts, lower, (upper - lower) / base, base, 2, 1.5, 1)
    h = build_hierarchy(lower, upper, base, tags, efficiency=0.7, periodic=(False, False, True),
                        n_ranks=comm.size)
    lv = LeafNumbering(h)
    cp = CompositePoisson(lv, cp_bounds())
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
    if kind == "amg":
        ksp.getPC().setType("gamg")
    else:
        from fluid_solver.navier_stokes.amr.composite_mg import configure_pcmg, levels
        mats, Ps, sizes = levels(h, cp_bounds(), rank=comm.rank)
        configure_pcmg(PETSc, ksp, mats, Ps, sizes, comm=PETSc.Comm(comm))
        ksp.setOptionsPrefix("cmg_")
        opts = PETSc.Options()
        for k, v in (("mg_levels_ksp_type", "chebyshev"), ("mg_levels_pc_type", "jacobi"),
                     ("mg_coarse_pc_type", "redundant"), ("mg_coarse_redundant_pc_type", "lu")):
            opts.setValue("cmg_" + k, v)
        ksp.setFromOptions()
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
                 counts=np.array(h.cell_counts()), rank_cells=h.rank_cells(),
                 mg_levels=len(mats) if kind == "mg" else 0)


if __name__ == "__main__":
    main(*sys.argv[1:])
