"""Stabilisation diagram: keep the poles that persist as the model order grows.

A physical mode is found by every model order above the one that first captures it, at nearly the same
frequency and damping; noise poles wander. The poles of one chosen order are the candidates (a single
order never returns the same mode twice, so close modes are not merged by clustering), each with the
fraction of orders that reproduce it: its stability.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: a pole at the next order is "the same" within these relative changes (the usual diagram criteria)
FREQUENCY_TOLERANCE = 0.01
DAMPING_TOLERANCE = 0.3
#: damping ratios outside this range are not structural modes of a pluck test (slightly negative values
#: are numerical estimates of undamped modes)
MIN_DAMPING, MAX_DAMPING = -0.01, 0.3
#: damping changes are relative to max(|ζ|, this): undamped modes have ζ ≈ 0 ± round-off
DAMPING_FLOOR = 1e-3


@dataclass
class Candidates:
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    stability: np.ndarray     # fraction of model orders reproducing the pole, 0..1
    order: int                # the model order the candidates come from


def physical(poles: np.ndarray, band_hz: float, min_hz: float):
    """(f [Hz], ζ) of the poles that can be structural modes in (min_hz, band_hz)."""
    poles = poles[np.isfinite(poles) & (poles.imag > 0.0)]
    magnitude = np.abs(poles)
    freq = magnitude / (2.0 * np.pi)
    zeta = -poles.real / magnitude
    keep = (freq > min_hz) & (freq < band_hz) & (zeta > MIN_DAMPING) & (zeta < MAX_DAMPING)
    return freq[keep], zeta[keep]


def _matches(f_a, z_a, f_b, z_b):
    """(len a, len b) boolean: pole a matches pole b."""
    df = np.abs(f_a[:, None] - f_b[None, :]) / f_a[:, None]
    dz = np.abs(z_a[:, None] - z_b[None, :]) / np.maximum(np.abs(z_a[:, None]), DAMPING_FLOOR)
    return (df < FREQUENCY_TOLERANCE) & (dz < DAMPING_TOLERANCE)


def select_candidates(poles_by_order: dict[int, np.ndarray], band_hz: float, min_hz: float) -> Candidates:
    orders = sorted(poles_by_order)
    found = [physical(poles_by_order[o], band_hz, min_hz) for o in orders]
    stable_counts = np.zeros(len(orders), dtype=int)
    for i in range(1, len(orders)):
        (f, z), (fp, zp) = found[i], found[i - 1]
        if f.size and fp.size:
            stable_counts[i] = int(_matches(f, z, fp, zp).any(axis=1).sum())
    # the plateau: the largest stable count reached by at least a quarter of the orders; take the
    # lowest order on it (fewest spurious poles)
    counts_sorted = np.sort(stable_counts)[::-1]
    plateau = counts_sorted[max(0, len(orders) // 4 - 1)]
    chosen = int(np.flatnonzero(stable_counts >= plateau)[0]) if plateau > 0 else len(orders) - 1
    f, z = found[chosen]
    if chosen > 0 and plateau > 0 and found[chosen - 1][0].size:
        keep = _matches(f, z, *found[chosen - 1]).any(axis=1)
        f, z = f[keep], z[keep]
    stability = np.zeros(f.size)
    for fo, zo in found:
        if fo.size and f.size:
            stability += _matches(f, z, fo, zo).any(axis=1)
    order = np.argsort(f)
    return Candidates(f[order], z[order], stability[order] / len(orders), orders[chosen])
