"""The projection stepper on the composite grid (composite_grid.py) and its face operators (amr/composite_faces.py)."""
from __future__ import annotations

import numpy as np

from fluid_solver.navier_stokes.amr.composite_faces import FaceValues
from fluid_solver.navier_stokes.amr.composite_fluxes import InterfaceFluxes
from fluid_solver.navier_stokes.amr.composite_fluxes import laplacian as conservative_laplacian
from fluid_solver.navier_stokes.amr.composite_mac import CompositeMAC
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import AMRHierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.boundary import Boundaries
from fluid_solver.navier_stokes.solver import NavierStokesSolver

PERIODIC = {f: "periodic" for f in ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")}
MIXED = {"x_min": {"type": "inflow", "velocity": [1.0, 0.0, 0.0]}, "x_max": "outflow", "y_min": "wall",
         "y_max": "slip", "z_min": "periodic", "z_max": "periodic"}


def _three_level(bounds_spec):
    """Base 8^3 of the unit cube, level 1 and level 2 off-centre (interfaces on every axis; the stencils of
    the ghosts stay clear of the periodic wrap, across which a linear field jumps)."""
    h = AMRHierarchy.from_boxes([0, 0, 0], [1.0, 1.0, 1.0], [8, 8, 8],
                                [np.array([[[4, 4, 4], [9, 9, 9]]]), np.array([[[10, 10, 10], [17, 15, 15]]])])
    lv = LeafNumbering(h)
    bounds = Boundaries(bounds_spec)
    mac = CompositeMAC(CompositePoisson(lv, bounds))
    return h, lv, mac, FaceValues(mac, bounds)


def _linear(x, d):
    return 0.3 + 1.1 * x[:, 0] - 0.7 * x[:, 1] + 0.4 * x[:, 2] + 0.2 * d


def test_face_values_are_exact_for_linear_fields_on_ghosts_and_covered_faces():
    # a linear field is reproduced by the restriction (mean of 4 fine faces), the cubic/quadratic coarse-fine
    # interpolation and the periodic wrap: every face of every level within 2 cells of level 1 and 2
    h, lv, mac, fv = _three_level(PERIODIC)
    for d in range(3):
        u = _linear(mac.face_centres(d), d)
        for l in range(h.n_levels):
            lev = h.levels[l]
            lo, hi = (lev.boxes[:, 0].min(axis=0) - 2, lev.boxes[:, 1].max(axis=0) + 2)
            hi[d] += 1
            grid = np.stack(np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 3)
            # keep positions whose periodic image is the same point (no wrap): inside the domain
            cells = lev.cells.copy()                  # periodic axes: face n is face 0 (not stored)
            grid = grid[np.all((grid >= 0) & (grid < cells), axis=1)]
            W, k = fv.matrix(l, d, grid)
            off = np.full(3, 0.5)
            off[d] = 0.0
            x = h.x0 + (grid + off) * lev.dx
            np.testing.assert_allclose(W @ u + k, _linear(x, d), rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.asarray(W.sum(axis=1)).ravel(), 1.0, atol=1e-12)


def test_composite_laplacian_and_cell_average_are_exact_for_linear_fields():
    h, lv, mac, fv = _three_level(PERIODIC)
    centres = lv.centres()
    for d in range(3):
        # periodic: use a field linear inside the domain only where the stencil does not wrap
        u = _linear(mac.face_centres(d), d)
        L, b = conservative_laplacian(fv, InterfaceFluxes(fv, d), d)
        x = mac.face_centres(d)
        away = np.all((x > 0.15) & (x < np.array([1.0, 1.0, 1.0]) - 0.15), axis=1)
        assert np.abs((L @ u + b)[away]).max() < 1e-9
        A, k = fv.cell_average(d)
        inner = np.all((centres > 0.15) & (centres < np.array([1.0, 1.0, 1.0]) - 0.15), axis=1)
        np.testing.assert_allclose((A @ u + k)[inner], _linear(centres, d)[inner], atol=1e-12)


def test_boundary_ghost_rules_match_the_uniform_solver():
    # single level: the composite Laplacian with walls, slip, inflow, outflow and periodic faces equals the
    # uniform solver's (whose Dirichlet columns are eliminated into b), applied to a field with the
    # boundary values in place
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1, 1, 0.25]}, "base_cells": [8, 6, 2], "boundaries": MIXED,
           "viscosity": 1e-2, "density": 1.0}
    uni = NavierStokesSolver(dict(cfg)).discretisation
    amr = NavierStokesSolver(dict(cfg, refinement={"levels": 1})).discretisation   # no body, no regions: one level
    assert amr.hierarchy.n_levels == 1
    rng = np.random.default_rng(3)
    for d in range(3):
        u = rng.standard_normal(uni.L[d].getSize()[0])
        u[uni.dir_mask[d]] = uni.dir_val[d][uni.dir_mask[d]]
        vec = uni.L[d].createVecRight()
        vec.setArray(u)
        out_u, out_a = uni.L[d].createVecLeft(), amr.L[d].createVecLeft()
        uni.L[d].mult(vec, out_u)
        amr.L[d].mult(vec, out_a)
        live = ~uni.dir_mask[d]
        np.testing.assert_allclose((out_a.getArray() + amr.L_bc[d])[live], (out_u.getArray() + uni.L_bc[d])[live],
                                   rtol=1e-12, atol=1e-9)


