"""Benchmark: the fluid solver's own pressure Poisson solve versus PETSc geometric multigrid on a DMDA.

    python benchmarks/pressure_solve.py --cells 64 --json

Ours: the Poisson operator the time step uses (NavierStokesSolver on N^3 cells of the unit cube, seed-case
boundaries: y_min wall, other faces outflow p = 0), its KSP (default CG + GAMG, case-file options on top),
zero initial guess, a fixed random right-hand side, rtol 1e-8. Setup (AMG hierarchy) is timed separately,
as in a run it happens once. Reference: the 7-point Dirichlet Laplacian on a (N+1)^3 DMDA solved by CG +
PCMG (Galerkin coarse operators, DMDA interpolation, Chebyshev/Jacobi smoothing), same rtol. Prints one
JSON line (or a table): unknowns, iterations, per_unknown_s for both and the ratio. Run on one core
(OMP_NUM_THREADS=1); use `nice -n 10` on a shared machine.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if "PETSC_DIR" not in os.environ and glob.glob("/usr/lib/petscdir/petsc3.*/*-real"):
    os.environ["PETSC_DIR"] = sorted(glob.glob("/usr/lib/petscdir/petsc3.*/*-real"))[0]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402


def time_solves(solve, ksp, b, x, repeat):
    """Best of `repeat` calls of solve(b, x) from a zero guess; iterations of the last."""
    best, its = np.inf, 0
    for _ in range(repeat):
        x.set(0.0)
        t0 = time.perf_counter()
        solve(b, x)
        best = min(best, time.perf_counter() - t0)
        its = ksp.getIterationNumber()
        if ksp.getConvergedReason() < 0:
            raise RuntimeError(f"solve diverged: reason {ksp.getConvergedReason()}")
    return best, its


def ours(n, options, repeat, rtol):
    from fluid_solver.navier_stokes import NavierStokesSolver
    bcs = {f: "outflow" for f in ("x_min", "x_max", "y_max", "z_min", "z_max")}
    bcs["y_min"] = "wall"
    cfg = dict(domain={"lower": [0, 0, 0], "upper": [1, 1, 1]}, base_cells=[n, n, n], boundaries=bcs,
               density=1000.0, viscosity=1e-3,
               linear_solvers={"pressure": f"-ksp_rtol {rtol} " + (options or "")})
    t0 = time.perf_counter()
    s = NavierStokesSolver(cfg)
    build = time.perf_counter() - t0
    ks = s.pressure_ksp
    b = s.p.duplicate()
    b.setArray(np.random.default_rng(0).standard_normal(s.layout.n_owned_cells()))
    x = s.p.duplicate()
    t0 = time.perf_counter()
    ks.solve(b, x)                 # first solve includes the preconditioner setup
    first = time.perf_counter() - t0
    # the time step's own call (KrylovSolver.solve: null-space handling, statistics, KSPSolve)
    best, its = time_solves(lambda rhs, sol: ks.solve(rhs, sol), ks.ksp, b, x, repeat)
    pc = ks.ksp.getPC()
    return {"unknowns": int(b.getSize()), "iterations": int(its), "solve_s": best,
            "per_unknown_s": best / b.getSize(), "first_solve_s": first, "build_operators_s": build,
            "ksp": ks.ksp.getType(), "pc": pc.getType()}


def dmda_reference(n_points, repeat, rtol, levels):
    from petsc4py import PETSc
    m = n_points
    da = PETSc.DMDA().create(dim=3, sizes=(m, m, m), dof=1, stencil_width=1,
                             stencil_type=PETSc.DMDA.StencilType.STAR, comm=PETSc.COMM_SELF)
    da.setUniformCoordinates(0, 1, 0, 1, 0, 1)
    h = 1.0 / (m - 1)
    # natural ordering (x fastest); boundary points are identity rows (Dirichlet), interior 7-point stencil
    k, j, i = np.meshgrid(np.arange(m), np.arange(m), np.arange(m), indexing="ij")
    idx = (k * m + j) * m + i
    bnd = (i == 0) | (j == 0) | (k == 0) | (i == m - 1) | (j == m - 1) | (k == m - 1)
    rows, cols, vals = [idx[bnd]], [idx[bnd]], [np.ones(bnd.sum())]
    inner = ~bnd
    rows.append(idx[inner]); cols.append(idx[inner]); vals.append(np.full(inner.sum(), 6.0 / h ** 2))
    for off in (1, -1, m, -m, m * m, -m * m):
        r = idx[inner]
        c = r + off
        keep = ~bnd.ravel()[c]          # couple to interior neighbours only (symmetric elimination)
        rows.append(r[keep]); cols.append(c[keep]); vals.append(np.full(keep.sum(), -1.0 / h ** 2))
    A_sp = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m ** 3,) * 2)
    A_sp.sort_indices()
    A = da.createMatrix()
    A.setValuesCSR(A_sp.indptr.astype(PETSc.IntType), A_sp.indices.astype(PETSc.IntType), A_sp.data)
    A.assemble()
    ksp = PETSc.KSP().create(comm=PETSc.COMM_SELF)
    ksp.setDM(da)
    ksp.setDMActive(False)
    ksp.setOperators(A)
    opts = PETSc.Options()
    pre = "dmdaref_"
    for key, val in (("ksp_type", "cg"), ("pc_type", "mg"), ("pc_mg_levels", str(levels)),
                     ("pc_mg_galerkin", "pmat"), ("ksp_rtol", str(rtol)), ("ksp_norm_type", "unpreconditioned"),
                     ("mg_levels_ksp_type", "chebyshev"), ("mg_levels_pc_type", "jacobi")):
        opts.setValue(pre + key, val)
    ksp.setOptionsPrefix(pre)
    ksp.setFromOptions()
    b = A.createVecLeft()
    b.setArray(np.random.default_rng(0).standard_normal(m ** 3))
    x = b.duplicate()
    t0 = time.perf_counter()
    ksp.solve(b, x)
    first = time.perf_counter() - t0
    best, its = time_solves(ksp.solve, ksp, b, x, repeat)
    return {"unknowns": int(m ** 3), "iterations": int(its), "solve_s": best, "per_unknown_s": best / m ** 3,
            "first_solve_s": first, "ksp": "cg", "pc": f"mg ({levels} levels, DMDA)"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=64, help="N: cells per axis of the fluid grid (N^3 unknowns)")
    ap.add_argument("--options", default="", help="extra PETSc options for our pressure solver")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--repeat", type=int, default=3, help="timed solves; the best is reported")
    ap.add_argument("--json", action="store_true", help="print one JSON line")
    args = ap.parse_args(argv)
    from fluid_solver.navier_stokes.linear_solvers import init_petsc
    init_petsc()
    mine = ours(args.cells, args.options, args.repeat, args.rtol)
    n_ref = args.cells + 1
    levels = max(1, int(np.log2(n_ref - 1)) - 1)     # 65 -> 33 -> 17 -> 9 -> 5
    ref = dmda_reference(n_ref, args.repeat, args.rtol, levels)
    out = dict(mine, reference=ref, ratio_to_reference=mine["per_unknown_s"] / ref["per_unknown_s"],
               rtol=args.rtol)
    if args.json:
        print(json.dumps(out))
    else:
        for name, r in (("ours", mine), ("DMDA + PCMG", ref)):
            print(f"{name:12s} {r['ksp']}+{r['pc']:24s} unknowns {r['unknowns']:9d}  iterations {r['iterations']:3d}"
                  f"  solve {r['solve_s']:.3f} s  {r['per_unknown_s'] * 1e6:.2f} us/unknown"
                  f"  (first solve incl. setup {r['first_solve_s']:.3f} s)")
        print(f"ratio ours / reference per unknown: {out['ratio_to_reference']:.2f}")


if __name__ == "__main__":
    main()
