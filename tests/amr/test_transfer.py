"""Regrid transfers: conservation of sum(V p), identity on an unchanged hierarchy, and a discretely
divergence-free composite velocity stays divergence-free on the new hierarchy."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fluid_solver.navier_stokes.amr.composite_mac import CompositeMAC
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import build_hierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.amr.transfer import cell_transfer, face_offsets, face_transfer
from fluid_solver.navier_stokes.boundary import Boundaries


def hierarchy(seed, levels=2):
    """Boxes around random blobs (Berger-Rigoutsos), base 16 x 16 x 2, walls everywhere."""
    rng = np.random.default_rng(seed)
    base = np.array([16, 16, 2])
    t0 = rng.integers([2, 2, 0], [14, 14, 2], size=(5, 3))
    tags0 = np.unique(np.concatenate([t0 + o for o in np.argwhere(np.ones((3, 3, 1))) - [1, 1, 0]]), axis=0)
    tags = [tags0, 2 * tags0[::2] + 1][:levels]
    return build_hierarchy([0, 0, 0], [1, 1, 0.125], base, tags, efficiency=0.8, n_ranks=1)


def numbering(h):
    lv = LeafNumbering(h)
    cp = CompositePoisson(lv, Boundaries({}))
    return lv, CompositeMAC(cp)


PAIRS = [(3, 5, 2, 2), (3, 3, 2, 1), (4, 7, 1, 2)]        # (old seed, new seed, old levels, new levels)


@pytest.mark.parametrize("a,b,la,lb", PAIRS)
def test_cell_transfer_conserves_and_keeps_constants(a, b, la, lb):
    old, new = numbering(hierarchy(a, la))[0], numbering(hierarchy(b, lb))[0]
    T = cell_transfer(old, new)
    assert np.allclose(T @ np.ones(old.n), 1.0, rtol=0, atol=1e-14)
    p = np.random.default_rng(0).standard_normal(old.n)
    assert abs(new.volumes() @ (T @ p) - old.volumes() @ p) < 1e-13 * (old.volumes() @ np.abs(p))


def test_transfers_are_identities_on_the_same_hierarchy():
    lv, mac = numbering(hierarchy(3))
    assert abs(cell_transfer(lv, lv) - sp.identity(lv.n)).max() == 0.0
    n = sum(mac.n_faces(d) for d in range(3))
    assert abs(face_transfer(mac, mac) - sp.identity(n)).max() == 0.0


@pytest.mark.parametrize("a,b,la,lb", PAIRS)
def test_divergence_free_velocity_stays_divergence_free(a, b, la, lb):
    (lv_o, mac_o), (lv_n, mac_n) = numbering(hierarchy(a, la)), numbering(hierarchy(b, lb))
    rng = np.random.default_rng(2)
    u = [rng.standard_normal(mac_o.n_faces(d)) for d in range(3)]
    for d in range(3):
        u[d][mac_o.prescribed_faces(d)] = 0.0
    D = [mac_o.divergence_flux_csr(d) for d in range(3)]
    G = [mac_o.gradient_csr(d) for d in range(3)]
    V = lv_o.volumes()
    A = -sum(D[d] @ G[d] for d in range(3))
    A = sp.bmat([[A, sp.csr_matrix(V[:, None])], [sp.csr_matrix(V[None, :]), None]]).tocsc()
    phi = spla.spsolve(A, np.concatenate([-sum(D[d] @ u[d] for d in range(3)), [0.0]]))[:-1]
    u = [u[d] - G[d] @ phi for d in range(3)]
    scale = max(np.abs(G[d] @ phi).max() for d in range(3)) / lv_o.h.levels[-1].dx[0]
    assert np.abs(sum(D[d] @ u[d] for d in range(3)) / V).max() < 1e-10 * scale
    off = face_offsets(mac_n)
    flat = face_transfer(mac_o, mac_n) @ np.concatenate(u)
    u_new = [flat[off[d]:off[d + 1]] for d in range(3)]
    div = sum(mac_n.divergence_flux_csr(d) @ u_new[d] for d in range(3)) / lv_n.volumes()
    assert np.abs(div).max() < 1e-10 * scale
    for d in range(3):                                  # walls stay walls
        assert np.all(u_new[d][mac_n.prescribed_faces(d)] == 0.0)


@pytest.mark.parametrize("a,b,la,lb", PAIRS)
def test_uniform_stream_is_transferred_exactly(a, b, la, lb):
    """Constant components stay constant: the prolongation reduces to the linear one (W y = x0)."""
    (_, mac_o), (_, mac_n) = numbering(hierarchy(a, la)), numbering(hierarchy(b, lb))
    u = np.concatenate([np.full(mac_o.n_faces(d), c) for d, c in enumerate((1.0, -2.0, 0.5))])
    out = face_transfer(mac_o, mac_n) @ u
    off = face_offsets(mac_n)
    for d, c in enumerate((1.0, -2.0, 0.5)):
        assert np.abs(out[off[d]:off[d + 1]] - c).max() < 1e-14
