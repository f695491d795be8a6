"""Lid-driven cavity against Ghia, Ghia & Shin (1982) (docs/references.md §6 "Fluid"), quasi-2D, library level.

Run to a steady state (max |du/dt| < 1e-4 1/s over 100 steps), then sample the Ghia centre-line points
with the solver's probes. Tolerances from the spatial error, second order: measured max deviations are
0.003 (Re 100, 32^2) and 0.038 / 0.025 (Re 400 on 32^2 / 40^2, ratio 1.52 ~ (40/32)^2 = 1.56), i.e. the
error is discretisation error C h^2 with C ~ 40 at Re 400 (thin lid and wall layers). We allow 1.5x the
measured value at the resolution used. Ghia's own data are from a 129^2 grid, accurate to ~1e-3.
"""
import numpy as np
import pytest

from fluid_cases import GHIA, cavity_config
from fluid_solver.navier_stokes import NavierStokesSolver


def steady_cavity(n, Re, cfl=0.8, t_end=40.0):
    s = NavierStokesSolver(cavity_config(n, Re))
    dt = cfl / n               # lid speed 1 m/s: CFL ~ cfl along the lid
    previous = s.u[0].getArray().copy()
    while s.t < t_end:
        s.step(dt)
        if s.steps % 100 == 0:
            now = s.u[0].getArray().copy()
            rate = np.abs(now - previous).max() / (100 * dt)
            previous = now
            if rate < 1e-4:
                break
    return s, rate


@pytest.mark.parametrize("Re, n, tol", [(100, 32, 0.006), (400, 40, 0.04)])
def test_centreline_velocities_against_ghia(Re, n, tol):
    s, rate = steady_cavity(n, Re)
    assert rate < 1e-4, f"not steady by t = {s.t}: max |du/dt| = {rate}"
    samples = s.probes.sample()
    deviations = {}
    for name, ref in GHIA[Re].items():
        vel, _ = samples[name]
        value = vel[0] if name.startswith("u") else vel[1]
        deviations[name] = value - ref
    worst = max(abs(v) for v in deviations.values())
    assert worst < tol, deviations
    # the projection keeps the discrete divergence at solver tolerance throughout
    assert s.max_divergence() < 1e-9
