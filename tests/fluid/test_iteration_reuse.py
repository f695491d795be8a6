"""What coupling iterations of one step share: the explicit terms of the same u^n (explicit_terms.py) and
the viscous predictor's solves of the same right-hand side (KrylovSolver.solve reuse=). Both must give
exactly what a fresh computation gives, and notice any change of their inputs."""
import numpy as np

from fluid_cases import cavity_config
from fluid_solver.navier_stokes import NavierStokesSolver

REFINED = {"refinement": {"levels": 1, "regions": [{"lower": [0.25, 0.25, 0.25], "upper": [0.75, 0.75, 0.75]}]}}


def _random_velocity(solver, seed):
    rng = np.random.default_rng(seed)
    for d in range(3):
        solver.u[d].setArray(rng.standard_normal(solver.u[d].getLocalSize()))


def test_explicit_terms_are_reused_only_for_the_same_velocity():
    for extra in ({}, REFINED):
        s = NavierStokesSolver(cavity_config(8, 100, **extra))
        grid = s.discretisation
        _random_velocity(s, 1)
        state = grid.explicit_state(s.u)
        N = grid.advection(state, s.scheme)
        assert grid.explicit_state(s.u) is state and grid.advection(state, s.scheme) is N
        assert grid.stability_limits(s.u, state, s.nu) is grid.stability_limits(s.u, state, s.nu)
        fresh = grid._advection(grid._explicit_state(s.u), s.scheme)
        for d in range(3):
            np.testing.assert_array_equal(N[d], fresh[d])
            assert not N[d].flags.writeable            # shared between iterations: read-only
        a = s.u[0].getArray()
        a[a.size // 2] += 1e-12                          # any change of u is a new state
        assert grid.explicit_state(s.u) is not state


def test_repeated_predictor_solves_are_answered_from_the_last_one():
    s = NavierStokesSolver(cavity_config(8, 100))
    ks = s.helmholtz_solvers(1.0e2)[0]
    rhs, x = s._rhs_u[0], s._ustar[0]
    rng = np.random.default_rng(2)
    b = rng.standard_normal(rhs.getLocalSize())
    guess = rng.standard_normal(rhs.getLocalSize())
    rhs.setArray(b)
    x.setArray(guess)
    its = ks.solve(rhs, x, warm_start=True, reuse=True)
    first = x.getArray().copy()
    x.setArray(guess)
    assert ks.solve(rhs, x, warm_start=True, reuse=True) == its and ks.reused == 1
    np.testing.assert_array_equal(x.getArray(), first)
    x.setArray(guess + 1e-9)                           # another guess: solved again
    ks.solve(rhs, x, warm_start=True, reuse=True)
    assert ks.reused == 1 and ks.solves == 2
    rhs.setArray(2 * b)                                # another right-hand side: solved again
    x.setArray(guess + 1e-9)
    ks.solve(rhs, x, warm_start=True, reuse=True)
    assert ks.reused == 1 and ks.solves == 3
    np.testing.assert_allclose(x.getArray(), 2 * first, rtol=1e-8, atol=1e-8 * np.abs(first).max())