def test_single_level_composite_solver_reproduces_the_uniform_solver():
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1, 1, 0.25]}, "base_cells": [16, 16, 4], "boundaries": MIXED,
           "viscosity": 1e-2, "density": 1.0, "initial_condition": {"type": "uniform", "velocity": [0.5, 0.1, 0]}}
    uni = NavierStokesSolver(dict(cfg))
    amr = NavierStokesSolver(dict(cfg, refinement={"levels": 1}))
    for _ in range(5):
        uni.step(0.01)
        amr.step(0.01)
    scale = max(np.abs(uni.u[d].getArray()).max() for d in range(3))
    for d in range(3):
        np.testing.assert_allclose(amr.u[d].getArray(), uni.u[d].getArray(), rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(amr.p.getArray(), uni.p.getArray(), rtol=0, atol=1e-8)


def _translating_taylor_green(n, levels, T=0.25, U0=(1.0, 0.5), scheme="barton"):
    """Taylor-Green vortex (U = 1, k = 2 pi) carried by a uniform stream U0 across a static refined box on a
    periodic unit square: u = U0 + TG(x - U0 t, t) exactly. Returns (max error, solver)."""
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 1.0 / n]}, "base_cells": [n, n, 1],
           "boundaries": PERIODIC, "viscosity": 1e-2, "density": 1.0, "advection": scheme,
           "initial_condition": {"type": "taylor_green", "amplitude": 1.0},
           "refinement": {"levels": levels, "regions": [{"lower": [0.3, 0.2, 0.0], "upper": [0.6, 0.55, 1.0]}]}}
    s = NavierStokesSolver(cfg)
    grid = s.discretisation
    k = 2 * np.pi

    def exact(t):
        out = []
        for d in range(3):
            x, y, _ = grid.face_coordinates(d)
            shape = grid.face_shape(d)
            xs, ys = x - U0[0] * t, y - U0[1] * t
            decay = np.exp(-2 * s.nu * k * k * t)
            if d == 0:
                v = U0[0] - np.cos(k * xs) * np.sin(k * ys) * decay
            elif d == 1:
                v = U0[1] + np.sin(k * xs) * np.cos(k * ys) * decay
            else:
                v = 0.0 * xs
            out.append(np.broadcast_to(v, shape).ravel())
        return out

    for d, v in enumerate(exact(0.0)):
        s.u[d].setArray(v)
    dt = 0.2 / n
    for _ in range(int(round(T / dt))):
        s.step(dt)
    ex = exact(s.t)
    err = max(np.abs(s.u[d].getArray() - ex[d]).max() for d in range(2))
    # the same outside the refined box grown by 3 base cells (the far field an interface could pollute)
    lo, hi = np.array([0.3, 0.2]) - 3.0 / n, np.array([0.55, 0.55]) + 3.0 / n
    far = 0.0
    for d in range(2):
        x, y, _ = grid.face_coordinates(d)
        x, y = (np.broadcast_to(c, grid.face_shape(d)).ravel() for c in (x, y))
        out = (x < lo[0]) | (x > hi[0]) | (y < lo[1]) | (y > hi[1])
        far = max(far, np.abs(s.u[d].getArray() - ex[d])[out].max())
    s.far_error = far
    return err, s


