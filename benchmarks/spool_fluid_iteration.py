"""Benchmark: fluid wall time per coupling iteration of the seed spool (cases/spool_pluck_navier_stokes.yaml:
3-level refined grid, 637 184 leaf cells, ~34 000 Lagrangian points) on 2 fluid ranks, and its breakdown.

    nice -n 10 .venv/bin/python benchmarks/spool_fluid_iteration.py [--ranks 2] [--steps 3] [--iterations 4]
        [--set fluid.refinement.levels=2 ...] [--profile prof.out] [--json]

Each rank builds the case's Navier-Stokes participant (in-process, the fluid group = the mpiexec world) and
its own serial copy of the Timoshenko structure (deterministic, identical on every rank). Per step the
participant's `begin_step` saves the state and every coupling iteration is what the coupler asks for:
`solve(kinematics)` restores the saved state, moves the body and steps. The kinematics come from a plain
fixed-relaxation (0.5) Gauss-Seidel loop with the structure (rest state + the case's pluck), so the points
move by less from one iteration to the next as in a converging coupled step. The first --warmup steps
(default 2: the SBDF1 start and the first SBDF2 step, each building its Helmholtz operators) are not timed.

Phases per coupling iteration (mean over the timed iterations, the slowest rank's figure):
  pressure solve    KSPSolves of the composite Poisson problem: the projection's, and those of the IB
                    projection (fluid.immersed_boundary.forcing: projection) inside the forcing hook
  velocity solves   KSPSolves of the three Helmholtz operators (the predictor's, and the IB's with
                    viscous_forcing implicit)
  immersed boundary body.move (points, J/S updates), the forcing hook without its KSP solves, loads
  advection         explicit fluxes (solver.timers["advection"]: explicit state, CFL, fluxes)
  glue              everything else of the iteration (restore, right-hand sides, projection mat-vecs, ...)
The target is 0.6 s per iteration on 2 ranks (issue 13). The fixed-relaxation loop moves the body far more
between iterations than the coupled run does (its later tries cost 20 and 17 Krylov iterations here, 0-3
there): benchmarks/spool_coupled_iteration.py measures the coupled run's own iterations. CPU time per rank is printed next to the wall
time: on the shared machine a wall time well above it means the ranks waited for a core.
--profile FILE runs rank 0's timed iterations under cProfile, writes FILE and prints the top functions.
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

CASE = ROOT / "cases" / "spool_pluck_navier_stokes.yaml"
TARGET_S = 0.6           # fluid wall time per coupling iteration, 2 ranks (issue 13)
RELAXATION = 0.5         # of the loads handed to the structure (the case's Aitken starts here)
PHASES = ("pressure_solve", "velocity_solves", "immersed_boundary", "advection", "glue")


class _Clock:
    """Accumulated wall time of wrapped callables (instance attributes: the classes stay untouched)."""

    def __init__(self):
        self.seconds = {}

    def wrap(self, obj, name: str, key: str) -> None:
        inner = getattr(obj, name)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.seconds[key] = self.seconds.get(key, 0.0) + time.perf_counter() - t0
        setattr(obj, name, timed)


def _helmholtz_seconds(solver) -> dict:
    return {id(ks): ks.time_s for solvers in solver._helmholtz.values() for ks in solvers}


def _assemblies(body) -> int:
    """Full J/S assemblies so far (a version without row updates counts every build as one)."""
    return getattr(body, "operator_assemblies", body.operator_builds)


def child(args) -> None:
    from mpi4py import MPI
    import numpy as np

    from coupler.case import load_case
    from coupler.solver_api import SolverContext
    from fluid_solver.navier_stokes.participant import NavierStokesParticipant, implicit_load_tolerance
    from structure_solver.timoshenko.participant import build as build_structure

    comm = MPI.COMM_WORLD
    case = load_case(CASE, list(args.set))
    t0 = time.perf_counter()
    structure = build_structure(SolverContext(case.data, case.dir, None))
    # the coupled run's IB projection tolerance: 1e-2 x the case's tightest relative load limit
    fluid = NavierStokesParticipant(case["fluid"], comm=comm, case_dir=case.dir,
                                    coupling_rtol=implicit_load_tolerance(case.data))
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    comm.Barrier()
    setup = time.perf_counter() - t0
    s = fluid.solver
    clock = _Clock()
    clock.wrap(fluid.body, "move", "move")
    clock.wrap(fluid.body, "loads", "loads")
    dt = float(case["time"]["dt"])
    n_nodes = structure.interface().n_nodes
    profiler = None
    rows = []
    pressure_its, velocity_its, builds = [], [], []
    krylov_its, ib_solves, ib_pressure_its = [], [], []
    for step in range(args.warmup + args.steps):
        timed = step >= args.warmup
        t = step * dt
        fluid.begin_step(t, dt)
        structure.begin_step(t, dt)
        loads = np.zeros((n_nodes, 6))
        for _ in range(args.iterations):
            kin = structure.solve(loads)
            pressure_ksp = s.discretisation.pressure_ksp
            before = (dict(s.timers), dict(clock.seconds), _helmholtz_seconds(s), _assemblies(fluid.body),
                      pressure_ksp.time_s)
            projection = fluid.forcing._projection
            solves0 = (projection.solves, projection.pressure_iterations) if projection is not None else (0, 0)
            if timed and profiler is None and args.profile and comm.rank == 0:
                import cProfile
                profiler = cProfile.Profile()
            comm.Barrier()
            if profiler is not None:
                profiler.enable()
            w0, c0 = time.perf_counter(), time.process_time()
            new = fluid.solve(kin)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            if profiler is not None:
                profiler.disable()
            loads = loads + RELAXATION * (new - loads)
            if not timed:
                continue
            timers, seconds, helm0, assemblies0, pressure0 = before
            dts = {k: s.timers[k] - timers[k] for k in s.timers}
            dclk = {k: clock.seconds.get(k, 0.0) - seconds.get(k, 0.0) for k in ("move", "loads")}
            helm = sum(v - helm0.get(i, 0.0) for i, v in _helmholtz_seconds(s).items())
            pressure = pressure_ksp.time_s - pressure0
            # the forcing hook's own solves (the IB projection: pressure and Helmholtz) are counted there
            ib = (dclk["move"] + dclk["loads"] + dts["forcing"] - (helm - dts["velocity_solve"])
                  - (pressure - dts["pressure_solve"]))
            row = {"pressure_solve": pressure, "velocity_solves": helm, "immersed_boundary": ib,
                   "ib_pressure_solves": pressure - dts["pressure_solve"],
                   "advection": dts["advection"], "wall": wall, "cpu": cpu,
                   "ib_move": dclk["move"], "ib_loads": dclk["loads"]}
            row["glue"] = wall - sum(row[k] for k in PHASES[:-1])
            rows.append(row)
            info = s.last_info
            pressure_its.append(info["pressure_iterations"])
            velocity_its.append(sum(info["velocity_iterations"]))
            builds.append(_assemblies(fluid.body) - assemblies0)
            projection = fluid.forcing._projection
            if fluid.forcing.method == "projection" and projection is not None:
                krylov_its.append(fluid.forcing.last_iterations)
                ib_solves.append(projection.solves - solves0[0])
                ib_pressure_its.append(projection.pressure_iterations - solves0[1])
        fluid.commit()
        structure.commit()
    if args.save:             # this rank's final state and the last loads, to compare two versions
        np.savez(f"{args.save}.rank{comm.rank}.npz", loads=new, p=s.p.getArray(readonly=True),
                 **{f"u{d}": s.u[d].getArray(readonly=True) for d in range(3)})
    # the slowest rank's mean per phase
    keys = list(rows[0])
    mean = {k: float(np.mean([r[k] for r in rows])) for k in keys}
    worst = {k: comm.allreduce(v, op=MPI.MAX) for k, v in mean.items()}
    cpu_per_rank = comm.gather(mean["cpu"], root=0)
    if profiler is not None:
        import pstats
        profiler.dump_stats(args.profile)
        stats = pstats.Stats(profiler, stream=sys.stderr).sort_stats("tottime")
        stats.print_stats(40)
    if comm.rank == 0:
        counts = s.discretisation.cell_counts()
        out = {"case": str(CASE.relative_to(ROOT)), "overrides": list(args.set), "ranks": comm.size,
               "cells": counts["cells"], "cells_per_level": counts["cells_per_level"],
               "points": int(fluid.body.surface.area.size), "steps": args.steps,
               "iterations_per_step": args.iterations, "setup_s": setup, "per_iteration_s": worst,
               "cpu_s_per_rank": cpu_per_rank, "ratio_to_target": worst["wall"] / TARGET_S,
               "pressure_iterations_mean": float(np.mean(pressure_its)),
               "velocity_iterations_mean": float(np.mean(velocity_its)),
               "operator_assemblies_per_iteration": float(np.mean(builds)),
               "ib_krylov_iterations": krylov_its, "ib_pressure_solves": ib_solves,
               "ib_pressure_iterations_per_solve": (float(np.sum(ib_pressure_its) / max(np.sum(ib_solves), 1))),
               "load_average": os.getloadavg()}
        print(json.dumps(out), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--steps", type=int, default=2, help="timed steps")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps before them")
    ap.add_argument("--iterations", type=int, default=4, help="coupling iterations per step")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="case override (as fsi run --set), e.g. fluid.refinement.levels=2")
    ap.add_argument("--profile", default=None, help="cProfile rank 0's timed iterations into this file")
    ap.add_argument("--save", default=None, metavar="PREFIX",
                    help="write each rank's final velocity, pressure and loads to PREFIX.rank<r>.npz")
    ap.add_argument("--json", action="store_true", help="the JSON line only")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args)
        return
    cmd = ["mpiexec", "--oversubscribe", "-n", str(args.ranks)]
    if os.geteuid() == 0:
        cmd.insert(1, "--allow-run-as-root")
    cmd += [sys.executable, __file__, "--child", "--steps", str(args.steps), "--warmup", str(args.warmup),
            "--iterations", str(args.iterations)]
    for s in args.set:
        cmd += ["--set", s]
    if args.profile:
        cmd += ["--profile", str(Path(args.profile).resolve())]
    if args.save:
        cmd += ["--save", str(Path(args.save).resolve())]
    uptime_before = os.getloadavg()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    if proc.returncode != 0:
        print(f"spool fluid iteration on {args.ranks} rank(s) failed:\n{proc.stderr[-3000:]}", file=sys.stderr)
        raise SystemExit(1)
    if args.profile:
        print(proc.stderr, file=sys.stderr)
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["load_average_before"] = uptime_before
    if args.json:
        print(json.dumps(res))
        return
    w = res["per_iteration_s"]
    print(f"{res['case']} {' '.join(res['overrides'])}: {res['cells']} leaf cells {res['cells_per_level']}, "
          f"{res['points']} Lagrangian points, {res['ranks']} ranks, {res['steps']} steps x "
          f"{res['iterations_per_step']} coupling iterations (set-up {res['setup_s']:.1f} s)")
    print("per coupling iteration (mean, slowest rank):")
    for k in PHASES:
        print(f"  {k:18s} {w[k]:7.3f} s  {w[k] / w['wall']:5.1%}")
    print(f"  {'total':18s} {w['wall']:7.3f} s  (target {TARGET_S} s: ratio {res['ratio_to_target']:.2f}); "
          f"CPU per rank {', '.join(f'{c:.3f}' for c in res['cpu_s_per_rank'])} s")
    print(f"  of the pressure solves: {w['ib_pressure_solves']:.3f} s in the IB forcing hook; "
          f"of the immersed boundary: move {w['ib_move']:.3f} s, loads {w['ib_loads']:.3f} s; "
          f"full operator assemblies per iteration {res['operator_assemblies_per_iteration']:.2f}")
    print(f"  pressure iterations {res['pressure_iterations_mean']:.1f}, velocity iterations (3 components) "
          f"{res['velocity_iterations_mean']:.1f}; load average {res['load_average_before'][0]:.2f} before, "
          f"{res['load_average'][0]:.2f} after")
    if res["ib_krylov_iterations"]:
        print(f"  IB projection: Krylov iterations per coupling iteration {res['ib_krylov_iterations']}, pressure "
              f"solves {res['ib_pressure_solves']} at {res['ib_pressure_iterations_per_solve']:.1f} iterations each")


if __name__ == "__main__":
    main()
