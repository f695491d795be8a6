"""The physics a checkpoint records (coupler.results.physics): null defaults as the values the solver
resolves them to, and checkpoints written by an older fsi (a key absent, or recorded null) accepted when the
case leaves that key at its default, with a note; every other difference still refused."""
from __future__ import annotations

from pathlib import Path

from coupler.case import load_case
from coupler.checkpoints import physics_differences
from coupler.results import physics

SPOOL = Path(__file__).resolve().parents[2] / "cases" / "spool_pluck_navier_stokes.yaml"


def test_null_defaults_are_recorded_as_the_values_the_fluid_uses():
    data = load_case(SPOOL).data
    assert data["fluid"]["immersed_boundary"].get("projection_deflation") is None     # the case leaves it
    written, used = physics(data, effective=False), physics(data)
    assert written["fluid.immersed_boundary.projection_deflation"] is None
    # a no-penetration body: deflation on, retraction 0.3 h, no viscous layer to follow
    assert used["fluid.immersed_boundary.projection_deflation"] is True
    assert used["fluid.immersed_boundary.retraction"] == 0.3
    assert used["fluid.refinement.vorticity_fraction"] is None
    no_slip = load_case(SPOOL, overrides=["fluid.immersed_boundary.constraint=no_slip"]).data
    assert physics(no_slip)["fluid.immersed_boundary.projection_deflation"] is False
    assert physics(no_slip)["fluid.refinement.vorticity_fraction"] == 0.05


def test_a_checkpoint_of_an_older_fsi_restarts_when_the_case_keeps_the_defaults():
    data = load_case(SPOOL).data
    # what the fsi of the seed run's start wrote: deflation explicit (then its default), retraction null,
    # no vorticity_fraction key
    older = physics(data, effective=False)
    older["fluid.immersed_boundary.projection_deflation"] = True
    del older["fluid.refinement.vorticity_fraction"]
    differences, note = physics_differences(older, data)
    assert differences == []
    assert "fluid.immersed_boundary.retraction = 0.3" in note
    assert "fluid.refinement.vorticity_fraction = None" in note
    assert "projection_deflation" not in note                       # recorded, and the same value
    # the same checkpoint against a case that sets a key the checkpoint does not know: refused
    other = load_case(SPOOL, overrides=["fluid.refinement.vorticity_fraction=0.1"]).data
    differences, _ = physics_differences(older, other)
    assert differences == ["fluid.refinement.vorticity_fraction: '(not set)' -> 0.1"]
    # a default that resolves differently from what the checkpoint ran: refused
    older["fluid.immersed_boundary.projection_deflation"] = False
    differences, _ = physics_differences(older, data)
    assert differences == ["fluid.immersed_boundary.projection_deflation: False -> True"]


def test_a_current_checkpoint_needs_no_note():
    data = load_case(SPOOL).data
    assert physics_differences(physics(data), data) == ([], "")
