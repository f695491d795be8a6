"""Time integrators for M a + C v + K u = f(t), one step at a time, as pure functions of (state, load).

`step(state, dt, f1)` never modifies `state` (states are immutable values), so a coupling iteration can be
repeated from the same saved state any number of times. The load is piecewise linear in time between step
ends: state.f at t0, f1 at t0 + dt.

* `Newmark` — average acceleration (beta = 1/4, gamma = 1/2): unconditionally stable, second order, no
  numerical dissipation (conserves the energy of a free undamped linear system to round-off).
* `GeneralizedAlpha` — Chung & Hulbert (1993) with high-frequency spectral radius rho_inf: second order,
  dissipates the poorly resolved high modes (rho_inf = 1: no dissipation).
* `ModalRKF45` — the seed paper's choice: u = q_static + Phi eta with the lowest modes Phi (mass normalised),
  eta'' + (gamma + beta omega^2) eta' + omega^2 eta = Phi^T (f - W) as a first-order state space integrated by
  Runge-Kutta-Fehlberg 4(5) with local error control (error of the modal displacements and velocities relative
  to their largest component; the 5th-order solution is kept).

The implicit schemes factorise their effective stiffness once per distinct dt (scipy splu) and reuse it for
every iteration and step with that dt.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from structure_solver.timoshenko.eigen import natural_modes


@dataclass(frozen=True)
class State:
    t: float              # [s]
    u: np.ndarray         # (ndof,) displacement [m, rad]
    v: np.ndarray         # velocity [m/s, rad/s]
    a: np.ndarray         # acceleration [m/s2, rad/s2]
    f: np.ndarray         # total applied load at t [N, N m]
    modal: tuple | None = None   # ModalRKF45: (eta, eta_dot, suggested substep [s])


class _FactorCache:
    """splu factorisations keyed by dt (a coupled run uses one dt; keep a couple in case it changes)."""

    def __init__(self, build, keep: int = 2):
        self._build, self._keep, self._items = build, keep, {}

    def __call__(self, dt: float):
        key = float(dt)
        if key not in self._items:
            if len(self._items) >= self._keep:
                self._items.pop(next(iter(self._items)))
            self._items[key] = spla.splu(self._build(key).tocsc())
        return self._items[key]


class _Implicit:
    def __init__(self, M, C, K):
        self.M, self.C, self.K = M.tocsr(), C.tocsr(), K.tocsr()
        self._mass_lu = None

    def initial_state(self, u0, v0, f0, t0: float = 0.0) -> State:
        """State at t0 with the acceleration from the equation of motion."""
        if self._mass_lu is None:
            self._mass_lu = spla.splu(self.M.tocsc())
        a0 = self._mass_lu.solve(f0 - self.C @ v0 - self.K @ u0)
        return State(float(t0), np.array(u0, float), np.array(v0, float), a0, np.array(f0, float))


class Newmark(_Implicit):
    def __init__(self, M, C, K, beta: float = 0.25, gamma: float = 0.5):
        super().__init__(M, C, K)
        self.beta, self.gamma = beta, gamma
        self._lu = _FactorCache(lambda dt: self.K + (gamma / (beta * dt)) * self.C + (1 / (beta * dt * dt)) * self.M)

    def step(self, s: State, dt: float, f1: np.ndarray) -> State:
        b, g = self.beta, self.gamma
        rhs = (f1 + self.M @ (s.u / (b * dt * dt) + s.v / (b * dt) + (0.5 / b - 1) * s.a)
               + self.C @ (g / (b * dt) * s.u + (g / b - 1) * s.v + dt * (0.5 * g / b - 1) * s.a))
        u1 = self._lu(dt).solve(rhs)
        a1 = (u1 - s.u) / (b * dt * dt) - s.v / (b * dt) - (0.5 / b - 1) * s.a
        v1 = s.v + dt * ((1 - g) * s.a + g * a1)
        return State(s.t + dt, u1, v1, a1, np.array(f1, float))

    def load_response(self, dt: float, df: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(du, dv) of `step` per change df (ndof, m) of f1: step is affine in f1."""
        du = self._lu(dt).solve(np.asarray(df, float))
        return du, (self.gamma / (self.beta * dt)) * du


