"""From a case's `fluid` section to an immersed body: the keys of `fluid.immersed_boundary`, the surface
spacing, and the surface itself (used by the Navier-Stokes participant and by `fsi surface CASE -o X.stl`).

Keys (all optional; `IMMERSED_BOUNDARY_PROPERTIES` is the JSON-schema fragment for the fluid schema):
  surface            "generated" (tube around the beam) or an STL path relative to the case file
  forcing            "projection" (the IB projection) | "direct" (multi-direct forcing)
  forcing_iterations N_f of multi-direct forcing
  kernel             "roma3" | "peskin4" | "hat2"
  retraction         Breugem's inward retraction of the points, in finest-level grid spacings
                     (default 0.4 no_slip, 0.3 no_penetration; 0.3 for no_slip with the hat2 kernel)
  spacing            Lagrangian point spacing, in finest-level grid spacings (1.0)
  constraint         "no_slip" | "no_penetration" (free slip: force the normal velocity only)
  layer_correction   "auto" | "none" | a: the thin Stokes layer's wall-shear correction (layer_correction.py)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

IMMERSED_BOUNDARY_PROPERTIES = {
    "surface": {"type": "string", "default": "generated",
                "description": "'generated' from the beam's cross-sections, or an STL file [m] (relative to the case)"},
    "forcing": {"enum": ["projection", "direct"], "default": "projection",
                "description": "projection: the IB projection, forces and pressure solved together so the "
                               "velocity after the step meets the constraint (projection_rtol); direct: "
                               "multi-direct forcing before the projection (forcing_iterations), whose slip "
                               "after the step grows with nu dt/h^2 (docs/fsi.md)"},
    "projection_rtol": {"type": ["number", "null"], "exclusiveMinimum": 0.0, "maximum": 0.1, "default": None,
                        "description": "forcing projection: the constraint's residual after the step, relative "
                                       "to the points' velocity scale (patch means, weighted RMS); default "
                                       "(null) 1e-3, and in an implicit coupling 1e-2 x its tightest relative "
                                       "force/moment limit (the fluid's response must be smooth at the "
                                       "coupling's tolerance, docs/fsi.md)"},
    "projection_max_iterations": {"type": "integer", "minimum": 1, "default": 200,
                                  "description": "forcing projection: Krylov iterations per step (one "
                                                 "pressure solve each)"},
    "projection_deflation": {"type": ["boolean", "null"], "default": None,
                             "description": "on a refined grid (GMRES), the IB projection and the added-mass "
                                            "operator deflate the breathing modes, one per beam node (one "
                                            "pressure solve each per grid); default (null) true for "
                                            "no_penetration (the spool: 28 instead of 106 iterations), false "
                                            "for no_slip (the Stokes cylinder on 1 level: 10-18 instead of "
                                            "5.4 per step; docs/fsi.md)"},
    "projection_local_radius": {"type": ["integer", "null"], "minimum": 0, "maximum": 4, "default": None,
                                "description": "with the deflation, the IB projection and the added-mass "
                                               "operator precondition GMRES with the two-level method: the "
                                               "couplings between force patches up to this many lattice cubes "
                                               "apart, probed with (2 r + 1)^3 pressure solves per grid "
                                               "(docs/fsi.md); 0: the deflation alone; default (null) 2 where "
                                               "the deflation is on (the seed spool's first try of a step: "
                                               "7.3 GMRES iterations instead of 26.8), else 0"},
    "forcing_iterations": {"type": "integer", "minimum": 1, "default": 3,
                           "description": "forcing direct: multi-direct-forcing iterations per time step"},
    "kernel": {"enum": ["roma3", "peskin4", "hat2"], "default": "roma3",
               "description": "regularised delta: roma3 (3 points per axis; the verified default), peskin4 "
                              "(4), hat2 (the linear hat, 2; its no-slip figures in docs/fsi.md predate the "
                              "layer correction, at an RMS point slip of 1-5 %)"},
    "retraction": {"type": ["number", "null"], "minimum": 0.0, "default": None,
                   "description": "Breugem's inward retraction of the Lagrangian points, in grid spacings h "
                                  "of the finest level (0 = points on the surface); default (null) 0.4 for "
                                  "no_slip (0.3 with kernel hat2), 0.3 for no_penetration: where each "
                                  "constraint's effective surface meets the body (docs/fsi.md, "
                                  "docs/wet_modes.md)"},
    "spacing": {"type": "number", "exclusiveMinimum": 0.0, "default": 1.0,
                "description": "distance between Lagrangian points, in grid spacings h of the finest level"},
    "constraint": {"enum": ["no_slip", "no_penetration"], "default": "no_slip",
                   "description": "no_slip: force all velocity components; no_penetration: only the normal one"},
    "layer_correction": {"anyOf": [{"enum": ["auto", "none"]}, {"type": "number", "minimum": 0.0}],
                         "default": "auto",
                         "description": "no_slip with forcing projection: the tangential point forces corrected "
                                        "for the second-order error of a thin unsteady viscous layer, "
                                        "F - a (h^2/nu) dF/dt (low-passed above the frequency of a 0.5 h "
                                        "layer); auto: the kernel's a from the one-dimensional discrete "
                                        "Stokes layer (roma3 0.074, peskin4 0.100, hat2 0.085); none: "
                                        "uncorrected; a number: that a. The Stokes cylinder's damping at "
                                        "delta = 1.28 h, D/h = 16: -4.5 % instead of -13 % (docs/fsi.md)"},
    "operator_rtol": {"type": "number", "exclusiveMinimum": 0.0, "maximum": 0.1, "default": 1.0e-4,
                      "description": "added-mass operator (`fsi modes --wet`, the IQN-ILS Jacobian): relative "
                                     "residual of the impulsive projection's constraints (the normal "
                                     "equations' with operator_force_spacing 0)"},
    "operator_max_iterations": {"type": "integer", "minimum": 1, "default": 500,
                                "description": "added-mass operator: CG iterations per right-hand side (one pressure solve each; CGLS with two when operator_force_spacing is 0)"},
    "operator_force_spacing": {"type": "number", "minimum": 0, "default": 1.5,
                               "description": "added-mass operator and forcing projection: side of the patches "
                                              "of Lagrangian points that share one force unknown, in "
                                              "finest-level grid spacings h (the constraints stay at every "
                                              "point); 0: one unknown per point"},
    "viscous_forcing": {"enum": ["implicit", "explicit"], "default": "implicit",
                        "description": "implicit: the force's velocity change goes through the implicit "
                                       "viscous operator (the force is part of the viscous step); explicit: "
                                       "added to u* after the viscous step, which leaves an O(nu dt/h^2) "
                                       "splitting error in the forces (docs/fsi.md)"},
}

_DEFAULTS = {key: spec["default"] for key, spec in IMMERSED_BOUNDARY_PROPERTIES.items()}
#: the retraction [h] at which the measured added mass meets the exact one: no_slip with the IB projection and
#: its layer correction, the Stokes cylinder at D/h = 16 in an unbounded fluid (C_a -1.9 % at 0.45 h, -0.8 % at
#: 0.4 h for beta = 20; +0.4 % at 0.4 h for beta = 50: docs/fsi.md; the 8 D box's confinement, +2 %, had put
#: it at 0.5 h); no_penetration, the
#: impulsive (potential-flow) added mass of the sphere and the cylinder (docs/wet_modes.md); with the linear
#: hat kernel the no_slip surface lies nearer the points (the Stokes cylinder at D/h = 16, beta = 20: C_a
#: +1.1 % at 0.3 h, -1.5 % at 0.35 h, -3.0 % at 0.4 h; docs/fsi.md). Keyed by (constraint, kernel); a
#: kernel not listed takes its constraint's entry under None
RETRACTION_DEFAULT_H = {("no_slip", None): 0.4, ("no_penetration", None): 0.3, ("no_slip", "hat2"): 0.3}
#: the two-level preconditioner's local radius [lattice cubes] where the deflation is on (ib_local_operator.py:
#: radius 1 gave 17 iterations, 2 gave 8 at 125 probes, 3 gave 7 at 343 on the seed spool's first try)
LOCAL_RADIUS_DEFAULT = 2


def immersed_boundary_config(fluid: dict) -> dict:
    """The `immersed_boundary` keys of a fluid section with defaults filled in."""
    config = dict(_DEFAULTS)
    config.update(fluid.get("immersed_boundary") or {})
    if config.get("retraction") is None:
        constraint = config["constraint"] if (config["constraint"], None) in RETRACTION_DEFAULT_H else "no_slip"
        config["retraction"] = RETRACTION_DEFAULT_H.get((constraint, config["kernel"]),
                                                        RETRACTION_DEFAULT_H[(constraint, None)])
    if config.get("projection_deflation") is None:
        config["projection_deflation"] = config.get("constraint") == "no_penetration"
    if config.get("projection_local_radius") is None:
        config["projection_local_radius"] = LOCAL_RADIUS_DEFAULT if config["projection_deflation"] else 0
    unknown = set(config) - set(_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown immersed_boundary keys {sorted(unknown)}")
    return config


def finest_spacing(fluid: dict) -> float:
    """Grid spacing h [m] of the finest level: the smallest base spacing / 2^levels (refinement ratio 2),
    the level that surrounds the body."""
    lower = np.asarray(fluid["domain"]["lower"], dtype=np.float64)
    upper = np.asarray(fluid["domain"]["upper"], dtype=np.float64)
    cells = np.asarray(fluid["base_cells"], dtype=np.float64)
    levels = int((fluid.get("refinement") or {}).get("levels", 0))
    return float(np.min((upper - lower) / cells) / 2**levels)


def periodic_axes(fluid: dict) -> np.ndarray:
    """(3,) bool: axes whose min face is periodic (the case check makes min and max agree)."""
    faces = fluid.get("boundaries") or {}
    out = []
    for axis in "xyz":
        face = faces.get(f"{axis}_min", "wall")
        kind = face.get("type") if isinstance(face, dict) else face
        out.append(kind == "periodic")
    return np.array(out)


#: points per smallest outer diameter when the case has no Navier-Stokes grid to take h from
DEFAULT_POINTS_PER_DIAMETER = 16


def surface_for_case(fluid: dict, interface, case_dir=".", grid_spacing: float | None = None):
    """The Lagrangian surface a case's fluid would use (`fsi surface CASE -o spool.stl` writes it).

    grid_spacing: h [m] to use instead of the case's finest level; when the fluid section has no grid
    (e.g. a strip-theory case), h = min(outer diameter) / 16."""
    from .stl import surface_from_stl
    from .surface import generate_surface

    config = immersed_boundary_config(fluid)
    if grid_spacing is not None:
        h = float(grid_spacing)
    elif "domain" in fluid and "base_cells" in fluid:
        h = finest_spacing(fluid)
    else:
        h = float(np.min(interface.outer_diameters)) / DEFAULT_POINTS_PER_DIAMETER
    spacing = config["spacing"] * h
    retraction = config["retraction"] * h
    if config["surface"] == "generated":
        domain = fluid.get("domain") or {}
        return generate_surface(interface, spacing, retraction=retraction, domain_lower=domain.get("lower"),
                                domain_upper=domain.get("upper"), periodic=periodic_axes(fluid))
    path = Path(config["surface"])
    if not path.is_absolute():
        path = Path(case_dir) / path
    return surface_from_stl(path, interface, spacing=spacing, retraction=retraction)


def body_for_case(fluid: dict, interface, box, case_dir=".", comm=None, layout: str = "owned"):
    """An `ImmersedBody` on this rank's `box` configured by the case (layout "owned" matches solvers that
    store each face once per rank)."""
    from .body import ImmersedBody

    config = immersed_boundary_config(fluid)
    surface = surface_for_case(fluid, interface, case_dir)
    return ImmersedBody(interface, surface, box, config["kernel"], config["forcing_iterations"], comm=comm,
                        layout=layout, constraint=config["constraint"])
