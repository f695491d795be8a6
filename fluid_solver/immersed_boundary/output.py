"""ParaView output of the Lagrangian points: one VTU file per output step (the points move, so a fixed-mesh
time series does not fit). Point data: velocity [m/s], force on the body [N] per point, area [m^2]."""
from __future__ import annotations

import numpy as np


def write_points_vtu(path, positions: np.ndarray, point_data: dict[str, np.ndarray]) -> None:
    """Write points (m, 3) [m] as VTU vertices with the given per-point arrays ((m,) or (m, k))."""
    import meshio

    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    cells = [("vertex", np.arange(positions.shape[0], dtype=np.int64).reshape(-1, 1))]
    data = {name: np.asarray(values, dtype=np.float64) for name, values in point_data.items()}
    meshio.write_points_cells(str(path), positions, cells, point_data=data, file_format="vtu")


def write_body_vtu(path, body, density: float) -> None:
    """The points of an `ImmersedBody` after its last forcing: velocity, force on the body
    (-rho F_L dV_L) [N] and area weight [m^2]."""
    data = {"velocity": body.velocities, "area": body.surface.area}
    if body.last_result is not None:
        data["force"] = -density * body.last_result.lagrangian_force * body.operators.lagrangian_volume[:, None]
    write_points_vtu(path, body.positions, data)
