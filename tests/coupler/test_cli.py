"""The `fsi` subcommands that do not run a coupled job: validate, modes, surface, postprocess input errors."""
from __future__ import annotations

import json
import math

import meshio
import numpy as np

from tests.conftest import OSCILLATOR_CASE, REPO, run_fsi

SPOOL = REPO / "cases" / "spool_pluck.yaml"


def test_validate_ok(write_case):
    proc = run_fsi("validate", write_case(OSCILLATOR_CASE))
    assert proc.returncode == 0 and proc.stdout.startswith("ok:")


def test_modes_of_the_spool(tmp_path):
    proc = run_fsi("modes", SPOOL, "--output", tmp_path)
    assert proc.returncode == 0, proc.stderr
    modes = json.loads((tmp_path / "modes.json").read_text())
    f = modes["frequencies_hz"]
    assert len(f) >= 11 and f == sorted(f) and f[0] > 0
    assert all(m["dominant_direction"] in "xyz" for m in modes["modes"])
    assert (tmp_path / "modes.png").stat().st_size > 10_000
    assert len(meshio.read(tmp_path / "modes.vtu").point_data) >= 6
    assert "frequency [Hz]" in proc.stdout


def test_modes_needs_a_beam(write_case):
    proc = run_fsi("modes", write_case(OSCILLATOR_CASE))
    assert proc.returncode == 2 and "needs the timoshenko solver" in proc.stderr


def test_surface_of_the_spool_is_reproducible(tmp_path):
    a, b = tmp_path / "a.stl", tmp_path / "b.stl"
    for path in (a, b):
        proc = run_fsi("surface", SPOOL, "-o", path, "--spacing", "0.05", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
    assert a.read_bytes() == b.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.stl", "b.stl"]      # nothing else written
    mesh = meshio.read(a)
    tri = mesh.cells_dict["triangle"]
    p = mesh.points
    area = 0.5 * np.linalg.norm(np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]), axis=1).sum()
    d = 0.27305 + 2 * 0.032766                        # coated diameter [m]
    tube = math.pi * d * 123.5 * 0.27305               # pi D L of the 123.5 phi centre line
    caps = 2 * math.pi * d * d / 4
    assert abs(area - (tube + caps)) / (tube + caps) < 0.02   # faceting at h = 0.05 m and the trimmed bends


def test_postprocess_input_errors(tmp_path):
    proc = run_fsi("postprocess", tmp_path)
    assert proc.returncode == 2 and "no history.h5" in proc.stderr and "Traceback" not in proc.stderr
