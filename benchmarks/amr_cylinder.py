"""Benchmark: the oscillating Stokes cylinder (cases/verification/oscillating_cylinder.yaml, no immersed-boundary
key set: the IB projection) on refined grids versus the uniform grid of the same finest spacing, in the same
run: leaf cells, wall time, cost per leaf cell and step, C_a and damping against the exact Stokes solution.

    nice -n 10 .venv/bin/python benchmarks/amr_cylinder.py [--beta 25] [--cells 20] [--steps 80]
                                                            [--levels 1 2] [--periods 2] [--repeat 1] [--json]

Defaults: issue 12's cylinder (beta = 25, KC = 0.13 scaled to D = 0.02 m, f = 0.05 Hz, D/h = 20 on the finest
level, 80 steps per period), two periods, the force fitted over the second. Every grid is 2^max(levels) finest
cells thick in z (periodic; the flow is 2D), so the uniform and the refined runs span the same domain and
their cells are cubes. The refinement keys are the defaults (the surface band plus the viscous layer's
vorticity fraction). Prints one row per grid and the ratios to the uniform run; issue 12 asks for <= 1.5x the
uniform cost per leaf cell and step and <= 0.4x its wall time at equal accuracy (C_a within 1 %, damping
within 3 % of the uniform run). The cost per leaf cell and step is the stepping's (begin_step, solve, commit,
with the regrids during the run); the wall time adds the set-up (the participant's construction and
initialize: the grid, the first one around the body, its operators and multigrid), printed apart.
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

from fsi_cases import cylinder_participant, layer_overrides, run_prescribed  # noqa: E402
from stokes_reference import fit_force, stokes_coefficients  # noqa: E402

D, F, A, RHO = 0.02, 0.05, 2.0e-4, 1000.0


def variant(beta, cells, steps, levels, thickness, periods, sets=()):
    nu = D * D * F / beta
    extra = ["fluid.immersed_boundary={surface: generated}", f"fluid.viscosity={nu * RHO}",
             *layer_overrides(cells, levels, thickness), *(sets if levels else ())]
    t0 = time.perf_counter()
    case, structure, fluid = cylinder_participant(cells, extra, steps)
    fluid.initialize(structure.interface(), structure.initial_kinematics())     # the grid, once per run
    t1 = time.perf_counter()
    t, force = run_prescribed(fluid, structure, periods * steps, case["time"]["dt"], initialize=False)
    t2 = time.perf_counter()
    setup, stepping = t1 - t0, t2 - t1
    length = case["structure"]["geometry"]["points"][1][2]
    ca, damping = fit_force(t, force[:, 0], A, F, RHO, D, length, periods_skipped=periods - 1)
    ca_exact, damping_exact = stokes_coefficients(D, F, nu)
    grid = fluid.solver.discretisation
    leaves = int(grid.cell_counts()["cells"])
    return {"levels": levels, "leaf_cells": leaves, "wall_s": round(setup + stepping, 2),
            "setup_s": round(setup, 2), "steps_s": round(stepping, 2),
            "us_per_leaf_cell_step": 1e6 * stepping / (leaves * periods * steps),
            "C_a": float(ca), "damping": float(damping),
            "C_a_vs_exact": float(ca / ca_exact - 1), "damping_vs_exact": float(damping / damping_exact - 1),
            "projection_iterations_per_step": float(np.mean(fluid._projection_iterations)),
            "regrids": int(fluid.solver.regrids)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--beta", type=float, default=25.0, help="Stokes number D^2 f / nu")
    ap.add_argument("--cells", type=int, default=20, help="finest cells per diameter D/h")
    ap.add_argument("--steps", type=int, default=80, help="steps per period")
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--periods", type=int, default=2, help="periods run (the fit takes the last)")
    ap.add_argument("--set", action="append", default=[], help="key=value for the refined runs")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run the whole sequence (uniform, then each refined grid) this many times; each "
                         "repeat's ratios are to its own uniform run, so a host whose speed drifts shows as "
                         "a spread of ratios rather than a biased one")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    thickness = 2 ** max(args.levels + [1])
    repeats = []
    for repeat in range(max(args.repeat, 1)):
        rows = [variant(args.beta, args.cells, args.steps, lv, thickness, args.periods, args.set)
                for lv in [0] + args.levels]
        ref = rows[0]
        for r in rows:
            r["repeat"] = repeat + 1
            r["cells_ratio"] = r["leaf_cells"] / ref["leaf_cells"]
            r["wall_ratio"] = r["wall_s"] / ref["wall_s"]
            r["cost_ratio"] = r["us_per_leaf_cell_step"] / ref["us_per_leaf_cell_step"]
            r["C_a_vs_uniform"] = r["C_a"] / ref["C_a"] - 1.0
            r["damping_vs_uniform"] = r["damping"] / ref["damping"] - 1.0
        repeats.append(rows)
    if args.json:
        print(json.dumps({"beta": args.beta, "D_over_h": args.cells, "steps_per_period": args.steps,
                          "load_average": os.getloadavg()[0], "rows": [r for rows in repeats for r in rows]}))
        return
    h = D / args.cells
    nu = D * D * F / args.beta
    print(f"oscillating cylinder, beta = {args.beta:g}, D/h = {args.cells} on the finest level "
          f"(delta/h = {D / np.sqrt(np.pi * args.beta) / h:.2f}), {args.steps} steps per period "
          f"(nu dt/h^2 = {nu / (F * args.steps) / h**2:.3f}), {args.periods} periods, {thickness} finest cells in z; "
          f"load average {os.getloadavg()[0]:.2f}")
    print("levels  leaf cells  cells/uniform  set-up [s]  wall [s]  wall/uniform  us/(leaf cell step)  "
          "cost/uniform  IB its/step  C_a vs exact  vs uniform  damping vs exact  vs uniform")
    for r in (r for rows in repeats for r in rows):
        print(f"{r['levels']:6d}  {r['leaf_cells']:10d}  {r['cells_ratio']:13.3f}  {r['setup_s']:10.1f}  {r['wall_s']:8.1f}  "
              f"{r['wall_ratio']:12.3f}  {r['us_per_leaf_cell_step']:19.1f}  {r['cost_ratio']:12.2f}  "
              f"{r['projection_iterations_per_step']:11.1f}  {100 * r['C_a_vs_exact']:+11.2f} %  "
              f"{100 * r['C_a_vs_uniform']:+8.2f} %  {100 * r['damping_vs_exact']:+15.2f} %  "
              f"{100 * r['damping_vs_uniform']:+8.2f} %")
    if len(repeats) > 1:
        for k, lv in enumerate(args.levels, start=1):
            costs = [rows[k]["cost_ratio"] for rows in repeats]
            walls = [rows[k]["wall_ratio"] for rows in repeats]
            print(f"{lv} level(s), {len(repeats)} repeats: cost/uniform {min(costs):.2f}-{max(costs):.2f} "
                  f"(median {float(np.median(costs)):.2f}), wall/uniform {min(walls):.3f}-{max(walls):.3f}")


if __name__ == "__main__":
    main()
