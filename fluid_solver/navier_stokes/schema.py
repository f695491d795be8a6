"""JSON schema of the `fluid` section keys of `solver: navier_stokes` and its semantic checks (plain data;
no heavy imports). The registry's schema and check for the solver (fluid_solver/registry.py).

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


_INLET_PROFILE = {
    "type": "object", "additionalProperties": False, "required": ["x_end", "max_velocity", "walls"],
    "description": "parabolic channel profile u = 4 U_max (y - y0)(y1 - y)/(y1 - y0)^2, v = w = 0, on the x_min "
                   "inflow faces and imposed by direct forcing on the faces with x < x_end every step (an "
                   "entrance zone behind an x_min inflow of the same mean velocity 2 U_max / 3; uniform grids)",
    "properties": {
        "x_end": {"type": "number", "description": "faces with x < x_end [m] are forced to the profile"},
        "max_velocity": {"type": "number", "description": "centre-line velocity U_max [m/s]"},
        "walls": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
                  "description": "y0, y1 [m] of the channel walls (the profile vanishes there)"},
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
        "description": "immersed body: the beam's pipe surface forced by multi-direct forcing; loads (force and "
                       "moment per beam node, with the internal-fluid inertia) go back to the structure",
        "properties": copy.deepcopy(IMMERSED_BOUNDARY_PROPERTIES),
    }
    schema["properties"]["inlet_profile"] = copy.deepcopy(_INLET_PROFILE)
    return schema


def __getattr__(name):
    # SCHEMA is built on first access (PEP 562): importing this module stays free of the IB library
    if name == "SCHEMA":
        value = _schema()
        globals()["SCHEMA"] = value
        return value
    raise AttributeError(name)


#: refinement.vorticity_fraction around a no-slip immersed body by default: |omega| of a Stokes layer
#: decays as exp(-y / delta), so 0.05 of the peak tags about 3 delta (docs/fsi.md "Refinement that follows")
VISCOUS_LAYER_FRACTION = 0.05


def viscous_layer_fraction(config: dict) -> float | None:
    """The effective refinement.vorticity_fraction of a fluid section: its value (0: off), or by default
    VISCOUS_LAYER_FRACTION around a no-slip immersed body (a no-penetration body has no viscous layer to
    follow), None without refinement or body."""
    from ..immersed_boundary.case_setup import immersed_boundary_config

    ref = config.get("refinement") or {}
    fraction = ref.get("vorticity_fraction")
    if fraction is None:
        if (not ref.get("levels") or config.get("immersed_boundary") is None
                or immersed_boundary_config(config)["constraint"] != "no_slip"):
            return None
        fraction = VISCOUS_LAYER_FRACTION
    return float(fraction) if fraction > 0 else None


def effective(fluid: dict) -> dict:
    """{dotted key in the fluid section: the value the solver uses} for the keys whose default (null) is
    resolved from other keys, so a checkpoint or results folder records what ran, not "null"."""
    from ..immersed_boundary.case_setup import immersed_boundary_config

    out = {"refinement.vorticity_fraction": viscous_layer_fraction(fluid)}
    if fluid.get("immersed_boundary") is not None:       # the one place its defaults are resolved
        out.update({f"immersed_boundary.{k}": v for k, v in immersed_boundary_config(fluid).items()})
    return out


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
                and refinement.get("vorticity_threshold") is None and not refinement.get("vorticity_fraction")):
            raise CaseInputError("refinement.levels > 0 refines around the immersed surface, static regions or "
                                 "vorticity: give fluid.immersed_boundary, refinement.regions or "
                                 "refinement.vorticity_threshold or vorticity_fraction", ("fluid", "refinement", "levels"))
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
    _check_inlet_profile(fluid)
    if fluid.get("immersed_boundary") is not None:
        _check_immersed_body(fluid, case["structure"])


def _check_inlet_profile(fluid) -> None:
    """The profile is a uniform-grid option and replaces an x_min inflow of its own mean velocity."""
    from coupler.case import CaseInputError

    inlet = fluid.get("inlet_profile")
    if inlet is None:
        return
    if (fluid.get("refinement") or {}).get("levels", 0) > 0:
        raise CaseInputError("inlet_profile is implemented on uniform grids only (refinement.levels: 0)",
                             ("fluid", "inlet_profile"))
    face = (fluid.get("boundaries") or {}).get("x_min", "wall")
    velocity = face.get("velocity") if isinstance(face, dict) and face.get("type") == "inflow" else None
    mean = 2.0 * inlet["max_velocity"] / 3.0
    if velocity is None or abs(velocity[0] - mean) > 1e-9 * max(abs(mean), 1e-300) or any(velocity[1:]):
        raise CaseInputError(f"inlet_profile needs x_min: {{type: inflow, velocity: [{mean:.6g}, 0, 0]}} "
                             "(the profile's mean velocity, so the zone conserves the flux)",
                             ("fluid", "boundaries", "x_min"))


def _check_immersed_body(fluid, structure) -> None:
    """An immersed body needs a grid that resolves it at least coarsely; the IB projection needs patches."""
    from coupler.case import CaseInputError

    ib = fluid["immersed_boundary"]
    if ib.get("forcing", "projection") == "projection" and ib.get("operator_force_spacing", 1.5) <= 0:
        raise CaseInputError("forcing: projection needs force patches (operator_force_spacing > 0): with one "
                             "force unknown per point its constraint system is singular; set "
                             "operator_force_spacing (default 1.5) or forcing: direct",
                             ("fluid", "immersed_boundary", "operator_force_spacing"))

    diameter = (structure.get("section") or {}).get("outer_diameter")
    if diameter is None:
        return
    from fluid_solver.immersed_boundary.case_setup import finest_spacing

    h = finest_spacing(fluid)
    coating = (structure.get("section") or {}).get("coating") or {}
    outer = float(diameter) + 2.0 * float(coating.get("thickness", 0.0))
    # below ~3 cells per diameter the retracted points (0.3 h each side) and the 3-cell kernels of
    # opposite sides overlap completely: the body is not represented at all
    if outer / h < 3.0:
        raise CaseInputError(f"the grid spacing h = {h:.4g} m gives only {outer / h:.2f} cells per pipe "
                             f"diameter ({outer:.4g} m); the immersed boundary needs at least 3",
                             ("fluid", "base_cells"))
