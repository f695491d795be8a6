"""Checkpoints are verified before a restart changes anything (issue 16): checksums with a fallback to the
previous complete checkpoint, the physics fingerprint (changed physics refused listing the keys; output,
end-time and timeout changes allowed), and the history cut only after the restart state has loaded."""
from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from tests.coupler.test_restart import datasets
from tests.conftest import OSCILLATOR_CASE, run_fsi

pytestmark = pytest.mark.mpi
SETS = ["time.end=0.2", "output.checkpoint_interval=10", "output.postprocess=false"]   # 40 steps: 20 and 30 kept


def run(case, out, *sets, restart=None):
    args = ["run", case, "--output", out]
    for s in [*SETS, *sets]:
        args += ["--set", s]
    if restart:
        args += ["--restart", restart]
    return run_fsi(*args, cwd=out.parent, timeout=120)




@pytest.fixture(scope="module")
def full(tmp_path_factory):
    """One uninterrupted run with checkpoints (the reference of every test here)."""
    tmp = tmp_path_factory.mktemp("ckpt")
    case = tmp / "case.yaml"
    case.write_text(OSCILLATOR_CASE)
    out = tmp / "full"
    proc = run(case, out)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step_00000020", "step_00000030"]
    manifest = json.loads((out / "checkpoints" / "step_00000030" / "manifest.json").read_text())
    assert set(manifest["files"]) == {"coupler_state.pkl", "fluid_rank00000.npz", "structure_rank00000.npz"}
    assert manifest["physics"]["structure.stiffness"] == 2900.0 and "output.dir" not in manifest["physics"]
    return case, out


def copy_of(full, tmp_path):
    target = tmp_path / "inplace"
    shutil.copytree(full, target)
    return target


def test_corrupt_latest_checkpoint_falls_back_to_the_previous(full, tmp_path):
    case, ref = full
    out = copy_of(ref, tmp_path)
    npz = out / "checkpoints" / "step_00000030" / "structure_rank00000.npz"
    npz.write_bytes(npz.read_bytes()[:100])                           # cut short
    proc = run(case, out, restart=out)
    assert proc.returncode == 0, proc.stderr
    assert f"{npz}: checksum mismatch" in proc.stderr and "using the previous complete checkpoint" in proc.stderr
    assert "step_00000020" in proc.stderr
    a, b = datasets(ref / "history.h5"), datasets(out / "history.h5")
    assert sorted(a) == sorted(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


def test_no_usable_checkpoint_exits_2_naming_the_file_and_changes_nothing(full, tmp_path):
    case, ref = full
    out = copy_of(ref, tmp_path)
    for step in ("20", "30"):
        state = out / "checkpoints" / f"step_000000{step}" / "coupler_state.pkl"
        state.write_bytes(b"\0" * state.stat().st_size)
    history = (out / "history.h5").read_bytes()
    proc = run(case, out, restart=out)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "no usable checkpoint" in proc.stderr and "step_00000020/coupler_state.pkl: checksum mismatch" in proc.stderr
    assert (out / "history.h5").read_bytes() == history
    # a checkpoint folder named explicitly: no fallback, the file is named
    proc = run(case, out, restart=out / "checkpoints" / "step_00000030")
    assert proc.returncode == 2 and "step_00000030/coupler_state.pkl: checksum mismatch" in proc.stderr


def test_restart_with_other_physics_is_refused_listing_the_keys(full, tmp_path):
    case, ref = full
    out = copy_of(ref, tmp_path)
    history = (out / "history.h5").read_bytes()
    proc = run(case, out, "structure.stiffness=5000", "fluid.added_mass=30", "coupling.acceleration.method=iqn-ils",
               restart=out)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    for shown in ("physics differs", "structure.stiffness: 2900.0 -> 5000", "fluid.added_mass: 21.9 -> 30",
                  "coupling.acceleration.method: 'aitken' -> 'iqn-ils'"):
        assert shown in proc.stderr, proc.stderr
    assert (out / "history.h5").read_bytes() == history
    # output, end-time and watchdog changes are allowed (into a new folder, from the results folder's latest
    # checkpoint): run control, not physics
    proc = run(case, tmp_path / "longer", "time.end=0.25", "output.progress_interval_s=0.5",
               "coupling.solve_timeout_s=120", restart=out)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "longer" / "history.h5", "r") as h:
        assert h["time"].shape == (50,)


def test_history_is_cut_only_after_the_restart_state_loaded(full, tmp_path):
    case, ref = full
    out = copy_of(ref, tmp_path)
    folder = out / "checkpoints" / "step_00000030"
    # a checkpoint whose manifest holds (the file is not listed), but whose fluid state is missing
    (folder / "fluid_rank00000.npz").unlink()
    manifest = json.loads((folder / "manifest.json").read_text())
    del manifest["files"]["fluid_rank00000.npz"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    proc = run(case, out, restart=folder)
    assert proc.returncode == 2 and "no fluid_rank00000.npz" in proc.stderr, proc.stderr
    with h5py.File(out / "history.h5", "r") as h:
        assert h["time"].shape == (40,)                 # untouched: the restart failed before cutting it
