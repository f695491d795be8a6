"""Exact in-line force on a circular cylinder oscillating in a viscous fluid at rest (Stokes 1851, Wang 1968;
docs/references.md §3 "Added mass") and the least-squares fit of a recorded force against F = -m_a a - c v.

Per unit length, for x = A sin(w t): F = -C_a rho pi D^2/4 a - c_lin v with
G = 1 + 4 K1(ka) / (ka K0(ka)), a = D/2, k = sqrt(i w / nu), C_a = Re G, c_lin = -w Im G rho pi D^2 / 4.
"""
from __future__ import annotations

import numpy as np
from scipy.special import kv


def stokes_coefficients(diameter: float, frequency: float, nu: float) -> tuple[float, float]:
    """(C_a, c_lin / (rho pi D^2/4 w)) of the exact solution: the added-mass coefficient and the
    dimensionless linear damping -Im G."""
    omega = 2.0 * np.pi * frequency
    ka = np.sqrt(1j * omega / nu) * 0.5 * diameter
    G = 1.0 + 4.0 * kv(1, ka) / (ka * kv(0, ka))
    return float(G.real), float(-G.imag)


def fit_force(time, force, displacement_amplitude: float, frequency: float, density: float, diameter: float,
              length: float, periods_skipped: float = 1.0):
    """Least-squares fit of force(t) (N, in-line) = -m_a a(t) - c v(t) + const over whole periods after
    the first `periods_skipped`, for x = A sin(w t); returns (C_a, -Im G equivalent) per unit length."""
    time = np.asarray(time, dtype=float)
    force = np.asarray(force, dtype=float)
    omega = 2.0 * np.pi * frequency
    period = 1.0 / frequency
    n_periods = np.floor((time[-1] + 1e-9 * period) / period - periods_skipped)
    keep = (time > periods_skipped * period + 1e-12) & (time <= (periods_skipped + n_periods) * period + 1e-9)
    t = time[keep]
    v = displacement_amplitude * omega * np.cos(omega * t)
    a = -displacement_amplitude * omega**2 * np.sin(omega * t)
    basis = np.stack([-a, -v, np.ones_like(t)], axis=1)
    (m_a, c, _), *_ = np.linalg.lstsq(basis, force[keep], rcond=None)
    scale = density * np.pi * diameter**2 / 4.0 * length
    return m_a / scale, c / (scale * omega)


def unbounded(small, large, ratio: float):
    """The unbounded fluid's value of a coefficient (or array of them) from runs in square boxes of side L
    and ratio L: the slip walls' confinement falls as (D/L)^2 (potential flow's first image), so
    X = X_large + (X_large - X_small) / (ratio^2 - 1). Checked at beta = 20, D/h = 16: from 8 D and 16 D it
    predicts the 24 D box's C_a -3.43 % and damping -6.60 %; measured -3.42 % and -6.58 % (docs/fsi.md)."""
    return large + (large - small) / (ratio * ratio - 1.0)


def discrete_stokes_layer_damping(delta_over_h: float, wall: str) -> float:
    """The in-phase (dissipative) wall shear of Stokes' second problem on a uniform second-order grid, exact
    in time, relative to the exact layer's, rho nu U / delta (delta = sqrt(2 nu / w)): what a body-fitted
    grid would give for the damping of a layer delta/h cells thick, an independent yardstick for the
    immersed boundary's (docs/fsi.md "The damping of a thin Stokes layer").

    wall 'node': velocities at y = j h with u_0 = U on the wall, shear (u_1 - u_0)/h; wall 'face' (the MAC
    grid's tangential velocity next to a wall face): velocities at y = (j + 1/2) h, ghost u_-1 = 2U - u_0,
    shear 2 (u_0 - U)/h. The periodic state u_j = C lam^j solves i w u = nu (u_{j+1} - 2 u_j + u_{j-1})/h^2,
    lam + 1/lam = 2 + 2 i (h/delta)^2, |lam| < 1."""
    q = 1.0 / float(delta_over_h)
    z = 2j * q * q
    b = 2.0 + z
    lam = 0.5 * (b - np.sqrt(b * b - 4.0))
    if abs(lam) > 1.0:
        lam = 1.0 / lam
    if wall == "node":
        shear = (1.0 - lam) / q                       # -(du/dy) delta / U
    elif wall == "face":
        c = 2.0 / (z + 3.0 - lam)                     # u_0 / U from the first cell's equation
        shear = 2.0 * (1.0 - c) / q
    else:
        raise ValueError(f"wall must be 'node' or 'face', not {wall!r}")
    return float(shear.real)                          # the exact layer's: Re((1 + i) U / delta) delta / U = 1
