"""Aitken and IQN-ILS on fixed-point problems with a known root (as preCICE tests its acceleration):
the root is asserted and the iteration count must fall in a narrow window around what the method needs."""
from __future__ import annotations

import numpy as np
import pytest

from coupler import acceleration

RNG = np.random.default_rng(7)
N_NODES = 2
ROOT = RNG.normal(size=(N_NODES, 12))


def linear_map():
    """G(x) = x* + J (x - x*): per data block a random symmetric J with eigenvalues in [-3, 0.5].
    Plain fixed-point iteration diverges (spectral radius 3)."""
    blocks = []
    for _ in range(4):
        q, _ = np.linalg.qr(RNG.normal(size=(N_NODES * 3, N_NODES * 3)))
        eig = np.linspace(-3.0, 0.5, N_NODES * 3)
        blocks.append(q @ np.diag(eig) @ q.T)

    def G(x):
        d = (x - ROOT).reshape(N_NODES, 4, 3).transpose(1, 0, 2).reshape(4, -1)   # per block
        out = np.stack([b @ v for b, v in zip(blocks, d)])
        return ROOT + out.reshape(4, N_NODES, 3).transpose(1, 0, 2).reshape(N_NODES, 12)

    return G


def nonlinear_map(x):
    """Root x*, Jacobian -2 I at the root: diverges without acceleration."""
    return ROOT - 2.0 * np.tanh(x - ROOT)


def iterate(method, G, x0, tol=1e-10, max_iterations=200):
    method.begin_step(x0)
    x = x0
    for k in range(1, max_iterations + 1):
        xt = G(x)
        if np.linalg.norm(xt - x) <= tol * np.linalg.norm(xt):
            return xt, k
        x = method.next(x, xt)
    return x, max_iterations


@pytest.mark.parametrize("G, name", [(linear_map(), "linear"), (nonlinear_map, "nonlinear")])
def test_plain_iteration_diverges(G, name):
    _, k = iterate(acceleration.NoAcceleration(), G, np.zeros_like(ROOT), max_iterations=60)
    assert k == 60


def test_iqn_ils_linear_root_and_count():
    x, k = iterate(acceleration.IQNILS(0.1, reused_steps=0), linear_map(), np.zeros_like(ROOT))
    assert np.allclose(x, ROOT, atol=1e-8)
    # A multi-secant method on a linear map needs about one iteration per eigen-direction the residual
    # excites (Krylov): 6 distinct eigenvalues per block, shared scalings -> measured 8.
    assert 6 <= k <= 10, k


def test_iqn_ils_nonlinear_root_and_count():
    x, k = iterate(acceleration.IQNILS(0.1, reused_steps=0), nonlinear_map, np.zeros_like(ROOT))
    assert np.allclose(x, ROOT, atol=1e-8)
    assert 10 <= k <= 18, k   # measured 14 (one secant model for all 24 coupled unknowns)


def test_aitken_nonlinear_root_and_count():
    x, k = iterate(acceleration.Aitken(0.1), nonlinear_map, np.zeros_like(ROOT))
    assert np.allclose(x, ROOT, atol=1e-8)
    assert 5 <= k <= 10, k    # measured 7: the map is diagonal, one factor per block suffices


def test_aitken_linear_root_converges():
    x, k = iterate(acceleration.Aitken(0.1), linear_map(), np.zeros_like(ROOT), max_iterations=400)
    assert np.allclose(x, ROOT, atol=1e-7)
    assert 25 <= k <= 45, k   # measured 34: one scalar factor per block for 6 eigenvalues


def test_constant_relaxation_root():
    # w = 0.3 maps the eigenvalue range [-3, 0.5] of J to 1 - w(1 - lambda) in [-0.2, 0.85]: converges.
    x, k = iterate(acceleration.ConstantRelaxation(0.3), linear_map(), np.zeros_like(ROOT), max_iterations=400)
    assert np.allclose(x, ROOT, atol=1e-7)
    assert 110 <= k <= 150, k  # measured 129: slowest mode contracts by 0.85 (0.85^129 ~ 1e-9)


def test_iqn_reuse_speeds_up_following_steps():
    """With columns of past steps kept, the next solve whose residual lies in the same Krylov space (as in
    successive time steps) converges at once."""
    G = linear_map()
    method = acceleration.IQNILS(0.1, reused_steps=4)
    _, k1 = iterate(method, G, np.zeros_like(ROOT))
    method.end_step()
    x, k2 = iterate(method, G, 0.5 * ROOT)
    assert np.allclose(x, ROOT, atol=1e-8)
    assert k2 <= 2 < k1, (k1, k2)


def test_aitken_factor_is_carried_between_steps():
    method = acceleration.Aitken(0.5)
    iterate(method, nonlinear_map, np.zeros_like(ROOT))
    w = method.omegas.copy()
    method.begin_step(ROOT)
    method.next(ROOT, nonlinear_map(ROOT + 0.01))
    assert np.allclose(np.abs(method.omegas), np.minimum(0.5, np.abs(w)))


@pytest.mark.parametrize("filter_name", ["qr1", "qr2"])
def test_filter_drops_dependent_columns(filter_name):
    method = acceleration.IQNILS(0.1, reused_steps=0, filter=filter_name, filter_limit=1e-3)
    v = RNG.normal(size=24)
    V = np.column_stack([v, 2 * v + 1e-9 * RNG.normal(size=24), RNG.normal(size=24)])
    Q, R, kept = method._filtered_qr(V)
    assert len(kept) == 2
    assert np.allclose(Q @ R, V[:, kept])
