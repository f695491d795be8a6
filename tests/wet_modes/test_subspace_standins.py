"""Wet modes with the analytic fluids (docs/wet_modes.md, docs/references.md §3, §7), in-process.

- strip theory on a uniform cantilever: the exact Timoshenko frequencies with the added mass
  m_a = C_a rho pi D^2/4 on the translational inertia only (rho A -> rho A + m_a, rho I unchanged);
- the subspace iteration against the dense generalised eigenproblem K x = w^2 (M + A) x with the strip-theory
  A assembled explicitly (the seed spool: bends, point masses, 12 modes);
- a rigid oscillator on an added mass: f = sqrt(k / (m + m_a)) / (2 pi), exactly;
- vacuum: the wet modes are the vacuum modes.
"""
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from coupler.case import load_case
from coupler.wet_modes import run_wet_modes
from timoshenko_reference import cantilever_omegas

ROOT = Path(__file__).resolve().parents[2]
CANTILEVER = ROOT / "cases" / "verification" / "cantilever_strip_theory.yaml"
SPOOL = ROOT / "cases" / "spool_pluck.yaml"
OSCILLATOR = ROOT / "cases" / "verification" / "oscillator_added_mass.yaml"


def test_strip_theory_cantilever_matches_exact_timoshenko_with_added_mass(tmp_path):
    """41 elements of 0.2 m (L/D = 30). The FE error of the first three bending modes is below 0.1 % at 24
    elements (tests/structure/test_frequencies.py) and the lumped nodal added mass differs from the
    distributed one by O(h^2) (6e-6 on mode 1, case file); 0.3 % is the issue's bound."""
    case = load_case(CANTILEVER)
    result = run_wet_modes(case, tmp_path, log=lambda line: None)
    from structure_solver.timoshenko.model import Beam

    section = Beam.from_case(case.data).section
    diameter = section.coated_diameter
    m_a = 1025.0 * math.pi * diameter**2 / 4
    L = case["structure"]["geometry"]["points"][1][0]
    exact = cantilever_omegas(section.youngs_modulus * section.second_moment,
                              section.kappa * section.shear_modulus * section.area,
                              section.mass_per_length + m_a, section.rotary_inertia_per_length, L, 3) / (2 * math.pi)
    wet = result.frequencies_hz[:6].reshape(3, 2)          # bending pairs (y, z)
    assert np.allclose(wet[:, 0], wet[:, 1], rtol=1e-9)
    assert np.max(np.abs(wet[:, 0] / exact - 1)) < 3e-3, (wet[:, 0], exact)
    assert result.dominant_direction[:2] in (["y", "z"], ["z", "y"])
    assert set(result.vacuum_mode[:2].tolist()) == {1, 2}
    # the ratio of a uniform beam with uniform added mass: sqrt(m / (m + m_a)) (case file: 0.82916)
    assert result.frequency_ratio[0] == pytest.approx(math.sqrt(section.mass_per_length / (section.mass_per_length + m_a)),
                                                      rel=1e-4)
    for name in ("wet_modes.json", "wet_modes.vtu", "wet_modes.png"):
        assert (tmp_path / name).stat().st_size > 0


def _strip_theory_added_mass_matrix(case, beam):
    """A (ndof, ndof): per node m_a (I - t t^T) on the translational DOFs (strip_theory.py's force law)."""
    from coupler.solver_api import SolverContext
    from fluid_solver.standins.strip_theory import build
    from structure_solver.timoshenko.participant import build as build_structure

    structure = build_structure(SolverContext(case.data, case.dir, None))
    fluid = build(SolverContext(case.data, case.dir, None))
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    A = np.zeros((beam.ndof, beam.ndof))
    m_a = fluid.added_mass_per_node(structure.initial_kinematics())
    for i in range(beam.n_nodes):
        t = fluid.tangent[i]
        A[6 * i:6 * i + 3, 6 * i:6 * i + 3] = m_a[i] * (np.eye(3) - np.outer(t, t))
    return A


def test_subspace_iteration_equals_the_dense_wet_eigenproblem_on_the_seed_spool(tmp_path):
    """Converged Ritz values are the eigenvalues of the full pencil (K, M + A). With the default tolerance
    one fluid pass over the 20 vacuum modes suffices (its nested check: 9e-6); with 1e-9 the inverse
    iteration runs and must converge to the dense solution (measured: 5 iterations)."""
    case = load_case(SPOOL)
    quick = run_wet_modes(case, None, log=lambda line: None)
    assert len(quick.iterations) == 1
    case = load_case(SPOOL, ["wet_modes.tolerance=1e-9"])
    result = run_wet_modes(case, None, log=lambda line: None)
    from structure_solver.timoshenko.model import Beam

    beam = Beam.from_case(case.data)
    A = _strip_theory_added_mass_matrix(case, beam)
    K, M = beam.K.toarray(), beam.M.toarray()
    shift = -1.0
    mu = sla.eigh(M + A, K - shift * (M + A), eigvals_only=True)
    dense = np.sort(np.sqrt(shift + 1.0 / mu[-12:]) / (2 * np.pi))
    assert np.max(np.abs(quick.frequencies_hz / dense - 1)) < 1e-4, (quick.frequencies_hz, dense)
    assert np.max(np.abs(result.frequencies_hz / dense - 1)) < 1e-8, (result.frequencies_hz, dense)
    assert 2 <= len(result.iterations) <= 6
    assert np.all(np.diff(result.frequencies_hz) >= 0)
    # Ritz values never increase between iterations (Rayleigh-Ritz on an improved subspace)
    first, last = result.iterations[0], result.iterations[-1]
    assert np.all(last <= first * (1 + 1e-12))


def test_oscillator_on_an_added_mass_has_the_exact_frequency():
    case = load_case(OSCILLATOR)
    result = run_wet_modes(case, None, log=lambda line: None)
    s, f = case["structure"], case["fluid"]
    m_a = np.broadcast_to(np.asarray(f["added_mass"], float), (3,))
    k = np.broadcast_to(np.asarray(s["stiffness"], float), (3,))
    exact = np.sort(np.sqrt(k / (s["mass"] + m_a)) / (2 * np.pi))
    assert np.allclose(result.frequencies_hz, exact[:result.frequencies_hz.size], rtol=1e-12)


def test_in_vacuum_the_wet_modes_are_the_vacuum_modes():
    case = load_case(ROOT / "cases" / "verification" / "cantilever_vacuum.yaml")
    result = run_wet_modes(case, None, log=lambda line: None)
    assert np.allclose(result.frequencies_hz, result.vacuum_frequencies_hz[:result.frequencies_hz.size], rtol=1e-10)
    assert np.allclose(result.frequency_ratio, 1.0, rtol=1e-10)
    assert np.all(np.abs(result.modal_added_mass) == 0.0)
