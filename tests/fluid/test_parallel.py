"""The same run on 1 and 2 fluid ranks agrees to solver tolerance (linear solves to rtol 1e-12)."""
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import mpirun_script

HERE = Path(__file__).parent
ROOT = HERE.parent.parent


def mpirun(n, out, kind):
    mpirun_script(HERE / "parallel_run.py", n, out, kind)
    return np.load(out)


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="no mpiexec")
@pytest.mark.parametrize("kind, ranks", [("cavity", 2), ("cavity_mg", 2), ("channel", 2), ("cavity_mg", 3)])
def test_one_and_two_ranks_agree(tmp_path, kind, ranks):
    # 3 ranks on 32 x cells: uneven slabs (11, 11, 10) and uneven coarse multigrid slabs (6, 5, 5)
    one = mpirun(1, tmp_path / "one.npz", kind)
    two = mpirun(ranks, tmp_path / "two.npz", kind)
    for key in ("u", "v", "w", "p", "probe_velocity", "probe_pressure"):
        scale = max(1.0, float(np.abs(one[key]).max()))
        # the Krylov iterates differ with the partition (different AMG aggregates, reduction order);
        # both are converged to rtol 1e-12, so 15 steps differ by far less than 1e-8 of the field scale
        assert np.abs(one[key] - two[key]).max() < 1e-8 * scale, key


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="no mpiexec")
@pytest.mark.parametrize("ranks", [1, 2])
def test_adding_padded_arrays_into_owned_faces_conserves_the_total(tmp_path, ranks):
    # what the immersed boundary's spreading needs across slab boundaries: every in-domain padded entry
    # lands on exactly one owned face (ghosts go to the neighbour rank), so the totals agree to rounding
    r = mpirun(ranks, tmp_path / "spread.npz", "spread")
    assert abs(float(r["total_padded"]) - float(r["total_vec"])) < 1e-10 * max(1.0, abs(float(r["total_padded"])))
