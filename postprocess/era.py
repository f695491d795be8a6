"""Eigensystem Realization Algorithm (Juang & Pappa 1985) on a multi-channel free response.

A free response y_k = C A^k x_0 of a linear system fills a block Hankel matrix of rank equal to the
system order; its SVD gives a balanced realization whose state-matrix eigenvalues are the discrete poles.
Block rows are `stride` samples apart and the columns use every sample: the rows then span a long time
(low frequencies are resolved, the poles z = exp(λ·stride·Δt) stay away from z = 1) while the many
columns average the noise, without the low-pass filter and its lost start-up samples that a decimated
record would need. One SVD serves every model order (order n uses the first n singular triplets).
"""
from __future__ import annotations

import numpy as np

#: largest number of Hankel rows: beyond ~600 the SVD cost grows without improving the poles
MAX_HANKEL_ROWS = 600


def hankel_blocks(values: np.ndarray, max_order: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """(H0, H1): block Hankel matrices of the (n, m) samples, rows `stride` samples apart, and the same
    shifted by `stride` samples. Block rows r span about half the record, at least max_order/m + 1."""
    n, m = values.shape
    rows = max(int(np.ceil(max_order / m)) + 1, (n // 2) // (stride * 1))
    rows = min(rows, max(1, MAX_HANKEL_ROWS // m), (n - stride) // (2 * stride))
    cols = n - rows * stride - stride
    index = stride * np.arange(rows)[:, None] + np.arange(cols)[None, :]   # sample at (block row, column)
    h0 = values[index].transpose(0, 2, 1).reshape(rows * m, cols)
    h1 = values[index + stride].transpose(0, 2, 1).reshape(rows * m, cols)
    return h0, h1


def era_poles(values: np.ndarray, dt_s: float, orders, stride: int = 1) -> dict[int, np.ndarray]:
    """Continuous-time poles λ [1/s] for each model order in `orders` (even numbers)."""
    orders = [int(o) for o in orders]
    h0, h1 = hankel_blocks(values, max(orders), stride)
    u, s, vt = np.linalg.svd(h0, full_matrices=False)
    top = min(max(orders), s.size)
    inv_sqrt = 1.0 / np.sqrt(s[:top])
    core = (u[:, :top].T @ h1 @ vt[:top].T) * inv_sqrt[:, None] * inv_sqrt[None, :]
    poles = {}
    for order in orders:
        order = min(order, top)
        z = np.linalg.eigvals(core[:order, :order])
        poles[order] = np.log(z.astype(complex)) / (stride * dt_s)
    return poles
