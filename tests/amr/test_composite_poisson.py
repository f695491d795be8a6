"""Composite-grid Poisson operator: consistency with the uniform solver, exactness for quadratics
(what the quadratic coarse-fine ghost promises), conservation, null space, second-order convergence of a
manufactured solution across two static refined levels, and Krylov + AMG iteration counts."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fluid_solver.navier_stokes.amr import boxes as bx
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import AMRHierarchy, build_hierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.boundary import Boundaries
from fluid_solver.navier_stokes.layout import Layout
from fluid_solver.navier_stokes.operators import divergence_csr, gradient_csr

QUASI_2D = {"z_min": "periodic", "z_max": "periodic"}


def two_level_boxes(n):
    """Static boxes scaling with the base resolution n (same geometry on every grid): level 1 over
    x in [0.25, 0.625], y in [0.375, 0.75]; level 2 over x in [0.375, 0.5], y in [0.5, 0.625]; full z."""
    b1 = np.array([[n // 2, 3 * n // 4, 0], [5 * n // 4 - 1, 3 * n // 2 - 1, 1]])
    b2 = np.array([[3 * n // 2, 2 * n, 0], [2 * n - 1, 5 * n // 2 - 1, 3]])
    return [b1, b2]


def quasi_2d(n, levels=2):
    return AMRHierarchy.from_boxes([0, 0, 0], [1, 1, 1.0 / n], [n, n, 1], two_level_boxes(n)[:levels],
                                   periodic=(False, False, True))


def op(h, spec):
    lv = LeafNumbering(h)
    return lv, CompositePoisson(lv, Boundaries(spec))


@pytest.mark.parametrize("spec", [{}, {"x_min": "outflow", "y_max": "outflow"}, dict(QUASI_2D, x_max="outflow"),
                                  {"x_min": "periodic", "x_max": "periodic"}])
def test_single_level_equals_uniform_solver_operator(spec):
    """No fine level: -M / V is exactly the uniform solver's -sum_d D_d G_d (same boundary rules)."""
    cells = (6, 5, 4)
    h = AMRHierarchy.from_boxes([0, 0, 0], [1.2, 1.0, 0.6], cells, [],
                                periodic=Boundaries(spec).periodic)
    lv, cp = op(h, spec)
    bounds = Boundaries(spec)
    lay = Layout(cells, bounds.periodic, (0, cells[0]), 1, 0)
    dx = np.array([0.2, 0.2, 0.15])
    ref = -sum(divergence_csr(lay, bounds, d, dx) @ gradient_csr(lay, bounds, d, dx) for d in range(3))
    mine = cp.matrix_csr() / lv.volumes()[:, None]
    assert abs(sp.csr_matrix(mine) - ref).max() < 1e-10 * abs(ref).max()


def nested_3d():
    """Fully 3D: level 1 a box inside an 8^3 base, level 2 a box inside level 1 (interfaces on all axes)."""
    return AMRHierarchy.from_boxes([0, 0, 0], [1, 1, 1], [8, 8, 8],
                                   [np.array([[4, 2, 4], [11, 11, 13]]), np.array([[12, 8, 12], [19, 15, 21]])])


def test_exact_for_quadratics_away_from_the_domain_boundary():
    """The quadratic ghost is exact for quadratic p, so every flux is exact (centred difference of a
    quadratic at the face; the coarse flux is the mean of exact fine fluxes, the exact face mean of a
    linear dp/dn): M p / V = lap p to round-off on every leaf cell whose faces are all interior."""
    h = nested_3d()
    lv, cp = op(h, {})
    x = lv.centres()
    c = np.array([1.0, -2.0, 0.5, 0.7, -0.3, 1.1])
    p = c[0] * x[:, 0] ** 2 + c[1] * x[:, 1] ** 2 + c[2] * x[:, 2] ** 2 + c[3] * x[:, 0] * x[:, 1] \
        + c[4] * x[:, 1] * x[:, 2] + c[5] * x[:, 0] * x[:, 2] + x[:, 0] - 3 * x[:, 2]
    lap = 2 * (c[0] + c[1] + c[2])
    levels = lv.level_of()
    dx = np.array([h.levels[l].dx[0] for l in levels])
    interior = np.all((x > dx[:, None] * 1.01) & (x < 1 - dx[:, None] * 1.01), axis=1)
    err = np.abs(cp.laplacian(p)[interior] - lap)
    assert err.max() < 1e-9 * abs(lap) * 64          # round-off of (p_nb - p)/h^2 with h = 1/32
    n_cf = {l: int(interior[levels == l].sum()) for l in range(3)}
    assert min(n_cf.values()) > 0


