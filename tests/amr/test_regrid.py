"""The refinement section and the regrid driver around a moving body."""
import numpy as np
import pytest

from fluid_solver.navier_stokes.amr import boxes as bx
from fluid_solver.navier_stokes.amr.regrid import REFINEMENT_PROPERTIES, RefinementConfig, regrid
from fluid_solver.navier_stokes.amr.tagging import surface_radius, tag_near_points


def test_config_defaults_and_errors():
    cfg = RefinementConfig.from_case({"levels": 2})
    assert (cfg.levels, cfg.buffer_cells, cfg.efficiency, cfg.regrid_interval) == (2, 4, 0.7, 10)
    assert all("description" in p and "default" in p for p in REFINEMENT_PROPERTIES.values())
    with pytest.raises(ValueError, match="unknown"):
        RefinementConfig.from_case({"level": 2})
    with pytest.raises(ValueError):
        RefinementConfig.from_case({"efficiency": 1.5})


def cylinder(centre, d=0.25, n=96):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([centre[0] + d / 2 * np.cos(t), centre[1] + d / 2 * np.sin(t), np.full(n, 0.03)], axis=1)


def test_regrid_follows_the_body_and_keeps_the_kernel_support_fine():
    cfg = RefinementConfig.from_case({"levels": 2, "buffer_cells": 2, "efficiency": 0.75})
    lower, upper, base = [0, 0, 0], [2.0, 1.0, 0.0625], [32, 16, 1]
    finest = (np.array(upper) - lower) / (np.array(base) * 4)
    for centre in ((0.6, 0.5), (1.3, 0.45)):
        pts = cylinder(centre)
        h, lv = regrid(cfg, lower, upper, base, (False, False, True), 2, pts)
        h.check()
        need = tag_near_points(pts, lower, finest, np.array(base) * 4, surface_radius(finest, 1.5, 2))
        assert bx.contains_points(h.levels[2].boxes, need).all()
        # the finest level sits near the body: its boxes lie within 2 * radius + a coarse cell of a point
        fine_centres = np.concatenate([h.x0 + (bx.cells_of(b) + 0.5) * h.levels[2].dx for b in h.levels[2].boxes])
        dist = np.abs(fine_centres[:, None, :2] - pts[None, :, :2]).max(axis=2).min(axis=1)
        assert dist.max() < 0.125 + 2 * surface_radius(finest, 1.5, 2) + 2 * h.levels[0].dx[0]
        assert lv.n < 0.3 * np.prod(np.array(base) * 4)        # vs the uniform finest grid