def test_translating_vortex_across_a_refined_box_converges_at_second_order():
    # measured (docs/amr.md; base n = 16 / 32 / 64, one level over [0.3, 0.6] x [0.2, 0.55], t = 0.25 s, with
    # the conservative interface fluxes), max error, ratio to the uniform base grid's, and the same ratio in
    # the far field (outside the box grown by 3 base cells):
    #   central:  0.05581 / 0.01513 / 0.003924 (orders 1.88, 1.95); 2.15 / 2.41 / 2.53 x; far 1.68 / 1.62 / 1.61 x
    #   van Leer: 0.05281 / 0.01513 / 0.003339; 1.07 / 1.02 / 1.02 x; far 1.04 / 1.02 / 1.02 x
    #   Barton:   0.1136 / 0.04356 / 0.008788; 1.40 / 1.56 / 1.005 x; far 0.94 / 1.01 / 1.005 x
    # The refluxed interface has an O(h) local truncation error (the stretched control volumes' centroids sit
    # h/4 off their unknowns), which the non-dissipative central scheme carries downstream; the monotone
    # schemes (the default Barton, van Leer) keep the far field at the uniform grid's error.
    for scheme, order_min, far_limit in (("central", 1.8, 1.75), ("van_leer", None, 1.06), ("barton", None, 1.05)):
        e_amr, e_uni, far = [], [], []
        for n in (16, 32):
            err, s = _translating_taylor_green(n, 1, scheme=scheme)
            e_amr.append(err)
            # discretely divergence-free at solver tolerance (rtol 1e-10) relative to |u| / h_finest
            assert s.discretisation.hierarchy.n_levels == 2 and s.max_divergence() < 1e-10 * 1.5 * 2 * n
            err_u, su = _translating_taylor_green(n, 0, scheme=scheme)
            e_uni.append(err_u)
            far.append(s.far_error / su.far_error)
        if order_min is not None:
            order = np.log2(e_amr[0] / e_amr[1])
            assert order > order_min, (e_amr, order)
        assert max(far) < far_limit, (scheme, far, e_amr, e_uni)


def test_interface_fluxes_conserve_momentum_across_levels():
    # periodic box, two levels around a static region, a random velocity field: the advection and the
    # viscous operator change sum_f V_f u_f (V_f the control volumes, 1.5 h^3 on the stretched interface
    # faces) by round-off only; without the refluxing the advective sum was O(1) of its scale
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 0.5]}, "base_cells": [16, 16, 8],
           "boundaries": PERIODIC, "viscosity": 1e-2, "density": 1.0,
           "refinement": {"levels": 2, "regions": [{"lower": [0.3, 0.25, 0.1], "upper": [0.6, 0.5, 0.3]}]}}
    s = NavierStokesSolver(cfg)
    grid = s.discretisation
    assert grid.hierarchy.n_levels == 3
    rng = np.random.default_rng(7)
    for d in range(3):
        s.u[d].setArray(rng.standard_normal(grid.face_shape(d)[0]))
    N = grid.advection(grid.explicit_state(s.u), s.scheme)
    for d in range(3):
        assert grid.interface_fluxes[d].stretch[-1].size > 0 and grid.interface_fluxes[d].unmatched == 0.0
        V = grid.face_volumes(d)
        assert abs(V @ N[d]) < 1e-12 * np.abs(V * N[d]).sum(), d
        Lu = grid.L[d].createVecLeft()
        grid.L[d].mult(s.u[d], Lu)
        lap = Lu.getArray() + grid.L_bc[d]
        assert abs(V @ lap) < 1e-12 * np.abs(V * lap).sum(), d


