"""JSON schemas of the case file's common sections (docs/design.md §4). Solver-specific keys come from the
solver packages (see coupler/registry.py)."""
from __future__ import annotations

from coupler import registry

NUMBER = {"type": "number"}
POSITIVE = {"type": "number", "exclusiveMinimum": 0}
VECTOR3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}

FLUID_DENSITY = {"type": "number", "minimum": 0, "default": 1025.0,
                 "description": "fluid density [kg/m3] (sea water 1025; 0 = vacuum)"}
FLUID_VISCOSITY = {"type": "number", "minimum": 0, "default": 1.62e-3,
                   "description": "dynamic viscosity [Pa s] (sea water 1.62e-3)"}

KINEMATIC_DATA = ["displacement", "rotation", "velocity", "angular_velocity"]
LOAD_DATA = ["force", "moment"]

CONVERGENCE_MEASURE = {
    "type": "object",
    "additionalProperties": False,
    "required": ["data"],
    "anyOf": [{"required": ["relative"]}, {"required": ["absolute"]}],
    "properties": {
        "data": {"enum": LOAD_DATA + KINEMATIC_DATA,
                 "description": "interface data the measure watches: loads change between iterations, "
                                "kinematics residual x~_k - x_k"},
        "relative": {"type": "number", "exclusiveMinimum": 0, "maximum": 1,
                     "description": "holds when |delta| <= relative * |x_new| (L2 over all interface nodes)"},
        "absolute": {"type": "number", "minimum": 0,
                     "description": "holds when |delta| <= absolute (L2, in the data's SI unit)"},
    },
}

INITIAL_RELAXATION = {"type": "number", "exclusiveMinimum": 0, "maximum": 2, "default": 0.5,
                      "description": "omega_0 (aitken: first iteration of a step uses min(omega_0, |omega_prev|); "
                                     "constant: the factor; iqn-ils: first iteration of the first step)"}

#: The keys each acceleration method takes besides `method`: a key of another method is an input error.
ACCELERATION_KEYS = {
    "none": {},
    "constant": {"initial_relaxation": INITIAL_RELAXATION},
    "aitken": {"initial_relaxation": INITIAL_RELAXATION},
    "iqn-ils": {
        "initial_relaxation": INITIAL_RELAXATION,
        "reused_steps": {"type": "integer", "minimum": 0, "maximum": 100, "default": 8,
                         "description": "iqn-ils: past steps whose iterations stay in V and W"},
        "filter": {"enum": ["qr1", "qr2", "none"], "default": "qr2",
                   "description": "iqn-ils: drop nearly dependent columns of V (preCICE's QR1/QR2)"},
        "filter_limit": {"type": "number", "exclusiveMinimum": 0, "maximum": 1, "default": 1.0e-3,
                         "description": "iqn-ils: filter threshold"},
        "initial_jacobian": {"enum": ["none", "added_mass", "fluid_step"], "default": "none",
                             "description": "iqn-ils: none relaxes the residual outside the secants' span by "
                                            "initial_relaxation; added_mass gives it a Newton step with the "
                                            "Jacobian the fluid's added-mass operator implies, fluid_step with "
                                            "the fluid's step response measured on the same modes at the first "
                                            "step (the structure, and for added_mass the fluid, must support "
                                            "it; docs/design.md §6.4)"},
        "added_mass_modes": {"type": "integer", "minimum": 1, "maximum": 1000, "default": 40,
                             "description": "iqn-ils with initial_jacobian added_mass: vacuum modes on which "
                                            "the fluid's operator is sampled at start (one added-mass solve "
                                            "each)"},
    },
}

ACCELERATION_METHOD = {"enum": sorted(ACCELERATION_KEYS), "default": "aitken",
                       "description": "how the next iterate is formed from the residual; the other keys of "
                                      "this section depend on it"}


def acceleration_schema(method: str) -> dict:
    """The acceleration section of one method (an unknown method keeps only `method`, whose enum reports it)."""
    return {"type": "object", "additionalProperties": False, "default": {},
            "description": "a method takes only its own keys: " + "; ".join(
                f"{m}: {', '.join(keys) or 'none'}" for m, keys in ACCELERATION_KEYS.items()),
            "properties": {"method": ACCELERATION_METHOD, **ACCELERATION_KEYS.get(method, {})}}


#: Every method's keys together: what the key reference documents; a case is validated against its own
#: method's section (`select_acceleration`).
ACCELERATION_ALL_METHODS = acceleration_schema("")
for _keys in ACCELERATION_KEYS.values():
    ACCELERATION_ALL_METHODS["properties"].update(_keys)


