"""Oscillating cylinder in fluid at rest (cases/verification/oscillating_cylinder.yaml) through `fsi run`:
C_a and the linear damping from a least-squares fit of /interface/force_total[:, 0] against
F = -m_a a - c v (periods 2-3), compared with the exact Stokes solution, at several resolutions; also the
fit without the internal-fluid correction (the failure mode C_a + 1).

    nice -n 10 .venv/bin/python benchmarks/verify_oscillating_cylinder.py --cells 8 16 32 [--steps 100]
        [--box 8] [--set fluid.immersed_boundary.forcing_iterations=20 ...] [--ranks 1]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fsi"))
from fsi_cases import cylinder_overrides  # noqa: E402
from stokes_reference import fit_force, stokes_coefficients  # noqa: E402

CASE = ROOT / "cases" / "verification" / "oscillating_cylinder.yaml"
D, F, A, RHO, NU = 0.02, 0.05, 2.0e-4, 1000.0, 1.0e-6


def run(cpd, steps, box, sets, ranks, out):
    cmd = [sys.executable, "-m", "coupler.cli", "run", str(CASE), "--output", str(out)]
    for s in cylinder_overrides(cpd, steps, box) + [f"fluid.ranks={ranks}"] + list(sets):
        cmd += ["--set", s]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    subprocess.run(cmd, check=True, env=env, cwd=ROOT, capture_output=True)
    with h5py.File(out / "history.h5", "r") as h:
        t, force = h["time"][:], h["interface/force_total"][:, 0]
    wall = json.loads((out / "summary.json").read_text())["wall_time_s"]
    L = 2 * D / cpd
    ca, c = fit_force(t, force, A, F, RHO, D, L)
    # the IB force alone (no internal-fluid term): subtract rho V dv/dt (BDF2, as the participant adds it)
    dt = t[1] - t[0]
    v = A * 2 * np.pi * F * np.cos(2 * np.pi * F * np.concatenate([[0.0], t]))
    acc = np.empty_like(t)
    acc[0] = (v[1] - v[0]) / dt
    acc[1:] = (1.5 * v[2:] - 2.0 * v[1:-1] + 0.5 * v[:-2]) / dt
    ca_raw, _ = fit_force(t, force - RHO * np.pi * D**2 / 4 * L * acc, A, F, RHO, D, L)
    return ca, c, ca_raw, wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, nargs="+", default=[8, 16])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--box", type=float, default=8.0)
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    ca_ex, c_ex = stokes_coefficients(D, F, NU)
    print(f"beta = {D * D * F / NU:g}, KC = {2 * np.pi * A / D:.3f}; exact C_a = {ca_ex:.4f}, -Im G = {c_ex:.4f}")
    print(f"box {args.box} D, {args.steps} steps per period, overrides {args.set}")
    print("D/h   C_a     err      -ImG    err      C_a without internal-fluid term   wall [s]")
    with tempfile.TemporaryDirectory() as tmp:
        for cpd in args.cells:
            ca, c, raw, wall = run(cpd, args.steps, args.box, args.set, args.ranks, Path(tmp) / f"r{cpd}")
            print(f"{cpd:3d}  {ca:.4f}  {ca / ca_ex - 1:+.4f}  {c:.4f}  {c / c_ex - 1:+.4f}  {raw:.4f}"
                  f"                            {wall:.1f}", flush=True)


if __name__ == "__main__":
    main()
