"""The fluids' time discretisation: variable-step SBDF2 (SBDF1 on the first step), written once.

A step from t_n to t_{n+1} = t_n + dt, with the previous step dt_prev and w = dt / dt_prev, discretises
the time derivative and extrapolates the explicit terms as (Wang & Ruuth 2008, docs/references.md):

    dy/dt ~ a0 y^{n+1} + a1 y^n + a2 y^{n-1}        N^{n+1} ~ b0 N(y^n) + b1 N(y^{n-1})

    SBDF2: a0 = (1 + 2w) / ((1 + w) dt),  a1 = -(1 + w) / dt,  a2 = w^2 / ((1 + w) dt),  b0 = 1 + w,  b1 = -w
    SBDF1: a0 = 1 / dt,  a1 = -1 / dt,  a2 = 0,  b0 = 1,  b1 = 0     (first step, or `time_scheme: sbdf1`)

The Navier-Stokes projection stepper takes its coefficients from here and reports the ones it used; the
immersed boundary differentiates the interface kinematics with exactly those (its internal-fluid inertia
must match the fluid's own time derivative), and the velocity-driven stand-ins use the same formula.
"""
from __future__ import annotations

from dataclasses import dataclass

SCHEMES = ("sbdf1", "sbdf2")


@dataclass(frozen=True)
class BDFCoefficients:
    """Coefficients of one step [1/s for a0, a1, a2; 1 for b0, b1]; first: the one-step (SBDF1) formula."""
    a0: float
    a1: float
    a2: float
    b0: float
    b1: float
    first: bool

    def derivative(self, y_new, y_now, y_prev=None):
        """a0 y^{n+1} + a1 y^n + a2 y^{n-1}: the time derivative of y at t_{n+1} (y_prev unused when first)."""
        return self.a0 * y_new + self.a1 * y_now + (0.0 if self.first else self.a2 * y_prev)


class TimeDiscretisation:
    """scheme: "sbdf2" (SBDF1 on the first step) or "sbdf1" (every step)."""

    def __init__(self, scheme: str = "sbdf2"):
        if scheme not in SCHEMES:
            raise ValueError(f"time_scheme must be one of {SCHEMES}, not {scheme!r}")
        self.scheme = scheme

    def coefficients(self, dt: float, dt_prev: float | None) -> BDFCoefficients:
        """The coefficients of a step dt [s] after a step dt_prev [s] (None: no history, the first step)."""
        if dt_prev is None or self.scheme == "sbdf1":
            return BDFCoefficients(1.0 / dt, -1.0 / dt, 0.0, 1.0, 0.0, True)
        w = dt / dt_prev
        return BDFCoefficients((1.0 + 2.0 * w) / ((1.0 + w) * dt), -(1.0 + w) / dt, w * w / ((1.0 + w) * dt),
                               1.0 + w, -w, False)
