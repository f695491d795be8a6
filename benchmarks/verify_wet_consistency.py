"""Issue "wet natural frequencies": the time domain agrees with `fsi modes --wet`. The still-water cantilever
(cases/verification/cantilever_still_water.yaml, no_penetration) on the same grid, (1) its first wet mode
from the fluid's added-mass operator, (2) a pluck test (`fsi run`, IB projection, IQN-ILS with the added-mass
Jacobian), whose tip displacement a least-squares damped sinusoid fits. Prints both frequencies and their
difference (the issue's bound: 0.5 %).

    nice -n 10 .venv/bin/python benchmarks/verify_wet_consistency.py [--dir DIR] [--set k=v ...]
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from verify_cantilever_still_water import command_line, damped_fit  # noqa: E402

CASE = ROOT / "cases" / "verification" / "cantilever_still_water.yaml"
COMMON = ["fluid.immersed_boundary.constraint=no_penetration", "fluid.base_cells=[32, 32, 24]"]
PLUCK = ["coupling.acceleration={method: iqn-ils, initial_jacobian: added_mass}"]


def main():
    args, fsi, env = command_line("results/verify_wet_consistency")
    out = Path(args.dir)
    sets = [a for s in COMMON + args.set for a in ("--set", s)]
    subprocess.run(fsi + ["modes", str(CASE), "--wet", "--output", str(out / "wet"), "--set", "wet_modes.modes=1",
                          "--set", "wet_modes.subspace=2"] + sets, check=True, env=env, cwd=ROOT)
    wet = json.loads((out / "wet" / "wet_modes.json").read_text())
    subprocess.run(fsi + ["run", str(CASE), "--output", str(out / "pluck"), "--force"] + sets
                   + [a for s in PLUCK for a in ("--set", s)], check=True, env=env, cwd=ROOT)
    with h5py.File(out / "pluck" / "history.h5", "r") as h:
        t, x, its = h["time"][:], h["probes/tip/displacement"][:, 0], h["coupling/iterations"][:]
    dt = t[1] - t[0]
    keep = t > 2 * dt                                # after the pluck
    f_d, zeta = damped_fit(t[keep], x[keep])
    f_n = f_d / (1 - zeta**2) ** 0.5
    f_wet = wet["frequencies_hz"][0]
    summary = json.loads((out / "pluck" / "summary.json").read_text())
    print(f"vacuum {wet['vacuum_frequencies_hz'][0]:.4f} Hz; wet eigen-analysis {f_wet:.4f} Hz "
          f"({wet['fluid']['wall_time_s']:.1f} s); pluck test {f_n:.4f} Hz (damped {f_d:.4f} Hz, zeta {zeta:.4f}; "
          f"{summary.get('wall_time_s', float('nan')):.0f} s, coupling iterations {its.mean():.2f} per step, max "
          f"{its.max()}): difference {100 * (f_n / f_wet - 1):+.2f} %")


if __name__ == "__main__":
    main()
