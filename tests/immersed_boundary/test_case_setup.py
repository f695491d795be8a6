"""Case section -> surface and body: spacing from the finest level, periodic ends open, STL path relative to
the case folder, and the STL written from a case reproduces that case's surface."""
import numpy as np
import pytest

from ib_beams import polyline_beam, straight_beam
from fluid_solver.immersed_boundary import StaggeredBox, write_stl
from fluid_solver.immersed_boundary.case_setup import (body_for_case, finest_spacing, immersed_boundary_config,
                                                       periodic_axes, surface_for_case)

FLUID = {
    "domain": {"lower": [-1.0, -1.0, 0.0], "upper": [1.0, 1.0, 0.5]},
    "base_cells": [64, 64, 16],
    "boundaries": {"x_min": "outflow", "x_max": "outflow", "y_min": "wall",
                   "y_max": {"type": "wall", "velocity": [1, 0, 0]}, "z_min": "periodic", "z_max": "periodic"},
    "refinement": {"levels": 1},
    "immersed_boundary": {"surface": "generated", "forcing_iterations": 3, "kernel": "roma3"},
}


def test_spacing_periodicity_and_defaults():
    assert finest_spacing(FLUID) == pytest.approx(2.0 / 64 / 2)
    np.testing.assert_array_equal(periodic_axes(FLUID), [False, False, True])
    config = immersed_boundary_config(FLUID)
    assert config["retraction"] == 0.4 and config["spacing"] == 1.0 and config["constraint"] == "no_slip"
    assert config["forcing"] == "projection" and config["viscous_forcing"] == "implicit"
    # the retraction's default follows the constraint (each one's effective surface, docs/fsi.md)
    free_slip = immersed_boundary_config({"immersed_boundary": {"constraint": "no_penetration"}})
    assert free_slip["retraction"] == 0.3
    assert immersed_boundary_config({"immersed_boundary": {"retraction": 0.45}})["retraction"] == 0.45
    assert config["layer_correction"] == "auto"
    # and the kernel's, with no_slip: the linear hat's effective surface lies nearer its points
    assert immersed_boundary_config({"immersed_boundary": {"kernel": "hat2"}})["retraction"] == 0.3
    assert immersed_boundary_config({"immersed_boundary": {"kernel": "hat2", "constraint": "no_penetration"}}
                                    )["retraction"] == 0.3
    assert immersed_boundary_config({"immersed_boundary": {"kernel": "hat2", "retraction": 0.4}})["retraction"] == 0.4
    with pytest.raises(ValueError):
        immersed_boundary_config({"immersed_boundary": {"kernal": "roma3"}})


def test_generated_surface_spans_the_periodic_direction_without_caps():
    beam = straight_beam([0, 0, 0], [0, 0, 0.5], 10, 0.2)
    surface = surface_for_case(FLUID, beam)
    h = finest_spacing(FLUID)
    R = 0.1 - 0.4 * h                                                  # the default retraction
    assert surface.total_area == pytest.approx(2 * np.pi * R * 0.5, rel=1e-12)     # tube only, retracted


def test_stl_of_a_case_reproduces_its_surface(tmp_path):
    beam = polyline_beam([[-0.5, 0, 0.1], [0.5, 0, 0.1], [0.5, 0.5, 0.3]], 0.1, 0.15)
    fluid = dict(FLUID, boundaries={})
    generated = surface_for_case(fluid, beam)
    write_stl(generated, tmp_path / "body.stl")
    from_file = surface_for_case(dict(fluid, immersed_boundary={"surface": "body.stl"}), beam, case_dir=tmp_path)
    # same physical surface (faceted) up to float32 STL precision and the inscribed-facet area deficit
    np.testing.assert_allclose(from_file.faceted_area(), generated.faceted_area(), rtol=1e-6)
    box = StaggeredBox.uniform(fluid["domain"]["lower"], fluid["domain"]["upper"], [128, 128, 32])
    body = body_for_case(dict(fluid, immersed_boundary={"surface": "body.stl"}), beam, box, case_dir=tmp_path)
    body.move(np.zeros((beam.n_nodes, 12)))
    assert body.operators.shapes[0] == (129, 128, 32)


def test_a_case_without_a_fluid_grid_uses_sixteen_points_per_diameter():
    """`fsi surface` on a strip-theory case: h = D / 16, no periodic ends, caps at the free ends."""
    beam = straight_beam([0, 0, 0], [1.0, 0, 0], 4, 0.32)
    surface = surface_for_case({"solver": "strip_theory"}, beam)
    h = 0.32 / 16
    R = 0.16 - 0.4 * h          # the no-slip default retraction
    assert surface.total_area == pytest.approx(2 * np.pi * R * 1.0 + 2 * np.pi * R**2, rel=1e-12)
    override = surface_for_case({"solver": "strip_theory"}, beam, grid_spacing=0.04)
    assert override.n_points < surface.n_points
