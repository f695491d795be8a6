"""The pluck-test analysis on real MPMD runs (`fsi run` with output.postprocess: true): a Rayleigh-damped
cantilever in vacuum, whose identified damping must match zeta = gamma/(2 w) + beta w/2, and its frequencies
the structure's eigenvalues. (The oscillator and the strip-theory cantilever are analysed in
tests/coupler/test_mpmd_runs.py and test_mpmd_beam.py, on the runs made there.)"""
from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import REPO, run_fsi

pytestmark = pytest.mark.mpi
CASE = REPO / "cases" / "verification" / "cantilever_vacuum.yaml"
GAMMA, BETA, DT = 0.5, 1.0e-4, 0.005


def newmark_discrete(f_hz: float, zeta: float, dt: float) -> tuple[float, float]:
    """(frequency, damping ratio) the average-acceleration Newmark rule gives a continuous pole: it maps
    s to z = (1 + s dt/2)/(1 - s dt/2); the record then shows s_d = ln(z)/dt."""
    w = 2 * np.pi * f_hz
    s = complex(-zeta * w, w * np.sqrt(1 - zeta ** 2))
    s_d = np.log((1 + s * dt / 2) / (1 - s * dt / 2)) / dt
    return abs(s_d.imag) / (2 * np.pi), -s_d.real / abs(s_d)


def test_rayleigh_damped_cantilever(tmp_path):
    out = tmp_path / "results"
    proc = run_fsi("run", CASE, "--output", out, "--set", "time.end=4.0",
                   "--set", f"structure.damping.mass={GAMMA}", "--set", f"structure.damping.stiffness={BETA}",
                   cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "damping" in proc.stdout                      # the table is printed at the end of the run
    vacuum = json.loads((out / "modes.json").read_text())["frequencies_hz"]
    found = json.loads((out / "frequencies.json").read_text())["probes"]["tip"]["modes"]
    f1 = vacuum[0]                                       # bending pair: modes 1 and 2 share 3.09 Hz
    w1 = 2 * np.pi * f1
    f_expected, zeta_expected = newmark_discrete(f1, GAMMA / (2 * w1) + BETA * w1 / 2, DT)
    mode = min(found, key=lambda m: abs(m["frequency_hz"] - f_expected))
    # the fit of a noise-free 4 s record (12 periods, ~80 samples per period): 1e-4 in f, 1 % in zeta
    assert mode["frequency_hz"] == pytest.approx(f_expected, rel=1e-4)
    assert mode["damping_ratio"] == pytest.approx(zeta_expected, rel=0.01)
    assert zeta_expected == pytest.approx(0.01382, rel=2e-3)   # gamma/(2w) dominates: 0.0129 + 0.00097
