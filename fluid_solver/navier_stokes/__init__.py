"""Navier-Stokes fluid core: staggered MAC finite volumes, SBDF2 projection, PETSc linear solvers.

Library use (no MPI needed): ``NavierStokesSolver(config).step(dt)``; the coupled participant is
`participant.build`.
"""
from .solver import NavierStokesSolver, UnstableStepError

__all__ = ["NavierStokesSolver", "UnstableStepError"]
