"""Run by test_amr_parallel.py under mpiexec: the composite solver on N ranks (static region + a regrid
around moved points); writes every face's (level, centre, velocity) and each leaf's (level, centre, p)."""
import sys

import numpy as np
from mpi4py import MPI

from fluid_solver.navier_stokes import NavierStokesSolver

out = sys.argv[1]
cfg = {"domain": {"lower": [0, 0, 0], "upper": [1.0, 1.0, 0.25]}, "base_cells": [16, 16, 4],
       "boundaries": {"x_min": {"type": "inflow", "velocity": [1.0, 0.0, 0.0]}, "x_max": "outflow",
                      "y_min": "wall", "y_max": "slip", "z_min": "periodic", "z_max": "periodic"},
       "viscosity": 1e-2, "density": 1.0, "initial_condition": {"type": "uniform", "velocity": [1.0, 0.0, 0.0]},
       "refinement": {"levels": 2, "buffer_cells": 2, "regions": [{"lower": [0.1, 0.1, 0.0], "upper": [0.3, 0.4, 0.25]}]}}
points = np.array([[0.5, 0.5, 0.1], [0.55, 0.52, 0.12]])
s = NavierStokesSolver(cfg, comm=MPI.COMM_WORLD, points=points)
grid = s.discretisation
for k in range(6):
    if k == 3:
        s.regrid(points + [0.15, 0.05, 0.0])
    s.step(0.01)
comm = MPI.COMM_WORLD


def gathered(values, keys):
    v = comm.gather(values, root=0)
    k = comm.gather(keys, root=0)
    return (np.concatenate(v), np.concatenate(k)) if comm.rank == 0 else (None, None)


data = {}
for d in range(3):
    lo, hi = grid.face_range[d]
    keys = np.column_stack([grid.mac.faces[d]["level"][lo:hi], grid.mac.face_centres(d)[lo:hi]])
    data[f"u{d}"], data[f"k{d}"] = gathered(s.u[d].getArray().copy(), keys)
lo, hi = grid.cell_range
keys = np.column_stack([grid.leaves.level_of()[lo:hi], grid.leaves.centres()[lo:hi]])
data["p"], data["kp"] = gathered(s.p.getArray().copy(), keys)
loads = grid.hierarchy.rank_cells()
div = s.max_divergence()
if comm.rank == 0:
    np.savez(out, loads=loads, divergence=div, leaves=grid.leaves.n, **data)
