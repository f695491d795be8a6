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


def solve_with_options(PETSc, ksp, options, b):
    """Solve with `options` under a prefix of this KSP's own, removed again afterwards (PETSc's options
    database is small and shared); returns (converged reason, iterations)."""
    prefix = ksp.getOptionsPrefix()       # set before configure_pcmg, so the mg_levels_* options apply
    opts = PETSc.Options()
    for k, v in options.items():
        opts.setValue(prefix + k, v)
    try:
        ksp.setFromOptions()
        ksp.solve(b, b.duplicate())
    finally:
        for k in options:
            opts.delValue(prefix + k)
    return ksp.getConvergedReason(), ksp.getIterationNumber()


def krylov(h, spec, options):
    from fluid_solver.navier_stokes.linear_solvers import init_petsc
    PETSc = init_petsc()
    bounds = Boundaries(spec)
    mats, Ps, sizes = levels(h, bounds)
    lv = LeafNumbering(h)
    ksp = PETSc.KSP().create(comm=PETSc.COMM_WORLD)
    ksp.setOptionsPrefix(f"amrksp{id(ksp)}_")
    pm = configure_pcmg(PETSc, ksp, mats, Ps, sizes)
    ns = PETSc.NullSpace().create(constant=True, comm=PETSc.COMM_WORLD)
    pm[0].setNullSpace(ns)
    x = lv.centres()
    b = pm[0].createVecLeft()
    b.setArray(lv.volumes() * 5 * np.pi ** 2 * np.cos(np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1]))
    ns.remove(b)
    reason, its = solve_with_options(PETSc, ksp, options, b)
    out = reason, its, len(mats)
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


def pipe_hierarchy(base=(32, 16, 8)):
    """A cylinder along x (diameter 0.2 m) in a 4 x 2 x 1 m box, 2 levels, as the bench."""
    from fluid_solver.navier_stokes.amr.hierarchy import build_hierarchy
    from fluid_solver.navier_stokes.amr.tagging import surface_tags
    base = np.array(base)
    lower, upper = np.zeros(3), np.array([4.0, 2.0, 1.0])
    hf = 4.0 / base[0] / 4
    X, T = np.meshgrid(np.arange(0.5, 3.5, hf), np.arange(0, 2 * np.pi, hf / 0.1), indexing="ij")
    pts = np.stack([X.ravel(), 1.0 + 0.1 * np.cos(T.ravel()), 0.5 + 0.1 * np.sin(T.ravel())], axis=1)
    tags = surface_tags(pts, lower, (upper - lower) / base, base, 2, 1.5, 2)
    return build_hierarchy(lower, upper, base, tags, 0.7, (False, False, True))


def test_coarsen_all_is_nested_and_general_prolongation_is_linear_exact():
    from fluid_solver.navier_stokes.amr.composite_mg import coarsen_all, prolongation_general
    h = pipe_hierarchy()
    hc = coarsen_all(h)
    hc.check()
    assert hc.n_levels == 3 and np.array_equal(hc.levels[0].cells, h.levels[0].cells // 2)
    fine, coarse = LeafNumbering(h), LeafNumbering(hc)
    assert coarse.n < fine.n / 6                       # each MG level is much smaller
    P = prolongation_general(fine, coarse, ((False, False),) * 3)
    assert np.allclose(P @ np.ones(coarse.n), 1.0)
    f = lambda x: 1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 1] + 0.5 * x[:, 2]
    x = fine.centres()
    # trilinear everywhere, so exact for linear fields away from the domain faces (mirror images)
    err = np.abs(P @ f(coarse.centres()) - f(x))
    inner = np.all((x > 0.25) & (x < np.array([3.75, 1.75, 0.75])), axis=1)
    assert err[inner].max() < 1e-12


@pytest.mark.parametrize("mode", ["all", "finest"])
def test_composite_multigrid_on_a_pipe(mode):
    """3D pipe-like hierarchy (34448 leaves). Measured (rtol 1e-8, 2026-12-18): GMRES 10 ('all': MG level
    sizes 34448, 4992, 680, 288, 64; the same with the code of 2026-12-17, which this docstring gave as 8)
    and 7 ('finest': 34448, 11152, 4096, 512; outflow faces, so no coarsening below 512). Limit: measured + 2."""
    from fluid_solver.navier_stokes.amr.composite_mg import levels
    h = pipe_hierarchy()
    bounds = Boundaries({"x_min": "outflow", "x_max": "outflow", "z_min": "periodic", "z_max": "periodic"})
    mats, _, _ = levels(h, bounds, mode=mode)
    sizes = [m.shape[0] for m in mats]
    assert sum(sizes) < (1.3 if mode == "all" else 1.8) * sizes[0]
    from fluid_solver.navier_stokes.linear_solvers import init_petsc
    PETSc = init_petsc()
    opts = {"ksp_type": "gmres", "ksp_rtol": "1e-8", "ksp_norm_type": "unpreconditioned",
            "mg_levels_ksp_type": "chebyshev", "mg_levels_pc_type": "jacobi", "mg_coarse_pc_type": "lu"}
    reason, it, _ = krylov_pipe(PETSc, h, bounds, opts, mode)
    assert reason > 0 and it <= {"all": 12, "finest": 9}[mode], it


