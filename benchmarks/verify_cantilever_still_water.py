"""First real FSI: the stubby cantilever pipe in a viscous liquid (cases/verification/cantilever_still_water.yaml),
timoshenko + navier_stokes with Aitken through `fsi run`. Measures the first-mode frequency and damping from
the tip displacement (least-squares damped sinusoid after the pluck) and compares with
f_vac sqrt(m / (m + m_a)), m_a = C_a(beta) rho pi D^2/4 from the exact Stokes solution at the measured
frequency (fixed-point on beta), and the damping ratio zeta = -Im G rho pi D^2/4 / (2 (m + m_a)).

    nice -n 10 .venv/bin/python benchmarks/verify_cantilever_still_water.py [--run] [--set k=v ...] [--dir DIR]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fsi"))
from stokes_reference import stokes_coefficients  # noqa: E402

CASE = ROOT / "cases" / "verification" / "cantilever_still_water.yaml"


def damped_fit(t, x):
    """x(t) = A exp(-zeta w t) sin(w_d t + phi) + c: returns (f_d [Hz], zeta)."""
    crossings = t[1:][np.diff(np.sign(x - x.mean())) != 0]
    f0 = 0.5 / np.mean(np.diff(crossings)) if crossings.size > 2 else 1.0

    def residual(p):
        A, f, z, phi, c = p
        w = 2 * np.pi * f / np.sqrt(max(1 - z * z, 1e-12))
        return A * np.exp(-z * w * t) * np.sin(2 * np.pi * f * t + phi) + c - x

    p = least_squares(residual, [np.abs(x).max(), f0, 0.05, 0.0, 0.0]).x
    return p[1], p[2]


def reference(f_vac, m, D, rho, nu, f_guess):
    f = f_guess
    for _ in range(50):                                   # m_a depends on beta, i.e. on f itself
        ca, im = stokes_coefficients(D, f, nu)
        m_a = ca * rho * np.pi * D**2 / 4
        f_new = f_vac * np.sqrt(m / (m + m_a))
        if abs(f_new - f) < 1e-12:
            break
        f = f_new
    zeta = im * rho * np.pi * D**2 / 4 / (2 * (m + m_a))
    return f, ca, zeta, D**2 * f / nu


def analyse(results: Path, f_vac: float):
    import yaml
    case = yaml.safe_load((results / "case.yaml").read_text())
    s, fl = case["structure"], case["fluid"]
    D, Di = s["section"]["outer_diameter"], s["section"]["inner_diameter"]
    m = s["material"]["density"] * np.pi / 4 * (D**2 - Di**2) + s["section"]["contents_density"] * np.pi / 4 * Di**2
    rho, nu = fl["density"], fl["viscosity"] / fl["density"]
    with h5py.File(results / "history.h5", "r") as h:
        t = h["time"][:]
        x = h["probes/tip/displacement"][:, 0]
        its = h["coupling/iterations"][:]
    keep = t > 2 * case["time"]["dt"]       # after the pluck
    f_d, zeta = damped_fit(t[keep], x[keep])
    f_n = f_d / np.sqrt(1 - zeta**2)
    f_ref, ca, zeta_ref, beta = reference(f_vac, m, D, rho, nu, f_n)
    summary = json.loads((results / "summary.json").read_text())
    out = {"f_vac_hz": f_vac, "mass_per_length": m, "f_measured_undamped_hz": f_n, "f_measured_damped_hz": f_d,
           "zeta_measured": zeta, "f_reference_hz": f_ref, "zeta_reference": zeta_ref, "beta": beta,
           "C_a_stokes": ca, "frequency_error": f_n / f_ref - 1.0, "iterations_mean": float(its.mean()),
           "iterations_max": int(its.max()), "wall_time_s": summary.get("wall_time_s"), "steps": int(t.size)}
    return out


def command_line(default_dir: str, doc: str | None = None):
    """(arguments, `fsi` command prefix, environment) of a verification script: --dir, --set k=v ...;
    `doc`: also --run."""
    ap = argparse.ArgumentParser()
    if doc is not None:
        ap.add_argument("--run", action="store_true", help=doc)
    ap.add_argument("--dir", default=default_dir)
    ap.add_argument("--set", action="append", default=[])
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    return ap.parse_args(), [sys.executable, "-m", "coupler.cli"], env


def main():
    args, fsi, env = command_line("results/verify_cantilever_still_water", "run the case first (fsi run)")
    results = Path(args.dir)
    if args.run:
        cmd = fsi + ["run", str(CASE), "--output", str(results)] + [a for s in args.set for a in ("--set", s)]
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
    modes = results / "vacuum_modes"
    subprocess.run(fsi + ["modes", str(results / "case.yaml"), "--output", str(modes)], check=True, env=env,
                   cwd=ROOT, capture_output=True)
    f_vac = json.loads((modes / "modes.json").read_text())["frequencies_hz"][0]
    out = analyse(results, f_vac)
    for k, v in out.items():
        print(f"{k:26s} {v:.6g}" if isinstance(v, float) else f"{k:26s} {v}")
    print(f"first mode: measured {out['f_measured_undamped_hz']:.4f} Hz vs f_vac sqrt(m/(m+m_a)) "
          f"{out['f_reference_hz']:.4f} Hz: error {100 * out['frequency_error']:+.2f} %; damping ratio "
          f"{out['zeta_measured']:.4f} vs Stokes {out['zeta_reference']:.4f}; coupling iterations mean "
          f"{out['iterations_mean']:.2f}, max {out['iterations_max']}")


if __name__ == "__main__":
    main()
