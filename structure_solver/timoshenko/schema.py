"""Case-file keys of the `timoshenko` structure (the `structure:` section minus `solver` and `ranks`).

Plain data only at module level (the coupler imports this to validate case files); `check` imports the
geometry lazily to verify that every named point lies on the structure.
"""
from __future__ import annotations

_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}


def _vec3(description: str, default=None) -> dict:
    out = dict(_VEC3, description=description)
    if default is not None:
        out["default"] = default
    return out


def _number_or_vec3(description: str, default) -> dict:
    return {"description": description, "default": default,
            "anyOf": [{"type": "number", "minimum": 0.0},
                      {"type": "array", "items": {"type": "number", "minimum": 0.0}, "minItems": 3, "maxItems": 3}]}


_POINT = _vec3("a point on the structure [m], global axes; it becomes a node of the mesh")

SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["section", "geometry"],
    "properties": {
        "material": {
            "type": "object", "additionalProperties": False, "default": {},
            "description": "linear elastic pipe material (steel)",
            "properties": {
                "youngs_modulus": {"type": "number", "exclusiveMinimum": 0, "default": 2.07e11,
                                   "description": "Young's modulus E [Pa]"},
                "poisson_ratio": {"type": "number", "minimum": 0, "exclusiveMaximum": 0.5, "default": 0.29,
                                  "description": "Poisson's ratio [-]; shear modulus G = E / (2 (1 + nu))"},
                "density": {"type": "number", "exclusiveMinimum": 0, "default": 7850.0,
                            "description": "density of the pipe wall [kg/m3]"},
            },
        },
        "section": {
            "type": "object", "additionalProperties": False,
            "description": "pipe cross-section, uniform along the structure",
            "required": ["outer_diameter"],
            "properties": {
                "outer_diameter": {"type": "number", "exclusiveMinimum": 0,
                                   "description": "outer diameter of the steel tube [m] (without coating)"},
                "inner_diameter": {"type": "number", "minimum": 0, "default": 0.0,
                                   "description": "inner diameter of the steel tube [m]; 0 = solid bar"},
                "shear_coefficient": {"default": "cowper",
                                      "description": "Timoshenko shear coefficient kappa [-]: 'cowper' "
                                                     "(Cowper's hollow circle) or a number",
                                      "anyOf": [{"type": "string", "enum": ["cowper"]},
                                                {"type": "number", "exclusiveMinimum": 0}]},
                "coating": {"type": "object", "additionalProperties": False, "default": {},
                            "description": "coating: adds mass, weight and hydrodynamic diameter, no stiffness",
                            "properties": {
                                "thickness": {"type": "number", "minimum": 0, "default": 0.0,
                                              "description": "coating thickness [m]"},
                                "density": {"type": "number", "minimum": 0, "default": 0.0,
                                            "description": "coating density [kg/m3]"}}},
                "contents_density": {"type": "number", "minimum": 0, "default": 0.0,
                                     "description": "density of what fills the bore [kg/m3] (mass and "
                                                    "weight only, no stiffness, no rotary inertia)"},
            },
        },
        "geometry": {
            "type": "object", "additionalProperties": False,
            "description": "centre line of the pipe",
            "required": ["points"],
            "properties": {
                "points": {"type": "array", "minItems": 2, "items": _vec3("polyline vertex [m]"),
                           "description": "polyline vertices [m], global axes"},
                "element_length": {"type": "number", "exclusiveMinimum": 0, "default": 0.25,
                                   "description": "largest element length [m]"},
                "bend_radius": {"type": "number", "minimum": 0, "default": 0.0,
                                "description": "centre-line radius of the bends replacing the polyline's "
                                               "corners [m]; 0 = sharp corners"},
                "bend_max_angle": {"type": "number", "exclusiveMinimum": 0, "maximum": 90, "default": 15.0,
                                   "description": "largest angle subtended by one element in a bend [deg]"},
                "point_tolerance": {"type": "number", "exclusiveMinimum": 0, "default": 1.0e-3,
                                    "description": "largest distance [m] between a named point (support, "
                                                   "load, probe, mass, floater) and the centre line"},
            },
        },
        "supports": {
            "type": "array", "default": [],
            "description": "linear springs to ground on the node at a point",
            "items": {"type": "object", "additionalProperties": False, "required": ["point"],
                      "properties": {
                          "point": _POINT,
                          "stiffness": _number_or_vec3("translational spring stiffness [N/m], one number "
                                                       "for x, y, z or a 3-vector", 1.0e10),
                          "rotational_stiffness": _number_or_vec3("rotational spring stiffness [N m/rad], "
                                                                  "one number or a 3-vector", 1.0e10)}},
        },
        "point_masses": {
            "type": "array", "default": [],
            "description": "lumped masses (translational inertia and weight, no buoyancy)",
            "items": {"type": "object", "additionalProperties": False, "required": ["point", "mass"],
                      "properties": {"point": _POINT,
                                     "mass": {"type": "number", "minimum": 0, "description": "mass [kg]"}}},
        },
        "buoyancy": {
            "type": "array", "default": [],
            "description": "constant point forces of buoyancy modules (floaters)",
            "items": {"type": "object", "additionalProperties": False, "required": ["point", "force"],
                      "properties": {"point": _POINT,
                                     "force": _vec3("net force of the floater [N], global axes")}},
        },
        "gravity": _vec3("gravitational acceleration [m/s2]; with fluid.density > 0 the weight is the "
                         "submerged weight", [0.0, -9.81, 0.0]),
        "axial_force": {
            "default": 0.0,
            "description": "constant effective axial force in every element for the geometric stiffness: "
                           "a number [N] (tension positive), or the end-cap force of a closed pipe from "
                           "pressures, N = p_i pi D_i^2/4 - p_e pi D_o^2/4",
            "anyOf": [{"type": "number"},
                      {"type": "object", "additionalProperties": False,
                       "properties": {
                           "internal_pressure": {"type": "number", "default": 0.0,
                                                 "description": "pressure in the bore [Pa]"},
                           "external_pressure": {"type": "number", "default": 0.0,
                                                 "description": "pressure outside, on the steel outer "
                                                                "diameter [Pa]"}}}],
        },
        "damping": {
            "type": "object", "additionalProperties": False, "default": {},
            "description": "Rayleigh damping C = mass * M + stiffness * K",
            "properties": {
                "mass": {"type": "number", "minimum": 0, "default": 0.0,
                         "description": "mass-proportional coefficient gamma [1/s]"},
                "stiffness": {"type": "number", "minimum": 0, "default": 0.0,
                              "description": "stiffness-proportional coefficient beta [s]"}},
        },
        "integrator": {"type": "string", "enum": ["newmark", "generalized_alpha", "modal_rkf45"],
                       "default": "newmark",
                       "description": "time integration: newmark (average acceleration), generalized_alpha "
                                      "(Chung-Hulbert), modal_rkf45 (modal state space, Runge-Kutta-Fehlberg)"},
        "generalized_alpha": {
            "type": "object", "additionalProperties": False, "default": {},
            "description": "options of integrator generalized_alpha",
            "properties": {"spectral_radius": {"type": "number", "minimum": 0, "maximum": 1, "default": 0.9,
                                               "description": "high-frequency spectral radius rho_inf [-]; "
                                                              "1 = no numerical dissipation"}}},
        "modal_rkf45": {
            "type": "object", "additionalProperties": False, "default": {},
            "description": "options of integrator modal_rkf45",
            "properties": {
                "modes": {"type": "integer", "minimum": 1, "default": 30,
                          "description": "number of lowest modes kept in the modal state space [-]"},
                "relative_tolerance": {"type": "number", "exclusiveMinimum": 0, "default": 1.0e-6,
                                       "description": "RKF45 local error tolerance per substep, relative to the largest "
                                                      "modal coordinate [-]"},
                "absolute_tolerance": {"type": "number", "exclusiveMinimum": 0, "default": 1.0e-12,
                                       "description": "RKF45 local error tolerance on modal coordinates "
                                                      "[sqrt(kg) m]"}}},
        "modes": {"type": "integer", "minimum": 0, "default": 12,
                  "description": "number of natural modes computed (modes.json at start, `fsi modes`); 0 = none"},
        "loads": {
            "type": "array", "default": [],
            "description": "external time-dependent point forces",
            "items": {"type": "object", "additionalProperties": False,
                      "required": ["name", "type", "point", "force"],
                      "properties": {
                          "name": {"type": "string", "pattern": "^[A-Za-z0-9_.-]+$",
                                   "description": "name; history.h5 gets /loads/<name> (N)"},
                          "type": {"type": "string", "enum": ["impulse", "step", "harmonic"],
                                   "description": "impulse: rectangular pulse of `duration`; step: constant "
                                                  "from `time` on; harmonic: force * sin(2 pi f (t - time) "
                                                  "+ phase) from `time` on"},
                          "point": _POINT,
                          "force": _vec3("force amplitude [N], global axes"),
                          "time": {"type": "number", "minimum": 0, "default": 0.0,
                                   "description": "start time [s]"},
                          "duration": {"type": "number", "minimum": 0, "default": 0.0,
                                       "description": "impulse duration [s]; 0 = one time step"},
                          "frequency": {"type": "number", "minimum": 0, "default": 0.0,
                                        "description": "harmonic frequency [Hz]"},
                          "phase": {"type": "number", "default": 0.0, "description": "harmonic phase [rad]"}}},
        },
        "probes": {
            "type": "array", "default": [],
            "description": "displacement probes; history.h5 gets /probes/<name>/displacement (m, total "
                           "displacement from the undeformed geometry)",
            "items": {"type": "object", "additionalProperties": False, "required": ["name", "point"],
                      "properties": {"name": {"type": "string", "pattern": "^[A-Za-z0-9_.-]+$",
                                              "description": "probe name"},
                                     "point": _POINT}},
        },
    },
}


def check(case) -> None:
    """Semantic checks beyond the schema (the coupler calls this after validation): every named point must lie
    on the structure. Raises `coupler.case.CaseInputError` naming the key."""
    from coupler.case import CaseInputError

    from structure_solver.timoshenko.errors import StructureInputError
    from structure_solver.timoshenko.model import Beam

    data = case.data if hasattr(case, "data") else case
    try:
        Beam.from_case(data, assemble=False)
    except StructureInputError as exc:
        raise CaseInputError(str(exc), ("structure",) + tuple(exc.key_path)) from None
