"""Odd cell counts stop geometric coarsening early; with the constant null space the coarsest level is
solved densely (SVD), so a large coarsest level must hand over to GAMG instead of a minutes-long set-up."""
import numpy as np

from fluid_solver.navier_stokes import NavierStokesSolver
from fluid_solver.navier_stokes.uniform_grid import MAX_DENSE_COARSE_CELLS

WALLS = {"x_min": "wall", "x_max": "wall", "y_min": "wall", "y_max": {"type": "wall", "velocity": [1, 0, 0]},
         "z_min": "wall", "z_max": "wall"}


def cavity(cells):
    return NavierStokesSolver({"domain": {"lower": [0, 0, 0], "upper": [1, 1, 1]}, "base_cells": cells,
                               "density": 1.0, "viscosity": 0.01, "boundaries": WALLS})


def test_large_coarsest_level_falls_back_to_gamg():
    s = cavity([30, 30, 25])          # 30 -> 15 and 25 stop: coarsest 15 x 15 x 25 = 5625 cells
    assert 15 * 15 * 25 > MAX_DENSE_COARSE_CELLS
    assert s.discretisation.pressure_ksp.options["pc_type"] == "gamg"
    info = s.step(0.01)
    assert info["pressure_residual"] < 1e-6 and s.max_divergence() < 1e-8


def test_even_counts_keep_geometric_multigrid():
    s = cavity([16, 16, 16])
    assert s.discretisation.pressure_ksp.options["pc_type"] == "mg"
    assert np.isfinite(s.step(0.01)["pressure_residual"])
