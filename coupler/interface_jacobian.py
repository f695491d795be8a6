"""The interface Jacobian of IQN-ILS's `initial_jacobian`: from the fluid's added-mass operator (`added_mass`)
or from the fluid's step response measured on the same shapes (`fluid_step`, coupler/scheme.py).

Serial Dirichlet-Neumann coupling iterates x -> x~ = S(F(x)) on the interface kinematics x (n, 12). Its
residual R(x) = S(F(x)) - x has the Jacobian R' = S' F' - I (docs/design.md §6.4):
* F' -- the fluid's loads per change of the kinematics within a step. At the pluck test's amplitudes the
  dominant part is the added mass: d loads = -M_a (da/dv) dv, with da/dv [1/s] the fluid's time
  discretisation (3 / (2 dt) for BDF2) and dv the velocity block (linear and angular) of dx;
* S' -- the structure's step compliance, `StructureSolver.linear_response`.
M_a is sampled on m basis shapes B (the structure's first vacuum modes, as accelerations): A = M_a B is
minus the fluid's `added_mass_loads(B)`. The symmetric rank-m operator M^_a = A G^-1 A^T with G = B^T A
equals M_a on span(B) (M^_a B = A) and is what the Jacobian uses. Then S' F' = U Z^T is of rank m,
U = S'(A) (12n x m), Z^T = -(da/dv) G^-1 A^T P (P: velocity rows), and R'^-1 follows from the
Sherman-Morrison-Woodbury identity with one m x m solve:
    (U Z^T - I)^-1 r = -(r + U (I - Z^T U)^-1 Z^T r).
Everything here is small dense algebra on the interface (6n x m); the fluid's work is the m operator solves
at start, the structure's m linear solves per distinct dt.
"""
from __future__ import annotations

import numpy as np

from coupler.solver_api import KINEMATICS_WIDTH, LOADS_WIDTH

VELOCITY_ROWS = slice(6, 12)     # linear and angular velocity in a kinematics row (coupler/solver_api.py)
#: eigenvalues of G below this fraction of the largest in size are dropped (shapes the fluid does not load)
RANK_FLOOR = 1.0e-10


class InterfaceJacobian:
    """R'^-1 from a sampled added mass: `set_operator` once, `set_response` per dt, `kappa` per step."""

    def __init__(self, modes: int, source: str = "added_mass"):
        self.modes = int(modes)         # basis size asked of the structure
        self.source = source            # "added_mass" (the fluid's operator) | "fluid_step" (its measured step)
        self.A = None                   # (6n, m) M_a B [N per (m/s^2) ...]
        self.G_inv = None               # (m, m) pseudo-inverse of B^T A [1/kg]
        self.responses: dict[float, np.ndarray] = {}   # dt -> U (12n, m)
        self.kappa = None               # the current step's da/dv [1/s]
        self.n = 0

    @property
    def ready(self) -> bool:
        return self.A is not None

    def set_operator(self, basis: np.ndarray, loads: np.ndarray) -> dict:
        """basis (m, n, 6) shapes taken as accelerations; loads (m, n, 6) the fluid's answer (-M_a B).
        Returns figures for the log: rank kept, the largest modal added mass [kg] and the asymmetry of G."""
        basis = np.asarray(basis, dtype=float)
        m, self.n = basis.shape[0], basis.shape[1]
        B = basis.reshape(m, self.n * LOADS_WIDTH).T
        A = -np.asarray(loads, dtype=float).reshape(m, self.n * LOADS_WIDTH).T
        G = B.T @ A
        scale = max(np.abs(G).max(), 1e-300)
        asymmetry = float(np.abs(G - G.T).max() / scale)
        lam, Q = np.linalg.eigh(0.5 * (G + G.T))
        # a measured step response need not be an added mass (positive): keep what is not noise
        keep = np.abs(lam) > RANK_FLOOR * np.abs(lam).max(initial=0.0)
        self.A = A
        self.G_inv = (Q[:, keep] / lam[keep]) @ Q[:, keep].T
        self.responses.clear()
        return {"rank": int(keep.sum()), "basis": m, "largest_modal_added_mass": float(lam[np.argmax(np.abs(lam))]) if lam.size else 0.0,
                "asymmetry": asymmetry}

    def added_mass_loads(self, acceleration: np.ndarray) -> np.ndarray:
        """-M^_a a: the model's load change (n, 6) for an interface acceleration change a (n, 6)."""
        a = np.asarray(acceleration, dtype=float).reshape(-1)
        return -(self.A @ (self.G_inv @ (self.A.T @ a))).reshape(self.n, LOADS_WIDTH)

    def response_loads(self) -> np.ndarray:
        """The m load cases (m, n, 6) whose structural response U the Jacobian needs: the columns of A."""
        return np.ascontiguousarray(self.A.T.reshape(-1, self.n, LOADS_WIDTH))

    def set_response(self, dt: float, kinematics: np.ndarray) -> None:
        """kinematics (m, n, 12): the structure's `linear_response(response_loads())` at step size dt."""
        m = self.A.shape[1]
        self.responses[float(dt)] = np.asarray(kinematics, dtype=float).reshape(m, -1).T

    def has_response(self, dt: float) -> bool:
        return float(dt) in self.responses

    def solve(self, r: np.ndarray, dt: float) -> np.ndarray:
        """R'^-1 r for a residual r (n, 12) of a step of size dt (after `kappa` is set for it)."""
        U = self.responses[float(dt)]
        shape = r.shape
        r = np.asarray(r, dtype=float).reshape(-1, KINEMATICS_WIDTH)

        def z_t(columns):      # Z^T applied to kinematics given as (n, 12) blocks stacked in columns
            velocity = columns.reshape(self.n, KINEMATICS_WIDTH, -1)[:, VELOCITY_ROWS, :].reshape(
                self.n * LOADS_WIDTH, -1)
            return -self.kappa * (self.G_inv @ (self.A.T @ velocity))

        zr = z_t(r.reshape(-1, 1))                                   # (m, 1)
        small = np.eye(U.shape[1]) - z_t(U)                          # I - Z^T U
        correction = U @ np.linalg.solve(small, zr)
        return -(r.reshape(-1, 1) + correction).reshape(shape)
