"""Acceleration of the fixed-point iteration x_{k+1} = G(x_k) of serial Dirichlet-Neumann coupling.

x is the interface kinematics sent to the fluid, x~ = G(x) what the structure returns, r = x~ - x.
Methods (docs/references.md §5 "Coupling"):
* `none`      x_{k+1} = x~_k
* `constant`  x_{k+1} = x_k + w r_k
* `aitken`    w_k = -w_{k-1} r_{k-1}.(r_k - r_{k-1}) / |r_k - r_{k-1}|^2 (preCICE's form), one w per data
              block; the first iteration of a step uses sign(w_prev) min(w_0, |w_prev|), so w is carried
              between steps
* `iqn-ils`   V = [dr], W = [dx~] (newest first, columns of `reused_steps` past steps kept), QR of V with a
              filter for nearly dependent columns, R c = -Q^T r_k, x_{k+1} = x~_k + W c
              (Degroote et al. 2009). With `initial_jacobian: added_mass` the part of the residual outside
              span(V) is not relaxed but given a Newton step with the Jacobian the fluid's added-mass
              operator implies (coupler/interface_jacobian.py): dx = -H0 (r - V c') - dX c' with
              c' = argmin |V c - r|, dX = W - V and H0 ~ R'^-1 (H0 = -I gives the plain method).
Inner products use per-block weights (displacement, rotation, velocity, angular velocity have different
units): each block is divided by its norm in the previous step's converged x~ (preCICE's value
preconditioner), frozen within a step.
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS

NORM_FLOOR = 1.0e-10   # in the data's SI unit per sqrt(entry): below this a block is "zero" for scaling


class BlockScaling:
    def __init__(self):
        self.weights = None

    def update(self, reference: np.ndarray) -> None:
        n = max(reference.shape[0], 1)
        weights = np.ones(reference.shape[1])
        for cols in KINEMATICS_FIELDS.values():
            norm = np.linalg.norm(reference[:, cols])
            weights[cols] = 1.0 / max(norm, NORM_FLOOR * np.sqrt(n * 3))
        self.weights = weights

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Scaled, flattened copy of an (n, 12) array."""
        w = self.weights if self.weights is not None else 1.0
        return (x * w).ravel()


