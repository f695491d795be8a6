"""Shared helpers: run the real `fsi` command line, write small case files."""
from __future__ import annotations

import glob
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable

# One thread per process; PETSc's directory before any test imports petsc4py (the venv's .pth sets it too,
# this keeps the tests runnable with the plain /usr/bin/python3 and PYTHONPATH=.).
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if "PETSC_DIR" not in os.environ:
    _dirs = sorted(glob.glob("/usr/lib/petscdir/petsc3.*/*-real"))
    if _dirs:
        os.environ["PETSC_DIR"] = _dirs[-1]


def clean_env(extra=None) -> dict:
    """The environment for a child MPI job: Python's view of it. Once this test process has initialised MPI
    itself (in-process solver tests), Open MPI has put its singleton's variables into the C environment,
    which a child started without an explicit env would inherit, and its mpiexec then fails silently."""
    env = dict(os.environ)
    env.update(extra or {})
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def mpirun_script(script: Path, n: int, *args, timeout=120) -> subprocess.CompletedProcess:
    """`mpiexec -n N python SCRIPT ARGS` (a small parallel check), with the script's folder importable."""
    cmd = ["mpiexec", "--allow-run-as-root", "--oversubscribe", "-n", str(n), PYTHON, str(script), *map(str, args)]
    env = clean_env({"PYTHONPATH": str(Path(script).parent)})
    return subprocess.run(cmd, check=True, env=env, timeout=timeout, capture_output=True)


def run_fsi(*args, cwd=None, env=None, timeout=300) -> subprocess.CompletedProcess:
    """`fsi ARGS` as a user types it (same interpreter as the tests), output captured."""
    return subprocess.run([PYTHON, "-m", "coupler.cli", *map(str, args)], cwd=cwd or REPO, env=clean_env(env),
                          capture_output=True, text=True, timeout=timeout)


OSCILLATOR_CASE = """\
case: osc
time: {dt: 0.005, end: 0.1}
coupling:
  scheme: implicit
  acceleration: {method: aitken, initial_relaxation: 0.5}
  convergence:
    - {data: force, relative: 1.0e-7}
    - {data: displacement, relative: 1.0e-8, absolute: 1.0e-14}
fluid:
  solver: added_mass
  added_mass: 21.9
structure:
  solver: oscillator
  mass: 7.3
  stiffness: 2900.0
  initial_displacement: [0.01, 0.0, 0.0]
output: {dir: results/osc}
"""


@pytest.fixture
def write_case(tmp_path):
    def write(text: str, name: str = "case.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write
