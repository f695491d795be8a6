"""Benchmark: the oscillating cylinder (cases/verification/oscillating_cylinder.yaml) with refinement around
the body versus the uniform grid of the same finest spacing: cells, wall time, added mass and damping.

    nice -n 10 .venv/bin/python benchmarks/amr_cylinder.py [--cells 16] [--levels 1 2] [--steps 200] [--json]

Each variant runs in-process (prescribed motion, 100 steps per period, beta = 20, KC = 0.063) and the force
is fitted over the second period against -m_a a - c v. Prints one row per variant and the ratios to the
uniform run; the issue asks for C_a and damping within 1 %, <= 25 % of the cells and < 1/2 of the wall time.
For 2 levels the quasi-2D z extent is one base cell = 4 finest cells, so the uniform reference of that row is
the 2-cell-thick uniform run scaled by 2 in cells and time (z is periodic and the flow is 2D).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "fsi"))

import numpy as np  # noqa: E402

from fsi_cases import cylinder_participant as _cylinder  # noqa: E402
from fsi_cases import refined_overrides as refined  # noqa: E402
from fsi_cases import run_prescribed  # noqa: E402
from stokes_reference import fit_force, stokes_coefficients  # noqa: E402


def variant(cpd, levels, steps):
    extra = [] if levels == 0 else refined(cpd, levels)
    if levels >= 2:                  # z: one base cell (2^levels finest cells)
        h = 0.02 / cpd
        z = 2 ** levels * h
        extra += [f"fluid.domain.upper=[{0.5 * 8 * 0.02}, {0.5 * 8 * 0.02}, {z}]",
                  f"structure.geometry.points=[[0, 0, 0], [0, 0, {z}]]", f"structure.geometry.element_length={z}"]
    t0 = time.perf_counter()
    case, structure, fluid = _cylinder(cpd, extra)
    t, F = run_prescribed(fluid, structure, steps, case["time"]["dt"])
    wall = time.perf_counter() - t0
    length = case["structure"]["geometry"]["points"][1][2]
    ca, damping = fit_force(t, F[:, 0], 2.0e-4, 0.05, 1000.0, 0.02, length)
    s = fluid.solver
    cells = s.discretisation.cell_counts()["cells"]
    thickness = 2 ** max(levels, 1) // 2        # z cells of the uniform reference (2) -> factor
    return {"levels": levels, "cells": int(cells), "wall_s": round(wall, 2), "step_ms": round(1e3 * wall / steps, 2),
            "C_a": float(ca), "damping": float(damping), "z_factor": thickness}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=16, help="finest cells per diameter D/h")
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    ca_ex, c_ex = stokes_coefficients(0.02, 0.05, 1.0e-6)
    rows = [variant(args.cells, 0, args.steps)] + [variant(args.cells, lv, args.steps) for lv in args.levels]
    ref = rows[0]
    for r in rows:
        f = r["z_factor"]
        r["cells_ratio"] = r["cells"] / (ref["cells"] * f)
        r["wall_ratio"] = r["wall_s"] / (ref["wall_s"] * f)
        r["C_a_vs_uniform"] = r["C_a"] / ref["C_a"] - 1.0
        r["damping_vs_uniform"] = r["damping"] / ref["damping"] - 1.0
        r["C_a_vs_exact"] = r["C_a"] / ca_ex - 1.0
    if args.json:
        print(json.dumps({"D_over_h": args.cells, "load_average": os.getloadavg()[0], "rows": rows}))
        return
    print(f"oscillating cylinder, D/h = {args.cells} on the finest level, {args.steps} steps; "
          f"load average {os.getloadavg()[0]:.2f}")
    print("levels   cells  cells/uniform  wall [s]  wall/uniform   C_a      vs uniform  damping  vs uniform")
    for r in rows:
        print(f"{r['levels']:5d} {r['cells']:8d}  {r['cells_ratio']:11.3f}  {r['wall_s']:8.2f}  {r['wall_ratio']:11.3f}"
              f"   {r['C_a']:.5f}  {r['C_a_vs_uniform']:+.5f}   {r['damping']:.5f}  {r['damping_vs_uniform']:+.5f}")


if __name__ == "__main__":
    main()
