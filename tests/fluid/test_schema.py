"""The navier_stokes case keys through the project's case loader (schema, defaults, semantic check)."""
import pytest

from coupler.case import CaseError, load_case

CASE = """\
case: ns
time: {{dt: 0.01, end: 0.1}}
fluid:
  solver: navier_stokes
  domain: {{lower: [0, 0, 0], upper: [1, 1, 0.1]}}
  base_cells: [8, 8, 1]
{extra}
structure: {{solver: none}}
"""


def load(tmp_path, extra=""):
    path = tmp_path / "case.yaml"
    path.write_text(CASE.format(extra=extra))
    return load_case(path)


def test_defaults_are_filled_in(tmp_path):
    fluid = load(tmp_path)["fluid"]
    assert fluid["advection"] == "barton" and fluid["projection"] == "incremental"
    assert fluid["refinement"]["levels"] == 0 and fluid["refinement"]["buffer_cells"] == 4
    assert fluid["refinement"]["regrid_interval"] == 10 and fluid["refinement"]["regions"] == []
    assert fluid["linear_solvers"] == {"pressure": "", "velocity": ""}
    assert fluid["density"] == 1025.0 and fluid["viscosity"] == 1.62e-3


def test_immersed_boundary_keys_come_from_the_ib_library(tmp_path):
    fluid = load(tmp_path, "  immersed_boundary: {kernel: peskin4, retraction: 0.3}")["fluid"]
    assert fluid["immersed_boundary"]["kernel"] == "peskin4"
    assert fluid["immersed_boundary"]["forcing_iterations"] == 3       # default from the IB fragment
    assert fluid["immersed_boundary"]["forcing"] == "projection"
    with pytest.raises(CaseError, match="unknown key 'kernal'"):
        load(tmp_path, "  immersed_boundary: {kernal: roma3}")


@pytest.mark.parametrize("extra, message", [
    ("  boundaries: {x_min: periodic}", "periodic must be set on both"),
    ("  boundaries: {x_min: inflow}", "inflow needs a velocity"),
    ("  refinement: {levels: 1}", "immersed surface, static regions or vorticity"),
    ("  probes: [{name: a, point: [2, 0, 0]}]", "outside the domain"),
    ("  advection: upwind", "is not one of"),
    ("  linear_solver: {pressure: ''}", "did you mean 'linear_solvers'"),
    ("  immersed_boundary: {operator_force_spacing: 0}", "forcing: projection needs force patches"),
])
def test_bad_input_names_the_key(tmp_path, extra, message):
    with pytest.raises(CaseError, match=message):
        load(tmp_path, extra)
