"""Nothing lost, nothing hung (issue 16), with real MPMD runs of the oscillator on its added mass: stop
signals, a hung participant, full / read-only / vanished results folders, one run per folder, another
run's folder; and the same lock and stop signals for `fsi modes --wet` (the Navier-Stokes cantilever).
Every test also checks that no process of the job is left."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import threading
import time

import h5py
import numpy as np
import pytest

from coupler import checkpoints
from coupler.case import load_case
from coupler.results import LOCK_NAME, RunLock
from tests.coupler.test_restart import datasets
from tests.conftest import OSCILLATOR_CASE, PYTHON, REPO, clean_env, run_fsi

pytestmark = pytest.mark.mpi
DT = 0.005
LONG = ["time.end=100", "output.progress_interval_s=0.1", "output.postprocess=false"]


def fsi_args(case, out, *sets):
    args = [PYTHON, "-m", "coupler.cli", "run", str(case), "--output", str(out)]
    for s in sets:
        args += ["--set", s]
    return args


class Run:
    """`fsi run` in the background; its output lines collected by a thread."""

    def __init__(self, case, out, *sets, env=None, args=None):
        self.proc = subprocess.Popen(args or fsi_args(case, out, *sets), cwd=out.parent, env=clean_env(env),
                                     text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.lines: list[str] = []
        self.thread = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout), daemon=True)
        self.thread.start()

    def wait_for_step(self, step, timeout=60):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            done = [int(line.split("step ")[1].split("/")[0]) for line in list(self.lines) if "progress: step" in line]
            if done and done[-1] >= step:
                return done[-1]
            assert self.proc.poll() is None, "".join(self.lines)
            time.sleep(0.05)
        raise AssertionError(f"no progress to step {step}: {''.join(self.lines)}")

    def wait_for_line(self, text, timeout=120):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(text in line for line in list(self.lines)):
                return
            assert self.proc.poll() is None, "".join(self.lines)
            time.sleep(0.05)
        raise AssertionError(f"no {text!r} in {''.join(self.lines)}")

    def stopped_by(self, signum) -> str:
        """Send `signum`; `fsi` must end within 5 s with 128 + signum and no traceback. Its output."""
        t0 = time.monotonic()
        self.proc.send_signal(signum)
        code, output = self.wait(timeout=30)
        stopped_s = time.monotonic() - t0
        assert stopped_s < 5.0, (stopped_s, output)
        assert code == 128 + signum and "Traceback" not in output, output
        return output

    def wait(self, timeout=60):
        code = self.proc.wait(timeout=timeout)
        self.thread.join(timeout=5)
        return code, "".join(self.lines)


def job_processes(marker) -> list[str]:
    """Command lines of live processes that belong to the run writing into `marker`."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
                with open(f"/proc/{entry}/stat") as f:
                    if f.read().rsplit(")", 1)[1].split()[0] == "Z":
                        continue
            except OSError:
                continue
            if str(marker) in cmd:
                out.append(cmd)
    return out


def history_rows(out) -> int:
    with h5py.File(out / "history.h5", "r") as h:
        return min(h[name].shape[0] for name in ("time", "coupling/iterations", "probes/body/displacement"))




