"""Boundary conditions per domain face and the ghost-cell rules they imply.

A face (`x_min` ... `z_max`) is `wall` (no-slip, optional wall velocity [m/s]: a moving lid), `slip`
(no penetration, no shear), `inflow` (prescribed velocity [m/s]), `outflow` (du/dn = 0, p = 0) or
`periodic` (both faces of the axis). For each velocity component and face this module derives whether the
component is Dirichlet (with its value) or Neumann there, and for the pressure whether p = 0 (outflow)
or dp/dn = 0. The same rules fill the ghost layers of padded patch arrays for the explicit terms and
build the implicit matrices (operators.py), so both see one boundary treatment.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FACE_NAMES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
BC_TYPES = ("wall", "slip", "inflow", "outflow", "periodic")


@dataclass(frozen=True)
class FaceBC:
    kind: str                 # one of BC_TYPES
    velocity: tuple = (0.0, 0.0, 0.0)   # m/s, wall or inflow velocity

    def component(self, d: int, axis: int) -> tuple[str, float]:
        """(`dirichlet` | `neumann` | `periodic`, value [m/s]) for velocity component d on this face,
        which is normal to `axis`."""
        if self.kind == "periodic":
            return "periodic", 0.0
        if self.kind in ("wall", "inflow"):
            return "dirichlet", float(self.velocity[d])
        if self.kind == "slip":
            return ("dirichlet", 0.0) if d == axis else ("neumann", 0.0)
        return "neumann", 0.0      # outflow

    @property
    def pressure_dirichlet(self) -> bool:
        return self.kind == "outflow"


class Boundaries:
    """The six faces' conditions, indexed as bc[axis][side] with side 0 = min, 1 = max."""

    def __init__(self, spec: dict):
        faces = {}
        for name in FACE_NAMES:
            raw = spec.get(name, "wall")
            if isinstance(raw, str):
                kind, vel = raw, (0.0, 0.0, 0.0)
            else:
                kind = raw["type"]
                vel = tuple(float(v) for v in raw.get("velocity", (0.0, 0.0, 0.0)))
            if kind not in BC_TYPES:
                raise ValueError(f"boundary {name}: unknown type {kind!r} (one of {BC_TYPES})")
            if kind == "inflow" and not isinstance(raw, dict):
                raise ValueError(f"boundary {name}: inflow needs a velocity: {{type: inflow, velocity: [u, v, w]}}")
            faces[name] = FaceBC(kind, vel)
        unknown = set(spec) - set(FACE_NAMES)
        if unknown:
            raise ValueError(f"unknown boundary face(s) {sorted(unknown)}; faces are {FACE_NAMES}")
        self.faces = faces
        self.bc = [[faces[FACE_NAMES[2 * a]], faces[FACE_NAMES[2 * a + 1]]] for a in range(3)]
        self.periodic = tuple(self.bc[a][0].kind == "periodic" for a in range(3))
        for a in range(3):
            if (self.bc[a][0].kind == "periodic") != (self.bc[a][1].kind == "periodic"):
                raise ValueError(f"periodic must be set on both {FACE_NAMES[2*a]} and {FACE_NAMES[2*a+1]}")

    @property
    def pressure_has_null_space(self) -> bool:
        """True when no face fixes the pressure level (no outflow): the Poisson matrix is singular."""
        return not any(bc.pressure_dirichlet for side in self.bc for bc in side)


def fill_ghosts(arr: np.ndarray, d: int, bounds: Boundaries, touches, g: int) -> None:
    """Overwrite the `g` ghost layers of the padded array of velocity component d on the physical,
    non-periodic domain faces the patch touches (`touches[axis][side]`), in place.

    Tangential to a face the unknowns are at cell centres, so Dirichlet value w gives the odd mirror
    ghost = 2w - interior (the wall value sits half a cell out); normal to it the unknown sits on the
    face itself, so the boundary face is set to w and the ghosts mirror about it. Neumann mirrors evenly
    (tangential) or extrapolates the boundary face value (normal, outflow).
    """
    for axis in range(3):
        if bounds.periodic[axis]:
            continue
        n = arr.shape[axis] - 2 * g            # interior points along axis (faces if axis == d)
        for side in (0, 1):
            if not touches[axis][side]:
                continue
            kind, value = bounds.bc[axis][side].component(d, axis)

            def sl(i):
                s = [slice(None)] * 3
                s[axis] = i
                return tuple(s)

            if axis != d:
                for k in range(g):
                    ghost = g - 1 - k if side == 0 else g + n + k
                    mirror = g + k if side == 0 else g + n - 1 - k
                    arr[sl(ghost)] = (2.0 * value - arr[sl(mirror)]) if kind == "dirichlet" else arr[sl(mirror)]
            else:
                face = g if side == 0 else g + n - 1
                step = 1 if side == 0 else -1
                if kind == "dirichlet":
                    arr[sl(face)] = value
                for k in range(g):
                    ghost = face - step * (k + 1)
                    if kind == "dirichlet":
                        arr[sl(ghost)] = 2.0 * value - arr[sl(face + step * (k + 1))]
                    else:
                        arr[sl(ghost)] = arr[sl(face)]
