"""Beam kinematics -> positions, velocities and normals of the Lagrangian surface points.

The map itself, with its shape functions and its transpose, is `mapping.BeamSurfaceMap`; these functions
are its kinematics half for callers that hold a surface and an interface rather than a map.
"""
from __future__ import annotations

import numpy as np

from .mapping import BeamSurfaceMap, rotate

__all__ = ["rotate", "node_positions", "surface_motion", "surface_normals"]


def node_positions(interface, kinematics: np.ndarray) -> np.ndarray:
    """(n, 3) deformed beam-node positions [m]."""
    return BeamSurfaceMap(interface).node_positions(kinematics)


def surface_motion(surface, interface, kinematics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m, 3) [m] and velocities (m, 3) [m/s] of the surface points for node kinematics (n, 12)."""
    return BeamSurfaceMap(interface, surface).point_motion(kinematics)


def surface_normals(surface, interface, kinematics: np.ndarray) -> np.ndarray:
    """(m, 3) outward unit normals of the points in the deformed configuration (rotated with the section)."""
    return BeamSurfaceMap(interface, surface).point_normals(kinematics)
