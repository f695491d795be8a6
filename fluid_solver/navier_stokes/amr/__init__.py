"""Structured adaptive mesh refinement building blocks: index boxes, tagging, Berger-Rigoutsos clustering,
properly nested hierarchies with load balancing, leaf-cell numbering, composite-grid operators and
multigrid, regridding transfers and field output. The solver on the composite grid is
`fluid_solver/navier_stokes/amr_solver.py` (chosen by `refinement.levels > 0`). See docs/amr.md."""
