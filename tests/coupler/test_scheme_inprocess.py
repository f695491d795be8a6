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
