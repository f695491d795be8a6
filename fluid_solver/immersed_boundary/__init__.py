"""Immersed-boundary library: Lagrangian surfaces of beams, regularised-delta interpolation/spreading as
sparse matrices on a staggered grid, multi-direct forcing, and the beam-surface map (kinematics to the
points, loads back to the beam nodes by its transpose).
See docs/immersed_boundary.md."""
from .body import ImmersedBody
from .forcing import ForcingResult, multi_direct_forcing
from .grid import StaggeredBox
from .kernels import KERNELS, Kernel, get_kernel, peskin4, roma3
from .kinematics import surface_motion
from .loads import (immersed_boundary_loads, internal_fluid_inertia, internal_fluid_inertia_from_acceleration,
                    point_forces_to_nodes)
from .mapping import BeamSurfaceMap, rotate
from .operators import BoxOperators, interpolation_operator
from .stl import read_stl, surface_from_stl, write_stl
from .surface import Surface, generate_surface

__all__ = [
    "ImmersedBody", "BeamSurfaceMap", "ForcingResult", "multi_direct_forcing", "StaggeredBox", "KERNELS", "Kernel", "get_kernel",
    "peskin4", "roma3", "rotate", "surface_motion", "immersed_boundary_loads", "internal_fluid_inertia",
    "point_forces_to_nodes", "internal_fluid_inertia_from_acceleration", "BoxOperators", "interpolation_operator", "read_stl", "surface_from_stl",
    "write_stl", "Surface", "generate_surface",
]