def select_acceleration(schema: dict, data: dict, error) -> None:
    """Put the section of the case's acceleration method into `schema` (the case schema); a key that
    belongs only to other methods is an input error naming it. `error(key_path, message)` builds it."""
    coupling = data.get("coupling", {})
    spec = coupling.get("acceleration", {}) if isinstance(coupling, dict) else None
    if not isinstance(spec, dict):
        return                 # ill-typed: the schema reports it
    method = spec.get("method", ACCELERATION_METHOD["default"])
    if method not in ACCELERATION_KEYS:
        return                 # the enum of `method` reports it, with a hint
    own = ACCELERATION_KEYS[method]
    for key in spec:
        owners = [m for m, keys in ACCELERATION_KEYS.items() if key in keys]
        if key != "method" and key not in own and owners:
            raise error(("coupling", "acceleration", key),
                        f"{key!r} does not apply to acceleration method {method!r} (it is a key of "
                        f"{', '.join(owners)}); keys of {method!r}: {', '.join(['method', *own])}")
    schema["properties"]["coupling"]["properties"]["acceleration"] = acceleration_schema(method)


COUPLING = {
    "type": "object",
    "additionalProperties": False,
    "default": {},
    "properties": {
        "scheme": {"enum": ["implicit", "explicit"], "default": "implicit",
                   "description": "implicit: serial Dirichlet-Neumann iterated to convergence every step; "
                                  "explicit: one iteration per step"},
        "predictor": {"enum": ["constant", "linear", "quadratic", "added_mass"], "default": "linear",
                      "description": "extrapolation of the interface kinematics from the previous steps; "
                                     "added_mass: the linear one corrected by a Newton step of the interface "
                                     "model loads = last loads - M_a (change of acceleration), with the "
                                     "initial Jacobian's M_a and one structure solve (needs "
                                     "acceleration.initial_jacobian; docs/design.md §6.4)"},
        "max_iterations": {"type": "integer", "minimum": 1, "maximum": 10000, "default": 50,
                           "description": "coupling iterations per step (implicit scheme)"},
        "min_iterations": {"type": "integer", "minimum": 1, "maximum": 10000, "default": 1,
                           "description": "iterate at least this often even if converged earlier"},
        "on_max_iterations": {"enum": ["abort", "accept"], "default": "abort",
                              "description": "what to do when max_iterations is reached unconverged"},
        "acceleration": ACCELERATION_ALL_METHODS,
        "convergence": {
            "type": "array", "minItems": 1, "items": CONVERGENCE_MEASURE,
            "default": [{"data": "force", "relative": 1.0e-4},
                        {"data": "displacement", "relative": 1.0e-5, "absolute": 1.0e-12},
                        {"data": "velocity", "relative": 1.0e-5, "absolute": 1.0e-12}],
        },
        "startup_timeout_s": {"type": "number", "exclusiveMinimum": 0, "default": 120.0,
                              "description": "s; a participant that has not started by then is reported"},
        "stop_timeout_s": {"type": "number", "exclusiveMinimum": 0, "default": 3.0,
                           "description": "s; after a failure, processes still busy then are killed"},
        "solve_timeout_s": {"type": "number", "exclusiveMinimum": 0,
                            "description": "s; a solve or commit not answered by then fails the run naming the "
                                           "process (unset: 10x the slowest answer so far, at least 60 s; 600 s "
                                           "for the first and for one a solver announced set-up work for, a "
                                           "regrid); may change on a restart"},
    },
}

