"""Schemas of the fluid stand-ins' keys (common keys solver/ranks/density/viscosity are added by the coupler)."""

NUMBER_OR_VECTOR = {"oneOf": [{"type": "number", "minimum": 0},
                              {"type": "array", "items": {"type": "number", "minimum": 0},
                               "minItems": 3, "maxItems": 3}]}

ADDED_MASS = {
    "type": "object",
    "properties": {
        "added_mass": dict(NUMBER_OR_VECTOR, description="m_a per interface node [kg] (number or per axis x, y, z)"),
        "damping": dict(NUMBER_OR_VECTOR, default=0.0,
                        description="c_a per interface node [N s/m]: F = -m_a a - c_a v"),
    },
    "required": ["added_mass"],
}

STRIP_THEORY = {
    "type": "object",
    "properties": {
        "added_mass_coefficient": {
            "oneOf": [{"type": "number", "minimum": 0}, {"const": "wall"}], "default": 1.0,
            "description": "C_a (1 = cylinder in unbounded fluid), or 'wall' for the DNV-RP-F105 gap "
                           "formula C_a = 0.68 + 1.6/(1 + 5 e/D) (e/D < 0.8, else 1) with the wall at wall_height"},
        "wall_height": {"type": "number", "default": 0.0,
                        "description": "position of the plane wall (seabed) along wall_normal [m]"},
        "wall_normal": {"enum": ["x", "y", "z"], "default": "y", "description": "axis normal to the wall"},
        "drag_coefficient": {"type": "number", "minimum": 0, "default": 0.0,
                             "description": "Morison C_d: F_d = -1/2 rho D l C_d |v_n| v_n (0 = none)"},
    },
}

# the vacuum: the common keys' defaults restated (coupler/schema.py), so a bare `solver: none` has no fluid
NONE = {"type": "object", "properties": {
    "density": {"type": "number", "minimum": 0, "default": 0.0, "description": "fluid density [kg/m3] (0: vacuum)"},
    "viscosity": {"type": "number", "minimum": 0, "default": 0.0,
                  "description": "dynamic viscosity [Pa s] (0: vacuum)"},
}}
