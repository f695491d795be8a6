"""Schaefer-Turek 2D-2 (cases/verification/schaefer_turek_2d2.yaml) through `fsi run`: Strouhal number from
the lift /interface/force_total[:, 1], drag and lift coefficients, pressure difference between the probes
front and back; at the grid given by --ny cells across the channel (h = 0.41 / ny, the same entrance zone).

    nice -n 10 .venv/bin/python benchmarks/verify_schaefer_turek.py --ny 32 64 [--end 8] [--dt-cfl 0.24]
Reference (docs/references.md §6 "Fluid"): St 0.2950-0.3050, delta p 2.46-2.50 Pa; (Schaefer & Turek 1996 also give
C_D,max 3.22-3.24 and C_L,max 0.99-1.01).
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
CASE = ROOT / "cases" / "verification" / "schaefer_turek_2d2.yaml"
D, U_MEAN, RHO, H = 0.1, 1.0, 1.0, 0.41


def overrides(ny: int, end: float, dt_factor: float) -> list[str]:
    h = H / ny
    nx = int(round(2.255 / h))
    x0 = 2.2 - nx * h
    dt = dt_factor * h / 1.5 / 1.0         # CFL dt_factor on the inflow maximum
    return [f"fluid.domain.lower=[{x0}, 0.0, 0.0]", f"fluid.domain.upper=[2.2, 0.41, {2 * h}]",
            f"fluid.base_cells=[{nx}, {ny}, 2]", f"structure.geometry.points=[[0.2, 0.2, 0.0], [0.2, 0.2, {2 * h}]]",
            f"structure.geometry.element_length={2 * h}", f"time.dt={dt}", f"time.end={end}",
            f"fluid.probes.0.point=[0.15, 0.2, {h}]", f"fluid.probes.1.point=[0.25, 0.2, {h}]"]


def analyse(out: Path, h: float):
    with h5py.File(out / "history.h5", "r") as f:
        t = f["time"][:]
        force = f["interface/force_total"][:]
        dp = f["fluid/probes/front/pressure"][:] - f["fluid/probes/back/pressure"][:]
    scale = 0.5 * RHO * U_MEAN**2 * D * 2 * h                 # per span 2h
    cd, cl = force[:, 0] / scale, force[:, 1] / scale
    late = t > 0.5 * t[-1]                                    # the shedding is periodic by then
    x = cl[late] - cl[late].mean()
    up = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    tl = t[late]
    # linear interpolation of the upward zero crossings
    tc = tl[up] - x[up] * (tl[up + 1] - tl[up]) / (x[up + 1] - x[up])
    f = (len(tc) - 1) / (tc[-1] - tc[0]) if len(tc) > 2 else float("nan")
    return {"St": f * D / U_MEAN, "periods": len(tc) - 1, "C_D_max": float(cd[late].max()),
            "C_L_max": float(cl[late].max()), "delta_p_mean": float(dp[late].mean()),
            "delta_p_range": [float(dp[late].min()), float(dp[late].max())]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ny", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--end", type=float, default=8.0)
    ap.add_argument("--dt-cfl", type=float, default=0.24, help="dt = this x h / 1.5 m/s")
    ap.add_argument("--keep", default=None, help="folder to keep the results in")
    ap.add_argument("--set", action="append", default=[], help="more case overrides, e.g. "
                    "fluid.immersed_boundary.retraction=0.5")
    args = ap.parse_args()
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.keep or tmp)
        for ny in args.ny:
            out = base / f"ny{ny}"
            cmd = [sys.executable, "-m", "coupler.cli", "run", str(CASE), "--output", str(out)]
            for s in overrides(ny, args.end, args.dt_cfl) + args.set:
                cmd += ["--set", s]
            subprocess.run(cmd, check=True, env=env, cwd=ROOT, capture_output=True)
            wall = json.loads((out / "summary.json").read_text())["wall_time_s"]
            r = analyse(out, H / ny)
            print(f"ny {ny} (D/h {D * ny / H:.1f}): St {r['St']:.4f} over {r['periods']} periods, C_D max "
                  f"{r['C_D_max']:.3f}, C_L max {r['C_L_max']:.3f}, delta p mean {r['delta_p_mean']:.3f} Pa "
                  f"(range {r['delta_p_range'][0]:.3f}..{r['delta_p_range'][1]:.3f}); wall {wall:.0f} s", flush=True)


if __name__ == "__main__":
    main()
