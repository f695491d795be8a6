"""Multi-direct forcing (Wang, Fan & Luo 2008) on the face velocities of a box.

Given the predicted velocity u* (u, v, w face arrays), the time step dt [s] and the points' target
velocities U_body (m, 3) [m/s], repeat N_f times:

    U_L = J u*                       (interpolate, m/s)
    F_L = (U_body - U_L) / dt        (Lagrangian force per unit mass, m/s^2)
    f   = S F_L                      (spread: Eulerian force per unit mass, m/s^2)
    u* += dt f,

and return the corrected velocity, the accumulated Eulerian force density f (m/s^2: multiply by the fluid
density for N/m^3) to use in the projection step, and the accumulated Lagrangian forces F_L (m/s^2; the
force the points exert on the fluid is rho F_L dV_L [N]).

On a rank-decomposed grid each rank holds the operators of its box; the interpolated U_L is a partial sum
that `comm.Allreduce` completes before F_L is formed, so every rank gets the same F_L and spreads it on its
own faces (duplicated faces get identical values, see grid.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .operators import BoxOperators


@dataclass
class ForcingResult:
    """velocities: corrected (u, v, w) [m/s]; force_density: accumulated (f_u, f_v, f_w) [m/s^2];
    lagrangian_force: accumulated F_L (m, 3) [m/s^2]; slip: max |U_body - J u| [m/s] before each
    iteration and after the last one (N_f + 1 values)."""

    velocities: list
    force_density: list
    lagrangian_force: np.ndarray
    slip: list = field(default_factory=list)      # of the constrained components only


def _interpolate(operators: BoxOperators, velocities, comm) -> np.ndarray:
    values = operators.interpolate(velocities)
    if comm is not None and comm.Get_size() > 1:
        from mpi4py import MPI

        comm.Allreduce(MPI.IN_PLACE, values, op=MPI.SUM)
    return values


def multi_direct_forcing(velocities, dt: float, operators: BoxOperators, target_velocity: np.ndarray,
                         iterations: int = 3, comm=None, weights: np.ndarray | None = None,
                         normals: np.ndarray | None = None, frozen=None, velocity_update=None) -> ForcingResult:
    """Apply `iterations` rounds of direct forcing (see module docstring); does not modify its inputs.

    weights: optional (m,) mask/weights of the points that take part (e.g. 0 for points outside the
        domain); default all ones.
    normals: optional (m, 3) unit normals: force only the normal velocity (no-penetration, free slip),
        F_L = n n.(U_body - U_L) / dt; default: all components (no slip).
    frozen: optional per-component bool arrays (face-array shape) of faces the forcing must not change
        (Dirichlet boundary faces); the spread force there is dropped.
    velocity_update: optional callable taking the three arrays dt * f of one iteration's spread force and
        returning the three velocity increments to add to u* (default: the increments themselves). A
        solver with an implicit viscous predictor passes (I - dt nu L)^-1 here, so that the forcing is
        diffused like the rest of the momentum equation (see navier_stokes/immersed_forcing.py).
    """
    if iterations < 1:
        raise ValueError("forcing_iterations must be at least 1")
    if dt <= 0.0:
        raise ValueError("time step must be positive")
    shapes = operators.shapes
    corrected = [np.array(velocities[d], dtype=np.float64, copy=True) for d in range(3)]
    for d in range(3):
        if corrected[d].shape != shapes[d]:
            raise ValueError(f"velocity component {d} has shape {corrected[d].shape}, "
                             f"expected {shapes[d]} for this box")
    target = np.asarray(target_velocity, dtype=np.float64).reshape(-1, 3)
    density = [np.zeros(shapes[d]) for d in range(3)]
    lagrangian = np.zeros_like(target)
    slip = []

    def constrained(deficit):
        if normals is not None:
            deficit = normals * np.sum(normals * deficit, axis=1)[:, None]
        if weights is not None:
            deficit = deficit * np.asarray(weights)[:, None]
        return deficit

    interpolated = _interpolate(operators, corrected, comm)
    for _ in range(iterations):
        deficit = constrained(target - interpolated)
        slip.append(float(np.max(np.abs(deficit))) if deficit.size else 0.0)
        increment = deficit / dt
        lagrangian += increment
        spread = operators.spread(increment)
        if frozen is not None:
            for d in range(3):
                if frozen[d] is not None:
                    spread[d][np.asarray(frozen[d]).reshape(shapes[d])] = 0.0
        for d in range(3):
            density[d] += spread[d]
        if velocity_update is None:
            increments = [dt * spread[d] for d in range(3)]
        else:
            increments = velocity_update([dt * spread[d] for d in range(3)])
        for d in range(3):
            corrected[d] += increments[d]
        interpolated = _interpolate(operators, corrected, comm)
    final = constrained(target - interpolated)
    slip.append(float(np.max(np.abs(final))) if final.size else 0.0)
    return ForcingResult(corrected, density, lagrangian, slip)
