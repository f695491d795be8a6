"""Benchmark: the seed spool's coupling iterations as the coupled run takes them (cases/spool_pluck_navier_stokes.yaml,
2 fluid ranks, the Timoshenko structure and the coupler's IQN-ILS with the added-mass Jacobian), and where a
step's time goes.

    .venv/bin/python benchmarks/spool_coupled_iteration.py [--steps 20] [--warmup 2] [--set KEY=VALUE ...] [--json]

It runs `fsi run` on the case for --steps steps (time.end = steps x dt) into a temporary folder and reads the
run's own iteration log: the coupler's line per coupling iteration and the fluid's (participant.py) with the
IB projection's Krylov iterations and the fluid's wall time, split into the forcing hook (the IB projection
with its pressure solves), the step's own pressure solve and advection. The first --warmup steps (the SBDF1
start, the first SBDF2 step) are left out of the means; the set-up (grid, deflation, the added-mass operator)
is printed apart. `benchmarks/spool_fluid_iteration.py` drives the fluid alone with a fixed-relaxation loop
whose later iterations move the body far more than the coupled run's do (there they cost 20 and 17 Krylov
iterations, here 0-3): this benchmark is the coupled run's own figure, that one the fluid's phase breakdown.

Targets (issue 13): 0.6 s of fluid per coupling iteration, and 2000 steps in 2 h (3.6 s per step).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_environment import prepare  # noqa: E402

prepare()

CASE = ROOT / "cases" / "spool_pluck_navier_stokes.yaml"
TARGET_ITERATION_S = 0.6          # fluid wall time per coupling iteration (issue 13)
TARGET_RUN_S = 2 * 3600.0         # the 20 s pluck, 2000 steps (issue 13)
RUN_STEPS = 2000

FLUID = re.compile(r"fluid step (\d+): IB projection (\d+) Krylov iterations, wall ([\d.]+) s \(forcing ([\d.]+) s, "
                   r"pressure solve ([\d.]+) s, advection ([\d.]+) s\)")
COUPLER = re.compile(r"^step\s+(\d+) t=\S+ it\s+(\d+)")
PROGRESS = re.compile(r"fsi progress: step (\d+)/\d+ .* elapsed (\d+):(\d\d):(\d\d)")


def parse(log_text: str) -> list[dict]:
    """One row per coupling iteration: step, iteration (1, 2, ...), the fluid's figures."""
    rows, pending = [], None
    for line in log_text.splitlines():
        m = FLUID.search(line)
        if m:
            pending = {"krylov": int(m[2]), "wall": float(m[3]), "forcing": float(m[4]),
                       "pressure": float(m[5]), "advection": float(m[6])}
            continue
        m = COUPLER.match(line)
        if m and pending is not None:
            rows.append(dict(pending, step=int(m[1]), iteration=int(m[2])))
            pending = None
    return rows


def summarise(rows: list[dict], warmup: int, step_seconds: float | None) -> dict:
    import numpy as np

    timed = [r for r in rows if r["step"] > warmup]
    if not timed:
        raise SystemExit("no coupling iteration after the warm-up steps in the run's log")
    steps = sorted({r["step"] for r in timed})
    per_step = [sum(1 for r in timed if r["step"] == s) for s in steps]
    mean = {k: float(np.mean([r[k] for r in timed])) for k in ("wall", "forcing", "pressure", "advection", "krylov")}
    mean["other"] = mean["wall"] - mean["forcing"] - mean["pressure"] - mean["advection"]
    by_try = {}
    for k in sorted({r["iteration"] for r in timed}):
        these = [r for r in timed if r["iteration"] == k]
        by_try[k] = {"count": len(these), "wall": float(np.mean([r["wall"] for r in these])),
                     "krylov": float(np.mean([r["krylov"] for r in these]))}
    fluid_per_step = float(np.sum([r["wall"] for r in timed])) / len(steps)
    out = {"steps": len(steps), "iterations_per_step": float(np.mean(per_step)), "per_iteration_s": mean,
           "by_iteration": by_try, "fluid_per_step_s": fluid_per_step, "step_s": step_seconds,
           "ratio_to_iteration_target": mean["wall"] / TARGET_ITERATION_S}
    if step_seconds is not None:
        out["projected_run_h"] = step_seconds * RUN_STEPS / 3600.0
        out["ratio_to_run_target"] = step_seconds * RUN_STEPS / TARGET_RUN_S
    return out


