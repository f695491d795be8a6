"""Which identified mode is which vacuum (or comparison-run) mode, for the frequency table.

Added mass lowers every mode by its own factor and can reorder modes of different families (the seed
pairs by rank, which then mixes them up). Two pieces of evidence are used:

- the frequency ratio, which is close to one common factor for most modes (it is exactly one factor for
  a uniform beam with uniform added mass);
- the direction of motion: the identified mode's displacement shares in x, y and z at the probes, against
  the vacuum mode's `translational_share` (or its `dominant_direction`) from modes.json. In-plane and
  out-of-plane modes of a planar jumper never pair.

The pairing is an assignment problem (scipy's linear_sum_assignment) in which a mode may stay unpaired
at a fixed cost. The common factor is chosen by a scan over factors, keeping the one of least total cost.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

DIRECTIONS = ("x", "y", "z")
#: a match whose ratio is off the common factor by this much (log scale, ≈ 10 %) costs as much as
#: leaving both modes unpaired
RATIO_SCATTER = 0.1
#: cost of a complete direction mismatch (Bhattacharyya coefficient 0): above the unpaired cost, so
#: in-plane and out-of-plane modes never pair
DIRECTION_WEIGHT = 4.0
UNPAIRED_COST = 1.0
#: a fluid cannot raise a frequency by more than numerical noise
MAX_FLUID_RATIO = 1.05


def shares_from_amplitude(amplitude: dict) -> np.ndarray | None:
    """(3,) share of squared displacement amplitude in x, y, z over all probes (keys "x" or "probe.x")."""
    if not amplitude:
        return None
    power = np.zeros(3)
    for key, value in amplitude.items():
        direction = key.split(".")[-1]
        if direction in DIRECTIONS:
            power[DIRECTIONS.index(direction)] += float(value) ** 2
    return power / power.sum() if power.sum() > 0 else None


def shares_from_vacuum(mode: dict) -> np.ndarray | None:
    """(3,) translational shares of a modes.json entry: `translational_share`, else `dominant_direction`."""
    share = mode.get("translational_share")
    if isinstance(share, dict):
        values = np.array([float(share.get(d, 0.0)) for d in DIRECTIONS])
        if values.sum() > 0:
            return values / values.sum()
    direction = mode.get("dominant_direction")
    if direction in DIRECTIONS:
        return np.eye(3)[DIRECTIONS.index(direction)]
    return None


def _direction_cost(a, b) -> float:
    if a is None or b is None:
        return 0.0
    return DIRECTION_WEIGHT * (1.0 - float(np.sum(np.sqrt(a * b))))


def pair_modes(here_hz, other_hz, here_shares=None, other_shares=None, common_ratio=None,
               max_ratio=None) -> dict:
    """{index in here: index in other} of the modes that pair.

    common_ratio: the expected here/other factor (1.0 for a vacuum run against its own eigenvalues);
    None scans factors from 0.3 to 1.2 and keeps the best. max_ratio: here/other above this never pair.
    """
    here = np.asarray(here_hz, float)
    other = np.asarray(other_hz, float)
    if here.size == 0 or other.size == 0:
        return {}
    here_shares = here_shares or [None] * here.size
    other_shares = other_shares or [None] * other.size
    log_ratio = np.log(here[:, None] / other[None, :])
    direction = np.array([[_direction_cost(a, b) for b in other_shares] for a in here_shares])
    blocked = np.zeros_like(log_ratio, dtype=bool) if max_ratio is None else log_ratio > np.log(max_ratio)
    factors = [common_ratio] if common_ratio is not None else np.exp(np.linspace(np.log(0.3), np.log(1.2), 181))
    best = (np.inf, {})
    n, m = here.size, other.size
    big = 1e6
    for factor in factors:
        match = ((log_ratio - np.log(factor)) / RATIO_SCATTER) ** 2 + direction
        match[blocked] = big
        # augmented square problem: rows here + dummies, columns other + dummies (unpaired at a cost)
        cost = np.full((n + m, m + n), big)
        cost[:n, :m] = match
        cost[:n, m:][np.diag_indices(n)] = UNPAIRED_COST
        cost[n:, :m][np.diag_indices(m)] = UNPAIRED_COST
        cost[n:, m:] = 0.0
        rows, cols = linear_sum_assignment(cost)
        total = float(cost[rows, cols].sum())
        if total < best[0]:
            best = (total, {int(i): int(j) for i, j in zip(rows, cols) if i < n and j < m and match[i, j] < big})
    return best[1]