def test_regrid_keeps_the_velocity_divergence_free_and_rebuilds_the_operators():
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 0.125]}, "base_cells": [16, 16, 2],
           "boundaries": PERIODIC, "viscosity": 1e-3, "density": 1.0,
           "initial_condition": {"type": "taylor_green", "amplitude": 1.0}, "refinement": {"levels": 2, "buffer_cells": 2}}
    pts = np.array([[0.3, 0.4, 0.05], [0.35, 0.42, 0.05]])
    s = NavierStokesSolver(cfg, points=pts)
    s.step(0.005)
    n0 = s.discretisation.leaves.n
    assert s.regrid(pts + [0.3, 0.2, 0.0])
    assert s.discretisation.leaves.n > 0 and s.discretisation.hierarchy.n_levels == 3
    info = s.last_regrid
    assert info["divergence_after"] < 1e-10 and info["divergence_transferred"] < 1e-10
    s.step(0.005)
    assert s.max_divergence() < 1e-10 * 1.0 * 64          # solver tolerance relative to |u| / h_finest
    assert not s.regrid(pts + [0.3, 0.2, 0.0])          # the same boxes: nothing rebuilt
    assert n0 > 0


def test_vorticity_threshold_refines_where_the_vorticity_is_high():
    # Taylor-Green |omega| = 2 U k |sin kx sin ky|: refine where it exceeds 80 % of its maximum
    n = 16
    k = 2 * np.pi
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 1.0 / n]}, "base_cells": [n, n, 1],
           "boundaries": PERIODIC, "viscosity": 1e-2, "density": 1.0,
           "initial_condition": {"type": "taylor_green", "amplitude": 1.0},
           "refinement": {"levels": 1, "vorticity_threshold": 0.8 * 2 * k}}
    s = NavierStokesSolver(cfg)
    grid = s.discretisation
    assert grid.hierarchy.n_levels == 1                  # nothing to refine before the field exists
    from fluid_solver.navier_stokes.amr.output import vorticity_magnitude
    omega = vorticity_magnitude(grid.leaves, grid.cell_velocity(s.u))
    hot = grid.leaves.centres()[omega > 0.8 * 2 * k]
    assert hot.shape[0] > 0
    assert s.regrid()
    assert grid.hierarchy.n_levels == 2
    fine = np.floor((hot - grid.x0) / grid.hierarchy.levels[1].dx).astype(np.int64)
    assert grid.leaves.in_level(1, fine).all()           # every hot cell is refined
    assert grid.leaves.n < 0.75 * (2 * n) ** 2 * 2        # and not the whole domain
    s.step(0.005)
    assert s.max_divergence() < 1e-10 * 1.0 * 2 * n


def test_vorticity_fraction_tags_the_same_cells_as_that_fraction_of_the_peak_as_threshold():
    n = 16
    k = 2 * np.pi
    base = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 1.0 / n]}, "base_cells": [n, n, 1],
            "boundaries": PERIODIC, "viscosity": 1e-2, "density": 1.0,
            "initial_condition": {"type": "taylor_green", "amplitude": 1.0}}
    from fluid_solver.navier_stokes.amr.output import vorticity_magnitude
    relative = NavierStokesSolver({**base, "refinement": {"levels": 1, "vorticity_fraction": 0.8}})
    grid = relative.discretisation
    peak = vorticity_magnitude(grid.leaves, grid.cell_velocity(relative.u)).max()
    absolute = NavierStokesSolver({**base, "refinement": {"levels": 1, "vorticity_threshold": 0.8 * peak}})
    assert relative.regrid() and absolute.regrid()
    a, b = (s.discretisation.hierarchy.levels[1].boxes for s in (relative, absolute))
    assert a.shape[0] > 0 and np.array_equal(a, b)


