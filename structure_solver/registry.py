"""The structure solvers (see coupler/registry.py for the meaning of the entries)."""
SOLVERS = {
    "timoshenko": {"schema": "structure_solver.timoshenko.schema:SCHEMA",
                   "check": "structure_solver.timoshenko.schema:check",
                   "build": "structure_solver.timoshenko.participant:build",
                   "class": "structure_solver.timoshenko.participant:TimoshenkoStructure", "serial": True},
    "oscillator": {"schema": "structure_solver.standins.schema:OSCILLATOR",
                   "build": "structure_solver.standins.oscillator:build",
                   "class": "structure_solver.standins.oscillator:Oscillator", "serial": True},
    "prescribed": {"schema": "structure_solver.standins.schema:PRESCRIBED",
                   "build": "structure_solver.standins.prescribed:build",
                   "class": "structure_solver.standins.prescribed:PrescribedMotion", "serial": True},
    "none": {"schema": "structure_solver.standins.schema:NONE",
             "build": "structure_solver.standins.no_body:build",
             "class": "structure_solver.standins.no_body:NoBody"},
}
