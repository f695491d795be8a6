"""Immersed-boundary benchmark: time to build the interpolation/spreading operators and to apply one
multi-direct forcing iteration (interpolate + spread + update, three velocity components) for 10^3, 10^4
and 2 x 10^5 Lagrangian points (the seed paper's spool had 198 124).

Set-up: a quasi-2D pipe of D = 20 h spanning a periodic box of 32 h x 32 h x Lz, with Lz chosen so the
generated surface has the requested number of points (spacing h, about 63 points per ring). Prints one line
per (points, kernel). Run:  OMP_NUM_THREADS=1 nice -n 10 python3 benchmarks/immersed_boundary.py [--quick]
[--layout box|owned]; in parallel: mpiexec -n 2 python3 benchmarks/immersed_boundary.py --mpi (one slab per
rank along the pipe, the interpolated velocities all-reduced every iteration; times of the slowest rank).
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from coupler.solver_api import InterfaceDescription
from fluid_solver.immersed_boundary import BoxOperators, StaggeredBox, generate_surface, multi_direct_forcing
from fluid_solver.immersed_boundary.kinematics import surface_motion


def case(n_points: int, h: float = 0.01):
    diameter = 20 * h
    per_ring = int(np.ceil(np.pi * diameter / h))
    rings = max(4, int(round(n_points / per_ring)))
    lz = rings * h
    cells = np.array([32, 32, rings])
    box = StaggeredBox.uniform([0, 0, 0], cells * h, cells, (True, True, True))
    n_el = max(1, rings // 25)
    z = np.linspace(0.0, lz, n_el + 1)
    coords = np.stack([np.full(n_el + 1, 16 * h), np.full(n_el + 1, 16 * h), z], axis=1)
    elements = np.stack([np.arange(n_el), np.arange(1, n_el + 1)], axis=1)
    beam = InterfaceDescription(coords, np.arange(n_el + 1), np.full(n_el + 1, lz / n_el),
                                np.full(n_el + 1, diameter), elements=elements)
    surface = generate_surface(beam, h, retraction=0.3 * h, domain_lower=[0, 0, 0], domain_upper=cells * h,
                               periodic=[True, True, True])
    kin = np.zeros((n_el + 1, 12))
    kin[:, 6] = 0.1
    positions, velocities = surface_motion(surface, beam, kin)
    return box, surface, positions, velocities


def best_of(function, repeats, comm=None):
    """Shortest of `repeats` runs [s]; with MPI, each run's time is the slowest rank's."""
    times = []
    for _ in range(repeats):
        if comm is not None:
            comm.Barrier()
        start = time.perf_counter()
        out = function()
        elapsed = time.perf_counter() - start
        times.append(elapsed if comm is None else comm.allreduce(elapsed, op=__import__("mpi4py").MPI.MAX))
    return min(times), out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="only 10^3 and 10^4 points")
    parser.add_argument("--layout", choices=("box", "owned"), default="owned",
                        help="face layout: owned (as the NS solver stores faces, default) or box")
    parser.add_argument("--mpi", action="store_true",
                        help="under mpiexec: one slab per rank along the pipe axis, Allreduce per iteration")
    args = parser.parse_args()
    comm = None
    if args.mpi:
        from mpi4py import MPI
        comm = MPI.COMM_WORLD
    rank = 0 if comm is None else comm.Get_rank()
    ranks = 1 if comm is None else comm.Get_size()
    say = print if rank == 0 else (lambda *a, **k: None)
    sizes = [1_000, 10_000] + ([] if args.quick else [200_000])
    # the machine is shared: the load average tells how far the figures are from a quiet core
    say(f"load average at start: {os.getloadavg()[0]:.2f} (cores: {os.cpu_count()}), layout {args.layout}, "
        f"ranks {ranks}")
    say(f"{'points':>8} {'kernel':>8} {'cells':>10} {'nnz(J)':>10} {'build [s]':>10} {'build/pt [us]':>13} "
          f"{'iter [s]':>10} {'iter/pt [us]':>12}")
    for n in sizes:
        whole, surface, positions, velocities = case(n)
        box = whole
        if ranks > 1:       # slabs along z, the pipe's axis, so that each rank holds its share of the points
            bounds = np.linspace(0, whole.domain_cells[2], ranks + 1).astype(int)
            box = StaggeredBox(whole.x0, whole.dx, [0, 0, bounds[rank]],
                               [whole.hi[0], whole.hi[1], bounds[rank + 1] - 1], whole.domain_cells, whole.periodic)
        u = [np.zeros(box.face_shape(d) if args.layout == "box" else box.owned_face_shape(d)) for d in range(3)]
        repeats = 3 if n <= 10_000 else 2
        for kernel in ("roma3", "peskin4"):
            build, ops = best_of(lambda: BoxOperators.build(box, positions, surface.area, kernel, args.layout),
                                 repeats, comm)
            iterations = 4
            apply, _ = best_of(lambda: multi_direct_forcing(u, 1e-3, ops, velocities, iterations, comm=comm),
                               repeats, comm)
            # N_f iterations cost N_f (interpolate + spread) + 1 final interpolation: per iteration ~ apply/N_f
            per_iteration = apply / iterations
            m = surface.n_points
            nnz = sum(ops.J[d].nnz for d in range(3))
            if comm is not None:
                nnz = comm.allreduce(nnz)
            say(f"{m:8d} {kernel:>8} {int(np.prod(whole.cells)):10d} {nnz:10d} {build:10.4f} {1e6 * build / m:13.2f} "
                  f"{per_iteration:10.4f} {1e6 * per_iteration / m:12.2f}", flush=True)
    say(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