def test_viscous_layer_fraction_defaults_on_around_a_no_slip_body_only():
    from fluid_solver.navier_stokes.schema import VISCOUS_LAYER_FRACTION, viscous_layer_fraction
    refined = {"refinement": {"levels": 2}}
    assert viscous_layer_fraction({**refined, "immersed_boundary": {"surface": "generated"}}) == VISCOUS_LAYER_FRACTION
    assert viscous_layer_fraction({**refined, "immersed_boundary": {"constraint": "no_slip"}}) == VISCOUS_LAYER_FRACTION
    assert viscous_layer_fraction({**refined, "immersed_boundary": {"constraint": "no_penetration"}}) is None
    assert viscous_layer_fraction(refined) is None                                    # no body
    assert viscous_layer_fraction({"refinement": {"levels": 0}, "immersed_boundary": {}}) is None
    off = {"refinement": {"levels": 2, "vorticity_fraction": 0.0}, "immersed_boundary": {}}
    assert viscous_layer_fraction(off) is None
    assert viscous_layer_fraction({"refinement": {"levels": 1, "vorticity_fraction": 0.2}}) == 0.2


def test_restart_brings_back_a_grid_that_followed_the_vorticity():
    # the refined boxes come from the field, not from points: the checkpoint carries them
    n = 16
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 1.0 / n]}, "base_cells": [n, n, 1],
           "boundaries": PERIODIC, "viscosity": 1e-2, "density": 1.0,
           "initial_condition": {"type": "taylor_green", "amplitude": 1.0},
           "refinement": {"levels": 1, "vorticity_fraction": 0.8}}
    s = NavierStokesSolver(cfg)
    assert s.regrid()
    s.step(0.005)
    saved = s.checkpoint()
    again = NavierStokesSolver(cfg)
    assert again.discretisation.hierarchy.n_levels == 1        # nothing to refine in a fresh solver
    again.restart(saved)
    for a, b in zip(s.discretisation.hierarchy.levels, again.discretisation.hierarchy.levels):
        assert np.array_equal(a.boxes, b.boxes) and np.array_equal(a.ranks, b.ranks)
    s.step(0.005)
    again.step(0.005)
    for d in range(3):
        assert np.array_equal(s.u[d].getArray(), again.u[d].getArray())


def test_a_regrid_keeps_a_grid_that_still_covers_every_tag():
    from fluid_solver.navier_stokes.amr import boxes as bx
    cfg = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 0.125]}, "base_cells": [16, 16, 2],
           "boundaries": PERIODIC, "viscosity": 1e-3, "density": 1.0,
           "initial_condition": {"type": "taylor_green", "amplitude": 1.0}, "refinement": {"levels": 1, "buffer_cells": 4}}
    pair = np.array([[0.5, 0.5, 0.05], [0.62, 0.5, 0.05]])
    pts = pair[:1]
    s = NavierStokesSolver(cfg, points=pair)
    grid = s.discretisation
    s.step(0.005)
    before = grid.hierarchy.levels[1].boxes.copy()
    # one of the two points: its band lies inside the refined region, so the grid is kept, where the tags
    # alone would have made smaller boxes
    grid.points = pts
    assert not np.array_equal(grid._make_hierarchy().levels[1].boxes, before)
    assert not s.regrid(pts)
    assert s.regrids == 0 and np.array_equal(grid.hierarchy.levels[1].boxes, before)
    far = pts + [0.25, 0.25, 0.0]                            # the band leaves it: a new grid around the points
    assert s.regrid(far)
    assert grid.covers(grid._tags())
    centre = np.floor((far[0] - grid.x0) / grid.hierarchy.levels[1].dx).astype(np.int64)
    assert bx.contains_points(grid.hierarchy.levels[1].boxes, centre[None]).all()
    assert not bx.contains_points(grid.hierarchy.levels[1].boxes, 2 * np.floor((pts - grid.x0) / grid.dx)).any()
