"""Structure role of fsi-cosim: `python -m structure_solver CASE --results DIR`.

Solvers: `timoshenko` (structure_solver.timoshenko) and the stand-ins `oscillator`, `prescribed` and
`none` (structure_solver.standins). Only `coupler.solver_api` links them to the fluid.
"""