class Acceleration:
    """Interface of all methods. `begin_step(reference, dt)` once per step, `next(x, x_tilde)` per iteration,
    `end_step()` when the step is converged (or accepted)."""

    omega = None   # the last relaxation factor, for logs (None: a quasi-Newton step)

    def __init__(self):
        self.scale = BlockScaling()

    def begin_step(self, reference: np.ndarray, dt: float | None = None) -> None:
        self.scale.update(reference)
        self.k = 0
        self.dt = dt

    def next(self, x: np.ndarray, x_tilde: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def end_step(self) -> None:
        pass


class NoAcceleration(Acceleration):
    def next(self, x, x_tilde):
        self.omega = 1.0
        return np.array(x_tilde, dtype=float)


class ConstantRelaxation(Acceleration):
    def __init__(self, omega: float):
        super().__init__()
        self.omega = float(omega)

    def next(self, x, x_tilde):
        return x + self.omega * (x_tilde - x)


class Aitken(Acceleration):
    """Aitken's dynamic relaxation with one factor per interface data block (displacement, rotation,
    velocity, angular velocity), each by preCICE's formula. One factor for all blocks would converge at the
    rate of the slowest: a fluid that responds to velocity but not to displacement makes the displacement
    block's eigenvalue 0 (ideal w = 1) while the velocity block's is about -m_a/m (ideal w = 1/(1 + m_a/m));
    a shared w shrinks the displacement residual only by (1 - w) per iteration."""

    def __init__(self, initial_relaxation: float):
        super().__init__()
        self.omega0 = float(initial_relaxation)
        self.blocks = list(KINEMATICS_FIELDS.values())
        self.omegas = np.full(len(self.blocks), self.omega0)
        self.r_prev = None

    @property
    def omega(self):
        return float(self.omegas[KINEMATICS_BLOCK_FOR_LOGS])

    def begin_step(self, reference, dt=None):
        super().begin_step(reference, dt)
        self.r_prev = None

    def next(self, x, x_tilde):
        r = x_tilde - x
        if self.r_prev is None:
            self.omegas = np.copysign(np.minimum(self.omega0, np.abs(self.omegas)), self.omegas)
        else:
            for i, cols in enumerate(self.blocks):
                rk, rp = r[:, cols].ravel(), self.r_prev[:, cols].ravel()
                dr = rk - rp
                denom = float(dr @ dr)
                if denom > 0:
                    self.omegas[i] = -self.omegas[i] * float(rp @ dr) / denom
        self.r_prev = r
        step = np.empty_like(r)
        for w, cols in zip(self.omegas, self.blocks):
            step[:, cols] = w * r[:, cols]
        return x + step


KINEMATICS_BLOCK_FOR_LOGS = 2   # the velocity block's factor is the one shown in logs


class IQNILS(Acceleration):
    def __init__(self, initial_relaxation: float, reused_steps: int = 8, filter: str = "qr2",
                 filter_limit: float = 1e-3, jacobian=None):
        super().__init__()
        self.jacobian = jacobian        # an InterfaceJacobian (set up by the scheme), or None
        self.omega0 = float(initial_relaxation)
        self.reused_steps = int(reused_steps)
        self.filter = filter
        self.filter_limit = float(filter_limit)
        self.past: list[tuple[list, list]] = []       # per past step: (dr columns, dx~ columns), unscaled
        self.V: list[np.ndarray] = []                  # this step, newest first (unscaled (n, 12) arrays)
        self.W: list[np.ndarray] = []
        self.r_prev = self.xt_prev = None
        self.columns_used = 0

    def begin_step(self, reference, dt=None):
        super().begin_step(reference, dt)
        self.V, self.W = [], []
        self.r_prev = self.xt_prev = None

    def end_step(self):
        if self.reused_steps > 0 and self.V:
            self.past.insert(0, (self.V, self.W))
            del self.past[self.reused_steps:]

    def forget_past(self) -> None:
        """Drop the columns reused from past steps (they were taken with another interface Jacobian)."""
        self.past.clear()

    def _columns(self):
        V = list(self.V)
        W = list(self.W)
        for pv, pw in self.past:
            V.extend(pv)
            W.extend(pw)
        return V, W

    def _filtered_qr(self, V: np.ndarray):
        """QR of V (columns newest first) dropping nearly dependent columns. Returns Q, R, kept indices."""
        if self.filter == "qr2":
            # Modified Gram-Schmidt in column order: drop a column whose component orthogonal to the kept
            # ones is below `limit` times its own norm (preCICE's QR2).
            q_cols, r_rows, kept = [], [], []
            for j in range(V.shape[1]):
                v = V[:, j].copy()
                norm0 = np.linalg.norm(v)
                coeffs = []
                for q in q_cols:
                    c = q @ v
                    v -= c * q
                    coeffs.append(c)
                norm = np.linalg.norm(v)
                if norm0 == 0 or norm < self.filter_limit * norm0:
                    continue
                q_cols.append(v / norm)
                r_rows.append((coeffs, norm))
                kept.append(j)
            m = len(kept)
            if m == 0:
                return None, None, []
            Q = np.column_stack(q_cols)
            R = np.zeros((m, m))
            for col, (coeffs, norm) in enumerate(r_rows):
                R[:len(coeffs), col] = coeffs
                R[col, col] = norm
            return Q, R, kept
        kept = list(range(V.shape[1]))
        while kept:
            Q, R = np.linalg.qr(V[:, kept])
            if self.filter == "none":
                return Q, R, kept
            diag = np.abs(np.diag(R))
            bad = np.flatnonzero(diag < self.filter_limit * np.linalg.norm(R))
            if not len(bad):
                return Q, R, kept
            del kept[int(bad[-1])]       # drop the oldest offending column and refactor (QR1)
        return None, None, []

    def next(self, x, x_tilde):
        r = x_tilde - x
        if self.r_prev is not None:
            self.V.insert(0, r - self.r_prev)
            self.W.insert(0, x_tilde - self.xt_prev)
        self.r_prev, self.xt_prev = r.copy(), np.array(x_tilde, dtype=float)
        V_list, W_list = self._columns()
        Q = R = None
        kept = []
        if V_list:
            Q, R, kept = self._filtered_qr(np.column_stack([self.scale(v) for v in V_list]))
        self.columns_used = len(kept)
        if not kept and self.jacobian is None:
            self.omega = self.omega0
            return x + self.omega0 * r
        self.omega = None
        c = np.linalg.solve(R, -Q.T @ self.scale(r)) if kept else []
        if self.jacobian is None:
            return x_tilde + sum(ci * W_list[j] for ci, j in zip(c, kept))
        # c = -c': r + V c is the part of r the secants do not explain, W - V the iterates' differences
        unexplained = r + sum(ci * V_list[j] for ci, j in zip(c, kept))
        secant_step = sum(ci * (W_list[j] - V_list[j]) for ci, j in zip(c, kept))
        return x - self.jacobian.solve(unexplained, self.dt) + secant_step


def from_case(spec: dict) -> Acceleration:
    method = spec["method"]
    if method == "none":
        return NoAcceleration()
    if method == "constant":
        return ConstantRelaxation(spec["initial_relaxation"])
    if method == "aitken":
        return Aitken(spec["initial_relaxation"])
    if method == "iqn-ils":
        jacobian = None
        if spec["initial_jacobian"] != "none":
            from coupler.interface_jacobian import InterfaceJacobian

            jacobian = InterfaceJacobian(spec["added_mass_modes"], spec["initial_jacobian"])
        return IQNILS(spec["initial_relaxation"], spec["reused_steps"], spec["filter"], spec["filter_limit"],
                      jacobian)
    raise ValueError(f"unknown acceleration {method!r}")
