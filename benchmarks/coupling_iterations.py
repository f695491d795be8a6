"""Coupling iterations per step on a cantilever pipe in water with strip-theory added mass, next to the
peer figures of docs/design.md §7: preCICE 3.4.1 needs 11.95 (Aitken) and 5.05 (IQN-ILS, 10 reused
windows) iterations per step on this kind of problem with relative limits 1e-8 displacement, 1e-7 force and
a constant predictor. The target of IQN-ILS started from the fluid's added-mass Jacobian is 0.8 x 5.05.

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
SETTINGS = ["coupling.predictor=constant", "time.end=2.0", "output.postprocess=false",
            "coupling.convergence=[{data: displacement, relative: 1.0e-8}, {data: force, relative: 1.0e-7}]"]
# (label, acceleration settings, preCICE 3.4.1's iterations per step on the same settings, target ratio)
RUNS = [
    ("aitken", ["method=aitken"], 11.95, 1.0),
    ("iqn-ils, 8 reused steps (default)", ["method=iqn-ils"], 5.05, 1.0),
    ("iqn-ils, 10 reused steps (preCICE's)", ["method=iqn-ils", "reused_steps=10"], 5.05, 1.0),
    ("iqn-ils + added-mass Jacobian (default 40 modes)", ["method=iqn-ils", "initial_jacobian=added_mass"],
     5.05, 0.8),
    ("iqn-ils + added-mass Jacobian, 20 modes",
     ["method=iqn-ils", "initial_jacobian=added_mass", "added_mass_modes=20"], 5.05, 0.8),
    # not preCICE's constant predictor: the first try corrected with the added-mass model (docs/design.md §6.4)
    ("iqn-ils + added-mass Jacobian + predictor added_mass",
     ["method=iqn-ils", "initial_jacobian=added_mass", "coupling.predictor=added_mass"], 5.05, 0.8),
]


def mean_iterations(acceleration: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as out:
        args = [sys.executable, "-m", "coupler.cli", "run", str(CASE), "--output", out, "--force"]
        # acceleration keys, or full keys (coupling.predictor=...)
        keys = [a if a.startswith("coupling.") else f"coupling.acceleration.{a}" for a in acceleration]
        for s in SETTINGS + keys:
            args += ["--set", s]
        proc = subprocess.run(args, capture_output=True, text=True, cwd=REPO)
        if proc.returncode:
            raise SystemExit(proc.stderr)
        return json.loads((Path(out) / "summary.json").read_text())["coupling"]


def main():
    for label, acceleration, peer, target in RUNS:
        c = mean_iterations(acceleration)
        ratio = c["iterations_mean"] / peer
        print(f"{label:50s}: {c['iterations_mean']:.2f} iterations per step (max {c['iterations_max']}); "
              f"preCICE 3.4.1 IQN-ILS/Aitken {peer:.2f}: ratio {ratio:.2f} (target <= {target:.1f}: "
              f"{'met' if ratio <= target else 'NOT met'})", flush=True)


if __name__ == "__main__":
    main()
