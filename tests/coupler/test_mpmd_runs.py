"""Real MPMD runs (coupler + fluid + structure processes under mpiexec) of the oscillator on a heavy
lumped added mass, explicit instability against its theory, and failure handling."""
from __future__ import annotations

import json
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from coupler import launcher
from coupler.case import load_case
from tests.conftest import OSCILLATOR_CASE, REPO, clean_env, run_fsi

pytestmark = pytest.mark.mpi

M, K, M_A = 7.3, 2900.0, 21.9          # m_a = 3 m
F_EXACT = np.sqrt(K / (M + M_A)) / (2 * np.pi)


def zero_crossing_frequency(t, x):
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    return 1.0 / np.diff(tc).mean()


def run_case(write_case, tmp_path, *overrides, env=None, timeout=120):
    path = write_case(OSCILLATOR_CASE)
    out = tmp_path / "results"
    args = ["run", path, "--output", out]
    for o in overrides:
        args += ["--set", o]
    t0 = time.monotonic()
    proc = run_fsi(*args, cwd=tmp_path, env=env, timeout=timeout)
    return proc, out, time.monotonic() - t0


ACCELERATIONS = {"aitken": "{method: aitken}", "iqn-ils": "{method: iqn-ils}",
                 # the added-mass Jacobian's messages (added_mass, wet_start, linear_response, acceleration_rate)
                 "iqn-ils-added-mass": "{method: iqn-ils, initial_jacobian: added_mass, added_mass_modes: 3}"}


# 2.5 s: 3.6 periods of 0.70 s. The discrete period and the iterations per step are settled from the first
# period on; measured at 2.5 s vs 5 s: frequency error -4.388e-4 vs -4.389e-4 (all three methods), mean
# iterations Aitken 4.37 vs 4.35, IQN-ILS 3.006 vs 3.003, with the added-mass Jacobian 3.0 vs 3.0, the
# identified frequency -4.33e-4 vs -4.38e-4 (5.4e-6 vs 1.4e-6 from the crossings)
STEPS = 500


@pytest.mark.parametrize("method", sorted(ACCELERATIONS))
def test_implicit_oscillator_on_added_mass(write_case, tmp_path, method):
    proc, out, _ = run_case(write_case, tmp_path, f"time.end={STEPS * 0.005}",
                            f"coupling.acceleration={ACCELERATIONS[method]}")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == STEPS
    assert summary["ranks"] == {"coupler": 1, "fluid": 1, "structure": 1}
    with h5py.File(out / "history.h5") as h:
        t, x = h["time"][:], h["probes/body/displacement"][:, 0]
        assert h["coupling/iterations"].shape == (STEPS,)
        assert h["interface/force_total"].shape == (STEPS, 3)
        assert h["structure/energy"].shape == (STEPS,)        # scalar rows stay scalars
    f = zero_crossing_frequency(t, x)
    # Discretisation error at dt = T/126: Newmark period error (w dt)^2/12 = 0.02 %, BDF2 velocity
    # differencing in the fluid (h w)^2/3 on the added-mass share = 0.06 %: 0.2 % bounds both.
    assert abs(f - F_EXACT) / F_EXACT < 2e-3, (f, F_EXACT)
    if method == "aitken":
        # the pluck-test analysis of the same run (a free decay: no loads recorded)
        post = run_fsi("postprocess", out)
        assert post.returncode == 0, post.stderr
        modes = json.loads((out / "frequencies.json").read_text())["probes"]["body"]["modes"]
        assert len(modes) == 1
        assert abs(modes[0]["frequency_hz"] - F_EXACT) / F_EXACT < 2e-3       # same budget as above
        assert abs(modes[0]["frequency_hz"] - f) / f < 1e-4                   # agrees with the crossings
    mean = summary["coupling"]["iterations_mean"]
    if method == "iqn-ils-added-mass":
        # the Jacobian is exact here (3 DOFs, linear): predictor, Newton step, force confirmed -- every step
        assert summary["coupling"]["iterations_max"] == 3 and mean == 3.0, summary["coupling"]
        assert "initial Jacobian: the fluid's added-mass operator on 3 vacuum modes" in (out / "log.txt").read_text()
    # measured: Aitken 4.37, IQN-ILS 3.01 (relative limits 1e-7 force, 1e-8 displacement/velocity)
    assert mean <= (5.0 if method == "aitken" else 3.5), mean
    (tmp_path / f"mean_{method}").write_text(str(mean))
    assert (out / "case.yaml").exists() and (out / "log.txt").read_text().count("it ") > STEPS


def explicit_growth_theory(dt):
    """Spectral radius of the explicit (one iteration) scheme of this case, derived by hand here:
    state (x_n, v_n, a_n, x_{n-1}, v_{n-1}, u_n, u_{n-1}), u = velocities the fluid was sent;
    predictor x_p = 2x_n - x_{n-1}; fluid BDF2 a_f = (3u_p - 4u_n + u_{n-1})/(2dt), F = -m_a a_f;
    structure average-acceleration Newmark."""
    def step(s):
        x, v, a, x1, v1, u, u1 = s
        vp = 2 * v - v1                 # predicted velocity: the added-mass fluid uses velocities only
        force = -M_A * (3 * vp - 4 * u + u1) / (2 * dt)
        x_pred = x + dt * v + 0.25 * dt * dt * a
        a_new = (force - K * x_pred) / (M + 0.25 * dt * dt * K)
        return np.array([x_pred + 0.25 * dt * dt * a_new, v + 0.5 * dt * (a + a_new), a_new, x, v, vp, u])

    A = np.column_stack([step(e) for e in np.eye(7)])
    return max(abs(np.linalg.eigvals(A)))


