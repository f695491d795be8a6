"""Structured adaptive mesh refinement building blocks: index boxes, tagging, Berger-Rigoutsos clustering,
properly nested hierarchies with load balancing, leaf-cell numbering, composite-grid operators and
multigrid, regridding transfers and field output. `fluid_solver/navier_stokes/composite_grid.py` puts
them together as the projection stepper's refined discretisation (chosen by `refinement.levels > 0`).
See docs/amr.md."""
