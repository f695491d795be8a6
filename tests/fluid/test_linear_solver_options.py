"""KrylovSolver's options (linear_solvers.py): PETSc reads most of them once, when the operator is set, so a
solver puts them into PETSc's database at every solve only when one is read by KSPSolve itself
(-ksp_converged_reason, -ksp_view, ...; tests/outputs/test_petsc_options.py runs those end to end)."""
import numpy as np

from fluid_solver.navier_stokes.linear_solvers import KrylovSolver, init_petsc


def _tridiagonal(PETSc, comm, n=50):
    A = PETSc.Mat().createAIJ([n, n], nnz=3, comm=comm)
    for i in range(n):
        A.setValue(i, i, 2.5)
        if i:
            A.setValue(i, i - 1, -1.0)
        if i < n - 1:
            A.setValue(i, i + 1, -1.0)
    A.assemble()
    return A


def test_setup_options_govern_the_solve_without_the_database():
    PETSc = init_petsc()
    from mpi4py import MPI

    comm = MPI.COMM_SELF
    A = _tridiagonal(PETSc, comm)
    options = "-ksp_type gmres -ksp_gmres_restart 3 -pc_type none -ksp_rtol 1e-9"
    pushed, plain = (KrylovSolver(PETSc, comm, "velocity", options) for _ in range(2))
    assert not plain._reads_options_at_solve
    pushed._reads_options_at_solve = True              # the old behaviour: options in the database at each solve
    results = []
    for ks in (pushed, plain):
        ks.set_operator(A)
        b = A.createVecRight()
        b.setArray(np.linspace(0.0, 1.0, b.getLocalSize()))
        x = b.duplicate()
        its = ks.solve(b, x)
        assert ks.ksp.getType() == "gmres"
        results.append((its, x.getArray().copy()))
    full = KrylovSolver(PETSc, comm, "velocity", options.replace("-ksp_gmres_restart 3", ""))
    full.set_operator(A)
    x = b.duplicate()
    # restarted every 3 iterations: more of them than unrestarted GMRES, so the option is in force
    assert results[0][0] == results[1][0] > full.solve(b, x), (results[0][0], full.iterations)
    np.testing.assert_array_equal(results[0][1], results[1][1])
    assert not PETSc.Options().hasName("fluid_velocity_ksp_gmres_restart")
    for ks in (pushed, plain, full):
        ks.destroy()
    A.destroy()


def test_solve_time_options_are_recognised():
    PETSc = init_petsc()
    from mpi4py import MPI

    for options, reads in (("-ksp_converged_reason", True), ("-ksp_view", True), ("-ksp_monitor", True),
                           ("-ksp_rtol 1e-6 -pc_type jacobi", False)):
        ks = KrylovSolver(PETSc, MPI.COMM_SELF, "velocity", options)
        assert ks._reads_options_at_solve is reads, options
        ks.destroy()
