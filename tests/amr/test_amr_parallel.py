"""The composite-grid solver on 2 ranks gives the 1-rank result (boxes balanced by cells over the ranks)."""
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import mpirun_script

SCRIPT = Path(__file__).with_name("parallel_amr_solver.py")


def _sorted(keys, values):
    order = np.lexsort(keys.T[::-1])
    return keys[order], values[order]


@pytest.mark.mpi
def test_two_ranks_reproduce_one_rank_through_a_regrid(tmp_path):
    runs = {}
    for n in (1, 2):
        mpirun_script(SCRIPT, n, tmp_path / f"r{n}.npz", timeout=300)
        runs[n] = np.load(tmp_path / f"r{n}.npz")
    one, two = runs[1], runs[2]
    assert int(one["leaves"]) == int(two["leaves"])
    per_rank = two["loads"].sum(axis=0)
    assert per_rank.max() <= 1.25 * per_rank.mean()                     # balanced by cell count
    for key in ("0", "1", "2"):
        k1, u1 = _sorted(one[f"k{key}"], one[f"u{key}"])
        k2, u2 = _sorted(two[f"k{key}"], two[f"u{key}"])
        np.testing.assert_array_equal(k1, k2)
        np.testing.assert_allclose(u2, u1, rtol=0, atol=1e-8)           # solver tolerance (rtol 1e-10)
    k1, p1 = _sorted(one["kp"], one["p"])
    k2, p2 = _sorted(two["kp"], two["p"])
    np.testing.assert_array_equal(k1, k2)
    np.testing.assert_allclose(p2, p1, rtol=0, atol=1e-7)
    assert float(two["divergence"]) < 1e-8
