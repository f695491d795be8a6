"""Structure stand-ins as plain library objects: oscillator (Newmark), prescribed motion, no body."""
from __future__ import annotations

import numpy as np
import pytest

from structure_solver.standins.no_body import NoBody
from structure_solver.standins.oscillator import Oscillator
from structure_solver.standins.polyline import discretise
from structure_solver.standins.prescribed import PrescribedMotion


def free_vibration(osc, dt, steps):
    energy = []
    for _ in range(steps):
        osc.begin_step(0.0, dt)
        osc.solve(np.zeros((1, 6)))
        energy.append(float(osc.commit()["structure/energy"]))
    return np.array(energy)


def test_oscillator_newmark_conserves_energy_and_period():
    m, k = 2.0, 800.0                    # w = 20 rad/s
    osc = Oscillator(m, k, x0=(0.01, 0, 0))
    dt = 0.005
    energy = free_vibration(osc, dt, 2000)
    assert np.allclose(energy, 0.5 * k * 0.01 ** 2, rtol=1e-12)
    # average-acceleration Newmark: discrete frequency w_h = (2/dt) atan(w dt / 2)
    w_h = 2 / dt * np.arctan(20 * dt / 2)
    osc2 = Oscillator(m, k, x0=(0.01, 0, 0))
    xs = []
    for _ in range(200):
        osc2.begin_step(0.0, dt)
        osc2.solve(np.zeros((1, 6)))
        xs.append(osc2.commit()["probes/body/displacement"][0])
    t = dt * np.arange(1, 201)
    assert np.allclose(xs, 0.01 * np.cos(w_h * t), atol=1e-12)


def test_oscillator_static_load():
    osc = Oscillator(1.0, [100.0, 200.0, 400.0], damping=50.0)
    load = np.zeros((1, 6))
    load[0, :3] = [1.0, 2.0, 4.0]
    for _ in range(4000):
        osc.begin_step(0.0, 0.01)
        out = osc.solve(load)
        osc.commit()
    assert np.allclose(out[0, :3], 0.01, rtol=1e-6)


def test_polyline_discretisation():
    nodes, elements, trib = discretise([[0, 0, 0], [1, 0, 0], [1, 2, 0]], 0.3)
    assert len(nodes) == 1 + 4 + 7
    assert trib.sum() == pytest.approx(3.0)
    assert np.allclose(nodes[4], [1, 0, 0])
    assert np.all(np.linalg.norm(nodes[elements[:, 1]] - nodes[elements[:, 0]], axis=1) <= 0.3 + 1e-12)


def test_prescribed_motion():
    body = PrescribedMotion([[0, 0, 0], [0, 0, 1]], 0.1, 0.2, [0.01, 0, 0], 2.0)
    body.begin_step(0.1, 0.025)
    k = body.solve(np.zeros((11, 6)))
    t = 0.125
    assert np.allclose(k[:, 0], 0.01 * np.sin(4 * np.pi * t))
    assert np.allclose(k[:, 6], 0.01 * 4 * np.pi * np.cos(4 * np.pi * t))
    assert body.interface().outer_diameters[0] == 0.2


def test_no_body():
    body = NoBody()
    assert body.interface().n_nodes == 0 and body.initial_kinematics().shape == (0, 12)
