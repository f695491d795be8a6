"""The IB projection's Stokes-cylinder table (docs/fsi.md "The IB projection"): the oscillating cylinder of
cases/verification/oscillating_cylinder.yaml with no immersed-boundary key set, in process, at Stokes
numbers beta, resolutions D/h and steps per period; C_a and damping from a least-squares fit over the second
period against the exact Stokes solution, the slip after the last step, the CG iterations per step.

    nice -n 10 .venv/bin/python benchmarks/verify_ib_projection.py              # the table's rows (~35 min)
    nice -n 10 .venv/bin/python benchmarks/verify_ib_projection.py --row 20 16 25 [--levels 2] [--set k=v]
        [--box 8 16]

Each row runs in square boxes of 8 D and 16 D with slip walls and extrapolates to the unbounded fluid of
the exact solution (`stokes_reference.unbounded`): the 8 D box alone adds about +2 % to C_a and +2.5 % to the damping.

A row with levels runs on a base grid 2^levels times coarser with the default refinement around the body,
2^levels finest cells thick in z (cubic finest cells).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fsi"))
from fsi_cases import cylinder_participant, layer_overrides, run_prescribed  # noqa: E402
from stokes_reference import fit_force, stokes_coefficients, unbounded  # noqa: E402

D, F, A, RHO = 0.02, 0.05, 2.0e-4, 1000.0
#: (beta, D/h on the finest level, steps per period, levels) of the table in docs/fsi.md, each in the 8 D and
#: 16 D boxes and extrapolated to the unbounded fluid
ROWS = [(10, 16, 25, 0), (20, 16, 25, 0), (20, 16, 50, 0), (20, 16, 100, 0), (25, 20, 80, 0),
        (50, 20, 50, 0), (50, 16, 50, 0), (100, 20, 50, 0), (100, 16, 50, 0), (20, 8, 50, 0),
        (50, 32, 50, 2), (100, 40, 50, 2)]                                 # refined until delta >= 2 h
#: rows run in the 8 D box only (the 16 D box takes 10-15 min each; `--row 20 32 50` runs it): the diffusion
#: number's low end and the finest grid of the order in h at beta = 20; docs/fsi.md gives them the 8 D ->
#: unbounded shift of their (beta, 16, 50) row (the confinement is the far field's: it does not depend on h
#: or dt to leading order; checked at D/h = 8 and 32 to 0.2 %)
ROWS_8D = [(50, 16, 500, 0), (20, 32, 50, 0)]


def measure(beta, cells, steps, levels=0, sets=(), box=8.0):
    """One run: a dict of the errors against the exact (unbounded) solution and the run's figures."""
    nu = D * D * F / beta
    extra = ["fluid.immersed_boundary={surface: generated}", f"fluid.viscosity={nu * RHO}", *sets]
    if levels:
        extra += layer_overrides(cells, levels, 2 ** levels, box_diameters=box)
    case, structure, fluid = cylinder_participant(cells, extra, steps, box_diameters=box)
    dt = case["time"]["dt"]
    t0 = time.perf_counter()
    t, force = run_prescribed(fluid, structure, 2 * steps, dt)
    wall = time.perf_counter() - t0
    ca_exact, damping_exact = stokes_coefficients(D, F, nu)
    ca, damping = fit_force(t, force[:, 0], A, F, RHO, D, case["structure"]["geometry"]["points"][1][2])
    body = fluid.body
    faces = [fluid.solver.u[d].getArray(readonly=True) for d in range(3)]
    slip = np.linalg.norm(body.velocities - body.operators.interpolate(faces), axis=1) / (A * 2 * np.pi * F)
    h = D / cells
    return {"ca": ca / ca_exact - 1, "damping": damping / damping_exact - 1, "delta_h": D / np.sqrt(np.pi * beta) / h,
            "diffusion": nu * dt / h**2, "slip_rms": np.sqrt(np.mean(slip**2)), "slip_max": slip.max(),
            "its": np.mean(fluid._projection_iterations) if fluid._projection_iterations else float("nan"),
            "cells": fluid.solver.discretisation.cell_counts()["cells"], "wall": wall}


def row(beta, cells, steps, levels=0, sets=(), boxes=(8.0, 16.0)):
    runs = [measure(beta, cells, steps, levels, sets, box) for box in boxes]
    r = runs[-1]
    if len(runs) == 2:
        ratio = boxes[1] / boxes[0]
        ca, damping = (unbounded(runs[0][k], runs[1][k], ratio) for k in ("ca", "damping"))
        boxed = " | ".join(f"{100 * runs[0][k]:+.1f} / {100 * runs[1][k]:+.1f} %" for k in ("ca", "damping"))
    else:
        ca, damping = r["ca"], r["damping"]
        boxed = " | ".join(f"{100 * r[k]:+.1f} %" for k in ("ca", "damping"))
    return (f"| {beta:g} | {cells} | {levels} | {r['delta_h']:.2f} | {steps} | {r['diffusion']:.3f} | "
            f"**{100 * ca:+.1f} %** | **{100 * damping:+.1f} %** | {boxed} | "
            f"{100 * r['slip_rms']:.2f} % / {100 * r['slip_max']:.2f} % | {r['its']:.1f} | {' / '.join(str(x['cells']) for x in runs)} | "
            f"{sum(x['wall'] for x in runs):.0f} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--row", type=int, nargs=3, metavar=("BETA", "D_OVER_H", "STEPS"))
    ap.add_argument("--levels", type=int, default=0, help="refinement levels around the body (same finest D/h)")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--box", type=float, nargs="+", default=[8.0, 16.0],
                    help="side(s) of the square box in diameters (slip walls); two: extrapolate to the "
                         "unbounded fluid")
    args = ap.parse_args()
    boxes = "/".join(f"{b:g} D" for b in args.box)
    print(f"| beta | D/h | levels | delta/h | steps/T | nu dt/h^2 | C_a error | damping error | C_a, damping in "
          f"the {boxes} box(es) | RMS / max slip after the last step | its/step | cells | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    if args.row:
        print(row(*args.row, args.levels, args.set, tuple(args.box)), flush=True)
        return
    for beta, cells, steps, levels in ROWS:
        print(row(beta, cells, steps, levels, args.set, tuple(args.box)), flush=True)
    for beta, cells, steps, levels in ROWS_8D:
        print(row(beta, cells, steps, levels, args.set, (8.0,)), flush=True)


if __name__ == "__main__":
    main()
