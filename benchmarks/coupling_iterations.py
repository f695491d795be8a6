"""Coupling iterations per step on a cantilever pipe in water with strip-theory added mass, next to the
peer figure of docs/design.md §7: preCICE 3.4.1 needs 11.95 (Aitken) and 5.05 (IQN-ILS) iterations per step on this
kind of problem with relative limits 1e-8 displacement, 1e-7 force and a constant predictor.

    python benchmarks/coupling_iterations.py
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CASE = REPO / "cases" / "verification" / "cantilever_strip_theory.yaml"
PEER = {"aitken": 11.95, "iqn-ils": 5.05}
SETTINGS = ["coupling.predictor=constant", "time.end=2.0", "output.postprocess=false",
            "coupling.convergence=[{data: displacement, relative: 1.0e-8}, {data: force, relative: 1.0e-7}]"]


def main():
    for method, peer in PEER.items():
        with tempfile.TemporaryDirectory() as out:
            args = [sys.executable, "-m", "coupler.cli", "run", str(CASE), "--output", out,
                    "--set", f"coupling.acceleration.method={method}"]
            for s in SETTINGS:
                args += ["--set", s]
            proc = subprocess.run(args, capture_output=True, text=True, cwd=REPO)
            if proc.returncode:
                raise SystemExit(proc.stderr)
            c = json.loads((Path(out) / "summary.json").read_text())["coupling"]
        print(f"{method:8s}: {c['iterations_mean']:.2f} iterations per step (max {c['iterations_max']}), "
              f"preCICE 3.4.1 {peer:.2f}: ratio {c['iterations_mean'] / peer:.2f}", flush=True)


if __name__ == "__main__":
    main()
