"""Fluid role of fsi-cosim: `python -m fluid_solver CASE --results DIR`.

Solvers: `navier_stokes` (fluid_solver.navier_stokes) and the analytic stand-ins `strip_theory`,
`added_mass` and `none` (fluid_solver.standins). Only `coupler.solver_api` links them to the structure.
"""
