"""Shared helpers: run the real `fsi` command line, write small case files."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


def run_fsi(*args, cwd=None, env=None, timeout=300) -> subprocess.CompletedProcess:
    """`fsi ARGS` as a user types it (same interpreter as the tests), output captured."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    full_env["PYTHONPATH"] = str(REPO) + os.pathsep + full_env.get("PYTHONPATH", "")
    return subprocess.run([PYTHON, "-m", "coupler.cli", *map(str, args)], cwd=cwd or REPO, env=full_env,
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
