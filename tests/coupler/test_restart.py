"""Checkpoints and `fsi run --restart`: a restarted run continues to the same result as an uninterrupted
one (every history dataset bit for bit), into a new folder or in place; bad restarts are input errors."""
from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest

from tests.conftest import clean_env, REPO, run_fsi

pytestmark = pytest.mark.mpi
OSCILLATOR = REPO / "cases" / "verification" / "oscillator_added_mass.yaml"
CANTILEVER = REPO / "cases" / "verification" / "cantilever_strip_theory.yaml"


def datasets(path):
    out = {}
    with h5py.File(path) as h:
        h.visititems(lambda name, obj: out.__setitem__(name, obj[:]) if isinstance(obj, h5py.Dataset) else None)
    return out


def run(case, out, *sets, restart=None):
    args = ["run", case, "--output", out, "--set", "output.postprocess=false"]
    for s in sets:
        args += ["--set", s]
    if restart:
        args += ["--restart", restart]
    proc = run_fsi(*args, cwd=out.parent, timeout=300)
    return proc


def assert_same_history(a, b):
    ha, hb = datasets(a / "history.h5"), datasets(b / "history.h5")
    assert sorted(ha) == sorted(hb)
    for name in ha:
        assert np.array_equal(ha[name], hb[name]), name


@pytest.mark.parametrize("case, sets", [
    (OSCILLATOR, ["time.end=0.5", "output.checkpoint_interval=40", "coupling.acceleration.method=iqn-ils"]),
    (CANTILEVER, ["time.end=0.3", "output.checkpoint_interval=25"]),
    # the added-mass predictor's three last steps are part of the coupler's checkpoint
    (CANTILEVER, ["time.end=0.3", "output.checkpoint_interval=25", "coupling.predictor=added_mass",
                  "coupling.acceleration={method: iqn-ils, initial_jacobian: added_mass}"]),
])
def test_restart_reproduces_the_uninterrupted_run(tmp_path, case, sets):
    full = tmp_path / "full"
    assert run(case, full, *sets).returncode == 0
    steps = sorted(p.name for p in (full / "checkpoints").iterdir())
    assert len(steps) == 2                                   # the last two are kept
    # into a new folder, from the first kept checkpoint
    again = tmp_path / "again"
    proc = run(case, again, *sets, restart=full / "checkpoints" / steps[0])
    assert proc.returncode == 0, proc.stderr
    assert "restarted from" in proc.stdout
    assert_same_history(full, again)
    # in place, from a results folder (its latest checkpoint): the history is truncated and continued
    inplace = tmp_path / "inplace"
    shutil.copytree(full, inplace)
    proc = run(case, inplace, *sets, restart=inplace)
    assert proc.returncode == 0, proc.stderr
    assert_same_history(full, inplace)


def test_bad_restarts_are_input_errors(tmp_path):
    sets = ["time.end=0.2", "output.checkpoint_interval=20"]
    full = tmp_path / "full"
    assert run(OSCILLATOR, full, *sets).returncode == 0
    for extra, message in [((), "no complete checkpoint"), (("time.dt=0.001",), "time.dt")]:
        target = full / "nothing" if not extra else full
        proc = run(OSCILLATOR, tmp_path / "r", *sets, *extra, restart=target)
        assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr


def test_navier_stokes_restart_on_two_ranks(tmp_path):
    sets = ["time.end=0.5", "output.checkpoint_interval=10", "output.fields_interval=0", "fluid.ranks=2"]
    case = REPO / "cases" / "verification" / "cavity_re100.yaml"
    full, again = tmp_path / "full", tmp_path / "again"
    assert run(case, full, *sets).returncode == 0
    proc = run(case, again, *sets, restart=full)
    assert proc.returncode == 0, proc.stderr
    assert_same_history(full, again)


def test_solver_without_checkpoints_is_refused(tmp_path, write_case):
    """A solver of the researcher's own without checkpoint()/restart() (benchmarks/busy_fluid.py)."""
    import subprocess
    import sys

    from coupler import launcher
    from coupler.case import load_case
    from tests.conftest import OSCILLATOR_CASE

    path = write_case(OSCILLATOR_CASE)
    case = load_case(path, ["output.checkpoint_interval=5"])
    cmd = launcher.mpiexec_command(case, path, tmp_path / "r", ["output.checkpoint_interval=5"])
    i = cmd.index("fluid_solver")
    cmd = cmd[:i - 2] + [sys.executable, str(REPO / "benchmarks" / "busy_fluid.py")] + cmd[i + 1:]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=REPO, env=clean_env())
    assert proc.returncode != 0
    assert "output.checkpoint_interval: the fluid solver 'added_mass' cannot write or read checkpoints" in (
        proc.stdout + proc.stderr)


def _restarted_cylinder_matches(tmp_path, sets):
    case = REPO / "cases" / "verification" / "oscillating_cylinder.yaml"
    full, again = tmp_path / "full", tmp_path / "again"
    proc = run(case, full, *sets)
    assert proc.returncode == 0, proc.stderr
    proc = run(case, again, *sets, restart=full)
    assert proc.returncode == 0, proc.stderr
    assert_same_history(full, again)
    return full


def test_immersed_boundary_restart(tmp_path):
    """Navier-Stokes with a moving immersed body (the oscillating cylinder, coarse): fluid state, body
    kinematics history and operator counters all come back."""
    _restarted_cylinder_matches(tmp_path, ["time.end=2.0", "output.checkpoint_interval=4",
                                           "fluid.base_cells=[32, 32, 2]"])


def _refined_cylinder_restart_log(tmp_path, regrid_interval: int, *sets) -> str:
    """The coarse oscillating cylinder on one refined level, run and restarted (the same history), its log."""
    full = _restarted_cylinder_matches(tmp_path, ["time.end=2.0", "output.checkpoint_interval=4",
                                                  "fluid.base_cells=[16, 16, 1]",
                                                  "fluid.refinement={levels: 1, buffer_cells: 2, "
                                                  f"regrid_interval: {regrid_interval}}}", *sets])
    return (full / "log.txt").read_text()


def test_refined_immersed_boundary_restart(tmp_path):
    """The same on a refined grid (one level around the body and, by default for a no-slip body, where the
    vorticity exceeds 5 % of its peak; regrids every 3 steps): the hierarchy comes back from the checkpointed
    boxes (the vorticity is not in the points), so the restarted run continues bit for bit. Each regrid is
    announced to the coupler as set-up work (the watchdog's first-reply allowance for that step's solve)."""
    log = _refined_cylinder_restart_log(tmp_path, 3, "structure.motion.amplitude=[0.004, 0.0, 0.0]")
    assert "fluid: regrid before step 4: set-up work, the watchdog allows its next reply 600 s" in log, log


def test_refined_no_penetration_restart_keeps_the_two_level_preconditioner(tmp_path):
    """A no_penetration body on the refined grid: the IB projection's GMRES takes the two-level
    preconditioner (the breathing deflation and the local patch operator, ib_local_operator.py), made once
    per grid from the operator at the body's points then. The checkpoint holds it (T, lam, A U and the local
    matrix), so the restarted run takes the same Krylov iterates and continues bit for bit."""
    log = _refined_cylinder_restart_log(tmp_path, 50, "fluid.immersed_boundary.constraint=no_penetration")
    assert "IB projection: local patch operator, radius 2" in log, log
