"""Taylor-Green vortex (docs/references.md §6 "Fluid"): order of accuracy in space and time, kinetic-energy decay.

Quasi-2D periodic box [0, 2 pi]^2, U = 1, k = 1, nu = 0.05 m^2/s, to t = 1 s. The scheme is second order
in space (MAC central differences; the limiter is inactive to leading order on this smooth field) and in
time (SBDF2), so halving h (or dt) should divide the error by ~4; we require an observed order >= 1.8,
which leaves room for the pre-asymptotic 16^2 grid and the SBDF1 first step (measured: 1.91, 2.02).
"""
import numpy as np
import pytest

from fluid_cases import observed_orders, taylor_green_config, velocity_error
from fluid_solver.navier_stokes import NavierStokesSolver


def run(n, steps, T=1.0, **extra):
    s = NavierStokesSolver(taylor_green_config(n, **extra))
    energy = [s.kinetic_energy()]
    for _ in range(steps):
        s.step(T / steps)
        energy.append(s.kinetic_energy())
    return s, np.array(energy)


def test_second_order_in_space():
    # dt = 1/80 s: the time error (~1e-5 at this dt, see the time test) is < 1 % of the 64^2 space error
    errors = [velocity_error(run(n, 80)[0]) for n in (16, 32, 64)]
    orders = observed_orders(errors)
    assert np.all(orders > 1.8), (errors, orders)
    assert errors[-1] < 2e-3        # measured 1.17e-3 on 64^2


@pytest.mark.parametrize("projection", ["incremental", "non_incremental"])
def test_second_order_in_time(projection):
    # same 32^2 grid for all runs; the reference uses dt = 1/256 s, so the spatial error cancels and the
    # reference's own time error (~(1/8)^2 of the dt = 1/32 run) biases the finest order by < 0.1
    ref, _ = run(32, 256, projection=projection)
    u_ref = [ref.u[d].getArray().copy() for d in range(2)]
    errors = []
    for steps in (8, 16, 32):
        s, _ = run(32, steps, projection=projection)
        errors.append(max(float(np.abs(s.u[d].getArray() - u_ref[d]).max()) for d in range(2)))
    orders = observed_orders(errors)
    assert np.all(orders > 1.8), (errors, orders)


def test_kinetic_energy_decay_rate():
    # exact rate -4 nu k^2 = -0.2 1/s; the discrete Laplacian and the advection's numerical dissipation
    # change it by O(h^2): measured +5.1 % on 32^2 and +1.2 % on 64^2 (ratio 4.2 = second order)
    deviations = []
    for n in (32, 64):
        s, energy = run(n, n)
        t = np.linspace(0.0, 1.0, n + 1)
        rate = np.polyfit(t, np.log(energy), 1)[0]
        deviations.append(abs(rate / (-4.0 * s.nu) - 1.0))
    assert deviations[1] < 0.02, deviations
    assert observed_orders(deviations)[0] > 1.8, deviations


def test_divergence_free_and_periodic_consistency():
    s, _ = run(32, 10)
    assert s.max_divergence() < 1e-10       # projection to rtol 1e-10 of an O(1) field on 32^2


def test_sbdf1_option_is_first_order_in_time():
    # the SBDF1 (backward/forward Euler) option: error ratio ~2 per halving of dt
    ref, _ = run(32, 256)
    u_ref = [ref.u[d].getArray().copy() for d in range(2)]
    errors = []
    for steps in (16, 32):
        s, _ = run(32, steps, time_scheme="sbdf1")
        errors.append(max(float(np.abs(s.u[d].getArray() - u_ref[d]).max()) for d in range(2)))
    assert 0.8 < observed_orders(errors)[0] < 1.3, errors


def test_variable_step_sbdf2_stays_second_order():
    # steps alternate between 0.75 and 1.25 of the mean (ratio w = 5/3 and 3/5): the variable-step
    # coefficients keep second order; with constant-step coefficients the error would be O(dt)
    ref, _ = run(32, 256)
    u_ref = [ref.u[d].getArray().copy() for d in range(2)]
    errors = []
    for steps in (16, 32):
        s = NavierStokesSolver(taylor_green_config(32))
        base = 1.0 / steps
        for i in range(steps):
            s.step(base * (0.75 if i % 2 == 0 else 1.25))
        assert s.t == pytest.approx(1.0)
        errors.append(max(float(np.abs(s.u[d].getArray() - u_ref[d]).max()) for d in range(2)))
    assert observed_orders(errors)[0] > 1.8, errors


@pytest.mark.parametrize("scheme", ["barton", "van_leer"])
def test_limited_advection_never_creates_kinetic_energy(scheme):
    # inviscid (nu = 0) Taylor-Green with a random perturbation, 32^2, CFL ~ 0.3: the monotone
    # reconstructions only dissipate, so the kinetic energy must not grow in any step (second-order
    # central does grow here, +5e-4 per step at worst: it is not energy-stable with extrapolated SBDF2)
    s = NavierStokesSolver(taylor_green_config(32, nu=0.0, advection=scheme))
    rng = np.random.default_rng(0)
    for d in range(2):
        a = s.u[d].getArray()
        a += 0.1 * rng.standard_normal(a.size)
    s.step(0.02)                                    # project the perturbed field first
    energy = [s.kinetic_energy()]
    for _ in range(100):
        s.step(0.05)
        energy.append(s.kinetic_energy())
    assert np.all(np.diff(energy) <= 1e-12 * energy[0]), np.diff(energy).max()
    assert energy[-1] < energy[0]
