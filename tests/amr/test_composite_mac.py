"""Composite MAC operators: D G equals the composite Poisson operator, the single-level case is the
uniform solver's G and D, and a projection leaves a discretely divergence-free composite field."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fluid_solver.navier_stokes.amr.composite_mac import CompositeMAC
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import AMRHierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.boundary import Boundaries
from fluid_solver.navier_stokes.layout import Layout
from fluid_solver.navier_stokes.operators import divergence_csr, gradient_csr

import importlib.util
import pathlib
_spec = importlib.util.spec_from_file_location("cp_tests", pathlib.Path(__file__).with_name("test_composite_poisson.py"))
cp_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cp_tests)

SPECS = [{}, {"x_min": "outflow", "y_max": "outflow"},
         {"z_min": "periodic", "z_max": "periodic", "x_max": "outflow"}]


def build(h, spec):
    lv = LeafNumbering(h)
    cp = CompositePoisson(lv, Boundaries(spec))
    return lv, cp, CompositeMAC(cp)


@pytest.mark.parametrize("spec", SPECS)
def test_single_level_equals_uniform_G_and_D(spec):
    bounds = Boundaries(spec)
    cells = (5, 4, 6)
    h = AMRHierarchy.from_boxes([0, 0, 0], [1.0, 0.8, 1.2], cells, [], periodic=bounds.periodic)
    lv, cp, mac = build(h, spec)
    lay = Layout(cells, bounds.periodic, (0, cells[0]), 1, 0)
    dx = np.full(3, 0.2)
    for d in range(3):
        # the uniform solver numbers faces in C order of the face index: so does a one-box level
        assert np.array_equal(mac.faces[d]["idx"], np.argwhere(np.ones(lay.faces(d), dtype=bool)))
        assert abs(mac.gradient_csr(d) - gradient_csr(lay, bounds, d, dx)).max() < 1e-12
        assert abs(mac.divergence_csr(d) - divergence_csr(lay, bounds, d, dx)).max() < 1e-12


def hierarchies():
    return [cp_tests.nested_3d(), cp_tests.random_hierarchy(), cp_tests.quasi_2d(16)]


@pytest.mark.parametrize("spec", SPECS)
def test_divergence_of_gradient_is_the_composite_poisson(spec):
    for h in hierarchies():
        if h.periodic != Boundaries(spec).periodic:
            continue
        lv, cp, mac = build(h, spec)
        DG = sum(mac.divergence_flux_csr(d) @ mac.gradient_csr(d) for d in range(3))
        M = cp.flux_form_csr()
        assert abs(DG - M).max() < 1e-12 * abs(M).max()


@pytest.mark.parametrize("spec", [{}, {"x_min": "outflow", "y_max": "outflow"}])
def test_projection_of_random_field_is_divergence_free(spec):
    """Random face velocities on 3 levels (walls: prescribed faces 0); after u -= G phi with
    -D G phi = -D u the composite divergence is at the linear solver's tolerance (direct solve: round-off)."""
    rng = np.random.default_rng(1)
    for h in (cp_tests.nested_3d(), cp_tests.random_hierarchy()):
        lv, cp, mac = build(h, spec)
        u = [rng.standard_normal(mac.n_faces(d)) for d in range(3)]
        for d in range(3):
            u[d][mac.prescribed_faces(d)] = 0.0
        D = [mac.divergence_flux_csr(d) for d in range(3)]
        G = [mac.gradient_csr(d) for d in range(3)]
        div0 = sum(D[d] @ u[d] for d in range(3))
        A = -sum(D[d] @ G[d] for d in range(3))
        if cp.has_null_space:
            V = lv.volumes()
            A = sp.bmat([[A, sp.csr_matrix(V[:, None])], [sp.csr_matrix(V[None, :]), None]]).tocsc()
            phi = spla.spsolve(A, np.concatenate([-div0, [0.0]]))[:-1]
        else:
            phi = spla.spsolve(A.tocsc(), -div0)
        u_new = [u[d] - G[d] @ phi for d in range(3)]
        div = sum(D[d] @ u_new[d] for d in range(3)) / lv.volumes()
        assert np.abs(div).max() < 1e-10 * np.abs(div0 / lv.volumes()).max()
        for d in range(3):          # the prescribed (wall) faces are untouched
            assert np.all(u_new[d][mac.prescribed_faces(d)] == 0.0)


def test_uniform_stream_through_interfaces_is_divergence_free():
    """u = (1, 2, -1) on every face: coarse face = mean of equal fine faces, so D u = 0 exactly."""
    h = cp_tests.random_hierarchy()
    lv, cp, mac = build(h, {"x_min": "outflow"})
    div = sum(mac.divergence_flux_csr(d) @ np.full(mac.n_faces(d), (1.0, 2.0, -1.0)[d]) for d in range(3))
    assert np.abs(div / lv.volumes()).max() < 1e-10       # round-off of sums of O(1/h) terms, h = 1/64
    assert h.n_levels == 3


def test_rank_rows_stack_to_the_full_operators():
    """Each rank assembles only its own rows (cells, faces); stacked they are the serial matrices."""
    h = cp_tests.random_hierarchy()                   # balanced over 2 ranks
    lv, cp, mac = build(h, {"x_min": "outflow"})
    for d in range(3):
        ranges = [mac.face_range(d, r) for r in range(2)]
        assert ranges[0][0] == 0 and ranges[0][1] == ranges[1][0] and ranges[1][1] == mac.n_faces(d)
        G = sp.vstack([mac.gradient_csr(d, r) for r in range(2)])
        D = sp.vstack([mac.divergence_flux_csr(d, r) for r in range(2)])
        assert abs(G - mac.gradient_csr(d)).max() == 0.0 and abs(D - mac.divergence_flux_csr(d)).max() == 0.0
    M = sp.vstack([cp.flux_form_csr(r) for r in range(2)])
    assert abs(M - cp.flux_form_csr()).max() < 1e-15 * abs(M).max()