@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_stop_signal_stops_everything_and_keeps_a_checkpoint(write_case, tmp_path, signum):
    case = write_case(OSCILLATOR_CASE)
    out = tmp_path / "results"
    run = Run(case, out, *LONG, "output.checkpoint_interval=100000")
    run.wait_for_step(20)
    output = run.stopped_by(signum)
    assert f"interrupted by {signum.name}" in output and job_processes(out) == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["signal"] == signum.name, summary
    rows = history_rows(out)
    assert rows >= 20 and summary["steps"] == rows and summary["time_end"] == pytest.approx(rows * DT)
    # the final checkpoint is that of the last history row, and verified
    folder, state, notes = checkpoints.select(out, load_case(case, ["time.end=100"]))
    assert state["step"] == rows and summary["final_checkpoint"] == str(folder) and not notes
    if signum != signal.SIGTERM:
        return
    # continued in place, it gives the history of an uninterrupted run bit for bit
    end = f"time.end={(rows + 15) * DT!r}"
    proc = run_fsi(*fsi_args(case, out, end, "output.postprocess=false")[3:], "--restart", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ref = tmp_path / "reference"
    assert run_fsi(*fsi_args(case, ref, end, "output.postprocess=false")[3:], cwd=tmp_path).returncode == 0
    a, b = datasets(out / "history.h5"), datasets(ref / "history.h5")
    assert sorted(a) == sorted(b) and a["time"].shape == (rows + 15,)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


def test_hung_participant_is_detected(write_case, tmp_path):
    case = write_case(OSCILLATOR_CASE)
    out = tmp_path / "results"
    t0 = time.monotonic()
    proc = run_fsi(*fsi_args(case, out, "coupling.solve_timeout_s=1.5", "coupling.stop_timeout_s=1")[3:],
                   cwd=tmp_path, env={"FSI_INJECT_FAULT": "structure:0:3:hang"}, timeout=60)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 1, proc.stderr
    assert "structure rank 0" in proc.stderr and "no answer to solve (step 3, iteration 1) within 1.5 s" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "structure rank 0" in summary["error"]
    assert summary["steps"] == 2 == history_rows(out)
    assert elapsed < 30 and job_processes(out) == []


@pytest.fixture
def tmpfs(tmp_path):
    """A 3 MB tmpfs (needs root, as a new user's machine often is not: skipped then)."""
    if os.geteuid() != 0 or not shutil.which("mount"):
        pytest.skip("mounting a small tmpfs needs root")
    mount = tmp_path / "tmpfs"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (container without CAP_SYS_ADMIN?)")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_full_disk_fails_cleanly_and_keeps_history_and_checkpoint(write_case, tmp_path, tmpfs):
    (tmpfs / "ballast").write_bytes(b"\0" * 2_800_000)          # ~250 steps of log and history fit
    case = write_case(OSCILLATOR_CASE)
    out = tmpfs / "results"
    t0 = time.monotonic()
    proc = run_fsi(*fsi_args(case, out, *LONG, "output.checkpoint_interval=50")[3:], cwd=tmp_path, timeout=120)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "No space left on device" in proc.stderr and "Traceback" not in proc.stderr + proc.stdout
    assert elapsed < 60 and job_processes(out) == []
    summary = json.loads((out / "summary.json").read_text())        # rewritten in place on the full disk
    rows = history_rows(out)
    assert summary["status"] == "failed" and "No space left on device" in summary["error"]
    assert 50 <= rows == summary["steps"]
    folder, state, _ = checkpoints.select(out, load_case(case, ["time.end=100"]))
    assert 0 < state["step"] <= rows and state["step"] % 50 == 0


def test_full_disk_during_the_postprocess(tmp_path, tmpfs):
    (tmpfs / "ballast").write_bytes(b"\0" * (3072 - 300) * 1024)     # the run fits, the plots do not
    out = tmpfs / "results"
    proc = run_fsi("run", REPO / "cases" / "verification" / "oscillator_added_mass.yaml", "--output", out,
                   "--set", "time.end=1.0", "--set", "output.postprocess=true", cwd=tmp_path, timeout=120)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "the run completed, the postprocess failed" in proc.stderr and "No space left on device" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and "No space left on device" in summary["postprocess_error"]
    assert history_rows(out) == 200 and job_processes(out) == []


def refused_output(case, tmp_path, output, message):
    t0 = time.monotonic()
    proc = run_fsi("run", case, "--output", output, cwd=tmp_path, timeout=30)
    assert proc.returncode == 2 and message in proc.stderr and str(output) in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and time.monotonic() - t0 < 10


def test_impossible_output_paths(write_case, tmp_path):
    case = write_case(OSCILLATOR_CASE)
    (tmp_path / "a_file").write_text("not a folder\n")
    for output, message in [(tmp_path / "a_file", "is a file"), (tmp_path / "a_file" / "sub", "Not a directory"),
                            ("/proc/fsi-results", "cannot create the results folder")]:
        refused_output(case, tmp_path, output, message)
    assert (tmp_path / "a_file").read_text() == "not a folder\n"


def test_read_only_output_folders(write_case, tmp_path, tmpfs):
    case = write_case(OSCILLATOR_CASE)
    (tmpfs / "existing").mkdir()
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    for output in (tmpfs / "existing", tmpfs / "new"):
        refused_output(case, tmp_path, output, "Read-only file system")


def test_vanished_results_folder(write_case, tmp_path):
    case = write_case(OSCILLATOR_CASE)
    out = tmp_path / "results"
    run = Run(case, out, *LONG)
    run.wait_for_step(10)
    shutil.rmtree(out)
    t0 = time.monotonic()
    code, output = run.wait(timeout=30)
    assert code == 1 and "was removed or replaced during the run" in output and "Traceback" not in output
    assert time.monotonic() - t0 < 10 and job_processes(out) == []


def test_second_run_into_a_busy_folder_is_refused_untouched(write_case, tmp_path):
    case = write_case(OSCILLATOR_CASE)
    out = tmp_path / "results"
    out.mkdir()
    before = {"history.h5": b"the first run's history", "log.txt": b"the first run's log\n",
              "summary.json": b'{"status": "running"}'}
    for name, data in before.items():
        (out / name).write_bytes(data)
    lock = RunLock(out).acquire("first")          # the first run, in this process
    try:
        proc = run_fsi("run", case, "--output", out, cwd=tmp_path, timeout=30)
    finally:
        lock.release()
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"in use by `fsi run` of case 'first', pid {os.getpid()}" in proc.stderr
    for name, data in before.items():
        assert (out / name).read_bytes() == data, name
    assert sorted(p.name for p in out.iterdir()) == sorted([*before, LOCK_NAME])


def test_another_runs_folder_needs_force(write_case, tmp_path):
    case = write_case(OSCILLATOR_CASE)
    out = tmp_path / "results"
    assert run_fsi("run", case, "--output", out, "--set", "output.checkpoint_interval=5", cwd=tmp_path).returncode == 0
    (out / "modes.json").write_text("{}")                       # another command's output kept in the folder
    history = (out / "history.h5").read_bytes()
    # the same case again (another end time): allowed; the previous run's checkpoints go with its history
    proc = run_fsi("run", case, "--output", out, "--set", "time.end=0.05", cwd=tmp_path)
    assert proc.returncode == 0 and not (out / "checkpoints").exists() and (out / "modes.json").exists()
    history = (out / "history.h5").read_bytes()
    # other physics, another case name: refused, naming the differences, nothing touched
    for sets, shown in [(["structure.stiffness=5000"], "structure.stiffness: 2900.0 -> 5000"),
                        (["case=other"], "case: 'osc' -> 'other'"),
                        (["coupling.acceleration.method=iqn-ils"], "coupling.acceleration.method: 'aitken' -> 'iqn-ils'")]:
        proc = run_fsi(*fsi_args(case, out, *sets)[3:], cwd=tmp_path)
        assert proc.returncode == 2 and shown in proc.stderr and "--force" in proc.stderr, proc.stderr
        assert (out / "history.h5").read_bytes() == history and (out / "modes.json").exists()
    # --force starts the folder clean
    proc = run_fsi(*fsi_args(case, out, "structure.stiffness=5000")[3:], "--force", cwd=tmp_path)
    assert proc.returncode == 0 and "--force: emptied" in proc.stdout
    assert not (out / "modes.json").exists() and "5000" in (out / "case.yaml").read_text()


WET_CASE = REPO / "cases" / "verification" / "cantilever_still_water.yaml"


def wet_modes_args(out):
    return [PYTHON, "-m", "coupler.cli", "modes", str(WET_CASE), "--wet", "--output", str(out)]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_stop_signal_stops_the_wet_modes_job(tmp_path, signum):
    out = tmp_path / "wet"
    run = Run(None, out, args=wet_modes_args(out))
    run.wait_for_line("wet modes: interface of")          # the job is computing the fluid's added mass
    output = run.stopped_by(signum)
    assert f"wet modes interrupted by {signum.name} after " in output
    assert "no wet_modes files written" in output
    assert job_processes(out) == [] and not (out / "wet_modes.json").exists()
    RunLock(out).acquire("next").release()                # the folder is free again


def test_wet_modes_into_a_busy_folder_is_refused_untouched(tmp_path):
    out = tmp_path / "wet"
    out.mkdir()
    (out / "wet_modes.json").write_text('{"the": "first run"}')
    lock = RunLock(out).acquire("first")
    try:
        proc = run_fsi(*wet_modes_args(out)[3:], cwd=tmp_path, timeout=60)
    finally:
        lock.release()
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert f"in use by `fsi run` of case 'first', pid {os.getpid()}" in proc.stderr
    assert (out / "wet_modes.json").read_text() == '{"the": "first run"}'
    assert sorted(p.name for p in out.iterdir()) == sorted(["wet_modes.json", LOCK_NAME])
    # and a run is refused while `fsi modes --wet` holds the folder, naming that command
    holder = RunLock(out).acquire(WET_CASE.stem, "fsi modes --wet")
    try:
        proc = run_fsi("run", WET_CASE, "--output", out, cwd=tmp_path, timeout=60)
    finally:
        holder.release()
    assert proc.returncode == 2 and "in use by `fsi modes --wet` of case" in proc.stderr, proc.stderr
