"""Composite geometric multigrid: prolongation properties and mesh-independent Krylov iterations."""
import importlib.util
import pathlib

import numpy as np
import pytest

from fluid_solver.navier_stokes.amr.composite_mg import configure_pcmg, levels, prolongation, truncated
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.boundary import Boundaries

_spec = importlib.util.spec_from_file_location("cp_tests", pathlib.Path(__file__).with_name("test_composite_poisson.py"))
cp_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cp_tests)


def test_prolongation_reproduces_linear_fields_and_constants():
    """Trilinear cell-centred interpolation is exact for linear p away from the boundary; shared leaves
    are copied; rows sum to 1 (Neumann mirror)."""
    h = cp_tests.nested_3d()
    fine, coarse = LeafNumbering(h), LeafNumbering(truncated(h, 2))
    P = prolongation(fine, coarse, ((False, False),) * 3)
    assert np.allclose(P @ np.ones(coarse.n), 1.0)
    f = lambda x: 1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 1] + 0.5 * x[:, 2]
    assert np.abs(P @ f(coarse.centres()) - f(fine.centres())).max() < 1e-13


def krylov(h, spec, options):
    from fluid_solver.navier_stokes.linear_solvers import init_petsc
    PETSc = init_petsc()
    bounds = Boundaries(spec)
    mats, Ps = levels(h, bounds)
    lv = LeafNumbering(h)
    ksp = PETSc.KSP().create(comm=PETSc.COMM_WORLD)
    pm = configure_pcmg(PETSc, ksp, mats, Ps)
    ns = PETSc.NullSpace().create(constant=True, comm=PETSc.COMM_WORLD)
    pm[0].setNullSpace(ns)
    prefix = f"amrmg{id(ksp)}_"
    ksp.setOptionsPrefix(prefix)
    opts = PETSc.Options()
    for k, v in options.items():
        opts.setValue(prefix + k, v)
    ksp.setFromOptions()
    x = lv.centres()
    b = pm[0].createVecLeft()
    b.setArray(lv.volumes() * 5 * np.pi ** 2 * np.cos(np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1]))
    ns.remove(b)
    sol = b.duplicate()
    ksp.solve(b, sol)
    out = ksp.getConvergedReason(), ksp.getIterationNumber(), len(mats)
    for k in options:
        opts.delValue(prefix + k)
    ksp.destroy()
    for A in pm:
        A.destroy()
    return out


@pytest.mark.parametrize("ksp_type,limit", [("gmres", 7), ("bcgs", 5)])
def test_composite_multigrid_iterations_do_not_grow(ksp_type, limit):
    """Measured (rtol 1e-8) on the 2-level quasi-2D problem, base 16/32/64 (3/4/5 MG levels): GMRES 6/6/6,
    BiCGStab 4/4/4, versus GMRES + GAMG 14/17/18 on the same matrices. Limit: measured + 1."""
    opts = {"ksp_type": ksp_type, "ksp_rtol": "1e-8", "ksp_norm_type": "unpreconditioned",
            "mg_levels_ksp_type": "chebyshev", "mg_levels_pc_type": "jacobi", "mg_coarse_pc_type": "svd"}
    its = []
    for n in (16, 32, 64):
        reason, it, n_levels = krylov(cp_tests.quasi_2d(n), cp_tests.QUASI_2D, opts)
        assert reason > 0
        its.append(it)
    assert max(its) <= limit and its[-1] - its[0] <= 1, its
