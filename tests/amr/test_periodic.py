"""Refinement that touches and wraps around a periodic face: nesting with periodic images, tags of
image points, and the composite operators (conservation, D G = M, second order)."""
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fluid_solver.navier_stokes.amr import boxes as bx
from fluid_solver.navier_stokes.amr.composite_mac import CompositeMAC
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import AMRHierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.amr.regrid import RefinementConfig, regrid
from fluid_solver.navier_stokes.amr.tagging import surface_radius, tag_near_points
from fluid_solver.navier_stokes.boundary import Boundaries

SPEC = {"x_min": "periodic", "x_max": "periodic", "z_min": "periodic", "z_max": "periodic"}
PERIODIC = (True, False, True)


def test_nesting_region_continues_across_periodic_faces():
    dom = np.array([[0, 0, 0], [15, 15, 0]])
    per = (True, False, False)
    touching = np.array([[0, 5, 0], [2, 10, 0]])                              # a fine region at x = 0
    one_side = np.array([[[0, 4, 0], [3, 11, 0]]])
    both = np.array([[[0, 4, 0], [3, 11, 0]], [[12, 4, 0], [15, 11, 0]]])      # wraps around x
    # a wall at x = 0 is a physical boundary: touching it is allowed
    assert bx.covers(bx.nesting_region(one_side, dom, 1), touching)
    # periodic: across x = 0 lies x = 15, which must be on the coarse level too
    assert not bx.covers(bx.nesting_region(one_side, dom, 1, per), touching)
    assert bx.covers(bx.nesting_region(both, dom, 1, per), touching)


def test_tags_of_a_body_across_the_periodic_face():
    cfg = RefinementConfig.from_case({"levels": 2, "buffer_cells": 2})
    lower, upper, base = [0, 0, 0], [1.0, 1.0, 1 / 16], [16, 16, 1]
    t = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    pts = np.stack([0.02 + 0.15 * np.cos(t), 0.5 + 0.15 * np.sin(t), np.full(t.size, 0.03)], axis=1) % [1, 1, 1]
    h, lv = regrid(cfg, lower, upper, base, PERIODIC, 1, pts)
    h.check()
    finest = (np.array(upper) - lower) / (np.array(base) * 4)
    need = tag_near_points(pts, lower, finest, np.array(base) * 4, surface_radius(finest, 1.5, 2),
                           periodic=PERIODIC)
    assert np.any(need[:, 0] > 50) and np.any(need[:, 0] < 10)              # on both sides of x = 0
    assert bx.contains_points(h.levels[2].boxes, need).all()


def wrapped(n):
    """Level 1 across x = 0 (two boxes), level 2 touching x = 0 from inside."""
    b1 = [np.array([[0, n // 2, 0], [n // 2 - 1, 3 * n // 2 - 1, 1]]),
          np.array([[3 * n // 2, n // 2, 0], [2 * n - 1, 3 * n // 2 - 1, 1]])]
    b2 = np.array([[0, 3 * n // 2, 0], [n // 2 - 1, 5 * n // 2 - 1, 3]])
    return AMRHierarchy.from_boxes([0, 0, 0], [1, 1, 1.0 / n], [n, n, 1], [np.stack(b1), b2], periodic=PERIODIC)


def test_operators_across_the_periodic_face():
    h = wrapped(16)
    lv = LeafNumbering(h)
    cp = CompositePoisson(lv, Boundaries(SPEC))
    mac = CompositeMAC(cp)
    M = cp.flux_form_csr()
    DG = sum(mac.divergence_flux_csr(d) @ mac.gradient_csr(d) for d in range(3))
    assert abs(DG - M).max() < 1e-12 * abs(M).max()
    assert np.abs(M @ np.ones(lv.n)).max() < 1e-12 * abs(M).max()
    assert np.abs(np.ones(lv.n) @ M).max() < 1e-12 * abs(M).max()


def test_second_order_across_the_periodic_face():
    """p = cos(2 pi x) cos(pi y): periodic in x, dp/dn = 0 on the y walls. Measured max errors on base
    16/32/64: 1.107e-2, 2.816e-3, 7.076e-4 (orders 1.98, 1.99); order > 1.85 as for the other cases."""
    errs = []
    for n in (16, 32, 64):
        lv = LeafNumbering(wrapped(n))
        cp = CompositePoisson(lv, Boundaries(SPEC))
        V, x = lv.volumes(), lv.centres()
        pe = np.cos(2 * np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1])
        A = sp.bmat([[cp.matrix_csr(), sp.csr_matrix(V[:, None])], [sp.csr_matrix(V[None, :]), None]]).tocsc()
        sol = spla.spsolve(A, np.concatenate([V * (-5 * np.pi ** 2 * pe) * -1.0, [np.sum(V * pe)]]))[:-1]
        errs.append(np.abs(sol - pe).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.85), orders