CASE_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["time", "fluid", "structure"],
    "properties": {
        "case": {"type": "string", "pattern": "^[A-Za-z0-9_.-]+$", "default": "case",
                 "description": "name of the case (letters, digits, _ . -)"},
        "description": {"type": "string", "description": "free text"},
        "time": {
            "type": "object", "additionalProperties": False, "required": ["dt", "end"],
            "properties": {
                "dt": {"type": "number", "exclusiveMinimum": 0, "description": "time step [s]"},
                "end": {"type": "number", "exclusiveMinimum": 0, "description": "end time [s]"},
            },
        },
        "coupling": COUPLING,
        "fluid": {"type": "object"},        # replaced by the chosen solver's schema
        "structure": {"type": "object"},    # replaced by the chosen solver's schema
        "wet_modes": {
            "type": "object", "additionalProperties": False, "default": {},
            "description": "`fsi modes --wet`: subspace iteration with the fluid's added-mass operator "
                           "(docs/wet_modes.md)",
            "properties": {
                "modes": {"type": "integer", "minimum": 1, "maximum": 1000,
                          "description": "wet modes reported (default: structure.modes, else 12)"},
                "subspace": {"type": "integer", "minimum": 0, "maximum": 2000, "default": 0,
                             "description": "basis vectors per iteration, each one fluid solve (0: modes + 8)"},
                "tolerance": {"type": "number", "exclusiveMinimum": 0, "maximum": 0.1, "default": 1.0e-4,
                              "description": "converged when no reported frequency changes by more than this "
                                             "(relative) between two iterations"},
                "max_iterations": {"type": "integer", "minimum": 1, "maximum": 100, "default": 6,
                                   "description": "subspace iterations before giving up"},
            },
        },
        "output": {
            "type": "object", "additionalProperties": False, "default": {},
            "properties": {
                "dir": {"type": "string", "minLength": 1,
                        "description": "results folder, relative to the current directory"},
                "fields_interval": {"type": "integer", "minimum": 0, "default": 0,
                                    "description": "steps between field outputs (0: none)"},
                "checkpoint_interval": {"type": "integer", "minimum": 0, "default": 0,
                                        "description": "steps between checkpoints (0: none): checkpoints/step_<n>/, the "
                                                       "last two kept; `fsi run CASE --restart DIR` continues "
                                                       "from one"},
                "postprocess": {"type": "boolean", "default": False,
                                "description": "run `fsi postprocess` on the results at the end"},
                "progress_interval_s": {"type": "number", "exclusiveMinimum": 0, "default": 2.0,
                                        "description": "s between progress lines when not on a terminal"},
            },
        },
    },
}


def role_common(role: str) -> dict:
    """Keys every solver of a role accepts; a solver's schema may restate one to change its default
    (the vacuum fluid's density and viscosity are 0)."""
    props = {
        "solver": {"enum": registry.solver_names(role), "description": f"{role} solver"},
        "ranks": {"type": "integer", "minimum": 1, "maximum": 100000, "default": 1,
                  "description": "MPI processes of this role"},
    }
    if role == "fluid":
        props["density"] = FLUID_DENSITY
        props["viscosity"] = FLUID_VISCOSITY
    return {"type": "object", "additionalProperties": False, "required": ["solver"], "properties": props}


def check_semantics(data: dict, error) -> None:
    """Checks that need more than one value. `error(key_path, message)` builds the CaseError."""
    time = data["time"]
    if time["end"] < time["dt"] * (1 - 1e-12):
        raise error(("time", "end"), f"end time {time['end']} s is shorter than one step dt = {time['dt']} s")
    steps = time["end"] / time["dt"]
    if steps > 1e8:
        raise error(("time", "dt"), f"{steps:.3g} steps: dt is too small for the end time")
    coupling = data["coupling"]
    if coupling["min_iterations"] > coupling["max_iterations"]:
        raise error(("coupling", "min_iterations"), "min_iterations exceeds max_iterations")
    for role in ("fluid", "structure"):
        if registry.solver_is_serial(role, data[role]["solver"]) and data[role]["ranks"] != 1:
            raise error((role, "ranks"), f"this {role} solver runs on exactly 1 rank")
    if coupling["acceleration"].get("initial_jacobian", "none") != "none":
        check_added_mass_jacobian(data, error)
    elif coupling["predictor"] == "added_mass":
        raise error(("coupling", "predictor"), "added_mass corrects the prediction with the interface "
                    "Jacobian: set coupling.acceleration: {method: iqn-ils, initial_jacobian: added_mass}")
    data["output"].setdefault("dir", f"results/{data.get('case', 'case')}")


def check_added_mass_jacobian(data: dict, error) -> None:
    """`initial_jacobian` needs the fluid's d a / d v (and for added_mass its operator) and the structure's
    vacuum modes and linearised step response (solver capabilities the registry can tell before launch)."""
    key = ("coupling", "acceleration", "initial_jacobian")
    fluid = registry.solver_class("fluid", data["fluid"]["solver"])
    source = data["coupling"]["acceleration"]["initial_jacobian"]
    if fluid is not None and not fluid.supports_acceleration_per_velocity():
        raise error(key, f"{source} needs the fluid's time discretisation rate d a / d v, and the fluid solver "
                         f"{data['fluid']['solver']!r} does not state it (use none)")
    if fluid is not None and source == "added_mass" and not fluid.supports_added_mass():
        raise error(key, f"added_mass needs the fluid's added-mass operator, and the fluid solver "
                         f"{data['fluid']['solver']!r} has none (use none)")
    structure = registry.solver_class("structure", data["structure"]["solver"])
    if structure is not None and not (structure.supports_wet_modes() and structure.supports_linear_response()):
        raise error(key, f"{source} needs the structure's vacuum modes and step response, and the structure "
                         f"solver {data['structure']['solver']!r} has none (use none)")
