"""Coupled in-process (no MPI): the timoshenko participant + the strip-theory fluid stand-in + the coupler's own
coupling scheme (Aitken). A uniform cantilever in water oscillates at f_vac sqrt(m/(m + m_a))
(docs/references.md §3 "Added mass"); case cases/verification/cantilever_strip_theory.yaml, first 3 s.

The real MPMD run of the same case (`fsi run`) is the coupler's test; this one checks the structure side of
the loop: fluid loads enter the right DOFs, re-iteration from the saved state is exact, and the kinematics
the structure returns are what the fluid needs.
"""
import math
from pathlib import Path

import numpy as np

from coupler.case import load_case
from coupler.scheme import CouplingScheme
from coupler.solver_api import SolverContext
from fluid_solver.standins.strip_theory import build as build_fluid
from structure_solver.timoshenko.eigen import natural_modes
from structure_solver.timoshenko.participant import build as build_structure

CASE = Path(__file__).resolve().parents[2] / "cases" / "verification" / "cantilever_strip_theory.yaml"


def _zero_crossing_frequency(signal, dt):
    """Mean frequency [Hz] from linearly interpolated upward zero crossings (least-squares slope)."""
    i = np.nonzero((signal[:-1] < 0) & (signal[1:] >= 0))[0]
    t = (i + signal[i] / (signal[i] - signal[i + 1])) * dt
    return 1.0 / np.polyfit(np.arange(t.size), t, 1)[0]


def test_cantilever_in_water_follows_added_mass_formula(tmp_path):
    case = load_case(CASE)
    data = case.data
    data["structure"]["modes"] = 0
    context = SolverContext(data, case.dir, tmp_path)
    structure = build_structure(context)
    fluid = build_fluid(context)
    kin0 = structure.initial_kinematics()
    fluid.initialize(structure.interface(), kin0)
    scheme = CouplingScheme(data["coupling"])
    scheme.initialize(kin0)

    beam, section = structure.beam, structure.beam.section
    vac = natural_modes(beam.K, beam.M, 2)
    phi1 = vac.shapes[:, 0]                       # vacuum mode 1: a modal filter for the response
    dt = data["time"]["dt"]
    steps = int(round(3.0 / dt))
    eta, iterations = [], []
    for n in range(steps):
        result = scheme.advance(fluid, structure, n + 1, n * dt, dt)
        fluid.commit()
        structure.commit()
        iterations.append(result.iterations)
        eta.append(phi1 @ (beam.M @ (structure.state.u - beam.static_displacement)))
    m = section.mass_per_length
    m_a = 1.0 * 1025.0 * math.pi / 4 * section.coated_diameter ** 2
    expected = vac.frequencies_hz[0] * math.sqrt(m / (m + m_a))
    measured = _zero_crossing_frequency(np.array(eta), dt)
    # Budget: Newmark period error (w dt)^2/12 = 5e-5, the fluid's BDF2 acceleration O((w dt)^2) ~ 1e-4, zero
    # crossings of a filtered signal sampled 78 times per period ~1e-4, strip theory's lumped added mass and the
    # missing added rotary inertia vs the formula 6e-6 (eigen-analysis): checked to 0.2 %.
    assert abs(measured / expected - 1) < 2e-3, (measured, expected)
    assert max(iterations) < 50 and min(iterations) >= 2
