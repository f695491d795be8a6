"""Real MPMD runs with the Timoshenko beam: a uniform cantilever pipe with strip-theory added mass
(C_a = 1) oscillates at f_vac sqrt(m/(m + m_a)) (docs/references.md §3 "Added mass");
case cases/verification/cantilever_strip_theory.yaml."""
from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from scipy.optimize import least_squares

from tests.conftest import REPO, run_fsi

pytestmark = pytest.mark.mpi
CASE = REPO / "cases" / "verification" / "cantilever_strip_theory.yaml"
# From the case header: m = 203.03 kg/m, m_a = 1025 pi 0.338582^2/4 = 92.29 kg/m, f_vac (FE) = 3.0900 Hz.
F_VAC = 3.0900
M, M_A = 203.03, 1025.0 * math.pi * 0.338582 ** 2 / 4


def two_mode_frequency(t, y, f_guess):
    """Least-squares fit of two undamped harmonics (modes 1 and 2 both ride on the tip signal)."""
    y = y - y.mean()

    def residual(p):
        f1, f2, a1, b1, a2, b2 = p
        return (a1 * np.cos(2 * np.pi * f1 * t) + b1 * np.sin(2 * np.pi * f1 * t)
                + a2 * np.cos(2 * np.pi * f2 * t) + b2 * np.sin(2 * np.pi * f2 * t) - y)

    scale = np.abs(y).max()
    fit = least_squares(residual, [f_guess, 6.2 * f_guess, 0, scale, 0, scale / 10], x_scale="jac")
    return fit.x[0]


def test_cantilever_in_water_through_mpmd(tmp_path):
    out = tmp_path / "results"
    proc = run_fsi("run", CASE, "--output", out, "--set", "output.postprocess=false", "--set", "time.end=4.0",
                   cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    with h5py.File(out / "history.h5") as h:
        t = h["time"][:]
        y = h["probes/tip/displacement"][:, 1]
    expected = F_VAC * math.sqrt(M / (M + M_A))          # 2.5621 Hz
    measured = two_mode_frequency(t, y, expected)
    # Newmark period error (w dt)^2/12 = 5e-5 and the fluid's BDF2 velocity differencing ~1e-4 on the
    # added-mass share; measured in-process -0.08 %. 0.2 % bounds the discretisation with margin.
    assert abs(measured - expected) / expected < 2e-3, (measured, expected)
    assert summary["coupling"]["iterations_mean"] < 12.0     # preCICE 3.4.1 Aitken on this kind of problem: 11.95
    post = run_fsi("postprocess", out)
    assert post.returncode == 0, post.stderr
    modes = json.loads((out / "frequencies.json").read_text())["probes"]["tip"]["modes"]
    first = min(modes, key=lambda m: m["frequency_hz"])
    assert abs(first["frequency_hz"] - expected) / expected < 2e-3
    assert abs(first["frequency_hz"] - measured) / measured < 2e-4          # agrees with the two-mode fit
