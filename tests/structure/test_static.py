"""Static state: shear deflection, weight, supports and input errors."""
import math

import numpy as np
import pytest

from beams import RIGID, TUBE, cantilever
from structure_solver.timoshenko.errors import StructureInputError
from structure_solver.timoshenko.model import Beam

L = 15 * TUBE.outer_diameter


@pytest.mark.parametrize("length", [L, 3 * TUBE.outer_diameter], ids=["L/D=15", "L/D=3"])
@pytest.mark.parametrize("elements", [1, 7])
def test_tip_deflection_with_shear(elements, length):
    """delta = P L^3/(3 EI) + P L/(kappa G A): the element is exact for nodal loads at any mesh, so only the
    root penalty springs (1e16 N/m: ~1e-9 relative) and round-off remain; checked to 1e-7."""
    P = 1.0e4
    L = length
    beam = cantilever(L, elements)
    f = np.zeros(beam.ndof)
    f[6 * elements + 1] = P
    u = __import__("scipy.sparse.linalg", fromlist=["spsolve"]).spsolve(beam.K.tocsc(), f)
    s = TUBE
    exact = P * L ** 3 / (3 * s.youngs_modulus * s.second_moment) + P * L / (s.kappa * s.shear_modulus * s.area)
    assert abs(u[6 * elements + 1] / exact - 1) < 1e-7
    # the shear term is 0.7 % of the deflection at L/D = 15 and 15 % at L/D = 3: both far above 1e-7
    assert P * L / (s.kappa * s.shear_modulus * s.area) / exact > 0.005


def test_static_state_carries_submerged_weight_and_floaters():
    """Support reactions of q = K^-1 W balance submerged weight + point-mass weight + floaters (to round-off),
    and the sag of a uniform cantilever under its weight matches q L^4/(8 EI) + q L^2/(2 kappa G A)."""
    case = {"fluid": {"density": 1025.0},
            "structure": {"section": {"outer_diameter": 0.27305, "inner_diameter": 0.23017,
                                      "coating": {"thickness": 0.032766, "density": 1100.0},
                                      "contents_density": 850.0},
                          "geometry": {"points": [[0, 0, 0], [L, 0, 0]], "element_length": L / 10},
                          "supports": [{"point": [0, 0, 0], "stiffness": RIGID, "rotational_stiffness": RIGID}]}}
    beam = Beam.from_case(case)
    s = beam.section
    q = s.submerged_mass_per_length(1025.0) * 9.81            # N/m downward
    sag = -beam.static_displacement[6 * 10 + 1]
    ei, kga = s.youngs_modulus * s.second_moment, s.kappa * s.shear_modulus * s.area
    assert abs(sag / (q * L ** 4 / (8 * ei) + q * L ** 2 / (2 * kga)) - 1) < 1e-7   # exact for uniform load
    # total load = the weight of steel + coating + contents minus the displaced water
    m_expected = (7850 * math.pi / 4 * (0.27305 ** 2 - 0.23017 ** 2)
                  + 1100 * math.pi / 4 * ((0.27305 + 2 * 0.032766) ** 2 - 0.27305 ** 2)
                  + 850 * math.pi / 4 * 0.23017 ** 2 - 1025 * math.pi / 4 * (0.27305 + 2 * 0.032766) ** 2)
    assert abs(beam.W[1::6].sum() / (-m_expected * 9.81 * L) - 1) < 1e-12

    case["structure"]["point_masses"] = [{"point": [L / 2, 0, 0], "mass": 100.0}]
    case["structure"]["buoyancy"] = [{"point": [L, 0, 0], "force": [0, 3000.0, 0]}]
    beam = Beam.from_case(case)
    reaction = beam.support_reactions(beam.static_displacement)
    np.testing.assert_allclose(reaction[:3] + beam.W.reshape(-1, 6)[:, :3].sum(axis=0), 0.0,
                               atol=1e-9 * abs(beam.W[1::6].sum()))
    assert abs(beam.W[1::6].sum() - (-m_expected * 9.81 * L - 100 * 9.81 + 3000.0)) < 1e-9 * 1e4


def _case(**structure):
    base = {"section": {"outer_diameter": 0.27305, "inner_diameter": 0.23017},
            "geometry": {"points": [[0, 0, 0], [0, 4, 0], [10, 4, 0]], "element_length": 0.5, "bend_radius": 1.0},
            "supports": [{"point": [0, 0, 0]}, {"point": [10, 4, 0]}]}
    base.update(structure)
    return {"structure": base}


def test_point_off_the_structure_is_an_input_error_naming_it():
    with pytest.raises(StructureInputError, match=r"probes\[0\]\.point \[5\.0, 5\.0, 0\.0\] is not on the structure"):
        Beam.from_case(_case(probes=[{"name": "p", "point": [5, 5, 0]}]))
    with pytest.raises(StructureInputError) as err:
        Beam.from_case(_case(supports=[{"point": [0, 0, 0]}, {"point": [10, 4.5, 0]}]))
    assert err.value.key_path == ("supports", 1, "point")


def test_bends_and_stations():
    """Arc length of the bent polyline, points become nodes, corner vertex maps to the bend's middle,
    elements respect element_length and the bend angle limit."""
    beam = Beam.from_case(_case(probes=[{"name": "a", "point": [3.3, 4, 0]}, {"name": "c", "point": [0, 4, 0]}]))
    length = 4 + 10 - 2 * 1.0 + math.pi / 2 * 1.0
    assert abs(beam.lengths.sum() / length - 1) < 2e-3            # chords of the arc: O((angle)^2) short
    assert abs(beam.centre_line.length - length) < 1e-12
    np.testing.assert_allclose(beam.nodes[beam.probes["a"]], [3.3, 4, 0], atol=1e-12)
    mid = np.array([1 - math.cos(math.pi / 4), 3 + math.sin(math.pi / 4), 0.0])
    np.testing.assert_allclose(beam.nodes[beam.probes["c"]], mid, atol=1e-12)
    assert beam.lengths.max() <= 0.5 + 1e-12
    with pytest.raises(StructureInputError, match="bend_radius"):
        Beam.from_case(_case(geometry={"points": [[0, 0, 0], [0, 1, 0], [10, 1, 0]], "bend_radius": 2.0}))


def test_unsupported_structure_is_an_input_error():
    with pytest.raises(StructureInputError, match="no supports"):
        Beam.from_case(_case(supports=[]))
