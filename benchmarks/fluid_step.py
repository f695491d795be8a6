"""Benchmark: wall time of one fluid time step, per cell, and its split, for N^3 periodic Taylor-Green.

    python benchmarks/fluid_step.py                      # 64^3 and 128^3 on 1 and 2 ranks
    python benchmarks/fluid_step.py --cells 64 --ranks 1 --steps 5 --json

Each (N, ranks) runs in its own `mpiexec -n ranks` child (this script with --child), takes 2 warm-up
steps (SBDF1 start and the first SBDF2 step, both with one-off setup), then times --steps steps. The
shares are measured inside `NavierStokesSolver.step`: advection (ghost exchange + Barton fluxes),
diffusion (Helmholtz right-hand sides and the three velocity solves), pressure (divergence, Poisson
solve, correction); "other" is the rest of the step (CFL check, bookkeeping: Python overhead).
Inside those, the PETSc KSP solves (velocity, pressure) are timed too; "Python/numpy glue" is everything
that is neither a KSP solve nor the advection kernel (right-hand sides, mat-vecs G/D, copies, CFL).
The busiest rank's CPU time per step is printed next to the wall time: on a shared machine a wall time
well above it means the ranks waited for a core (contention), not parallel overhead.
Peer: AMReX incflo 8.0 us per cell per step on 1 core for 64^3 (3.7 us on 2 ranks). Use `nice -n 10`.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_environment import prepare  # noqa: E402

prepare()

PEER_US = {1: 8.0, 2: 3.7}     # AMReX incflo, 64^3, us per cell per step (docs/design.md §7)


def child(n, steps, options):
    from mpi4py import MPI
    import numpy as np
    from fluid_solver.navier_stokes import NavierStokesSolver
    L = 2 * np.pi
    cfg = dict(domain={"lower": [0, 0, 0], "upper": [L, L, L]}, base_cells=[n, n, n],
               boundaries={f: "periodic" for f in ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")},
               density=1.0, viscosity=0.01, initial_condition={"type": "taylor_green", "amplitude": 1.0},
               linear_solvers={"pressure": options or ""})
    comm = MPI.COMM_WORLD
    t0 = time.perf_counter()
    s = NavierStokesSolver(cfg, comm=comm)
    setup = time.perf_counter() - t0
    dt = 0.5 * L / n          # CFL ~ 0.5 at U = 1
    for _ in range(2):
        s.step(dt)
    for k in s.timers:
        s.timers[k] = 0.0
    its = []
    comm.Barrier()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        its.append(s.step(dt)["pressure_iterations"])
    cpu = (time.process_time() - c0) / steps          # this rank's CPU time: tells contention from cost
    comm.Barrier()
    wall = (time.perf_counter() - t0) / steps
    cpu_max = comm.allreduce(cpu, op=MPI.MAX)
    timers = {k: comm.allreduce(v, op=MPI.MAX) / steps for k, v in s.timers.items()}
    if comm.rank == 0:
        cells = n ** 3
        shares = {k: timers[k] / wall for k in ("advection", "diffusion", "pressure")}
        shares["other"] = max(0.0, 1.0 - sum(shares.values()))
        # the split that matters for optimising: PETSc solves vs numpy kernels vs Python/numpy glue
        shares["velocity_ksp"] = timers["velocity_solve"] / wall
        shares["pressure_ksp"] = timers["pressure_solve"] / wall
        shares["python_glue"] = max(0.0, 1.0 - shares["advection"] - shares["velocity_ksp"] - shares["pressure_ksp"])
        print(json.dumps({"cells_per_axis": n, "cells": cells, "ranks": comm.size, "steps": steps,
                          "setup_s": setup, "step_s": wall, "cpu_s_per_step_max_rank": cpu_max, "per_cell_step_us": wall / cells * 1e6,
                          "shares": shares, "pressure_iterations_mean": float(np.mean(its)),
                          "peer_incflo_us": PEER_US.get(comm.size) if n == 64 else None}), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--options", default="", help="extra PETSc options for the pressure solver")
    ap.add_argument("--json", action="store_true", help="one JSON line per run instead of a table")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args.cells[0], args.steps, args.options)
        return
    for n in args.cells:
        for r in args.ranks:
            cmd = ["mpiexec", "--allow-run-as-root", "--oversubscribe", "-n", str(r), sys.executable, __file__,
                   "--child", "--cells", str(n), "--steps", str(args.steps), "--options", args.options]
            proc = subprocess.run(cmd, capture_output=True, text=True,
                                  env=dict(os.environ, PYTHONPATH=str(ROOT)))
            if proc.returncode != 0:
                print(f"{n}^3 on {r} rank(s) failed:\n{proc.stderr[-2000:]}", file=sys.stderr)
                continue
            res = json.loads(proc.stdout.strip().splitlines()[-1])
            if args.json:
                print(json.dumps(res), flush=True)
            else:
                sh = res["shares"]
                peer = f"  (incflo {res['peer_incflo_us']} us)" if res["peer_incflo_us"] else ""
                print(f"{n:4d}^3 on {r} rank(s): {res['step_s']:.3f} s/step, {res['per_cell_step_us']:.2f} us/cell/step"
                      f"{peer}; advection {sh['advection']:.0%}, diffusion {sh['diffusion']:.0%}, "
                      f"pressure {sh['pressure']:.0%}, other {sh['other']:.0%} (KSP: velocity "
                      f"{sh['velocity_ksp']:.0%}, pressure {sh['pressure_ksp']:.0%}; Python/numpy glue "
                      f"{sh['python_glue']:.0%}); "
                      f"pressure its {res['pressure_iterations_mean']:.1f}; setup {res['setup_s']:.1f} s; "
                      f"CPU of the busiest rank {res['cpu_s_per_step_max_rank']:.3f} s/step", flush=True)


if __name__ == "__main__":
    main()
