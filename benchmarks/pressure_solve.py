"""Benchmark: the fluid solver's own pressure Poisson solve versus PETSc geometric multigrid on a DMDA.

    python benchmarks/pressure_solve.py --cells 64 --json

Ours: the Poisson operator the time step uses (NavierStokesSolver on N^3 cells of the unit cube, seed-case
boundaries: y_min wall, other faces outflow p = 0), its KSP (default CG + GAMG, case-file options on top),
zero initial guess, a fixed random right-hand side, rtol 1e-8. Setup (AMG hierarchy) is timed separately,
as in a run it happens once. Reference: the 7-point Dirichlet Laplacian on a (N+1)^3 DMDA solved by CG +
PCMG (Galerkin coarse operators, DMDA interpolation, Chebyshev/Jacobi smoothing), same rtol. Prints one
JSON line (or a table): unknowns, iterations, per_unknown_s for both and the ratio. Run on one core
(OMP_NUM_THREADS=1); use `nice -n 10` on a shared machine.

    python benchmarks/pressure_solve.py --amr [--base 32 16 8] [--levels 2] [--ksp gmres] [--json]

--amr: the composite-grid pressure solve of block-structured AMR on the pipe-like body of
benchmarks/amr_pressure.py (cylinder along x in a 4 x 2 x 1 m box, outflow at both x faces,
walls in y, periodic z). Operator: the flux form -sum_d D_flux,d G_d of CompositeMAC (what the solver
will assemble; checked against CompositePoisson), solved by the default for levels > 0: a Krylov method
(GMRES unless --ksp) preconditioned by the composite geometric MG (amr.composite_mg.levels, mode "all",
configure_pcmg, options composite_mg.DEFAULT_PRESSURE_OPTIONS, then --options), rtol 1e-8, zero guess,
a fixed random right-hand side (zero mean if the operator has a null space), best of --repeat. Setup (MG hierarchy
build, PCMG setup) is reported separately. Reference: the DMDA + CG + PCMG above on a cube of
round(n^(1/3)) points per side (n = leaf unknowns; m - 1 rounded to c 2^k, c in 4..7, see reference_side).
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
sys.path.insert(0, str(Path(__file__).resolve().parent))          # amr_pressure (the pipe-like body)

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
    ks = s.discretisation.pressure_ksp
    b = s.p.duplicate()
    b.setArray(np.random.default_rng(0).standard_normal(s.discretisation.layout.n_owned_cells()))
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


def amr(base=(32, 16, 8), n_levels=2, ksp_type="fgmres", repeat=3, rtol=1e-8, options="", covered="pair"):
    """The composite pressure solve on the pipe-like body (see the module docstring): a dict of
    unknowns, iterations, solve_s, per_unknown_s, setup times, the true relative residual, MG level sizes."""
    from petsc4py import PETSc
    from fluid_solver.navier_stokes.amr import composite_mg
    from amr_pressure import pipe_hierarchy
    from fluid_solver.navier_stokes.amr.composite_mac import CompositeMAC
    from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
    from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
    from fluid_solver.navier_stokes.linear_solvers import parse_options
    t = {}
    h, bounds, _ = pipe_hierarchy(np.asarray(base), n_levels, t)
    lv = LeafNumbering(h)
    cp = CompositePoisson(lv, bounds)
    t0 = time.perf_counter()
    mac = CompositeMAC(cp)
    A_csr = -sum(mac.divergence_flux_csr(d) @ mac.gradient_csr(d) for d in range(3))
    A_csr = A_csr.tocsr()
    A_csr.eliminate_zeros()
    t["assembly_s"] = time.perf_counter() - t0
    M_cp = cp.matrix_csr()
    mac_vs_poisson = float(abs(A_csr - M_cp).max() / abs(M_cp).max())
    if mac_vs_poisson > 1e-12:
        raise AssertionError(f"-sum D_flux G differs from CompositePoisson by {mac_vs_poisson:.1e}")
    t0 = time.perf_counter()
    mats, Ps, sizes = composite_mg.levels(h, bounds, mode="all", covered=covered)
    mats[0] = A_csr                     # the solver's operator on the finest MG level
    t["mg_levels_s"] = time.perf_counter() - t0
    ksp = PETSc.KSP().create(comm=PETSc.COMM_SELF)
    pre = "amrbench_"
    ksp.setOptionsPrefix(pre)          # before configure_pcmg: PCMG gives its smoothers the prefix it has then
    t0 = time.perf_counter()
    pm = composite_mg.configure_pcmg(PETSc, ksp, mats, Ps, sizes, comm=PETSc.COMM_SELF)
    pairs = dict(composite_mg.DEFAULT_PRESSURE_OPTIONS)
    pairs.update({"ksp_type": ksp_type, "ksp_rtol": str(rtol), "ksp_norm_type": "unpreconditioned"})
    pairs.update(dict(parse_options(options)))
    opts = PETSc.Options()
    for key, val in pairs.items():
        opts.setValue(pre + key, val)
    A = pm[0]
    nullspace = None
    if cp.has_null_space:
        nullspace = PETSc.NullSpace().create(constant=True, comm=PETSc.COMM_SELF)
        A.setNullSpace(nullspace)
    b = A.createVecLeft()
    b.setArray(np.random.default_rng(0).standard_normal(lv.n))
    if nullspace is not None:
        nullspace.remove(b)
    x = b.duplicate()
    try:    # the smoothers read their options in PCSetUp, Chebyshev estimates eigenvalues in its first solve
        ksp.setFromOptions()
        ksp.setUp()
        t["pc_setup_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        ksp.solve(b, x)
        t["first_solve_s"] = time.perf_counter() - t0
        best, its = time_solves(ksp.solve, ksp, b, x, repeat)
        pc = ksp.getPC()
        smoother = pc.getMGSmoother(pc.getMGLevels() - 1)
        t["smoother"] = f"{smoother.getType()}/{smoother.getPC().getType()}"
        t["coarse"] = pc.getMGCoarseSolve().getPC().getType()
    finally:
        for key in pairs:
            opts.delValue(pre + key)
    r = b.duplicate()
    A.mult(x, r)
    r.aypx(-1.0, b)
    residual = r.norm() / b.norm()
    out = {"unknowns": int(lv.n), "iterations": int(its), "solve_s": best, "per_unknown_s": best / lv.n,
           "relative_residual": float(residual), "converged_reason": int(ksp.getConvergedReason()),
           "ksp": ksp.getType(), "pc": f"composite mg ({len(mats)} levels)",
           "mg_level_cells": [int(m.shape[0]) for m in mats],
           "nnz_per_row": [round(m.nnz / m.shape[0], 2) for m in mats],
           "prolongation_nnz_per_row": [round(P.nnz / P.shape[0], 2) for P in Ps],
           "base": [int(v) for v in base], "levels": int(n_levels), "cells_per_level": h.cell_counts(),
           "null_space": bool(cp.has_null_space), "mac_vs_poisson": mac_vs_poisson,
           "options": pairs, **t}
    ksp.destroy()
    for M in pm:
        M.destroy()
    return out


def reference_side(n_unknowns):
    """(points per side m, PCMG levels) of the DMDA reference for about n_unknowns: m = round(n^(1/3)),
    moved to the nearest m with m - 1 = c 2^k, c in 4..7, because DMDA coarsening needs m - 1 even on every
    level; the levels halve m - 1 down to c intervals (65 -> 5 levels, 33 -> 4, 49 -> 4, 21 -> 3)."""
    target = int(round(n_unknowns ** (1 / 3))) - 1
    q = min((c * 2 ** k for c in range(4, 8) for k in range(1, 12)), key=lambda v: (abs(v - target), v))
    m, levels = q + 1, 1
    while q % 2 == 0 and q >= 8:
        q, levels = q // 2, levels + 1
    return m, levels


def amr_main(args):
    mine = amr(args.base, args.levels, args.ksp, args.repeat, args.rtol, args.options, args.prolongation)
    m, levels = reference_side(mine["unknowns"])
    ref = dmda_reference(m, args.repeat, args.rtol, levels)
    out = dict(mine, reference=ref, ratio_to_reference=mine["per_unknown_s"] / ref["per_unknown_s"],
               rtol=args.rtol, loadavg=_loadavg())
    if args.json:
        print(json.dumps(out))
    else:
        print(f"pipe-like body, base {mine['base']}, {mine['levels']} levels: cells per level "
              f"{mine['cells_per_level']}, MG levels {mine['mg_level_cells']}")
        print(f"setup: MG levels {mine['mg_levels_s']:.2f} s, PCMG {mine['pc_setup_s']:.2f} s, "
              f"operator -sum D G {mine['assembly_s']:.2f} s")
        for name, r in (("composite", mine), ("DMDA + PCMG", ref)):
            print(f"{name:12s} {r['ksp']}+{r['pc']:24s} unknowns {r['unknowns']:9d}  iterations {r['iterations']:3d}"
                  f"  solve {r['solve_s']:.3f} s  {r['per_unknown_s'] * 1e6:.2f} us/unknown")
        print(f"composite relative residual {mine['relative_residual']:.1e}")
        print(f"ratio composite / reference per unknown: {out['ratio_to_reference']:.2f} "
              f"(load average {out['loadavg']})")
    return out


def _loadavg():
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=64, help="N: cells per axis of the fluid grid (N^3 unknowns)")
    ap.add_argument("--options", default="", help="extra PETSc options for our pressure solver")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--repeat", type=int, default=3, help="timed solves; the best is reported")
    ap.add_argument("--json", action="store_true", help="print one JSON line")
    ap.add_argument("--amr", action="store_true", help="composite-grid (AMR) pressure solve on the pipe-like body")
    ap.add_argument("--base", type=int, nargs=3, default=[32, 16, 8], metavar=("NX", "NY", "NZ"),
                    help="--amr: base grid cells")
    ap.add_argument("--levels", type=int, default=2, help="--amr: refined levels")
    ap.add_argument("--ksp", choices=("fgmres", "gmres", "cg", "bcgs"), default="fgmres", help="--amr: Krylov method")
    ap.add_argument("--prolongation", choices=("pair", "mean"), default="pair",
                    help="--amr: covered coarse cells in the MG prolongation: mean of 2 opposite children "
                         "(default) or of all 8 (the earlier rule)")
    args = ap.parse_args(argv)
    from fluid_solver.navier_stokes.linear_solvers import init_petsc
    init_petsc()
    if args.amr:
        return amr_main(args)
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
