"""JSON schemas of the case file's common sections (DESIGN §4). Solver-specific keys come from the
solver packages (see coupler/registry.py)."""
from __future__ import annotations

NUMBER = {"type": "number"}
POSITIVE = {"type": "number", "exclusiveMinimum": 0}
VECTOR3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}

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

COUPLING = {
    "type": "object",
    "additionalProperties": False,
    "default": {},
    "properties": {
        "scheme": {"enum": ["implicit", "explicit"], "default": "implicit",
                   "description": "implicit: serial Dirichlet-Neumann iterated to convergence every step; "
                                  "explicit: one iteration per step"},
        "predictor": {"enum": ["constant", "linear", "quadratic"], "default": "linear",
                      "description": "extrapolation of the interface kinematics from the previous steps"},
        "max_iterations": {"type": "integer", "minimum": 1, "maximum": 10000, "default": 50,
                           "description": "coupling iterations per step (implicit scheme)"},
        "min_iterations": {"type": "integer", "minimum": 1, "maximum": 10000, "default": 1,
                           "description": "iterate at least this often even if converged earlier"},
        "on_max_iterations": {"enum": ["abort", "accept"], "default": "abort",
                              "description": "what to do when max_iterations is reached unconverged"},
        "acceleration": {
            "type": "object", "additionalProperties": False, "default": {},
            "properties": {
                "method": {"enum": ["aitken", "constant", "iqn-ils", "none"], "default": "aitken"},
                "initial_relaxation": {"type": "number", "exclusiveMinimum": 0, "maximum": 2, "default": 0.5,
                                       "description": "omega_0 (aitken: first iteration of a step uses "
                                                      "min(omega_0, |omega_prev|); constant: the factor; "
                                                      "iqn-ils: first iteration of the first step)"},
                "reused_steps": {"type": "integer", "minimum": 0, "maximum": 100, "default": 8,
                                 "description": "iqn-ils: past steps whose iterations stay in V and W"},
                "filter": {"enum": ["qr1", "qr2", "none"], "default": "qr2",
                           "description": "iqn-ils: drop nearly dependent columns of V (preCICE's QR1/QR2)"},
                "filter_limit": {"type": "number", "exclusiveMinimum": 0, "maximum": 1, "default": 1.0e-3,
                                 "description": "iqn-ils: filter threshold"},
            },
        },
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


def role_common(role: str, solver: str) -> dict:
    """Keys every solver of a role accepts."""
    names = __import__("coupler.registry", fromlist=["solver_names"]).solver_names(role)
    props = {
        "solver": {"enum": names, "description": f"{role} solver"},
        "ranks": {"type": "integer", "minimum": 1, "maximum": 100000, "default": 1,
                  "description": "MPI processes of this role"},
    }
    if role == "fluid":
        vacuum = solver == "none"
        props["density"] = {"type": "number", "minimum": 0, "default": 0.0 if vacuum else 1025.0,
                            "description": "fluid density [kg/m3] (sea water 1025; 0 = vacuum)"}
        props["viscosity"] = {"type": "number", "minimum": 0, "default": 0.0 if vacuum else 1.62e-3,
                              "description": "dynamic viscosity [Pa s] (sea water 1.62e-3)"}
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
    if data["structure"]["solver"] in ("oscillator", "prescribed", "timoshenko") and data["structure"]["ranks"] != 1:
        raise error(("structure", "ranks"), "this structure solver runs on exactly 1 rank")
    data["output"].setdefault("dir", f"results/{data.get('case', 'case')}")