def random_hierarchy(seed=3):
    """Berger-Rigoutsos boxes from scattered blobs: unions of boxes with concave corners, 2 levels."""
    rng = np.random.default_rng(seed)
    base = np.array([16, 16, 2])
    t0 = rng.integers([2, 2, 0], [14, 14, 2], size=(6, 3))
    tags0 = np.unique(np.concatenate([t0 + o for o in np.argwhere(np.ones((3, 3, 1))) - [1, 1, 0]]), axis=0)
    tags1 = (2 * tags0[::2] + 1)
    return build_hierarchy([0, 0, 0], [1, 1, 0.125], base, [tags0, tags1], efficiency=0.8, n_ranks=2)


@pytest.mark.parametrize("spec", [{}, {"x_min": "outflow", "y_max": "outflow", "z_min": "outflow"}])
def test_conservation_and_null_space(spec):
    """sum_c (M p)_c = boundary flux for any p (interior fluxes cancel), so with dp/dn = 0 everywhere
    1^T M = 0; then constants are also in the (right) null space (ghost weights sum to 1)."""
    for h in (nested_3d(), random_hierarchy()):
        lv, cp = op(h, spec)
        M = cp.flux_form_csr()
        scale = abs(M).max()
        if not spec:
            assert np.abs(M @ np.ones(lv.n)).max() < 1e-12 * scale
        p = np.random.default_rng(0).standard_normal(lv.n)
        # independent boundary flux: p = 0 on outflow faces, (0 - p_c) / (h/2) * area
        flux = 0.0
        levels = lv.level_of()
        for b, l in zip(lv.boxes, lv.box_level):
            lev = h.levels[l]
            cells = bx.cells_of(b)
            nums = lv.lookup(l, cells)
            for a in range(3):
                area = np.prod(lev.dx) / lev.dx[a]
                for side, face in ((0, 0), (1, lev.cells[a] - 1)):
                    name = ("x", "y", "z")[a] + ("_min", "_max")[side]
                    if spec.get(name) == "outflow":
                        hit = nums[cells[:, a] == face]
                        flux += np.sum(-2.0 * area / lev.dx[a] * p[hit])
        assert abs(np.sum(M @ p) - flux) < 1e-12 * scale * np.abs(p).sum()
        assert not np.any(np.isnan(M.data)) and levels.max() == h.n_levels - 1
        if not spec:
            assert np.abs(np.ones(lv.n) @ M).max() < 1e-12 * scale