def krylov_pipe(PETSc, h, bounds, options, mode):
    mats, Ps, sizes = levels(h, bounds, mode=mode)
    lv = LeafNumbering(h)
    ksp = PETSc.KSP().create(comm=PETSc.COMM_WORLD)
    ksp.setOptionsPrefix(f"amrksp{id(ksp)}_")
    pm = configure_pcmg(PETSc, ksp, mats, Ps, sizes)
    x = lv.centres()
    b = pm[0].createVecLeft()
    b.setArray(lv.volumes() * np.sin(np.pi * x[:, 0] / 4) * np.cos(np.pi * x[:, 1]))
    reason, its = solve_with_options(PETSc, ksp, options, b)
    out = reason, its, [m.shape[0] for m in mats]
    ksp.destroy()
    return out


@pytest.mark.parametrize("base,with_null_space,with_outflow", [
    ((40, 40, 1), [1600, 400, 100, 25], [1600, 400]),   # every axis with cells halved: on below 512, to <= 64
    ((40, 40, 2), [3200, 800, 200], [3200, 800, 200]),  # z = 2 is not halved: 200 stays the (exact) coarsest
])
def test_serial_base_coarsens_below_512_cells_only_by_full_halvings(base, with_null_space, with_outflow):
    """With the constant null space (no outflow) the coarse solve is a dense SVD, n^2 per application, so
    the serial base is coarsened on to 64 cells as long as every axis with more than one cell is halved; a
    semi-coarsened (anisotropic) level stays the coarsest instead. With an outflow face (sparse LU) the
    coarsening stops at 512 as before."""
    from fluid_solver.navier_stokes.amr.hierarchy import AMRHierarchy
    h = AMRHierarchy.from_boxes(np.zeros(3), np.array([1.0, 1.0, 0.05]), np.array(base), [], (False, False, True))
    closed = Boundaries({"z_min": "periodic", "z_max": "periodic"})
    outflow = Boundaries({"x_min": "outflow", "z_min": "periodic", "z_max": "periodic"})
    assert closed.pressure_has_null_space and not outflow.pressure_has_null_space
    assert [m.shape[0] for m in levels(h, closed)[0]] == with_null_space
    assert [m.shape[0] for m in levels(h, outflow)[0]] == with_outflow


@pytest.mark.parametrize("ksp_type,extra_applies", [("fgmres", 0), ("gmres", 1)])
def test_default_krylov_method_applies_the_multigrid_once_per_iteration(ksp_type, extra_applies):
    """The composite pressure solve's default Krylov method (DEFAULT_PRESSURE_OPTIONS, FGMRES) applies the
    V-cycle once per iteration; right-preconditioned GMRES applies it once more per solve to form its
    solution x0 + M^-1 V y (the reason for the default: the IB projection's inner solves take 2-7
    iterations, docs/amr.md). PCApply is counted from PETSc's event log."""
    from fluid_solver.navier_stokes.amr.composite_mg import DEFAULT_PRESSURE_OPTIONS
    from fluid_solver.navier_stokes.linear_solvers import init_petsc
    PETSc = init_petsc()
    assert DEFAULT_PRESSURE_OPTIONS["ksp_type"] == "fgmres"
    h = pipe_hierarchy((16, 8, 4))
    bounds = Boundaries({"x_min": "outflow", "x_max": "outflow", "z_min": "periodic", "z_max": "periodic"})
    PETSc.Log.begin()
    event = PETSc.Log.Event("PCApply")
    before = event.getPerfInfo()["count"]
    opts = dict(DEFAULT_PRESSURE_OPTIONS, ksp_type=ksp_type, ksp_rtol="1e-10", ksp_pc_side="right")
    reason, its, _ = krylov_pipe(PETSc, h, bounds, opts, "all")
    applies = event.getPerfInfo()["count"] - before
    # (PETSc counts an event nested in itself once: the coarsest level's LU inside the V-cycle is not added)
    assert reason > 0 and its > 3
    assert applies == its + extra_applies, (applies, its)
