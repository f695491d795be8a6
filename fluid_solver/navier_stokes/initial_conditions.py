"""Initial velocity and pressure on the owned faces/cells: rest, uniform, Taylor-Green (SI units)."""
from __future__ import annotations

import numpy as np


def face_coordinates(layout, x0, dx, d: int):
    """Broadcastable coordinate arrays [m] of the owned faces of component d."""
    lo, shape = layout.owned_face_box(d)
    out = []
    for a in range(3):
        i = np.arange(lo[a], lo[a] + shape[a], dtype=float)
        x = x0[a] + (i if a == d else i + 0.5) * dx[a]
        s = [1, 1, 1]
        s[a] = -1
        out.append(x.reshape(s))
    return out


def cell_coordinates(layout, x0, dx):
    """Broadcastable coordinate arrays [m] of the owned cell centres."""
    lo, shape = layout.owned_cell_box()
    out = []
    for a in range(3):
        x = x0[a] + (np.arange(lo[a], lo[a] + shape[a]) + 0.5) * dx[a]
        s = [1, 1, 1]
        s[a] = -1
        out.append(x.reshape(s))
    return out


def taylor_green(layout, x0, dx, nu: float, t: float, U: float, k: float):
    """Exact Taylor-Green vortex in the x-y plane (coordinates from the lower corner) at time t [s]:
    velocity [m/s] per component on the owned faces (flat) and kinematic pressure [m^2/s^2] on the owned
    cells (flat). u = -U cos kx sin ky e^(-2 nu k^2 t), v = U sin kx cos ky e^(-2 nu k^2 t)."""
    decay = np.exp(-2.0 * nu * k * k * t)
    shapes = [layout.owned_face_box(d)[1] for d in range(3)]
    x, y, _ = face_coordinates(layout, x0, dx, 0)
    u = -U * np.cos(k * (x - x0[0])) * np.sin(k * (y - x0[1])) * decay
    x, y, _ = face_coordinates(layout, x0, dx, 1)
    v = U * np.sin(k * (x - x0[0])) * np.cos(k * (y - x0[1])) * decay
    x, y, _ = cell_coordinates(layout, x0, dx)
    p = -0.25 * U * U * (np.cos(2 * k * (x - x0[0])) + np.cos(2 * k * (y - x0[1]))) * decay ** 2
    p = np.broadcast_to(p, layout.owned_cell_box()[1])
    return ([np.broadcast_to(u, shapes[0]).ravel(), np.broadcast_to(v, shapes[1]).ravel(),
             np.zeros(int(np.prod(shapes[2])))], p.ravel())


def initial_state(spec: dict, face_counts, n_cells: int, length_x: float, exact_taylor_green):
    """(velocity per component, kinematic pressure, Taylor-Green (U, k) or None) from the case's
    `initial_condition`, on face_counts[d] owned faces and n_cells owned cells of any grid.
    exact_taylor_green(t, U, k) -> (velocity, pressure) is the grid's Taylor-Green field; length_x [m]
    gives its default wavenumber 2 pi / length_x. The pressure is non-zero only for Taylor-Green."""
    kind = spec.get("type", "rest")
    if kind == "rest":
        return [np.zeros(n) for n in face_counts], np.zeros(n_cells), None
    if kind == "uniform":
        U = np.asarray(spec.get("velocity", [0.0, 0.0, 0.0]), dtype=float)
        return [np.full(n, U[d]) for d, n in enumerate(face_counts)], np.zeros(n_cells), None
    if kind == "taylor_green":
        U = float(spec.get("amplitude", 1.0))
        k = float(spec.get("wavenumber", 2.0 * np.pi / length_x))
        vel, p = exact_taylor_green(0.0, U, k)
        return vel, p, (U, k)
    raise ValueError(f"initial_condition.type {kind!r}: one of rest, uniform, taylor_green")
