"""The parabolic inlet profile: a boundary option of the x_min inflow (`fluid.inlet_profile`).

    inlet_profile: {x_end: 0.0, max_velocity: 1.5, walls: [0.0, 0.41]}

u = 4 U_max (y - y0)(y1 - y) / (y1 - y0)^2, v = w = 0. Two parts, both on the uniform grid:

* the boundary: the x_min inflow faces take the profile as their Dirichlet value, and the first interior
  faces the matching boundary vector of the implicit Laplacian (the eliminated boundary column). Without it
  the uniform inflow face and the parabolic zone behind it disagree cell by cell and the projection spreads
  the mismatch through the channel (measured: 0.5 m/s off the parabola at x = 0.05 m);
* the entrance zone: the faces with x < x_end are set to the profile every step, after the viscous
  predictor. The explicit advection still fills its ghosts from the uniform inflow value (the case's
  x_min velocity, the profile's mean 2 U_max / 3: schema.check); the zone absorbs that.
"""
from __future__ import annotations

import numpy as np


class InletProfile:
    def __init__(self, x_end: float, max_velocity: float, walls):
        self.x_end = float(x_end)                          # m
        self.max_velocity = float(max_velocity)            # m/s
        self.y0, self.y1 = (float(v) for v in walls)       # m

    @classmethod
    def from_config(cls, config: dict):
        """The profile of a fluid section, or None without `inlet_profile`."""
        spec = config.get("inlet_profile")
        return None if spec is None else cls(spec["x_end"], spec["max_velocity"], spec["walls"])

    @property
    def mean_velocity(self) -> float:
        """2 U_max / 3 [m/s]: the flux of the profile, the uniform inflow velocity it replaces."""
        return 2.0 * self.max_velocity / 3.0

    def velocity(self, y):
        """u [m/s] of the profile at y [m]."""
        return 4.0 * self.max_velocity * (y - self.y0) * (self.y1 - y) / (self.y1 - self.y0) ** 2

    def boundary_rows(self, x, y, x0: float, dx: float, values: np.ndarray, b: np.ndarray):
        """(values, b) of the u faces (x, y broadcastable [m], shape of `values`): the Dirichlet values
        on the inflow faces (x = x0) and the Laplacian's boundary vector b [m/s^3 / (m^2/s)] on the faces
        next to them (x = x0 + dx) with the profile in place of the uniform inflow value."""
        shape = values.shape
        x = np.broadcast_to(x, shape)
        profile = np.broadcast_to(self.velocity(y), shape)
        tol = 1e-9 * dx
        values = np.array(values, dtype=float)
        inflow = np.abs(x - x0) < tol
        values[inflow] = profile[inflow]
        b = np.array(b, dtype=float)
        neighbour = np.abs(x - (x0 + dx)) < tol
        b[neighbour] += (profile[neighbour] - self.mean_velocity) / dx ** 2
        return values, b

    def force_zone(self, arrays, coordinates, frozen) -> None:
        """Set the faces of the entrance zone x < x_end to the profile (u) and to 0 (v, w), in place;
        arrays[d]: writable face arrays, coordinates[d]: their broadcastable (x, y, z) [m], frozen[d]:
        the Dirichlet faces (left alone)."""
        for d in range(3):
            x, y, _ = coordinates[d]
            zone = np.broadcast_to(x < self.x_end, arrays[d].shape) & ~frozen[d]
            target = 0.0
            if d == 0:
                target = self.velocity(np.broadcast_to(y, arrays[d].shape))[zone]
            arrays[d][zone] = target
