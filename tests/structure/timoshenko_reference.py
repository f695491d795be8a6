"""Exact Timoshenko-beam natural frequencies (docs/references.md §2), implemented independently of the solver.

Uniform beam: bending stiffness EI [N m2], shear stiffness kGA = kappa G A [N], mass per length rhoA [kg/m],
rotary inertia per length rhoI [kg m], length L [m]. Returns circular frequencies omega [rad/s].
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

EB_CANTILEVER = (1.875104, 4.694091, 7.854757)   # beta L, clamped-free


def simply_supported_omega(EI, kGA, rhoA, rhoI, L, n):
    """Closed form (code_aster V2.04.302): Omega_n = rhoA L^4 omega^2 / EI, j = I/(A L^2), g = EI/(kGA L^2)."""
    j = rhoI / (rhoA * L ** 2)
    g = EI / (kGA * L ** 2)
    lam2 = (n * math.pi) ** 2
    omega_bar = ((g + j) * lam2 + 1 - math.sqrt((g - j) ** 2 * lam2 ** 2 + 2 * (g + j) * lam2 + 1)) / (2 * g * j)
    return math.sqrt(omega_bar * EI / (rhoA * L ** 4))


def _cantilever_determinant(omega, EI, kGA, rhoA, rhoI, L):
    """Boundary determinant of kGA(w'' - psi') + rhoA w^2 w = 0, EI psi'' + kGA(w' - psi) + rhoI w^2 psi = 0
    with w = psi = 0 at x = 0 and psi' = 0, w' - psi = 0 at x = L (below the shear cut-off frequency)."""
    w2 = omega * omega
    # s^4 kGA EI + s^2 (kGA rhoI + rhoA EI) w^2 + rhoA w^2 (rhoI w^2 - kGA) = 0, quadratic in s^2
    qa, qb, qc = kGA * EI, (kGA * rhoI + rhoA * EI) * w2, rhoA * w2 * (rhoI * w2 - kGA)
    disc = math.sqrt(qb * qb - 4 * qa * qc)
    r1, r2 = (-qb + disc) / (2 * qa), (-qb - disc) / (2 * qa)     # r1 > 0 > r2
    a, b = math.sqrt(r1), math.sqrt(-r2)
    c = rhoA * w2 / kGA
    alpha = (a * a + c) / a       # w = cosh(ax) -> psi = alpha sinh(ax); w = sinh -> psi = alpha cosh
    beta = (c - b * b) / b        # w = cos(bx)  -> psi = beta sin(bx);   w = sin  -> psi = -beta cos
    # scale the hyperbolic columns by e^{-aL} so the determinant stays O(1) for slender beams
    e = math.exp(-a * L)
    ch, sh = math.cosh(a * L) * e, math.sinh(a * L) * e
    cb, sb = math.cos(b * L), math.sin(b * L)
    m = np.array([
        [e, 0.0, 1.0, 0.0],                                        # w(0)
        [0.0, alpha * e, 0.0, -beta],                              # psi(0)
        [alpha * a * ch, alpha * a * sh, beta * b * cb, beta * b * sb],   # psi'(L)
        [(a - alpha) * sh, (a - alpha) * ch, -(b + beta) * sb, (b + beta) * cb],  # w'(L) - psi(L)
    ])
    return float(np.linalg.det(m))


def cantilever_omegas(EI, kGA, rhoA, rhoI, L, count=3):
    """The lowest `count` roots of the cantilever determinant [rad/s], bracketed on a fine scan that starts from
    Euler-Bernoulli estimates (the Timoshenko roots lie below them)."""
    eb1 = EB_CANTILEVER[0] ** 2 / L ** 2 * math.sqrt(EI / rhoA)
    grid = np.linspace(0.05 * eb1, 1.2 * (2 * count) ** 2 * eb1, 20000)
    vals = np.array([_cantilever_determinant(w, EI, kGA, rhoA, rhoI, L) for w in grid])
    roots = []
    for i in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]:
        roots.append(brentq(_cantilever_determinant, grid[i], grid[i + 1], args=(EI, kGA, rhoA, rhoI, L),
                            xtol=1e-14 * grid[i], rtol=1e-14))
        if len(roots) == count:
            break
    return np.array(roots)