def step_seconds(progress_text: str, warmup: int) -> float | None:
    """Wall time per step after the warm-up, from the progress lines' elapsed time."""
    points = [(int(m[1]), 3600 * int(m[2]) + 60 * int(m[3]) + int(m[4])) for m in PROGRESS.finditer(progress_text)]
    points = [p for p in points if p[0] > warmup]
    if len(points) < 2:
        return None
    (s0, t0), (s1, t1) = points[0], points[-1]
    return (t1 - t0) / (s1 - s0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20, help="steps of the run")
    ap.add_argument("--warmup", type=int, default=2, help="first steps left out of the means")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="case override (as fsi run --set)")
    ap.add_argument("--keep", default=None, help="results folder to keep (default: a temporary one)")
    ap.add_argument("--json", action="store_true", help="the JSON line only")
    args = ap.parse_args(argv)
    if args.steps <= args.warmup + 1:
        ap.error("--steps must exceed --warmup + 1")
    import yaml

    dt = float(yaml.safe_load(CASE.read_text())["time"]["dt"])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.keep) if args.keep else Path(tmp) / "run"
        cmd = [str(Path(sys.executable).parent / "fsi"), "run", str(CASE), "--output", str(out), "--force",
               "--set", f"time.end={args.steps * dt:.10g}", "--set", "output.checkpoint_interval=0",
               "--set", "output.postprocess=false"]
        for s in args.set:
            cmd += ["--set", s]
        started = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
        wall = time.perf_counter() - started
        if proc.returncode != 0:
            print(f"fsi run failed ({proc.returncode}):\n{proc.stderr[-3000:]}", file=sys.stderr)
            raise SystemExit(1)
        log_text = (out / "log.txt").read_text()
    res = summarise(parse(log_text), args.warmup, step_seconds(proc.stdout + proc.stderr, args.warmup))
    setup = re.search(r"added-mass operator: .*?, ([\d.]+) s", log_text)
    res.update(case=str(CASE.relative_to(ROOT)), overrides=list(args.set), run_wall_s=wall,
               added_mass_operator_s=float(setup[1]) if setup else None, load_average=os.getloadavg())
    if args.json:
        print(json.dumps(res))
        return
    m = res["per_iteration_s"]
    print(f"{res['case']} {' '.join(res['overrides'])}: {args.steps} steps of the coupled run ({wall:.0f} s wall, of it "
          f"the added-mass operator {res['added_mass_operator_s']} s); means over steps {args.warmup + 1}-{args.steps}")
    print(f"  coupling iterations per step {res['iterations_per_step']:.2f}")
    print(f"  fluid per coupling iteration {m['wall']:.3f} s (target {TARGET_ITERATION_S} s: ratio "
          f"{res['ratio_to_iteration_target']:.2f}): forcing (IB projection) {m['forcing']:.3f} s, the step's pressure "
          f"solve {m['pressure']:.3f} s, advection {m['advection']:.3f} s, other {m['other']:.3f} s; "
          f"IB Krylov iterations {m['krylov']:.1f}")
    for k, v in res["by_iteration"].items():
        print(f"    iteration {k}: {v['count']} times, fluid {v['wall']:.3f} s, IB Krylov iterations {v['krylov']:.1f}")
    print(f"  fluid per step {res['fluid_per_step_s']:.2f} s", end="")
    if res["step_s"] is not None:
        print(f"; whole step {res['step_s']:.2f} s: 2000 steps in {res['projected_run_h']:.2f} h "
              f"(target 2 h: ratio {res['ratio_to_run_target']:.2f})")
    else:
        print()
    print(f"  load average after {res['load_average'][0]:.2f}")


if __name__ == "__main__":
    main()
