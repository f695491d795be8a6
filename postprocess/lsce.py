"""Least-squares complex exponential (Prony) on a multi-channel free response.

Every channel of a free response with p poles obeys one linear recurrence
y_{k+p·s} + a_{p-1} y_{k+(p-1)·s} + ... + a_0 y_k = 0 (lag s = `stride` samples, the same for all k, so
every sample is used); the coefficients, fitted by least squares over all channels and samples, form the
characteristic polynomial whose roots are the discrete poles z = exp(λ·s·Δt).
"""
from __future__ import annotations

import numpy as np


def lsce_poles(values: np.ndarray, dt_s: float, orders, stride: int = 1) -> dict[int, np.ndarray]:
    """Continuous-time poles λ [1/s] for each polynomial order in `orders`."""
    n, m = values.shape
    poles = {}
    for order in (int(o) for o in orders):   # one small least-squares problem per model order
        index = np.arange(n - order * stride)[:, None] + stride * np.arange(order + 1)[None, :]
        # lagged[k, j, c] = y_{k+j·s}[c]; rows stacked over samples and channels
        lagged = values[index].transpose(0, 2, 1).reshape(-1, order + 1)
        coeffs, *_ = np.linalg.lstsq(lagged[:, :order], -lagged[:, order], rcond=None)
        z = np.roots(np.concatenate([[1.0], coeffs[::-1]]))
        poles[order] = np.log(z.astype(complex)) / (stride * dt_s)
    return poles