def touching_boundary(n):
    """Level 1 on x in [0, 0.5], y in [0, 0.625] (touching x_min and y_min), level 2 on x in [0, 0.25],
    y in [0.125, 0.375] (touching x_min): the tangential quadratics meet the mirror rule."""
    b1 = np.array([[0, 0, 0], [n - 1, 5 * n // 4 - 1, 1]])
    b2 = np.array([[0, n // 2, 0], [n - 1, 3 * n // 2 - 1, 3]])
    return AMRHierarchy.from_boxes([0, 0, 0], [1, 1, 1.0 / n], [n, n, 1], [b1, b2], periodic=(False, False, True))


def manufactured(n, spec, exact, geometry=quasi_2d):
    h = geometry(n)
    lv, cp = op(h, spec)
    M, V, x = cp.flux_form_csr(), lv.volumes(), lv.centres()
    pe = exact(x)
    b = -V * (-5 * np.pi ** 2 * pe)
    A = -M
    if cp.has_null_space:        # border the singular system with the volume-weighted mean
        A = sp.bmat([[A, sp.csr_matrix(V[:, None])], [sp.csr_matrix(V[None, :]), None]]).tocsc()
        sol = spla.spsolve(A, np.concatenate([b, [np.sum(V * pe)]]))[:-1]
    else:
        sol = spla.spsolve(A.tocsc(), b)
    err = np.abs(sol - pe)
    return err.max(), np.sum(V * err) / V.sum(), lv.n


@pytest.mark.parametrize("geometry", [quasi_2d, touching_boundary])
@pytest.mark.parametrize("spec,exact", [
    (QUASI_2D, lambda x: np.cos(np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])),
    (dict(QUASI_2D, x_min="outflow", x_max="outflow"), lambda x: np.sin(np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])),
])
def test_manufactured_solution_second_order(spec, exact, geometry):
    """lap p = -5 pi^2 p on two static refined levels, base 16, 32, 64. Measured max-norm orders:
    interior boxes 1.97/1.99 (Neumann), 2.00/2.00 (outflow in x); boxes touching the domain 2.00/2.00
    both. The O(h) truncation error confined to the interface cells does not lower the order.
    Tolerance 1.85 leaves room for the pre-asymptotic 16."""
    errs = [manufactured(n, spec, exact, geometry) for n in (16, 32, 64)]
    emax = np.array([e[0] for e in errs])
    e1 = np.array([e[1] for e in errs])
    orders = np.log2(emax[:-1] / emax[1:])
    assert np.all(orders > 1.85), orders
    assert np.all(np.log2(e1[:-1] / e1[1:]) > 1.85)
    assert emax[-1] < 1.2e-3


def krylov_iterations(h, spec, options):
    from fluid_solver.navier_stokes.linear_solvers import init_petsc
    PETSc = init_petsc()
    lv, cp = op(h, spec)
    A = cp.petsc_matrix(PETSc, PETSc.COMM_WORLD)
    ns = PETSc.NullSpace().create(constant=True, comm=PETSc.COMM_WORLD)
    A.setNullSpace(ns)
    x = lv.centres()
    b = A.createVecLeft()
    b.setArray(lv.volumes() * 5 * np.pi ** 2 * np.cos(np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1]))
    ns.remove(b)
    ksp = PETSc.KSP().create(comm=PETSc.COMM_WORLD)
    ksp.setOperators(A)
    prefix = f"amrtest{id(ksp)}_"
    ksp.setOptionsPrefix(prefix)
    opts = PETSc.Options()
    for k, v in options.items():
        opts.setValue(prefix + k, v)
    ksp.setFromOptions()
    sol = b.duplicate()
    ksp.solve(b, sol)
    r = b.duplicate()
    A.mult(sol, r)
    r.aypx(-1.0, b)
    out = ksp.getConvergedReason(), ksp.getIterationNumber(), r.norm() / b.norm()
    for k in options:
        opts.delValue(prefix + k)
    ksp.destroy(); A.destroy(); ns.destroy()
    return out


@pytest.mark.parametrize("ksp,pc,limit", [("gmres", "gamg", 22), ("bcgs", "gamg", 13), ("gmres", "hypre", 10)])
def test_krylov_amg_iterations_close_to_uniform(ksp, pc, limit):
    """One PETSc AIJ over all leaf cells. Measured (rtol 1e-8, unpreconditioned norm), composite at base
    16/32/64 vs uniform base: GMRES+GAMG 14/17/18 vs 11/12/13 (uniform at the finest spacing, 64^2..128^2:
    20-21); BiCGStab+GAMG 9/10/10 vs 7/7/8; GMRES+hypre 7/7/8 vs 5/6/6. Limits: the measured composite
    count + 3 to 4, and the count must not grow by more than 2 from 32 to 64."""
    opts = {"ksp_type": ksp, "pc_type": pc, "ksp_rtol": "1e-8", "ksp_norm_type": "unpreconditioned"}
    its = []
    for n in (32, 64):
        reason, it, rel = krylov_iterations(quasi_2d(n), QUASI_2D, opts)
        assert reason > 0 and rel < 1.01e-8
        its.append(it)
    uniform = krylov_iterations(AMRHierarchy.from_boxes([0, 0, 0], [1, 1, 1 / 64], [64, 64, 1], [],
                                                        periodic=(False, False, True)), QUASI_2D, opts)[1]
    assert its[-1] <= limit and its[1] - its[0] <= 2
    assert its[-1] <= uniform + 6


def test_leaf_lookups_and_level_membership():
    """in_level by key lookups equals the box test; lookup finds every leaf and nothing outside."""
    for h in (nested_3d(), random_hierarchy()):
        lv = LeafNumbering(h)
        rng = np.random.default_rng(4)
        for l, lev in enumerate(h.levels):
            idx = rng.integers(-2, lev.cells + 2, size=(4000, 3))
            inside = np.all((idx >= 0) & (idx < lev.cells), axis=1)
            assert np.array_equal(lv.in_level(l, idx), bx.contains_points(lev.boxes, idx) & inside)
            num = lv.lookup(l, idx)
            assert np.all(num[~inside] == -1)
        seen = np.concatenate([lv.lookup(l, bx.cells_of(b)) for b, l in zip(lv.boxes, lv.box_level)])
        assert np.array_equal(seen, np.arange(lv.n))
