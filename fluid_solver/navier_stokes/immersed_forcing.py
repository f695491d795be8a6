"""The immersed boundary's body-forcing hook of the projection stepper: multi-direct forcing of u*.

    solver.body_forcing = ImmersedForcing(body, viscous_forcing="explicit")

The stepper calls it after the viscous predictor with the three Vecs of u* (owned faces) and the BDF
coefficient a0 of the step; the forcing's time step is 1 / a0, so that the accumulated Eulerian force
density is the f of the discrete momentum equation a0 u^{n+1} + ... = f. The body (ImmersedBody, layout
"owned") must sit on the discretisation's `immersed_box()` / `immersed_face_map()`; the caller moves it
(`body.move`) before the step and asks for its loads after. The prescribed faces (the discretisation's
`dir_mask`: walls, inflow) are left alone.
"""
from __future__ import annotations

import numpy as np

VISCOUS_FORCING = ("explicit", "implicit")


class ImmersedForcing:
    """viscous_forcing: "explicit" (the forcing acts on u* after the viscous solve) or "implicit" (each
    forcing iteration's velocity increment is diffused by the predictor's own Helmholtz operator)."""

    def __init__(self, body, viscous_forcing: str = "explicit"):
        if viscous_forcing not in VISCOUS_FORCING:
            raise ValueError(f"viscous_forcing must be one of {VISCOUS_FORCING}, not {viscous_forcing!r}")
        self.body = body
        self.viscous_forcing = viscous_forcing

    def __call__(self, solver, u_star, dt, a0) -> None:
        """Multi-direct forcing of u* with the forcing time step 1/a0. Implicit: each iteration's velocity
        increment is diffused by H = I - (nu/a0) L, so u* solves H u* = rhs + f/a0 with the IB force f
        inside the implicit viscous step. Adding f/a0 after the viscous solve instead (plain direct
        forcing) lets the step's diffusion cross the body unconstrained: an O(nu dt / h^2) splitting
        error, measured as C_a +46 % at D/h = 32, 50 steps per period (docs/fsi.md)."""
        grid = solver.discretisation
        shapes = [grid.face_shape(d) for d in range(3)]
        arrays = [np.asarray(u_star[d].getArray(readonly=True)).reshape(shapes[d]).copy() for d in range(3)]
        frozen = [np.asarray(grid.dir_mask[d], dtype=bool).reshape(shapes[d]) for d in range(3)]
        update = None
        if self.viscous_forcing == "implicit" and solver.nu > 0.0:
            helmholtz = solver.helmholtz_solvers(a0)
            rhs = [v.duplicate() for v in u_star]
            out = [v.duplicate() for v in u_star]

            def update(increments):
                result = []
                for d in range(3):
                    rhs[d].setArray(increments[d].ravel())
                    out[d].set(0.0)
                    helmholtz[d].solve(rhs[d], out[d], warm_start=False)
                    result.append(out[d].getArray(readonly=True).reshape(shapes[d]).copy())
                return result
        result = self.body.force(arrays, 1.0 / a0, frozen=frozen, velocity_update=update)
        for d in range(3):
            u_star[d].setArray(result.velocities[d].ravel())
        if update is not None:
            for v in rhs + out:
                v.destroy()
