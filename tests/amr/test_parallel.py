"""The composite Poisson matrix assembled on 2 ranks (each rank its own rows) equals the 1-rank one."""
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import mpirun_script

HERE = Path(__file__).parent
ROOT = HERE.parent.parent


def mpirun(n, out, kind="amg"):
    mpirun_script(HERE / "parallel_poisson.py", n, out, kind)
    return np.load(out)


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="no mpiexec")
def test_two_rank_assembly_and_solve_match_one_rank(tmp_path):
    one = mpirun(1, tmp_path / "one.npz")
    two = mpirun(2, tmp_path / "two.npz")
    assert np.array_equal(one["counts"], two["counts"])
    # load balance by cell count: every level within 25 % of the mean
    rc = two["rank_cells"]
    assert np.all(rc.max(axis=1) <= 1.25 * rc.mean(axis=1)), rc
    # same operator: A x to round-off (only the summation order of duplicate entries differs)
    assert np.abs(one["Ax"] - two["Ax"]).max() < 1e-12 * np.abs(one["Ax"]).max()
    # both solves converged to rtol 1e-12 (p = 0 on x_max: nonsingular), so they agree far below 1e-8
    assert one["reason"] > 0 and two["reason"] > 0
    scale = np.abs(one["solution"]).max()
    assert np.abs(one["solution"] - two["solution"]).max() < 1e-8 * scale


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="no mpiexec")
def test_composite_multigrid_on_two_ranks(tmp_path):
    """The composite MG levels assembled per rank (coarsened boxes keep their owner, the halved base is
    rebalanced): same operator, same iteration count to within 1, solutions agree (rtol 1e-12)."""
    one = mpirun(1, tmp_path / "one.npz", "mg")
    two = mpirun(2, tmp_path / "two.npz", "mg")
    assert one["reason"] > 0 and two["reason"] > 0
    assert one["mg_levels"] >= 4 and two["mg_levels"] >= 4
    assert abs(int(one["iterations"]) - int(two["iterations"])) <= 1, (one["iterations"], two["iterations"])
    assert np.abs(one["Ax"] - two["Ax"]).max() < 1e-12 * np.abs(one["Ax"]).max()
    scale = np.abs(one["solution"]).max()
    assert np.abs(one["solution"] - two["solution"]).max() < 1e-8 * scale
