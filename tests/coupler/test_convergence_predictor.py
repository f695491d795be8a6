"""Convergence measures (every data kind, absolute/relative) and predictor orders."""
from __future__ import annotations

import numpy as np
import pytest

from coupler.convergence import Measure, evaluate_all
from coupler.predictor import Predictor
from coupler.solver_api import KINEMATICS_FIELDS, LOADS_FIELDS


@pytest.mark.parametrize("data", sorted(KINEMATICS_FIELDS) + sorted(LOADS_FIELDS))
def test_measure_watches_only_its_columns(data):
    new = np.zeros((3, 12 if data in KINEMATICS_FIELDS else 6))
    cols = (KINEMATICS_FIELDS | LOADS_FIELDS)[data]
    new[:, cols] = 2.0                      # |new| = sqrt(9 * 4) = 6
    diff = np.full_like(new, 100.0)         # huge everywhere else
    diff[:, cols] = 0.01                    # |diff| = sqrt(9e-4) = 0.03
    result = Measure(data, relative=0.006).evaluate(new, diff)
    assert result.norm == pytest.approx(0.03) and result.relative == pytest.approx(0.005)
    assert result.holds
    assert not Measure(data, relative=0.004).evaluate(new, diff).holds
    assert Measure(data, absolute=0.031).evaluate(new, diff).holds
    assert not Measure(data, absolute=0.029).evaluate(new, diff).holds
    # either limit suffices when both are given
    assert Measure(data, relative=1e-9, absolute=0.031).evaluate(new, diff).holds
    assert Measure(data, relative=0.006, absolute=1e-9).evaluate(new, diff).holds


def test_zero_data_converges_with_relative_only():
    zero = np.zeros((2, 12))
    assert Measure("velocity", relative=1e-5).evaluate(zero, zero).holds


def test_loads_measures_use_change_kinematics_use_residual():
    loads, loads_prev = np.ones((1, 6)), np.ones((1, 6)) * 0.5
    x_tilde, x_in = np.ones((1, 12)), np.ones((1, 12))
    force, disp = evaluate_all([Measure("force", absolute=1e-9), Measure("displacement", absolute=1e-9)],
                               loads, loads_prev, x_tilde, x_in)
    assert force.norm == pytest.approx(np.sqrt(3) * 0.5) and not force.holds
    assert disp.norm == 0 and disp.holds


@pytest.mark.parametrize("kind, order", [("constant", 0), ("linear", 1), ("quadratic", 2)])
def test_predictor_exact_for_its_polynomial_degree(kind, order):
    poly = lambda t: np.full((2, 12), 1.0 + 2.0 * t + (3.0 * t * t if order == 2 else 0.0))  # noqa: E731
    if order == 0:
        poly = lambda t: np.full((2, 12), 4.2)  # noqa: E731
    p = Predictor(kind)
    for t in range(5):
        p.push(poly(t))
    assert np.allclose(p.predict(), poly(5))
    if order < 2:   # one degree higher is not exact
        q = Predictor(kind)
        for t in range(5):
            q.push(np.full((2, 12), float(t) ** (order + 1)))
        assert not np.allclose(q.predict(), 5.0 ** (order + 1))


def test_predictor_falls_back_with_short_history():
    p = Predictor("quadratic")
    p.push(np.ones((1, 12)))
    assert np.allclose(p.predict(), 1.0)
    p.push(np.full((1, 12), 2.0))
    assert np.allclose(p.predict(), 3.0)       # linear from two values