def test_explicit_coupling_grows_as_theory_says(write_case, tmp_path):
    rho = explicit_growth_theory(0.005)
    assert rho > 1.1                                    # m_a/m = 3: unstable whatever the step
    proc, out, _ = run_case(write_case, tmp_path, "coupling.scheme=explicit", "time.end=0.4")
    assert proc.returncode == 0, proc.stderr
    with h5py.File(out / "history.h5") as h:
        x = h["probes/body/displacement"][:, 0]
    envelope = np.maximum.accumulate(np.abs(x))
    growth = np.exp(np.polyfit(np.arange(40, 80), np.log(envelope[40:80]), 1)[0])
    assert growth == pytest.approx(rho, rel=0.02), (growth, rho)


def test_explicit_coupling_fails_cleanly(write_case, tmp_path):
    proc, out, elapsed = run_case(write_case, tmp_path, "coupling.scheme=explicit", "time.end=5.0")
    assert proc.returncode == 1
    assert "not finite" in proc.stderr and "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "not finite" in summary["error"]
    with h5py.File(out / "history.h5") as h:
        assert h["time"].shape[0] == summary["steps"] > 100


@pytest.mark.parametrize("fault, expect", [("structure:0:20:raise", "structure rank 0"),
                                           ("fluid:0:20:raise", "fluid rank 0"),
                                           ("fluid:0:20:nan", "not finite")])
def test_participant_failure_stops_everyone(write_case, tmp_path, fault, expect):
    proc, out, elapsed = run_case(write_case, tmp_path, "time.end=1.0", env={"FSI_INJECT_FAULT": fault})
    assert proc.returncode == 1
    assert elapsed < 10.0 + 3.0, elapsed          # 10 s for the processes; ~3 s for interpreter start-up
    assert expect in proc.stderr and "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and expect in summary["error"]
    with h5py.File(out / "history.h5") as h:
        assert h["time"].shape[0] == 19 == summary["steps"]      # every completed step is kept
        assert np.allclose(h["time"][:], 0.005 * np.arange(1, 20))


def _mpmd(case_path, out, replace_structure=None, drop_structure=False):
    case = load_case(case_path)
    cmd = launcher.mpiexec_command(case, case_path, out, ["coupling.startup_timeout_s=3"])
    cut = len(cmd) - cmd[::-1].index(":") - 1
    if drop_structure:
        cmd = cmd[:cut]
    elif replace_structure:
        cmd = cmd[:cut + 3] + replace_structure
    return cmd


def test_participant_that_never_starts_is_reported(write_case, tmp_path):
    cmd = _mpmd(write_case(OSCILLATOR_CASE), tmp_path / "r",
                replace_structure=[sys.executable, "-c", "import time; time.sleep(60)"])
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=REPO, env=clean_env())
    assert proc.returncode != 0
    assert time.monotonic() - t0 < 20
    assert "not every process of the MPI job started within 3 s" in proc.stderr


def test_missing_role_is_reported(write_case, tmp_path):
    cmd = _mpmd(write_case(OSCILLATOR_CASE), tmp_path / "r", drop_structure=True)
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=REPO, env=clean_env())
    assert proc.returncode != 0
    assert "has no structure process" in proc.stderr


def test_launch_prints_both_forms(write_case, tmp_path):
    proc = run_fsi("launch", write_case(OSCILLATOR_CASE), "--set", "time.end=1")
    assert proc.returncode == 0
    text = proc.stdout
    assert "-m coupler" in text and "-m fluid_solver" in text and "-m structure_solver" in text
    assert "srun --ntasks=3" in text and "--multi-prog" in text and "--set time.end=1" in text
    assert "--allow-run-as-root" not in text          # cluster form: no local-only flags


@pytest.mark.parametrize("policy", ["abort", "accept"])
def test_max_iterations_policy_through_mpmd(write_case, tmp_path, policy):
    proc, out, elapsed = run_case(write_case, tmp_path, "coupling.max_iterations=2",
                                  f"coupling.on_max_iterations={policy}")
    summary = json.loads((out / "summary.json").read_text())
    if policy == "abort":
        assert proc.returncode == 1 and "did not converge in 2 coupling iterations" in proc.stderr
        assert summary["status"] == "failed" and summary["steps"] == 0
    else:
        assert proc.returncode == 0, proc.stderr
        assert summary["status"] == "completed"
        assert summary["coupling"]["nonconverged_steps"] == summary["steps"] == 20
        with h5py.File(out / "history.h5") as h:
            assert not h["coupling/converged"][:].any()
            assert (h["coupling/iterations"][:] == 2).all()


def test_rank_failure_inside_a_parallel_fluid_aborts_the_job(tmp_path):
    """Fluid rank 1 raises before its solve, so fluid rank 0 waits inside a PETSc collective and cannot
    answer the coupler's stop: the job must be aborted within stop_timeout_s, with the reason kept."""
    out = tmp_path / "results"
    t0 = time.monotonic()
    proc = run_fsi("run", REPO / "cases" / "verification" / "taylor_green.yaml", "--output", out,
                   "--set", "fluid.ranks=2", "--set", "time.end=0.25", "--set", "output.fields_interval=0",
                   cwd=tmp_path, env={"FSI_INJECT_FAULT": "fluid:1:3:raise"})
    assert proc.returncode == 1
    assert time.monotonic() - t0 < 10.0 + 5.0          # 10 s for the processes, ~5 s for PETSc start-up
    assert "fluid rank 1" in proc.stderr and "aborting the MPI job" in proc.stdout   # the job's stream
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "fluid rank 1" in summary["error"] and summary["steps"] == 2
