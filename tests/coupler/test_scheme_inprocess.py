"""The coupling scheme with the stand-in solver objects in one process (no MPI): max_iterations
abort/accept and the iteration counts of the acceleration methods."""
from __future__ import annotations

import numpy as np
import pytest

from coupler.case import load_case
from coupler.scheme import CouplingNotConverged, CouplingScheme
from fluid_solver.standins.added_mass import AddedMassFluid
from structure_solver.standins.oscillator import Oscillator
from tests.conftest import OSCILLATOR_CASE


def run(case, steps):
    structure = Oscillator(7.3, 2900.0, x0=(0.01, 0, 0))
    fluid = AddedMassFluid(21.9)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    scheme = CouplingScheme(case["coupling"])
    scheme.initialize(structure.initial_kinematics())
    results = []
    dt = case["time"]["dt"]
    for step in range(1, steps + 1):
        results.append(scheme.advance(fluid, structure, step, (step - 1) * dt, dt))
        fluid.commit()
        structure.commit()
    return results


def test_max_iterations_abort(write_case):
    case = load_case(write_case(OSCILLATOR_CASE), ["coupling.max_iterations=2"])
    with pytest.raises(CouplingNotConverged, match="did not converge in 2 coupling iterations"):
        run(case, 5)


def test_max_iterations_accept(write_case):
    case = load_case(write_case(OSCILLATOR_CASE), ["coupling.max_iterations=2", "coupling.on_max_iterations=accept"])
    results = run(case, 5)
    assert all(r.iterations == 2 and not r.converged for r in results)


def test_min_iterations(write_case):
    case = load_case(write_case(OSCILLATOR_CASE), ["coupling.min_iterations=6"])
    assert all(r.iterations >= 6 for r in run(case, 3))


@pytest.mark.parametrize("method, mean_limit", [("aitken", 5.0), ("iqn-ils", 3.5)])
def test_iteration_counts(write_case, method, mean_limit):
    case = load_case(write_case(OSCILLATOR_CASE), [f"coupling.acceleration.method={method}"])
    results = run(case, 20)
    assert all(r.converged for r in results)
    assert np.mean([r.iterations for r in results]) <= mean_limit


def converged_step_matrix(m, k, m_a, dt):
    """The converged (monolithic) discrete system of the oscillator on a BDF2-differentiating added mass:
    Newmark x, v updates and m a' + k x' = -m_a (3 v' - 4 v + v_prev) / (2 dt); state (x, v, a, v_prev)."""
    def step(s):
        x, v, a, v_prev = s
        # x' = X0 + dt^2/4 a', v' = V0 + dt/2 a'
        X0, V0 = x + dt * v + dt * dt / 4 * a, v + dt / 2 * a
        a_new = (-k * X0 - m_a * (3 * V0 - 4 * v + v_prev) / (2 * dt)) / (m + k * dt * dt / 4 + 1.5 * m_a / 2)
        return np.array([X0 + dt * dt / 4 * a_new, V0 + dt / 2 * a_new, a_new, v])

    return np.column_stack([step(e) for e in np.eye(4)])


def test_added_mass_numerical_damping_matches_the_discrete_theory(write_case):
    """The BDF2 velocity differencing of the fluid stand-ins damps: to leading order
    zeta = (m_a/(m + m_a)) (w dt)^3 / 8 (Re of the BDF2 derivative of e^{iwt} is (1 - cos w dt)^2/dt).
    At dt = T/20 it is large enough to measure; the coupled run must follow the exact discrete roots."""
    m, k, m_a = 7.3, 2900.0, 21.9
    w = np.sqrt(k / (m + m_a))
    dt = 2 * np.pi / w / 20
    case = load_case(write_case(OSCILLATOR_CASE), [f"time.dt={dt}", "coupling.acceleration.method=iqn-ils"])
    results = run(case, 400)
    x = np.array([r.kinematics[0, 0] for r in results])
    roots = np.linalg.eigvals(converged_step_matrix(m, k, m_a, dt))
    z = roots[np.argmax(np.abs(roots.imag))]                   # the oscillating pair
    zeta_exact = -np.log(abs(z)) / abs(np.angle(z))             # per radian of discrete phase
    # measured: decay of the envelope over the last 15 of 20 periods (start-up transients gone)
    peaks = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1
    late = peaks[peaks > 100]
    slope = np.polyfit(late * dt, np.log(x[late]), 1)[0]
    zeta_measured = -slope / (abs(np.angle(z)) / dt)
    assert zeta_measured == pytest.approx(zeta_exact, rel=0.03)
    leading = m_a / (m + m_a) * (w * dt) ** 3 / 8
    assert zeta_exact == pytest.approx(leading, rel=0.15)        # higher-order terms at w dt = 0.31
