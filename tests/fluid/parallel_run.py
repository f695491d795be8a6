"""Run a small flow on however many ranks mpiexec gives and save the gathered fields (rank 0).

    mpiexec -n 2 python tests/fluid/parallel_run.py OUT.npz [cavity|cavity_mg|channel]
"""
import sys

from mpi4py import MPI
import numpy as np

from fluid_cases import cavity_config
from fluid_solver.navier_stokes import NavierStokesSolver


def spread_check(out):
    """add_to_owned conserves the sum of in-domain padded entries over all ranks (IB spreading)."""
    cfg = cavity_config(12, 100)
    cfg["base_cells"] = [12, 6, 4]
    cfg["domain"]["upper"] = [1.0, 0.5, 1 / 3]
    cfg["probes"] = []
    cfg["boundaries"]["z_min"] = "wall"
    cfg["boundaries"]["z_max"] = "wall"
    s = NavierStokesSolver(cfg, comm=MPI.COMM_WORLD)
    rng = np.random.default_rng(s.rank)
    padded, local_total = [], 0.0
    for d in range(3):
        lo, shape = s.discretisation.padded_face_box(d)
        a = rng.standard_normal(shape)
        keep = np.ones(shape, dtype=bool)
        for ax in range(3):
            idx = np.arange(lo[ax], lo[ax] + shape[ax])
            inside = (idx >= 0) & (idx <= s.discretisation.layout.faces(d)[ax] - 1)
            sh = [1, 1, 1]
            sh[ax] = -1
            keep &= inside.reshape(sh)
        local_total += a[keep].sum()
        padded.append(a)
    vecs = [v.duplicate() for v in s.u]
    for v in vecs:
        v.set(0.0)
    s.discretisation.add_to_owned(padded, vecs)
    total_padded = MPI.COMM_WORLD.allreduce(local_total)
    total_vec = sum(v.sum() for v in vecs)
    if s.rank == 0:
        np.savez(out, total_padded=total_padded, total_vec=total_vec)


def main(out, kind):
    if kind == "spread":
        return spread_check(out)
    if kind == "cavity":
        cfg = cavity_config(12, 100)
        cfg["base_cells"] = [12, 10, 3]     # 3D, uneven split of 12 x cells is fine
        cfg["domain"]["upper"] = [1.0, 1.0, 0.3]
        cfg["boundaries"]["z_min"] = "slip"
        cfg["boundaries"]["z_max"] = "wall"
    elif kind == "cavity_mg":       # big enough for two geometric-multigrid levels below the fine grid
        cfg = cavity_config(32, 100)
        cfg["base_cells"] = [32, 32, 2]
        cfg["domain"]["upper"] = [1.0, 1.0, 2 / 32]
        cfg["linear_solvers"] = {"pressure": "-pc_type mg -ksp_rtol 1e-12", "velocity": "-ksp_rtol 1e-12"}
    else:   # inflow / outflow with periodic z and walls in y
        cfg = dict(domain={"lower": [0, 0, 0], "upper": [2.0, 1.0, 0.25]}, base_cells=[16, 8, 2],
                   boundaries={"x_min": {"type": "inflow", "velocity": [1.0, 0, 0]}, "x_max": "outflow",
                               "y_min": "wall", "y_max": "wall", "z_min": "periodic", "z_max": "periodic"},
                   density=1.0, viscosity=0.01, probes=[{"name": "mid", "point": [1.0, 0.5, 0.1]}])
    cfg.setdefault("linear_solvers", {"pressure": "-ksp_rtol 1e-12", "velocity": "-ksp_rtol 1e-12"})
    s = NavierStokesSolver(cfg, comm=MPI.COMM_WORLD)
    for _ in range(15):
        s.step(0.02)
    probes = s.probes.sample()
    fields = s.discretisation.gather_fields(s.u, s.p, s.rho)
    if s.rank == 0:
        u, v, w = fields[0]
        np.savez(out, u=u, v=v, w=w, p=fields[1],
                 probe_velocity=np.array([probes[n][0] for n in s.probes.names]),
                 probe_pressure=np.array([probes[n][1] for n in s.probes.names]))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "cavity")
