"""The thin viscous layer's wall-shear correction (fluid_solver/immersed_boundary/layer_correction.py): the
one-dimensional discrete Stokes layer it takes its coefficient from, and the time-domain filter that applies
it (docs/fsi.md "The damping of a thin Stokes layer")."""
from __future__ import annotations

import numpy as np
import pytest

from fluid_solver.immersed_boundary.kernels import hat2, peskin4, roma3
from fluid_solver.immersed_boundary.layer_correction import (CAP_DELTA_H, LayerCorrection, discrete_layer_error,
                                                             layer_coefficient, layer_error_terms)
from fluid_solver.time_discretisation import TimeDiscretisation


def test_the_discrete_layer_converges_to_the_exact_stokes_layer():
    # Stokes' second problem outside a slab whose interior translates: the exterior wall shear is
    # nu (1 + i) U / delta per wall. The IB's discrete error falls at second order in h / delta where the
    # layer is thin (the (h/delta)^2 term the correction removes): from 1 h to 2 h by 3.4-4.6x on the
    # offset mean. On resolved layers what is left is first order (where the effective wall sits):
    # measured 2.2 %, 1.4 %, 0.9 % at 8, 16, 32 h.
    def mean_error(delta_h):
        return np.mean([discrete_layer_error(roma3, 0.5, delta_h, o) for o in np.arange(16) / 16])

    e1, e2 = mean_error(1.0), mean_error(2.0)
    assert 3.0 < abs(e1) / abs(e2) < 5.0, (e1, e2)
    e8, e16, e32 = mean_error(8.0), mean_error(16.0), mean_error(32.0)
    assert abs(e8) < 0.025 and abs(e16) < 0.016 and abs(e32) < 0.7 * abs(e16), (e8, e16, e32)
    # the damping (the in-phase part: Re e - Im e) comes out low for a thin layer, as on the Stokes cylinder
    # (docs/fsi.md: -10.6 % at delta = 1.28 h with Roma's kernel at 0.5 h in the 8 D box, -13.3 % in an
    # unbounded fluid; the model gives -9.2 %)
    e = np.mean([discrete_layer_error(roma3, 0.5, 1.28, o) for o in np.arange(16) / 16])
    assert -0.11 < e.real - e.imag < -0.08, e


def test_the_error_is_a_wall_offset_and_a_second_order_term():
    # e = s (1 + i) (h/delta) + a i w h^2/nu fits the model within 0.003-0.008 over delta = 1-2 h (|e| up to
    # 0.19). s is where the layer's effective wall sits outside the true one: it follows the retraction one
    # for one (Roma's kernel: s = 0.53 h - r); a is the kernel's own, the same at every retraction (0.074-
    # 0.077 for Roma's, 0.100 for Peskin's 4-point, 0.085 for the hat).
    fits = {r: layer_error_terms(roma3, r) for r in (0.3, 0.4, 0.5)}
    for r, (offset, a, residual) in fits.items():
        assert offset == pytest.approx(0.53 - r, abs=0.01), (r, offset)
        assert 0.072 < a < 0.079 and residual < 0.004, (r, a, residual)
    assert layer_coefficient(roma3, 0.4) == fits[0.4][1]
    offset, a, residual = layer_error_terms(peskin4, 0.5)
    assert offset == pytest.approx(0.27, abs=0.01) and a == pytest.approx(0.100, abs=0.003) and residual < 0.008
    offset, a, residual = layer_error_terms(hat2, 0.3)
    assert offset == pytest.approx(0.03, abs=0.01) and a == pytest.approx(0.085, abs=0.003) and residual < 0.005


def run_filter(correction, forces, normals, dt):
    scheme = TimeDiscretisation("sbdf2")
    out, dt_prev = [], None
    for f in forces:
        bdf = scheme.coefficients(dt, dt_prev)
        out.append(correction.correct(f, normals, bdf))
        correction.commit()
        dt_prev = dt
    return np.asarray(out)


def test_the_filter_applies_the_transfer_function_to_the_tangential_part():
    # A tangential force sin(w t) at a point whose normal is x: the corrected force is the input times
    # 1 - i w tau / (1 + i w / w_cap) in the periodic state, to SBDF2's O(w dt)^2; the normal part passes.
    h, nu, a = 1e-3, 1e-6, 0.096
    omega, dt = 2 * np.pi * 0.05, 0.02
    correction = LayerCorrection(a, h, nu)
    tau, cap = a * h * h / nu, 2 * nu / (CAP_DELTA_H * h) ** 2
    assert correction.tau == pytest.approx(tau) and correction.cap == pytest.approx(cap)
    t = dt * np.arange(1, 4001)
    normals = np.array([[1.0, 0.0, 0.0]])
    forces = np.zeros((t.size, 1, 3))
    forces[:, 0, 0] = 0.3 * np.sin(omega * t)          # normal: untouched
    forces[:, 0, 1] = np.sin(omega * t)                # tangential
    out = run_filter(correction, forces, normals, dt)
    np.testing.assert_allclose(out[:, 0, 0], forces[:, 0, 0], rtol=0, atol=1e-15)
    assert np.all(out[:, 0, 2] == 0.0)
    gain = 1 - 1j * omega * tau / (1 + 1j * omega / cap)
    expected = np.imag(gain * np.exp(1j * omega * t))
    keep = t > 0.5 * t[-1]
    assert np.abs(out[keep, 0, 1] - expected[keep]).max() < 2e-3 * abs(gain), abs(gain)
    # a step-to-step alternation keeps about the high-frequency gain |1 - tau w_cap| = 0.23 (0.235 with
    # SBDF2's coefficients and the start); a pure derivative would multiply it by ~2 tau / dt = 192
    correction = LayerCorrection(a, h, nu)
    saw = np.zeros((400, 1, 3))
    saw[:, 0, 1] = (-1.0) ** np.arange(400)
    out = run_filter(correction, saw, normals, 1e-3)
    assert np.abs(out[200:, 0, 1]).max() <= 1.05 * abs(1 - tau * cap)


def test_the_state_restarts_bit_for_bit():
    h, nu, dt = 1e-3, 1e-6, 0.02
    normals = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    rng = np.random.default_rng(3)
    forces = rng.standard_normal((12, 2, 3))
    whole = run_filter(LayerCorrection(0.1, h, nu), forces, normals, dt)
    first = LayerCorrection(0.1, h, nu)
    assert first.state() == {}
    run_filter(first, forces[:6], normals, dt)
    second = LayerCorrection(0.1, h, nu)
    second.restore(first.state())
    scheme = TimeDiscretisation("sbdf2")
    rest = []
    for f in forces[6:]:
        rest.append(second.correct(f, normals, scheme.coefficients(dt, dt)))
        second.commit()
    np.testing.assert_array_equal(np.asarray(rest), whole[6:])
