"""Coupling overhead benchmark (issue "Coupler backbone").

1. Wall time per coupling iteration with trivial solvers (fluid `none`, structure `prescribed`) for 10,
   1 000 and 100 000 interface nodes: a fixed number of iterations per step (min = max iterations,
   accepted), so the figure is pure protocol + coupling-scheme cost (two request/reply exchanges of
   (n, 12) and (n, 6) float64 arrays, measures, Aitken).
2. Idle-rank cost: a compute-bound fluid stand-in on 2 ranks (benchmarks/busy_fluid.py, ~150 ms of dense
   algebra per solve, the ranks meeting in an allreduce like a real fluid) coupled to a waiting coupler and
   structure (4 processes on this 2-core machine), against the same work on 2 processes alone. Target: within
   10 % of solo. Printed: the fluid's own work (time inside its solves) and the whole coupled run (which
   adds the serial Dirichlet-Neumann hand-offs).

    python benchmarks/coupling_latency.py [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from coupler import launcher  # noqa: E402
from coupler.case import load_case  # noqa: E402

ITERATIONS = 5


def case_text(nodes: int, steps: int, fluid_ranks: int = 1) -> str:
    # a straight line of `nodes` nodes: element_length 1 m, length nodes - 1
    return f"""
case: latency_{nodes}
time: {{dt: 0.001, end: {steps * 0.001}}}
coupling:
  min_iterations: {ITERATIONS}
  max_iterations: {ITERATIONS}
  on_max_iterations: accept
  convergence: [{{data: displacement, relative: 1.0e-30}}]
fluid: {{solver: none, ranks: {fluid_ranks}}}
structure:
  solver: prescribed
  geometry: {{points: [[0, 0, 0], [{nodes - 1}, 0, 0]], element_length: 1.0}}
  section: {{outer_diameter: 0.2}}
  motion: {{amplitude: [0.01, 0, 0], frequency: 1.0}}
"""


def run(case_path: Path, results: Path, fluid_command=None) -> dict:
    case = load_case(case_path)
    cmd = launcher.mpiexec_command(case, case_path, results)
    if fluid_command:
        i = cmd.index("fluid_solver")
        cmd = cmd[:i - 2] + fluid_command + cmd[i + 1:]   # replace "python -m fluid_solver"
    env = dict(os.environ, **launcher.THREAD_VARIABLES)
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO)
    if proc.returncode:
        raise SystemExit(f"benchmark run failed:\n{proc.stdout}\n{proc.stderr}")
    return json.loads((results / "summary.json").read_text())


def latency(tmp: Path) -> list[dict]:
    rows = []
    for nodes, steps in ((10, 400), (1000, 400), (100_000, 20)):
        path = tmp / f"latency_{nodes}.yaml"
        path.write_text(case_text(nodes, steps))
        summary = run(path, tmp / f"r{nodes}")
        per_iteration = summary["wall_time_s"] / (steps * ITERATIONS)
        rows.append({"nodes": nodes, "steps": steps, "iterations": steps * ITERATIONS,
                     "per_iteration_s": per_iteration})
        print(f"interface nodes {nodes:7d}: {per_iteration * 1e3:8.3f} ms per coupling iteration "
              f"({steps} steps x {ITERATIONS} iterations)", flush=True)
    return rows


def idle_cost(tmp: Path) -> dict:
    # x 5 iterations = 60 solves of ~150 ms each, about one Navier-Stokes step of a 48^3-64^3 grid here
    steps = 12
    solves = steps * ITERATIONS
    # Solo: the same two processes, same environment (one BLAS thread each), nothing else running; timed
    # from inside each (after its imports), like the coupled run's wall time.
    env = dict(os.environ, **launcher.THREAD_VARIABLES)
    code = (f"import sys, time; sys.path.insert(0, {str(REPO / 'benchmarks')!r}); import busy_fluid; "
            f"t = time.perf_counter(); [busy_fluid.work() for _ in range({solves})]; "
            f"print(time.perf_counter() - t)")
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    solo = max(float(p.communicate()[0]) for p in procs)
    path = tmp / "idle.yaml"
    path.write_text(case_text(10, steps, fluid_ranks=2))
    summary = run(path, tmp / "ridle", fluid_command=[sys.executable, str(REPO / "benchmarks" / "busy_fluid.py")])
    coupled = summary["wall_time_s"]
    ratio = coupled / solo
    inside = summary["fluid"]["solve_wall_s"]
    own_ratio = inside / solo
    idle_cpu = summary["coupler"]["cpu_time_s"] + summary["structure"]["cpu_time_s"]
    fluid_cpu = summary["fluid"]["cpu_time_s"]
    print(f"idle-rank cost: busy fluid on 2 ranks, {solves} solves each, solo {solo:.2f} s; coupled (+ the waiting "
          f"coupler and structure, 4 processes on {launcher.available_cores()} cores): the fluid's own work "
          f"{inside:.2f} s, ratio {own_ratio:.3f} (target <= 1.10); the whole coupled run {coupled:.2f} s, ratio "
          f"{ratio:.3f} (adds the serial hand-offs of Dirichlet-Neumann coupling); CPU time of the waiting "
          f"coupler + structure {idle_cpu:.2f} s = {100 * idle_cpu / fluid_cpu:.1f} % of the fluid rank's "
          f"{fluid_cpu:.2f} s", flush=True)
    return {"solo_s": solo, "fluid_work_coupled_s": inside, "own_ratio": own_ratio, "coupled_s": coupled,
            "ratio": ratio, "idle_cpu_s": idle_cpu, "fluid_cpu_s": fluid_cpu}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON line at the end")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = latency(Path(tmp))
        idle = idle_cost(Path(tmp))
    if args.json:
        print(json.dumps({"latency": rows, "idle": idle}))


if __name__ == "__main__":
    main()
