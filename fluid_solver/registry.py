"""The fluid solvers (see coupler/registry.py for the meaning of the entries)."""
SOLVERS = {
    "navier_stokes": {"schema": "fluid_solver.navier_stokes.schema:SCHEMA",
                      "check": "fluid_solver.navier_stokes.schema:check",
                      "effective": "fluid_solver.navier_stokes.schema:effective",
                      "build": "fluid_solver.navier_stokes.participant:build",
                      "class": "fluid_solver.navier_stokes.participant:NavierStokesParticipant"},
    "strip_theory": {"schema": "fluid_solver.standins.schema:STRIP_THEORY",
                     "build": "fluid_solver.standins.strip_theory:build",
                     "class": "fluid_solver.standins.strip_theory:StripTheoryFluid"},
    "added_mass": {"schema": "fluid_solver.standins.schema:ADDED_MASS",
                   "build": "fluid_solver.standins.added_mass:build",
                   "class": "fluid_solver.standins.added_mass:AddedMassFluid"},
    "none": {"schema": "fluid_solver.standins.schema:NONE",
             "build": "fluid_solver.standins.vacuum:build",
             "class": "fluid_solver.standins.vacuum:VacuumFluid"},
}
