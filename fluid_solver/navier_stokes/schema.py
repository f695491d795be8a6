"""JSON schema of the `fluid` section keys of `solver: navier_stokes` (plain data; no heavy imports).

The common keys (solver, ranks, density [kg/m3], viscosity [Pa s]) are added by the coupler.
"""

from .amr.regrid import REFINEMENT_PROPERTIES as _REFINEMENT

VECTOR3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}

_FACE = {
    "oneOf": [
        {"enum": ["wall", "slip", "inflow", "outflow", "periodic"]},
        {"type": "object", "additionalProperties": False, "required": ["type"],
         "properties": {"type": {"enum": ["wall", "slip", "inflow", "outflow", "periodic"]},
                        "velocity": dict(VECTOR3, description="wall (tangential, e.g. a moving lid) or inflow "
                                                              "velocity [m/s]")}},
    ],
    "default": "wall",
    "description": "wall (no-slip, optional velocity [m/s]), slip, inflow {velocity [m/s]}, "
                   "outflow (du/dn = 0, p = 0) or periodic (both faces of the axis)",
}

_BASE = {
    "type": "object",
    "required": ["domain", "base_cells"],
    "properties": {
        "domain": {
            "type": "object", "additionalProperties": False, "required": ["lower", "upper"],
            "description": "box of the fluid domain [m]",
            "properties": {"lower": dict(VECTOR3, description="lower corner [m]"),
                           "upper": dict(VECTOR3, description="upper corner [m]")},
        },
        "base_cells": {"type": "array", "items": {"type": "integer", "minimum": 1}, "minItems": 3, "maxItems": 3,
                       "description": "cells of the base level along x, y, z"},
        "boundaries": {
            "type": "object", "additionalProperties": False, "default": {},
            "description": "condition per domain face",
            "properties": {f: _FACE for f in ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")},
        },
        "refinement": {
            "type": "object", "additionalProperties": False, "default": {"levels": 0},
            "description": "structured AMR: levels of refinement (ratio 2, no time subcycling) around the immersed "
                           "surface and the static regions; regridded every regrid_interval steps (docs/amr.md)",
            "properties": _REFINEMENT,
        },
        "advection": {"enum": ["barton", "van_leer", "minmod", "superbee", "central"], "default": "barton",
                      "description": "reconstruction of the advected velocity: barton (monotone, default), "
                                     "TVD limiters van_leer / minmod / superbee, or second-order central"},
        "projection": {"enum": ["incremental", "non_incremental"], "default": "incremental",
                       "description": "pressure-increment projection or Chorin's non-incremental one"},
        "time_scheme": {"enum": ["sbdf2", "sbdf1"], "default": "sbdf2",
                        "description": "SBDF2 (implicit viscous, extrapolated advection; SBDF1 first step) or SBDF1"},
        "max_cfl": {"type": "number", "exclusiveMinimum": 0, "default": 1.0,
                    "description": "advective CFL above which a warning is logged; the step fails above 4x"},
        "body_force": dict(VECTOR3, description="constant volume force per unit mass [m/s^2] in the momentum "
                                                "equation (e.g. to drive a periodic channel); default none"),
        "linear_solvers": {
            "type": "object", "additionalProperties": False, "default": {},
            "description": "PETSc options (every -ksp_* / -pc_* option), added to the defaults",
            "properties": {
                "pressure": {"type": "string", "default": "",
                             "description": "pressure Poisson; default -ksp_type cg -pc_type gamg -ksp_rtol 1e-10"},
                "velocity": {"type": "string", "default": "",
                             "description": "velocity Helmholtz; default -ksp_type cg -pc_type jacobi -ksp_rtol 1e-10"},
            },
        },
        "probes": {
            "type": "array", "default": [],
            "description": "points recorded every step as fluid/probes/<name>/velocity [m/s] and /pressure [Pa]",
            "items": {"type": "object", "additionalProperties": False, "required": ["name", "point"],
                      "properties": {"name": {"type": "string", "pattern": "^[A-Za-z0-9_.-]+$"},
                                     "point": dict(VECTOR3, description="position [m]")}},
        },
        "initial_condition": {
            "type": "object", "additionalProperties": False, "default": {"type": "rest"},
            "description": "rest, uniform {velocity [m/s]} or taylor_green {amplitude [m/s], wavenumber [1/m]}",
            "properties": {
                "type": {"enum": ["rest", "uniform", "taylor_green"], "default": "rest"},
                "velocity": dict(VECTOR3, description="uniform velocity [m/s]"),
                "amplitude": {"type": "number", "description": "Taylor-Green U [m/s] (default 1)"},
                "wavenumber": {"type": "number", "exclusiveMinimum": 0,
                               "description": "Taylor-Green k [1/m] (default 2 pi / domain length in x)"},
            },
        },
    },
}


def _schema() -> dict:
    """The full schema: the keys above plus `immersed_boundary`, whose keys the immersed-boundary library
    defines (fluid_solver.immersed_boundary.case_setup) so the two never disagree."""
    import copy

    from fluid_solver.immersed_boundary.case_setup import IMMERSED_BOUNDARY_PROPERTIES

    schema = copy.deepcopy(_BASE)
    schema["properties"]["immersed_boundary"] = {
        "type": "object", "additionalProperties": False,
        "description": "immersed body around the structure (keys accepted; the forcing is not coupled in "
                       "this version: with a structure the fluid returns zero loads)",
        "properties": copy.deepcopy(IMMERSED_BOUNDARY_PROPERTIES),
    }
    return schema


def __getattr__(name):
    # SCHEMA is built on first access (PEP 562): importing this module stays free of the IB library
    if name == "SCHEMA":
        value = _schema()
        globals()["SCHEMA"] = value
        return value
    raise AttributeError(name)


def check(case) -> None:
    """Semantic checks the schema cannot express (raises coupler.case.CaseInputError)."""
    from coupler.case import CaseInputError

    fluid = case["fluid"]
    lower, upper = fluid["domain"]["lower"], fluid["domain"]["upper"]
    if any(u <= l for l, u in zip(lower, upper)):
        raise CaseInputError(f"domain.upper {upper} must exceed domain.lower {lower} on every axis",
                             ("fluid", "domain", "upper"))
    faces = fluid.get("boundaries", {})
    for axis in "xyz":
        lo = faces.get(f"{axis}_min", "wall")
        hi = faces.get(f"{axis}_max", "wall")
        kind = [f if isinstance(f, str) else f["type"] for f in (lo, hi)]
        if (kind[0] == "periodic") != (kind[1] == "periodic"):
            raise CaseInputError(f"periodic must be set on both {axis}_min and {axis}_max",
                                 ("fluid", "boundaries", f"{axis}_min"))
        for name, f in ((f"{axis}_min", lo), (f"{axis}_max", hi)):
            if (f if isinstance(f, str) else f["type"]) == "inflow" and (isinstance(f, str) or "velocity" not in f):
                raise CaseInputError("inflow needs a velocity: {type: inflow, velocity: [u, v, w]}",
                                     ("fluid", "boundaries", name))
    refinement = fluid.get("refinement", {})
    if refinement.get("levels", 0) > 0:
        for i, region in enumerate(refinement.get("regions", [])):
            if any(not (l <= a < b <= u) for l, a, b, u in zip(lower, region["lower"], region["upper"], upper)):
                raise CaseInputError(f"refinement region {region['lower']} .. {region['upper']} must be a non-empty "
                                     f"box inside the domain", ("fluid", "refinement", "regions", i))
        if (not refinement.get("regions") and fluid.get("immersed_boundary") is None
                and refinement.get("vorticity_threshold") is None):
            raise CaseInputError("refinement.levels > 0 refines around the immersed surface, static regions or "
                                 "vorticity: give fluid.immersed_boundary, refinement.regions or "
                                 "refinement.vorticity_threshold", ("fluid", "refinement", "levels"))
    if fluid["base_cells"][0] < fluid.get("ranks", 1):
        raise CaseInputError(f"{fluid['base_cells'][0]} cells along x cannot be shared by {fluid['ranks']} ranks",
                             ("fluid", "ranks"))
    for i, probe in enumerate(fluid.get("probes", [])):
        if any(not (l <= x <= u) for l, x, u in zip(lower, probe["point"], upper)):
            raise CaseInputError(f"probe {probe['name']!r} at {probe['point']} is outside the domain",
                                 ("fluid", "probes", i, "point"))
    names = [p["name"] for p in fluid.get("probes", [])]
    if len(set(names)) != len(names):
        raise CaseInputError(f"probe names must be unique: {names}", ("fluid", "probes"))
    ic = fluid.get("initial_condition", {})
    if ic.get("type") == "uniform" and "velocity" not in ic:
        raise CaseInputError("initial_condition uniform needs a velocity [m/s]", ("fluid", "initial_condition"))
