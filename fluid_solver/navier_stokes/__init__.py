"""Navier-Stokes fluid core: one SBDF2 projection stepper (solver.py) on a staggered discretisation, the
uniform MAC grid (uniform_grid.py) or the composite AMR grid (composite_grid.py, amr/), PETSc linear
solvers.

Library use (no MPI needed): ``NavierStokesSolver(config).step(dt)``; the coupled participant, with an
optional immersed body, is `participant.build`.
"""
from .solver import NavierStokesSolver, UnstableStepError

__all__ = ["NavierStokesSolver", "UnstableStepError"]
