"""An immersed beam in a fluid box: surface + kinematics + operators + forcing + loads in one object.

This is what the Navier-Stokes solver holds. Per coupling iteration:

    body.move(kinematics_new)                      # points follow the beam; operators rebuilt if they moved
    result = body.force((u, v, w), dt)             # in the projection's body-forcing callback, on u*
    loads = body.loads(density, kinematics_old, kinematics_new, dt)   # (n, 6) for the coupler

`result.force_density` (m/s^2) is the accumulated Eulerian forcing for the projection step.
"""
from __future__ import annotations

import numpy as np

from .forcing import ForcingResult, multi_direct_forcing
from .grid import StaggeredBox
from .kernels import get_kernel
from .mapping import BeamSurfaceMap
from .loads import immersed_boundary_loads, internal_fluid_inertia, internal_fluid_inertia_from_acceleration
from .operators import BoxOperators, remap_faces


class ImmersedBody:
    """surface: `Surface`; interface: InterfaceDescription; box: the `StaggeredBox` of this rank;
    kernel: "roma3" | "peskin4"; forcing_iterations: N_f; comm: the fluid communicator (None = serial);
    layout: "box" (face arrays of the whole box, grid convention) or "owned" (only the faces this rank owns,
    as stored in the Navier-Stokes solver's PETSc vectors), see BoxOperators.build;
    constraint: "no_slip" (force all velocity components, the standard IB) or "no_penetration" (force only
    the normal component: free slip, for the inviscid, high-Stokes-number limit)."""

    def __init__(self, interface, surface, box: StaggeredBox, kernel="roma3", forcing_iterations: int = 3,
                 comm=None, layout: str = "box", constraint: str = "no_slip"):
        self.interface = interface
        self.surface = surface
        self.interface_map = BeamSurfaceMap(interface, surface)
        self.box = box
        self.kernel = get_kernel(kernel)
        self.forcing_iterations = int(forcing_iterations)
        self.comm = comm
        self.layout = layout
        if constraint not in ("no_slip", "no_penetration"):
            raise ValueError(f"unknown immersed-boundary constraint {constraint!r} (no_slip | no_penetration)")
        self.constraint = constraint
        self.normals = None
        self.positions = None
        self.velocities = None
        self.operators: BoxOperators | None = None
        self.operator_builds = 0          # J, S made for new positions (refilled or assembled)
        self.operator_assemblies = 0      # of which assembled from scratch (a stencil moved, a new grid)
        self.last_result: ForcingResult | None = None
        # optional (to_unknown, n) per component: the solver's own face numbering (operators.remap_faces),
        # e.g. the finest level of a refined grid (`place_on` after a regrid)
        self.face_map = None

    def place_on(self, box: StaggeredBox, face_map=None) -> None:
        """Use a new grid (after a regrid): its box (the finest level, whose spacing sets dV_L = dA_L h)
        and face numbering; the operators are rebuilt on the next `move`."""
        self.box = box
        self.face_map = face_map
        self.operators = None

    def _inside_domain(self, positions: np.ndarray) -> np.ndarray:
        """(m,) 1.0 for points inside the domain along non-periodic axes, else 0.0 (they cannot be forced)."""
        lower = self.box.x0
        upper = self.box.x0 + self.box.domain_cells * self.box.dx
        inside = np.ones(positions.shape[0], dtype=bool)
        for a in range(3):
            if not self.box.periodic[a]:
                inside &= (positions[:, a] >= lower[a]) & (positions[:, a] <= upper[a])
        return inside.astype(np.float64)

    def rest_positions(self) -> np.ndarray:
        """(m, 3) the points [m] with the beam undeformed: what force patches are assigned by, so that a
        restart, a regrid and every operator made on the body share them."""
        return self.interface_map.point_motion(np.zeros((self.interface.n_nodes, 12)))[0]

    def move(self, kinematics: np.ndarray) -> None:
        """Place the points for node kinematics (n, 12); rebuild J and S only if a point moved (refill
        their weights only if every point stayed within its stencils)."""
        positions, velocities = self.interface_map.point_motion(kinematics)
        self.velocities = velocities
        if self.constraint == "no_penetration":
            self.normals = self.interface_map.point_normals(kinematics)
        if self.operators is None or not np.array_equal(positions, self.positions):
            self.positions = positions
            # points that stayed within their stencils (a coupling iteration moves them by far less than
            # h): only the weights change; the full assembly (with the remap onto a refined grid's face
            # numbering, the costly part) only when a stencil moved
            moved = None if self.operators is None else self.operators.moved(positions)
            if moved is not None:
                self.operators = moved
            else:
                self.operators = BoxOperators.build(self.box, positions, self.surface.area, self.kernel,
                                                    self.layout, spreading=self.face_map is None)
                if self.face_map is not None:
                    self.operators = remap_faces(self.operators, self.face_map)
                self.operator_assemblies += 1
            self.inside = self._inside_domain(positions)
            self.operator_builds += 1

    def force(self, velocities, dt: float, frozen=None, velocity_update=None) -> ForcingResult:
        """Multi-direct forcing of the face velocities (u, v, w) of the box towards the point velocities;
        `frozen`: per-component masks of faces not to touch (Dirichlet walls); `velocity_update`: see
        `multi_direct_forcing`."""
        if self.operators is None:
            raise RuntimeError("ImmersedBody.move(kinematics) must be called before force()")
        self.last_result = multi_direct_forcing(velocities, dt, self.operators, self.velocities,
                                                self.forcing_iterations, comm=self.comm, weights=self.inside,
                                                normals=self.normals, frozen=frozen,
                                                velocity_update=velocity_update)
        return self.last_result

    def loads(self, density: float, kinematics_old: np.ndarray, kinematics_new: np.ndarray, dt: float,
              acceleration: np.ndarray | None = None, lagrangian_force: np.ndarray | None = None) -> np.ndarray:
        """(n, 6) force [N] and moment [N m] of the fluid on the beam nodes for the last forcing:
        -rho sum F_L dV_L mapped to the nodes, plus the internal-fluid inertia correction, with the node
        accelerations (n, 6) given, or else (kinematics_new - kinematics_old) / dt; lagrangian_force: (m, 3)
        [m/s^2] to map instead of the last forcing's (a corrected one, layer_correction.py)."""
        if self.last_result is None:
            raise RuntimeError("no forcing has been applied yet")
        if lagrangian_force is None:
            lagrangian_force = self.last_result.lagrangian_force
        ib = immersed_boundary_loads(lagrangian_force, self.operators.lagrangian_volume,
                                     density, self.positions, self.surface, self.interface, kinematics_new)
        if acceleration is not None:
            return ib + internal_fluid_inertia_from_acceleration(self.interface, kinematics_new, acceleration,
                                                                 density, self.constraint)
        return ib + internal_fluid_inertia(self.interface, kinematics_old, kinematics_new, dt, density,
                                           self.constraint)