class GeneralizedAlpha(_Implicit):
    def __init__(self, M, C, K, spectral_radius: float = 0.9):
        super().__init__(M, C, K)
        r = float(spectral_radius)
        self.alpha_m = (2 * r - 1) / (r + 1)
        self.alpha_f = r / (r + 1)
        self.gamma = 0.5 - self.alpha_m + self.alpha_f
        self.beta = 0.25 * (1 - self.alpha_m + self.alpha_f) ** 2
        am, af, b, g = self.alpha_m, self.alpha_f, self.beta, self.gamma
        self._lu = _FactorCache(lambda dt: (1 - af) * self.K + ((1 - af) * g / (b * dt)) * self.C
                                + ((1 - am) / (b * dt * dt)) * self.M)

    def step(self, s: State, dt: float, f1: np.ndarray) -> State:
        am, af, b, g = self.alpha_m, self.alpha_f, self.beta, self.gamma
        pred = s.u + dt * s.v + dt * dt * (0.5 - b) * s.a          # u1 - beta dt^2 a1
        v_pred = s.v + dt * (1 - g) * s.a                            # v1 - gamma dt a1
        rhs = ((1 - af) * f1 + af * s.f
               - self.M @ (am * s.a - (1 - am) / (b * dt * dt) * pred)
               - self.C @ (af * s.v + (1 - af) * (v_pred - g / (b * dt) * pred))
               - af * (self.K @ s.u))
        u1 = self._lu(dt).solve(rhs)
        a1 = (u1 - pred) / (b * dt * dt)
        v1 = v_pred + g * dt * a1
        return State(s.t + dt, u1, v1, a1, np.array(f1, float))

    def load_response(self, dt: float, df: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(du, dv) of `step` per change df (ndof, m) of f1: step is affine in f1."""
        du = self._lu(dt).solve((1 - self.alpha_f) * np.asarray(df, float))
        return du, (self.gamma / (self.beta * dt)) * du


# Fehlberg's 4(5) pair
_C = np.array([0.0, 1 / 4, 3 / 8, 12 / 13, 1.0, 1 / 2])
_A = [[],
      [1 / 4],
      [3 / 32, 9 / 32],
      [1932 / 2197, -7200 / 2197, 7296 / 2197],
      [439 / 216, -8.0, 3680 / 513, -845 / 4104],
      [-8 / 27, 2.0, -3544 / 2565, 1859 / 4104, -11 / 40]]
_B5 = np.array([16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55])
_B4 = np.array([25 / 216, 0.0, 1408 / 2565, 2197 / 4104, -1 / 5, 0.0])


class ModalRKF45:
    """Modal state-space integration with RKF45. Needs Rayleigh damping (gamma, beta) so that the modal
    damping is diagonal, and the static load W with its displacement q = K^-1 W (the modal expansion is about q,
    so the static state itself is exact, not truncated)."""

    def __init__(self, M, K, static_load, static_displacement, n_modes: int, rayleigh=(0.0, 0.0),
                 rtol: float = 1e-6, atol: float = 1e-12, modes=None):
        self.M = M.tocsr()
        self.modes = modes if modes is not None else natural_modes(K, M, n_modes)
        self.phi = np.ascontiguousarray(self.modes.shapes)
        self.omega2 = self.modes.omega ** 2
        self.damp = rayleigh[0] + rayleigh[1] * self.omega2          # 2 zeta omega per mode [1/s]
        self.W = np.asarray(static_load, float)
        self.q = np.asarray(static_displacement, float)
        self.rtol, self.atol = float(rtol), float(atol)
        self.substeps = 0     # accepted RKF substeps so far (diagnostics)

    def initial_state(self, u0, v0, f0, t0: float = 0.0) -> State:
        eta = self.phi.T @ (self.M @ (np.asarray(u0, float) - self.q))
        eta_dot = self.phi.T @ (self.M @ np.asarray(v0, float))
        p0 = self.phi.T @ (np.asarray(f0, float) - self.W)
        acc = p0 - self.damp * eta_dot - self.omega2 * eta
        return self._expand(float(t0), eta, eta_dot, acc, f0, h=np.inf)

    def _expand(self, t, eta, eta_dot, eta_ddot, f, h) -> State:
        return State(t, self.q + self.phi @ eta, self.phi @ eta_dot, self.phi @ eta_ddot, np.array(f, float),
                     (eta, eta_dot, h))

    def step(self, s: State, dt: float, f1: np.ndarray) -> State:
        eta0, eta_dot0, h = s.modal
        p0 = self.phi.T @ (s.f - self.W)
        dp = self.phi.T @ (np.asarray(f1, float) - s.f) / dt
        k = eta0.size

        def rhs(tau, y):  # tau: time since the step start [s]
            return np.concatenate([y[k:], p0 + dp * tau - self.damp * y[k:] - self.omega2 * y[:k]])

        y = np.concatenate([eta0, eta_dot0])
        tau = 0.0
        # a substep never exceeds the coupling step; the explicit stability limit is about 2.8/omega_max
        h = min(h, dt, 2.0 / np.sqrt(self.omega2.max() + 1e-300) if self.omega2.size else dt)
        stages = np.empty((6, 2 * k))
        while tau < dt * (1 - 1e-12):
            h = min(h, dt - tau)
            stages[0] = rhs(tau, y)
            for i in range(1, 6):
                stages[i] = rhs(tau + _C[i] * h, y + h * np.dot(_A[i], stages[:i]))
            y5 = y + h * (_B5 @ stages)
            err = h * ((_B5 - _B4) @ stages)
            # error relative to the largest modal displacement / velocity (not per mode: the many modes with
            # near-zero amplitude would otherwise force absurdly small substeps to resolve noise)
            scale_d = self.atol + self.rtol * max(np.abs(y[:k]).max(), np.abs(y5[:k]).max())
            scale_v = self.atol + self.rtol * max(np.abs(y[k:]).max(), np.abs(y5[k:]).max())
            ratio = max(float(np.abs(err[:k]).max()) / scale_d, float(np.abs(err[k:]).max()) / scale_v)
            if ratio <= 1.0:
                tau += h
                y = y5
                self.substeps += 1
            h *= min(5.0, max(0.2, 0.9 * ratio ** -0.2 if ratio > 0 else 5.0))
        acc = rhs(dt, y)[k:]
        return self._expand(s.t + dt, y[:k], y[k:], acc, f1, h)

    def load_response(self, dt: float, df: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(du, dv) per change df (ndof, m) of f1, exact for the modal equations (the RKF45 steps follow them
        to their tolerance): a load ramping from 0 to Phi^T df over the step, from rest, per mode by the
        matrix exponential of the augmented system z = (eta, eta', tau/dt, 1/dt)."""
        from scipy.linalg import expm

        k = self.omega2.size
        system = np.zeros((k, 4, 4))
        system[:, 0, 1] = 1.0
        system[:, 1, 0] = -self.omega2
        system[:, 1, 1] = -self.damp
        system[:, 1, 2] = 1.0            # unit modal load at the step end, linear in time
        system[:, 2, 3] = 1.0
        gains = expm(system * dt)[:, 0:2, 3] / dt          # (k, 2): eta, eta' at dt for z0 = (0, 0, 0, 1/dt)
        p = self.phi.T @ np.asarray(df, float)               # (k, m)
        return self.phi @ (gains[:, 0:1] * p), self.phi @ (gains[:, 1:2] * p)


def make_integrator(beam, name: str, options: dict | None = None):
    """The integrator of schema `integrator` for an assembled `Beam`; `options` is the integrator's section of
    the case (`generalized_alpha` or `modal_rkf45`) with the schema's defaults filled in."""
    if name == "newmark":
        return Newmark(beam.M, beam.C, beam.K)
    if name == "generalized_alpha":
        return GeneralizedAlpha(beam.M, beam.C, beam.K, options["spectral_radius"])
    if name == "modal_rkf45":
        return ModalRKF45(beam.M, beam.K, beam.W, beam.static_displacement, options["modes"],
                          beam.rayleigh, options["relative_tolerance"],
                          options["absolute_tolerance"])
    raise ValueError(f"unknown integrator {name!r}")
