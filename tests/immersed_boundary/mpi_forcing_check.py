"""Run with `mpiexec -n 2`: multi-direct forcing on a grid split into one box per rank must give the same
corrected velocities, Lagrangian forces and beam loads as the whole grid on one process (round-off)."""
import sys

import numpy as np
from mpi4py import MPI

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from ib_beams import polyline_beam  # noqa: E402

from fluid_solver.immersed_boundary import ImmersedBody, StaggeredBox, generate_surface  # noqa: E402


def main():
    comm = MPI.COMM_WORLD
    rank, size = comm.Get_rank(), comm.Get_size()
    cells = np.array([24, 16, 8])
    periodic = (True, False, True)
    whole = StaggeredBox.uniform([0, 0, 0], [1.2, 0.8, 0.4], cells, periodic)
    beam = polyline_beam([[0.2, 0.3, 0.1], [0.7, 0.3, 0.1], [1.1, 0.5, 0.3]], 0.1, 0.12)
    surface = generate_surface(beam, whole.h, retraction=0.3 * whole.h)
    rng = np.random.default_rng(7)
    kinematics = rng.normal(scale=0.01, size=(beam.n_nodes, 12))
    old = np.zeros_like(kinematics)
    fields = [rng.normal(scale=0.05, size=whole.face_shape(d)) for d in range(3)]
    fields[0][-1] = fields[0][0]                          # periodic x: face N is face 0
    fields[2][:, :, -1] = fields[2][:, :, 0]

    # split along x (the periodic axis, so the seam is exercised too)
    bounds = np.linspace(0, cells[0], size + 1).astype(int)
    lo = np.array([bounds[rank], 0, 0])
    hi = np.array([bounds[rank + 1] - 1, cells[1] - 1, cells[2] - 1])
    box = StaggeredBox(whole.x0, whole.dx, lo, hi, cells, periodic)
    errors, active = [], []
    for layout in ("box", "owned"):
        if layout == "box":
            global_fields = fields
            local = [fields[d][lo[0]:hi[0] + 1 + (d == 0), :, :] for d in range(3)]
        else:       # each face stored once: drop the periodic copies (face N of u along x, of w along z)
            global_fields = [fields[0][:-1], fields[1], fields[2][:, :, :-1]]
            n_x = [box.owned_face_shape(d)[0] for d in range(3)]
            local = [global_fields[d][lo[0]:lo[0] + n_x[d]] for d in range(3)]
        body = ImmersedBody(beam, surface, box, "roma3", forcing_iterations=4, comm=comm, layout=layout)
        body.move(kinematics)
        result = body.force(local, 1e-3)
        loads = body.loads(1025.0, old, kinematics, 1e-3)

        serial = ImmersedBody(beam, surface, whole, "roma3", forcing_iterations=4, layout=layout)
        serial.move(kinematics)
        expected = serial.force(global_fields, 1e-3)
        expected_loads = serial.loads(1025.0, old, kinematics, 1e-3)

        errors.append(np.max(np.abs(result.lagrangian_force - expected.lagrangian_force)) /
                      np.max(np.abs(expected.lagrangian_force)))
        for d in range(3):
            reference = expected.velocities[d][lo[0]:lo[0] + result.velocities[d].shape[0], :, :]
            errors.append(np.max(np.abs(result.velocities[d] - reference)) / np.max(np.abs(reference)))
        errors.append(np.max(np.abs(loads - expected_loads)) / np.max(np.abs(expected_loads)))
        active.append(int(body.operators.active.size))
    errors = [max(errors)]
    worst = comm.allreduce(max(errors), op=MPI.MAX)
    active = comm.allgather(int(body.operators.active.size))
    if rank == 0:
        print(f"ranks {size} active points per rank {active} of {surface.n_points} worst relative error {worst:.3e}")
        print("OK" if worst < 1e-12 else "MISMATCH")


if __name__ == "__main__":
    main()
