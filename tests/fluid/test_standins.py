"""Fluid stand-ins as plain library objects: strip theory, lumped added mass, vacuum."""
from __future__ import annotations

import numpy as np
import pytest

from coupler.solver_api import InterfaceDescription
from fluid_solver.standins.acceleration import VelocityHistory
from fluid_solver.standins.added_mass import AddedMassFluid
from fluid_solver.standins.strip_theory import StripTheoryFluid, wall_added_mass_coefficient
from fluid_solver.standins.vacuum import VacuumFluid


def straight_beam(n=5, length=2.0, diameter=0.3, axis=0):
    x = np.zeros((n, 3))
    x[:, axis] = np.linspace(0, length, n)
    elements = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    trib = np.full(n, length / (n - 1))
    trib[[0, -1]] /= 2
    return InterfaceDescription(x, np.arange(n), trib, np.full(n, diameter), elements)


def kinematics_with_velocity(n, v):
    k = np.zeros((n, 12))
    k[:, 6:9] = v
    return k


def test_bdf2_acceleration_exact_for_quadratic_velocity():
    v = lambda t: np.array([[1 + 2 * t + 3 * t * t, 0, 0]])  # noqa: E731
    h = VelocityHistory(v(0.0))
    h.commit(v(0.1), 0.1)
    a = h.acceleration(v(0.15), 0.05)                      # variable step w = 0.5
    assert a[0, 0] == pytest.approx(2 + 6 * 0.15, rel=1e-12)


def test_strip_theory_force_is_ca_rho_area_length_times_normal_acceleration():
    beam = straight_beam()
    fluid = StripTheoryFluid(density=1025.0, added_mass_coefficient=1.0)
    fluid.initialize(beam, np.zeros((5, 12)))
    fluid.begin_step(0.0, 0.01)
    accel = np.array([0.7, 2.0, -1.0])                    # x is along the beam: no added mass there
    loads = fluid.solve(kinematics_with_velocity(5, accel * 0.01))
    m_a = 1025.0 * np.pi * 0.3 ** 2 / 4 * beam.tributary_lengths
    assert np.allclose(loads[:, 0], 0.0)
    assert np.allclose(loads[:, 1], -m_a * 2.0) and np.allclose(loads[:, 2], m_a * 1.0)
    # total added mass = C_a rho pi D^2/4 L
    assert (-loads[:, 1].sum() / 2.0) == pytest.approx(1025.0 * np.pi * 0.3 ** 2 / 4 * 2.0)


def test_strip_theory_wall_coefficient():
    assert wall_added_mass_coefficient(np.array([0.0]))[0] == pytest.approx(2.28)
    assert wall_added_mass_coefficient(np.array([0.5]))[0] == pytest.approx(0.68 + 1.6 / 3.5)
    assert wall_added_mass_coefficient(np.array([0.8, 2.0])) == pytest.approx([1.0, 1.0])
    beam = straight_beam(diameter=0.2)
    beam.coordinates[:, 1] = 0.1 + 0.1                    # centre 0.2 m above the wall: gap e = 0.1 m, e/D = 0.5
    fluid = StripTheoryFluid(1000.0, "wall", wall_height=0.0, wall_normal="y")
    fluid.initialize(beam, np.zeros((5, 12)))
    assert np.allclose(fluid.added_mass_coefficients(np.zeros((5, 12))), 0.68 + 1.6 / 3.5)


def test_strip_theory_drag_opposes_motion():
    beam = straight_beam()
    fluid = StripTheoryFluid(1025.0, 0.0, drag_coefficient=1.2)
    fluid.initialize(beam, kinematics_with_velocity(5, [0, 0.5, 0]))
    fluid.begin_step(0.0, 0.01)
    loads = fluid.solve(kinematics_with_velocity(5, [0, 0.5, 0]))   # steady: no added-mass force
    expected = -0.5 * 1025.0 * 0.3 * beam.tributary_lengths * 1.2 * 0.25
    assert np.allclose(loads[:, 1], expected)


def test_added_mass_and_damping():
    fluid = AddedMassFluid([1.0, 2.0, 3.0], damping=0.5)
    iface = InterfaceDescription(np.zeros((1, 3)), np.array([0]), np.ones(1), np.ones(1))
    fluid.initialize(iface, np.zeros((1, 12)))
    fluid.begin_step(0.0, 0.1)
    loads = fluid.solve(kinematics_with_velocity(1, [0.1, 0.1, 0.1]))   # a = 1 m/s2 (BDF1 first step)
    assert np.allclose(loads[0, :3], -np.array([1.0, 2.0, 3.0]) - 0.5 * 0.1)


def test_vacuum_is_zero():
    fluid = VacuumFluid()
    fluid.initialize(straight_beam(), np.zeros((5, 12)))
    assert not fluid.solve(np.ones((5, 12))).any()


def test_solve_is_pure_until_commit():
    """Coupling iterations re-solve the same step: the answer must depend only on (state, input)."""
    beam = straight_beam()
    fluid = StripTheoryFluid(1025.0)
    fluid.initialize(beam, np.zeros((5, 12)))
    fluid.begin_step(0.0, 0.01)
    first = fluid.solve(kinematics_with_velocity(5, [0, 1, 0]))
    fluid.solve(kinematics_with_velocity(5, [0, 5, 0]))
    again = fluid.solve(kinematics_with_velocity(5, [0, 1, 0]))
    assert np.array_equal(first, again)
