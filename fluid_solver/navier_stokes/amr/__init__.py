"""Structured adaptive mesh refinement building blocks (issue 7): index boxes, tagging, Berger-Rigoutsos
clustering, properly nested hierarchies with load balancing, leaf-cell numbering and the composite-grid
Poisson operator. See docs/amr.md. Not yet wired into NavierStokesSolver."""
