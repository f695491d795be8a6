"""Benchmark of the AMR building blocks on a pipe-like body (1 rank), with a same-run reference.

    nice -n 10 .venv/bin/python benchmarks/amr_pressure.py [--base 64 32 16] [--levels 2]

A cylinder of diameter 0.2 m along x in a 4 x 2 x 1 m box (outflow at both x faces, walls in y,
periodic z): surface points at the finest spacing, tags (kernel support 1.5 + buffer 2), clustering,
numbering, assembly of the composite Poisson and its MAC G/D, and solves to rtol 1e-8 with several
Krylov/AMG pairs. The reference is the uniform solver's own pressure solve (CG + geometric MG, the
default) on a cube with about as many cells, timed in the same process: on the shared machine the
ratio is what to read, not the absolute time.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from fluid_solver.navier_stokes.amr.composite_mac import CompositeMAC  # noqa: E402
from fluid_solver.navier_stokes.amr.composite_mg import DEFAULT_PRESSURE_OPTIONS  # noqa: E402
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson  # noqa: E402
from fluid_solver.navier_stokes.amr.hierarchy import build_hierarchy  # noqa: E402
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering  # noqa: E402
from fluid_solver.navier_stokes.amr.tagging import surface_tags  # noqa: E402
from fluid_solver.navier_stokes.boundary import Boundaries  # noqa: E402
from fluid_solver.navier_stokes.linear_solvers import init_petsc, parse_options  # noqa: E402

MG_SOLVERS = {   # composite geometric multigrid (composite_mg.py), coarsest level LU
    "gmres+composite mg (DEFAULT_PRESSURE_OPTIONS)": " ".join(f"-{k} {v}" for k, v in DEFAULT_PRESSURE_OPTIONS.items()),
    "gmres+composite mg": "-ksp_type gmres -mg_levels_ksp_type chebyshev -mg_levels_pc_type jacobi "
                          "-mg_coarse_pc_type lu",
    "bcgs+composite mg": "-ksp_type bcgs -mg_levels_ksp_type chebyshev -mg_levels_pc_type jacobi "
                         "-mg_coarse_pc_type lu",
    # CG on the mildly nonsymmetric operator: converges here, but nothing guarantees it
    "cg+composite mg": "-ksp_type cg -mg_levels_ksp_type chebyshev -mg_levels_pc_type jacobi "
                       "-mg_coarse_pc_type lu",
}
SOLVERS = {
    "bcgs+gamg": "-ksp_type bcgs -pc_type gamg",
    "gmres+gamg": "-ksp_type gmres -pc_type gamg",
    "gmres+hypre": "-ksp_type gmres -pc_type hypre",
}


def _ksp(PETSc, A, options, prefix, ksp=None):
    if ksp is None:
        ksp = PETSc.KSP().create()
        ksp.setOperators(A)
    ksp.setOptionsPrefix(prefix)
    opts = PETSc.Options()
    pairs = parse_options(options + " -ksp_rtol 1e-8 -ksp_norm_type unpreconditioned")
    for k, v in pairs:
        opts.setValue(prefix + k, v)
    ksp.setFromOptions()
    t0 = time.perf_counter()
    ksp.setUp()
    setup = time.perf_counter() - t0
    for k, _ in pairs:
        opts.delValue(prefix + k)
    return ksp, setup


def _timed_solve(ksp, b, repeat=3):
    best = np.inf
    for _ in range(repeat):
        x = b.duplicate()
        t0 = time.perf_counter()
        ksp.solve(b, x)
        best = min(best, time.perf_counter() - t0)
    return best, ksp.getIterationNumber(), ksp.getConvergedReason()


def uniform_reference(n_unknowns):
    """The uniform solver's own pressure solve (CG + geometric MG, rediscretised coarse levels, its
    defaults with rtol 1e-8) on an m^3 cavity with about n_unknowns cells: (cells, (time, its, reason))."""
    from fluid_solver.navier_stokes import NavierStokesSolver
    m = max(8, int(round(n_unknowns ** (1 / 3))) // 4 * 4)
    s = NavierStokesSolver({"domain": {"lower": [0, 0, 0], "upper": [1, 1, 1]}, "base_cells": [m, m, m],
                            "linear_solvers": {"pressure": "-ksp_rtol 1e-8"}})
    b = s.p.duplicate()
    b.setRandom()
    ksp = s.discretisation.pressure_ksp
    best = np.inf
    for _ in range(3):
        x = b.duplicate()
        t0 = time.perf_counter()
        ksp.solve(b.copy(), x)
        best = min(best, time.perf_counter() - t0)
    out = m ** 3, (best, ksp.iterations, 1)
    s.destroy()
    return out


PIPE_LOWER, PIPE_UPPER = np.zeros(3), np.array([4.0, 2.0, 1.0])
PIPE_BOUNDARIES = {"x_min": "outflow", "x_max": "outflow", "z_min": "periodic", "z_max": "periodic"}


def pipe_points(base, n_levels):
    """Surface points (N, 3) [m] of the cylinder (diameter 0.2 m, axis y = 1, z = 0.5, x in [0.5, 3.5))
    at the finest spacing of `base` refined `n_levels` times."""
    base = np.asarray(base)
    hf = (PIPE_UPPER - PIPE_LOWER)[0] / base[0] / 2 ** n_levels
    X, T = np.meshgrid(np.arange(0.5, 3.5, hf), np.arange(0, 2 * np.pi, hf / 0.1), indexing="ij")
    return np.stack([X.ravel(), 1.0 + 0.1 * np.cos(T.ravel()), 0.5 + 0.1 * np.sin(T.ravel())], axis=1)


def pipe_hierarchy(base=(64, 32, 16), n_levels=2, timings=None):
    """(AMRHierarchy, Boundaries, points) of the pipe-like body: tags (kernel support 1.5 + buffer 2),
    Berger-Rigoutsos at efficiency 0.7, z periodic. `timings` (a dict) receives the phase times [s]."""
    t = {} if timings is None else timings
    base = np.asarray(base)
    pts = pipe_points(base, n_levels)
    t0 = time.perf_counter()
    tags = surface_tags(pts, PIPE_LOWER, (PIPE_UPPER - PIPE_LOWER) / base, base, n_levels, 1.5, 2)
    t["tagging"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    h = build_hierarchy(PIPE_LOWER, PIPE_UPPER, base, tags, efficiency=0.7, periodic=(False, False, True))
    t["clustering+nesting"] = time.perf_counter() - t0
    return h, Boundaries(PIPE_BOUNDARIES), pts


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=int, nargs=3, default=[64, 32, 16])
    ap.add_argument("--levels", type=int, default=2)
    args = ap.parse_args(argv)
    PETSc = init_petsc()
    base = np.array(args.base)
    t = {}
    h, cp_bounds, pts = pipe_hierarchy(base, args.levels, t)
    t0 = time.perf_counter()
    lv = LeafNumbering(h)
    t["numbering"] = time.perf_counter() - t0
    cp = CompositePoisson(lv, cp_bounds)
    t0 = time.perf_counter()
    A_csr = cp.matrix_csr()
    t["poisson assembly"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    mac = CompositeMAC(cp)
    for d in range(3):
        mac.gradient_csr(d)
        mac.divergence_flux_csr(d)
    t["MAC faces+G+D"] = time.perf_counter() - t0
    uniform = int(np.prod(base * 2 ** args.levels))
    print(f"points {pts.shape[0]}; cells per level {h.cell_counts()}; boxes {[l.boxes.shape[0] for l in h.levels]}")
    print(f"leaf cells {lv.n} vs uniform finest {uniform} ({lv.n / uniform:.3f}); nonzeros/row {A_csr.nnz / lv.n:.1f}")
    print("  ".join(f"{k} {v:.3f} s" for k, v in t.items()),
          f"(assembly {t['poisson assembly'] / lv.n * 1e6:.2f} us/cell)")
    from fluid_solver.navier_stokes.operators import petsc_matrix
    A = petsc_matrix(PETSc, PETSc.COMM_WORLD, A_csr, (lv.n, lv.n), (lv.n, lv.n))
    x = lv.centres()
    b = A.createVecLeft()
    b.setArray(lv.volumes() * np.sin(np.pi * x[:, 0] / 4) * np.cos(np.pi * x[:, 1]))
    n_ref, (t_ref, it_ref, _) = uniform_reference(lv.n)
    ref = t_ref / n_ref * 1e6
    print(f"reference: uniform solver CG + geometric MG, {n_ref} cells: {it_ref} its, {ref:.2f} us/unknown")
    for name, opts in SOLVERS.items():
        ksp, setup = _ksp(PETSc, A, opts, name.replace("+", "_") + "_")
        ts, its, reason = _timed_solve(ksp, b)
        us = ts / lv.n * 1e6
        print(f"{name}: {its} its (reason {reason}), setup {setup:.2f} s, solve {us:.2f} us/unknown = "
              f"{us / ref:.1f} x reference")
    from fluid_solver.navier_stokes.amr.composite_mg import configure_pcmg, levels
    t0 = time.perf_counter()
    mats, Ps, sizes = levels(h, cp_bounds)
    print(f"composite MG: {len(mats)} levels of {[m.shape[0] for m in mats]} cells, built in "
          f"{time.perf_counter() - t0:.2f} s")
    for name, opts in MG_SOLVERS.items():
        ksp = PETSc.KSP().create()
        prefix = "".join(c if c.isalnum() else "_" for c in name) + "_"
        ksp.setOptionsPrefix(prefix)      # before configure_pcmg, else the smoothers miss their options
        t0 = time.perf_counter()
        pm = configure_pcmg(PETSc, ksp, mats, Ps, sizes)
        ksp, setup = _ksp(PETSc, pm[0], opts, prefix, ksp)
        setup += time.perf_counter() - t0
        ts, its, reason = _timed_solve(ksp, b)
        us = ts / lv.n * 1e6
        print(f"{name}: {its} its (reason {reason}), setup {setup:.2f} s, solve {us:.2f} us/unknown = "
              f"{us / ref:.1f} x reference")


if __name__ == "__main__":
    main()
