"""IQN-ILS started from the added-mass Jacobian (coupler/interface_jacobian.py): the Woodbury inverse against a
dense one, the structures' linearised step responses against finite differences of `solve`, and the coupled
iteration counts and results in-process (the MPMD path is in tests/coupler/test_mpmd_runs.py)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coupler.case import load_case
from coupler.interface_jacobian import InterfaceJacobian
from coupler.scheme import CouplingScheme
from coupler.solver_api import SolverContext
from fluid_solver.standins.strip_theory import build as build_strip_theory
from structure_solver.standins.oscillator import Oscillator
from structure_solver.timoshenko.participant import build as build_timoshenko
from tests.conftest import OSCILLATOR_CASE
from tests.coupler.test_scheme_inprocess import run as run_oscillator

CANTILEVER = Path(__file__).resolve().parents[2] / "cases" / "verification" / "cantilever_strip_theory.yaml"


def test_woodbury_inverse_equals_dense_inverse():
    rng = np.random.default_rng(3)
    n, m, dt, kappa = 4, 5, 0.01, 150.0
    B = rng.standard_normal((m, n, 6))
    M_a = rng.standard_normal((6 * n, 6 * n))
    M_a = M_a @ M_a.T                                       # symmetric positive definite
    loads = -(M_a @ B.reshape(m, -1).T).T.reshape(m, n, 6)
    jac = InterfaceJacobian(m)
    figures = jac.set_operator(B, loads)
    assert figures["rank"] == m and figures["asymmetry"] < 1e-12
    S = 1e-4 * rng.standard_normal((12 * n, 6 * n))         # a structure's step compliance
    jac.set_response(dt, (S @ jac.response_loads().reshape(m, -1).T).T.reshape(m, n, 12))
    jac.kappa = kappa
    # the dense Jacobian of the residual with the rank-m operator A G^-1 A^T, velocity rows only
    A = -loads.reshape(m, -1).T
    M_hat = A @ np.linalg.solve(B.reshape(m, -1) @ A, A.T)
    np.testing.assert_allclose(M_hat @ B.reshape(m, -1).T, A, rtol=1e-9, atol=1e-9)   # exact on span(B)
    P = np.zeros((6 * n, 12 * n))
    for node in range(n):
        P[6 * node:6 * node + 6, 12 * node + 6:12 * node + 12] = np.eye(6)
    J = S @ (-kappa * M_hat @ P) - np.eye(12 * n)
    r = rng.standard_normal((n, 12))
    np.testing.assert_allclose(jac.solve(r, dt).ravel(), np.linalg.solve(J, r.ravel()), rtol=1e-9, atol=1e-12)


def finite_difference_response(structure, loads0, dloads, t=0.0, dt=0.005):
    structure.begin_step(t, dt)
    base = structure.solve(loads0)
    predicted = structure.linear_response(dloads[None])[0]
    return structure.solve(loads0 + dloads) - base, predicted


@pytest.mark.parametrize("integrator", ["newmark", "generalized_alpha", "modal_rkf45"])
def test_timoshenko_linear_response_is_the_step_derivative(integrator, tmp_path):
    overrides = [f"structure.integrator={integrator}", "structure.modes=0", "structure.damping={mass: 0.1, stiffness: 1.0e-4}"]
    if integrator == "modal_rkf45":
        overrides += ["structure.modal_rkf45.relative_tolerance=1.0e-10"]
    case = load_case(CANTILEVER, overrides)
    structure = build_timoshenko(SolverContext(case.data, case.dir, None))
    n = structure.interface().n_nodes
    rng = np.random.default_rng(1)
    loads0 = 100.0 * rng.standard_normal((n, 6))
    dloads = 10.0 * rng.standard_normal((n, 6))
    difference, predicted = finite_difference_response(structure, loads0, dloads)
    scale = np.abs(difference).max(axis=0) + 1e-300
    # the implicit schemes are affine in the load: equal to round-off; RKF45 to its error control
    tolerance = 1e-9 if integrator != "modal_rkf45" else 1e-5
    assert np.all(np.abs(predicted - difference).max(axis=0) <= tolerance * scale.max())


def test_oscillator_linear_response_is_the_step_derivative():
    structure = Oscillator(7.3, [2900.0, 1000.0, 500.0], damping=3.0, x0=(0.01, 0, 0))
    loads0, dloads = np.zeros((1, 6)), np.array([[2.0, -1.0, 0.5, 0, 0, 0]])
    difference, predicted = finite_difference_response(structure, loads0, dloads)
    np.testing.assert_allclose(predicted, difference, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("source", ["added_mass", "fluid_step"])
def test_oscillator_newton_step_is_exact(write_case, source):
    """m_a / m = 3: plain Dirichlet-Neumann diverges. The basis spans all 3 DOFs and the system is linear, so
    the Jacobian is exact: the first update lands on the solution, the second iteration has a zero residual
    and the third confirms the force (the force measure compares two iterations), in every step (the change
    BDF1 -> BDF2 after step 1 drops the reused secants). The trajectory is the Aitken one's. The fluid is
    linear, so its step response measured by finite differences (fluid_step) is the same Jacobian."""
    plain = load_case(write_case(OSCILLATOR_CASE), ["coupling.acceleration.method=aitken"])
    newton = load_case(write_case(OSCILLATOR_CASE), ["coupling.acceleration={method: iqn-ils, "
                                                     f"initial_jacobian: {source}, added_mass_modes: 3}}"])
    reference = run_oscillator(plain, 20)
    results = run_oscillator(newton, 20)
    assert [r.iterations for r in results] == [3] * 20 and all(r.converged for r in results)
    x_ref = np.array([r.kinematics[0, 0] for r in reference])
    x = np.array([r.kinematics[0, 0] for r in results])
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-8 * np.abs(x_ref).max())


def run_cantilever(overrides):
    """The strip-theory cantilever in process: (iterations per step, tip y displacement per step, log lines)."""
    case = load_case(CANTILEVER, overrides)
    context = SolverContext(case.data, case.dir, None)
    structure, fluid = build_timoshenko(context), build_strip_theory(context)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    lines = []
    scheme = CouplingScheme(case["coupling"], log=lines.append)
    scheme.initialize(structure.initial_kinematics())
    dt, iterations, tip = case["time"]["dt"], [], []
    for step in range(1, int(round(case["time"]["end"] / dt)) + 1):
        result = scheme.advance(fluid, structure, step, (step - 1) * dt, dt)
        fluid.commit()
        structure.commit()
        assert result.converged
        iterations.append(result.iterations)
        tip.append(result.kinematics[-1, 1])
    return iterations, np.array(tip), lines


def test_cantilever_needs_fewer_iterations_with_the_jacobian():
    """Strip-theory cantilever with preCICE's limits (the benchmark's setting, first 0.5 s): the Jacobian cuts
    the iterations of plain IQN-ILS by at least 20 % (over 2 s, benchmarks/coupling_iterations.py: 4.88 ->
    3.75 per step) and reproduces the tip motion of plain IQN-ILS to the coupling tolerance."""
    settings = ["coupling.predictor=constant", "time.end=0.5", "structure.modes=0",
                "coupling.convergence=[{data: displacement, relative: 1.0e-8}, {data: force, relative: 1.0e-7}]"]
    tips, means = {}, {}
    for label, acceleration in (("plain", "{method: iqn-ils}"),
                                ("jacobian", "{method: iqn-ils, initial_jacobian: added_mass}")):
        iterations, tips[label], _ = run_cantilever(settings + [f"coupling.acceleration={acceleration}"])
        means[label] = float(np.mean(iterations))
    assert means["jacobian"] <= 0.8 * means["plain"], means
    np.testing.assert_allclose(tips["jacobian"], tips["plain"], rtol=0, atol=1e-6 * np.abs(tips["plain"]).max())


def test_added_mass_predictor_puts_the_wet_dynamics_into_the_first_try():
    """`predictor: added_mass` (coupler/scheme.py): the linear extrapolation corrected by a Newton step of the
    model loads = last loads - M^_a (change of acceleration), one structure solve. On the strip-theory
    cantilever (preCICE's limits, first 0.5 s) the strip-theory fluid is that model up to its memory-free
    BDF2 weights, so the first try's displacement residual drops by orders of magnitude and a step takes
    one iteration less (2 s: 3.66 -> 3.01 per step, measured), with the same tip motion."""
    settings = ["time.end=0.5", "structure.modes=0",
                "coupling.convergence=[{data: displacement, relative: 1.0e-8}, {data: force, relative: 1.0e-7}]",
                "coupling.acceleration={method: iqn-ils, initial_jacobian: added_mass}"]
    tips, means, first = {}, {}, {}
    for predictor in ("linear", "added_mass"):
        iterations, tips[predictor], lines = run_cantilever(settings + [f"coupling.predictor={predictor}"])
        # the first try's displacement residual of the steps after the three the correction waits for
        first[predictor] = max(float(line.split("displacement")[1].split("rel=")[1].split()[0])
                               for line in lines if " it   1 " in line and int(line.split()[1]) > 4)
        means[predictor] = float(np.mean(iterations))
    assert first["added_mass"] < 1e-3 * first["linear"], first
    assert means["added_mass"] <= means["linear"] - 0.5, means
    np.testing.assert_allclose(tips["added_mass"], tips["linear"], rtol=0, atol=1e-6 * np.abs(tips["linear"]).max())
