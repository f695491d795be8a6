"""Schemas of the structure stand-ins' keys (solver/ranks are added by the coupler)."""

VECTOR3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
NONNEG_OR_VECTOR = {"oneOf": [{"type": "number", "minimum": 0},
                              {"type": "array", "items": {"type": "number", "minimum": 0},
                               "minItems": 3, "maxItems": 3}]}

OSCILLATOR = {
    "type": "object",
    "required": ["mass", "stiffness"],
    "properties": {
        "mass": {"type": "number", "exclusiveMinimum": 0, "description": "rigid-body mass [kg]"},
        "stiffness": dict(NONNEG_OR_VECTOR, description="spring stiffness [N/m], number or per axis"),
        "damping": dict(NONNEG_OR_VECTOR, default=0.0, description="dashpot [N s/m], number or per axis"),
        "position": dict(VECTOR3, default=[0.0, 0.0, 0.0], description="the interface node [m]"),
        "outer_diameter": {"type": "number", "exclusiveMinimum": 0, "default": 1.0,
                           "description": "diameter reported to the fluid [m]"},
        "length": {"type": "number", "exclusiveMinimum": 0, "default": 1.0,
                   "description": "tributary length reported to the fluid [m]"},
        "initial_displacement": dict(VECTOR3, default=[0.0, 0.0, 0.0], description="x(0) [m]"),
        "initial_velocity": dict(VECTOR3, default=[0.0, 0.0, 0.0], description="v(0) [m/s]"),
    },
}

GEOMETRY = {
    "type": "object", "additionalProperties": False, "required": ["points"],
    "properties": {
        "points": {"type": "array", "minItems": 2, "items": VECTOR3, "description": "polyline [m]"},
        "element_length": {"type": "number", "exclusiveMinimum": 0, "default": 0.25,
                           "description": "largest element length [m]"},
    },
}

PRESCRIBED = {
    "type": "object",
    "required": ["geometry", "section", "motion"],
    "properties": {
        "geometry": GEOMETRY,
        "section": {"type": "object", "additionalProperties": False, "required": ["outer_diameter"],
                    "properties": {"outer_diameter": {"type": "number", "exclusiveMinimum": 0,
                                                      "description": "m"}}},
        "motion": {"type": "object", "additionalProperties": False, "required": ["amplitude", "frequency"],
                   "properties": {
                       "amplitude": dict(VECTOR3, description="A [m]: x(t) = A sin(2 pi f t + phase)"),
                       "frequency": {"type": "number", "minimum": 0, "description": "f [Hz]"},
                       "phase": {"type": "number", "default": 0.0, "description": "rad"},
                   }},
    },
}

NONE = {"type": "object", "properties": {}}
