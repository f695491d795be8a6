"""Advection kernels: Barton's rule, limiter properties, conservation (pure numpy, no PETSc)."""
import numpy as np
import pytest

from fluid_solver.navier_stokes.advection import advection_term, face_value


def test_barton_rule_cases():
    v = np.array([1.0])
    # rising data (phi_{i+1} > phi_i): max(Q3, min(Q1, Q2)) with Q1 = 1.5, Q2 = 2 -> 1.5
    assert face_value(*[np.array([x]) for x in (0.0, 1.0, 3.0, 9.0)], v, "barton")[0] == 1.5
    # local maximum at i: Q1 = 1.5, Q2 = 0.5, falling -> min(1, max(1.5, 0.5)) = 1
    assert face_value(*[np.array([x]) for x in (0.0, 1.0, 0.0, 9.0)], v, "barton")[0] == 1.0
    # negative velocity mirrors: upwind cell is i+1, far-upwind i+2
    assert face_value(*[np.array([x]) for x in (9.0, 3.0, 1.0, 0.0)], -v, "barton")[0] == 1.5


def test_barton_equals_minmod_slope():
    # Barton's min/max rule is algebraically phi_U + minmod(phi_U - phi_UU, phi_D - phi_U) / 2
    rng = np.random.default_rng(1)
    phis = [rng.standard_normal(1000) for _ in range(4)]
    vel = rng.standard_normal(1000)
    assert np.allclose(face_value(*phis, vel, "barton"), face_value(*phis, vel, "minmod"))


@pytest.mark.parametrize("scheme", ["barton", "van_leer", "superbee"])
def test_limited_face_values_stay_within_neighbours(scheme):
    rng = np.random.default_rng(2)
    phis = [rng.standard_normal(2000) for _ in range(4)]
    vel = rng.standard_normal(2000)
    f = face_value(*phis, vel, scheme)
    lo = np.minimum(phis[1], phis[2])
    hi = np.maximum(phis[1], phis[2])
    assert np.all(f >= lo - 1e-14) and np.all(f <= hi + 1e-14)


def test_central_is_not_monotone_but_exact_for_linear():
    phis = [np.array([x]) for x in (0.0, 0.0, 1.0, 1.0)]
    assert face_value(*phis, np.array([1.0]), "central")[0] == 0.5
    lin = [np.array([x]) for x in (1.0, 2.0, 3.0, 4.0)]
    for s in ("barton", "van_leer", "superbee", "central"):
        assert face_value(*lin, np.array([1.0]), s)[0] == pytest.approx(2.5)


@pytest.mark.parametrize("scheme", ["barton", "van_leer", "central"])
def test_advection_is_conservative_on_a_periodic_patch(scheme):
    # with periodic ghosts the flux differences telescope: sum of N_d over the patch is zero
    rng = np.random.default_rng(3)
    nc, g = (6, 5, 4), 2
    inner = [rng.standard_normal(nc) for _ in range(3)]
    padded = []
    for d in range(3):
        a = np.pad(inner[d], g, mode="wrap")
        a = np.concatenate([a, np.take(a, [g], axis=d)], axis=d)   # face n duplicates face 0
        padded.append(a)
    for d in range(3):
        N = advection_term(padded, d, nc, np.array([0.1, 0.2, 0.3]), g, scheme)
        s = [slice(None)] * 3
        s[d] = slice(0, nc[d])          # distinct faces only
        assert abs(N[tuple(s)].sum()) < 1e-11 * np.abs(N).sum()
