"""PETSc options pass through to the fluid's Krylov solvers in a real `fsi run`: the case's option strings
and PETSC_OPTIONS (unprefixed: every fluid solver; -fluid_pressure_/-fluid_velocity_: one), including the
options PETSc reads at each solve (-ksp_converged_reason), monitors (-ksp_monitor) and -log_view."""
from __future__ import annotations

import re

import pytest

from tests.conftest import REPO, run_fsi

pytestmark = pytest.mark.mpi
CASE = REPO / "cases" / "verification" / "taylor_green.yaml"
PRESSURE = "-ksp_type cg -pc_type gamg -ksp_rtol 1e-10"          # the case file's pressure options


def run(tmp_path, pressure, petsc_options, out="out"):
    proc = run_fsi("run", CASE, "--output", tmp_path / out, "--set", "time.end=0.025",
                   "--set", "output.fields_interval=0", "--set", f"fluid.linear_solvers.pressure={pressure}",
                   cwd=tmp_path, env={"PETSC_OPTIONS": petsc_options})
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def pressure_iterations(stdout):
    return [int(n) for n in re.findall(r"Linear fluid_pressure_ solve converged due to \w+ iterations (\d+)", stdout)]


def test_case_options_and_unprefixed_environment_options(tmp_path):
    out = run(tmp_path, PRESSURE + " -ksp_converged_reason -log_view", "-ksp_monitor")
    its = pressure_iterations(out)
    assert len(its) == 2 and min(its) > 5                      # one pressure solve per step, 2 steps
    assert "Linear fluid_velocity_ solve" not in out           # the case asked it of the pressure only
    # PETSC_OPTIONS' unprefixed monitor: every solver, 3 velocity components + 1 pressure solve per step
    assert out.count("Residual norms for fluid_velocity_ solve.") == 6
    assert out.count("Residual norms for fluid_pressure_ solve.") == 2
    assert "PETSc Performance Summary" in out and re.search(r"^KSPSolve\s+\d+", out, re.M)


def test_environment_wins_over_the_case(tmp_path):
    tight = pressure_iterations(run(tmp_path, PRESSURE + " -ksp_converged_reason", ""))
    loose = run(tmp_path, PRESSURE, "-ksp_converged_reason -fluid_pressure_ksp_rtol 1e-3 -log_view", "loose")
    assert "Linear fluid_velocity_ solve converged due to" in loose           # unprefixed: every solver
    assert "PETSc Performance Summary" in loose
    assert max(pressure_iterations(loose)) < min(tight)                          # rtol 1e-3 beat the case's 1e-10
