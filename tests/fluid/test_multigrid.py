"""Geometric multigrid for the pressure: interpolation weights and grid-independent convergence."""
import numpy as np
import pytest

from fluid_cases import cavity_config, taylor_green_config
from fluid_solver.navier_stokes import NavierStokesSolver
from fluid_solver.navier_stokes.multigrid import prolongation_1d


def test_prolongation_weights():
    P = prolongation_1d(4, periodic=False, dirichlet=(False, True)).toarray()
    assert np.allclose(P.sum(axis=1)[:-1], 1.0)            # interior and Neumann rows: constants preserved
    assert np.isclose(P[-1].sum(), 0.5)                     # next to p = 0: the odd ghost takes 1/4
    assert np.allclose(P[2], [0.25, 0.75, 0, 0]) and np.allclose(P[3], [0, 0.75, 0.25, 0])
    Pp = prolongation_1d(4, periodic=True).toarray()
    assert np.allclose(Pp[0], [0.75, 0, 0, 0.25])           # wraps around


def poisson_iterations(cfg):
    s = NavierStokesSolver(cfg)
    b = s.p.duplicate()
    b.setArray(np.random.default_rng(0).standard_normal(s.discretisation.layout.n_owned_cells()))
    x = b.duplicate()
    return s.discretisation.pressure_ksp.solve(b, x), s, b, x


@pytest.mark.parametrize("make", [lambda n: cavity_config(n, 100), lambda n: taylor_green_config(n)])
def test_iterations_do_not_grow_with_the_grid(make):
    # textbook multigrid: a V-cycle reduces the error by a fixed factor independent of h, so CG + MG
    # needs about the same number of iterations on 32^2 and 128^2 (rtol 1e-10); allow +3
    its = []
    for n in (32, 128):
        cfg = make(n)
        cfg["linear_solvers"] = {"pressure": "-pc_type mg"}
        its.append(poisson_iterations(cfg)[0])
    assert its[0] <= 12 and its[1] <= its[0] + 3, its


def test_mg_galerkin_and_gamg_give_the_same_pressure():
    sols = []
    for opts in ("-pc_type mg", "-pc_type mg -pc_mg_galerkin both", "-pc_type gamg"):
        cfg = cavity_config(32, 100)
        cfg["linear_solvers"] = {"pressure": f"{opts} -ksp_rtol 1e-12"}
        _, s, b, x = poisson_iterations(cfg)
        assert s.discretisation.pressure_ksp.ksp.getPC().getType() == opts.split()[1]
        a = x.getArray().copy()
        sols.append(a - a.mean())
    for other in sols[1:]:
        assert np.abs(sols[0] - other).max() < 1e-9 * np.abs(other).max()


def test_rediscretised_coarse_levels_keep_the_seven_point_stencil():
    # Galerkin products of cell-centred linear interpolation would have 64-125 entries per row
    bcs = {f: "outflow" for f in ("x_min", "x_max", "y_max", "z_min", "z_max")}
    bcs["y_min"] = "wall"
    s = NavierStokesSolver(dict(domain={"lower": [0, 0, 0], "upper": [1, 1, 1]}, base_cells=[32, 32, 32],
                                boundaries=bcs))
    pc = s.discretisation.pressure_ksp.ksp.getPC()
    assert pc.getType() == "mg" and pc.getMGLevels() == 3          # 32^3 -> 16^3 -> 8^3 (512 cells)
    for level in range(pc.getMGLevels()):
        A = (pc.getMGCoarseSolve() if level == 0 else pc.getMGSmoother(level)).getOperators()[0]
        assert A.getInfo()["nz_used"] / A.getSize()[0] <= 7.0


def test_warm_started_projection_needs_fewer_iterations_than_cold():
    # docs/design.md §7: the previous increment is the initial guess when it beats zero (measured on
    # Taylor-Green 64^2 over 60 steps: 7.2 vs 8.5 iterations on average)
    means = {}
    for mode in ("cold", "default"):
        s = NavierStokesSolver(taylor_green_config(64))
        if mode == "cold":
            solve = s.discretisation.pressure_ksp.solve
            s.discretisation.pressure_ksp.solve = lambda b, x, warm_start=False: solve(b, x, warm_start=False)
        its = []
        for _ in range(30):
            its.append(s.step(1.0 / 64)["pressure_iterations"])
        means[mode] = np.mean(its[2:])
    assert means["default"] < means["cold"] - 0.5, means


def test_grids_that_cannot_be_coarsened():
    # 33 x 33 cells: no axis can be halved. The default falls back to GAMG; an explicit -pc_type mg is
    # an input error naming the alternatives
    cfg = cavity_config(33, 100)
    assert NavierStokesSolver(cfg).discretisation.pressure_ksp.ksp.getPC().getType() == "gamg"
    cfg["linear_solvers"] = {"pressure": "-pc_type mg"}
    with pytest.raises(ValueError, match="gamg or hypre"):
        NavierStokesSolver(cfg)
