"""The IB projection's Stokes-cylinder table (docs/fsi.md "The IB projection"): the oscillating cylinder of
cases/verification/oscillating_cylinder.yaml with no immersed-boundary key set, in process, at Stokes
numbers beta, resolutions D/h and steps per period; C_a and damping from a least-squares fit over the second
period against the exact Stokes solution, the slip after the last step, the CG iterations per step.

    nice -n 10 .venv/bin/python benchmarks/verify_ib_projection.py              # the table's rows (~40 min)
    nice -n 10 .venv/bin/python benchmarks/verify_ib_projection.py --row 20 16 25 [--levels 2] [--set k=v]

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
from stokes_reference import fit_force, stokes_coefficients  # noqa: E402

D, F, A, RHO = 0.02, 0.05, 2.0e-4, 1000.0
#: (beta, D/h on the finest level, steps per period, levels) of the table in docs/fsi.md
ROWS = [(10, 16, 25, 0), (20, 16, 25, 0), (20, 16, 100, 0), (20, 16, 1000, 0), (25, 20, 80, 0),
        (20, 8, 50, 0), (20, 16, 50, 0), (20, 32, 50, 0),                  # the order in h at beta = 20
        (50, 16, 50, 0), (50, 16, 500, 0), (100, 20, 50, 0), (100, 16, 50, 0),
        (50, 32, 50, 2), (100, 40, 50, 2)]                                 # refined until delta >= 2 h


def measure(beta, cells, steps, levels=0, sets=()):
    nu = D * D * F / beta
    extra = ["fluid.immersed_boundary={surface: generated}", f"fluid.viscosity={nu * RHO}", *sets]
    if levels:
        extra += layer_overrides(cells, levels, 2 ** levels)
    case, structure, fluid = cylinder_participant(cells, extra, steps)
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
    its = np.mean(fluid._projection_iterations) if fluid._projection_iterations else float("nan")
    cells_total = fluid.solver.discretisation.cell_counts()["cells"]
    return (f"| {beta:g} | {cells} | {levels} | {D / np.sqrt(np.pi * beta) / h:.2f} | {steps} | {nu * dt / h**2:.3f} | "
            f"{100 * (ca / ca_exact - 1):+.1f} % | {100 * (damping / damping_exact - 1):+.1f} % | "
            f"{100 * np.sqrt(np.mean(slip**2)):.2f} % / {100 * slip.max():.2f} % | {its:.1f} | {cells_total} | "
            f"{wall:.0f} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--row", type=int, nargs=3, metavar=("BETA", "D_OVER_H", "STEPS"))
    ap.add_argument("--levels", type=int, default=0, help="refinement levels around the body (same finest D/h)")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    print("| beta | D/h | levels | delta/h | steps/T | nu dt/h^2 | C_a error | damping error | "
          "RMS / max slip after the last step | CG its/step | cells | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for beta, cells, steps, levels in ([(*args.row, args.levels)] if args.row else ROWS):
        print(measure(beta, cells, steps, levels, args.set), flush=True)


if __name__ == "__main__":
    main()
