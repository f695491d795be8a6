"""Real MPMD runs (`fsi run`) with the immersed boundary: 1 vs 2 fluid ranks, and the first real FSI
(timoshenko + navier_stokes, Aitken)."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from fsi_cases import cylinder_overrides

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.mpi, pytest.mark.skipif(shutil.which("mpiexec") is None, reason="no mpiexec")]


def fsi_run(case, out, *sets):
    cmd = [sys.executable, "-m", "coupler.cli", "run", str(ROOT / "cases" / "verification" / case),
           "--output", str(out)] + [a for s in sets for a in ("--set", s)]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with h5py.File(out / "history.h5", "r") as h:
        return {k: h[k][:] for k in ("time", "interface/force_total", "coupling/iterations")} | (
            {"tip": h["probes/tip/displacement"][:]} if "probes/tip" in h else {})


def test_two_fluid_ranks_give_the_one_rank_force(tmp_path):
    # slabs along x cut through the cylinder: interpolation partial sums are all-reduced, each rank
    # spreads onto the faces it owns. Equal to the solvers' tolerance (rtol 1e-10 on the velocity and
    # pressure solves; measured difference ~1e-9 of the force amplitude)
    sets = cylinder_overrides(8, 25, box_diameters=4.0, periods=0.4)
    one = fsi_run("oscillating_cylinder.yaml", tmp_path / "one", *sets)
    two = fsi_run("oscillating_cylinder.yaml", tmp_path / "two", *sets, "fluid.ranks=2")
    F1, F2 = one["interface/force_total"], two["interface/force_total"]
    assert F1.shape == (10, 3) and np.abs(F1[:, 0]).max() > 0
    np.testing.assert_allclose(F2, F1, rtol=0, atol=1e-7 * np.abs(F1).max())
