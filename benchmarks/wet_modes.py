"""Wall time of `fsi modes --wet` (docs/wet_modes.md): the seed spool on its 3-level Navier-Stokes grid and
a quick cylinder/cantilever check, as a user runs them (MPMD, the case's rank counts).

    python benchmarks/wet_modes.py [--case quick|spool|spool3|both]

Prints per case: wall time, fluid solves (pressure solves inside the operator), cost per pressure solve,
the fluid's share of the wall time, peak memory of the largest process, and the wet frequencies.
Targets (the issue): spool 12 modes <= 10 min on 2 cores; a cantilever or cylinder check < 1 min.
`spool` is the seed spool on 2 refinement levels (D/h = 5), `spool3` on the case's 3 (D/h = 9.9).
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "quick": (ROOT / "cases" / "verification" / "cantilever_still_water.yaml",
              ["fluid.immersed_boundary.constraint=no_penetration", "wet_modes.modes=2", "wet_modes.subspace=4"]),
    # the seed spool on 2 levels (D/h = 5): the case's 3-level operator does not converge yet (docs/wet_modes.md)
    "spool": (ROOT / "cases" / "spool_pluck_navier_stokes.yaml", ["fluid.refinement.levels=2"]),
    "spool3": (ROOT / "cases" / "spool_pluck_navier_stokes.yaml", []),
}


def run(name: str) -> None:
    case, overrides = CASES[name]
    out = Path(tempfile.mkdtemp(prefix=f"fsi-wet-{name}-"))
    cmd = [sys.executable, "-m", "coupler.cli", "modes", str(case), "--wet", "--output", str(out)]
    for o in overrides:
        cmd += ["--set", o]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:])
        raise SystemExit(f"{name}: fsi modes --wet failed ({proc.returncode})")
    summary = json.loads((out / "wet_modes.json").read_text())
    fluid = summary["fluid"]
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    solves = fluid.get("solves", 0)
    print(f"== {name}: {case.name} {' '.join(overrides)}")
    print(f"   wall time {wall:.1f} s (job), fluid operator {fluid.get('wall_time_s', 0):.1f} s on "
          f"{fluid.get('ranks', 1)} rank(s); {fluid.get('cells', 0)} cells, {fluid.get('lagrangian_points', 0)} points")
    print(f"   {fluid.get('right_hand_sides', 0)} right-hand sides, Krylov iterations mean "
          f"{fluid.get('krylov_iterations_mean', 0):.1f}, {solves} pressure solves "
          f"({fluid.get('pressure_iterations_mean', 0):.1f} iterations each), "
          f"{1e3 * fluid.get('wall_time_s', 0) / max(solves, 1):.1f} ms per solve")
    print(f"   subspace iterations {summary['subspace_iterations']}; peak memory of one process {peak_mb:.0f} MB")
    print("   wet f [Hz]: " + ", ".join(f"{f:.4f}" for f in summary["frequencies_hz"]))
    print("   wet/vacuum: " + ", ".join(f"{m['frequency_ratio']:.3f}" for m in summary["modes"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=["quick", "spool", "spool3", "both"], default="quick")
    args = parser.parse_args()
    for name in (["quick", "spool"] if args.case == "both" else [args.case]):
        run(name)


if __name__ == "__main__":
    main()
