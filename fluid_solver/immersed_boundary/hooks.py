"""Glue for the Navier-Stokes solver: its rank's box and its body-forcing callback.

The NS solver (fluid_solver/navier_stokes) stores u* in PETSc vectors of the faces each rank owns (slabs
along x, periodic axes with n faces), and calls `body_forcing(solver, u_star, dt, a0)` between the viscous
predictor and the projection; a body force f [m/s^2] there means u* += f / a0. This module relies only on
these attributes (duck typing, no import of the NS package): solver.x0, solver.dx (3,) [m];
solver.layout.cells, .periodic, .xlo, .xhi, .owned_face_box(d); optionally solver.dir_mask[d] (bool over
the owned faces of component d: Dirichlet faces the forcing must leave alone).
"""
from __future__ import annotations

import numpy as np

from .grid import StaggeredBox


def box_of_layout(x0, dx, layout) -> StaggeredBox:
    """The `StaggeredBox` of the slab of cells [xlo, xhi) x all y x all z that a rank owns."""
    cells = np.asarray(layout.cells, dtype=np.int64)
    return StaggeredBox(x0, dx, [layout.xlo, 0, 0], [layout.xhi - 1, cells[1] - 1, cells[2] - 1], cells,
                        layout.periodic)


def navier_stokes_forcing(body, record=None):
    """Callback for NavierStokesSolver(body_forcing=...): multi-direct forcing of u* in place.

    The forcing's time step is 1 / a0 (the BDF coefficient), so that the accumulated Eulerian force
    density is the f of the discrete momentum equation a0 u^{n+1} + ... = f. The body must be built with
    layout="owned" on `box_of_layout(solver.x0, solver.dx, solver.layout)`; call `body.move(kinematics)`
    before the step and `body.loads(...)` after it. `record` (a list) receives each step's ForcingResult.
    """
    def hook(solver, u_star, dt, a0):
        arrays, frozen = [], []
        masks = getattr(solver, "dir_mask", None)
        for d in range(3):
            shape = tuple(int(s) for s in solver.layout.owned_face_box(d)[1])
            arrays.append(np.asarray(u_star[d].getArray(readonly=True)).reshape(shape).copy())
            frozen.append(None if masks is None else np.asarray(masks[d], dtype=bool).reshape(shape))
        result = body.force(arrays, 1.0 / a0, frozen=frozen)
        for d in range(3):
            u_star[d].setArray(result.velocities[d].ravel())
        if record is not None:
            record.append(result)
    return hook
