"""External load histories (schema `loads`) and the pressure-derived axial force."""
import math

import numpy as np
import pytest

from structure_solver.timoshenko.loads import ExternalLoad
from structure_solver.timoshenko.model import axial_force_from_case
from structure_solver.timoshenko.section import PipeSection

F = [1.0, -2.0, 3.0]


def _load(**spec):
    return ExternalLoad(dict({"name": "l", "force": F, "time": 0.0, "duration": 0.0, "frequency": 0.0,
                              "phase": 0.0}, **spec), node=0)


@pytest.mark.parametrize("dt", [0.01, 0.003, 0.0007])
@pytest.mark.parametrize("start, duration", [(0.0, 0.01), (0.0123, 0.0051), (0.02, 0.0)])
def test_impulse_delivers_force_times_duration_for_any_dt(dt, start, duration):
    """Sum of step values x dt = force x duration (duration 0: one full step at the step containing `time`),
    also when the pulse is shorter than a step or straddles step ends."""
    load = _load(type="impulse", time=start, duration=duration)
    t = np.arange(0, 0.05 + dt, dt)
    values = np.array([load.value(a, b) for a, b in zip(t[:-1], t[1:])])
    np.testing.assert_allclose(values.sum(axis=0) * dt, np.array(F) * (duration or dt), rtol=1e-12, atol=1e-15)
    assert np.count_nonzero(values[:, 0]) <= math.ceil((duration or dt) / dt) + 1


def test_step_and_harmonic_are_sampled_at_the_step_end():
    step = _load(type="step", time=0.02)
    assert np.all(step.value(0.0, 0.02) == 0) and np.all(step.value(0.02, 0.03) == F)
    harmonic = _load(type="harmonic", time=0.1, frequency=2.0, phase=0.3)
    np.testing.assert_allclose(harmonic.value(0.12, 0.13), np.array(F) * math.sin(2 * math.pi * 2.0 * 0.03 + 0.3))
    assert np.all(harmonic.value(0.0, 0.05) == 0)


def test_axial_force_from_pressures():
    """End-cap force of a closed pipe: N = p_i pi D_i^2/4 - p_e pi D_o^2/4 (tension positive)."""
    s = PipeSection(2.07e11, 0.29, 7850.0, 0.27305, 0.23017)
    n = axial_force_from_case({"internal_pressure": 5e6, "external_pressure": 1e6}, s)
    assert abs(n - (5e6 * math.pi / 4 * 0.23017 ** 2 - 1e6 * math.pi / 4 * 0.27305 ** 2)) < 1e-6
    assert axial_force_from_case(-1234.5, s) == -1234.5
