"""Wet natural modes by subspace iteration with the fluid's added-mass operator (docs/wet_modes.md).

The wet eigenproblem is K x = w^2 (M + A) x, where A (the added mass on the structure's DOFs) is known only
through the fluid: for interface accelerations X the fluid returns the loads F = -A X. A dense A would
cost one fluid solve per interface DOF; subspace iteration (Bathe's method) needs m solves per iteration:

    X_0 = the first m vacuum modes (M-orthonormal)
    repeat:  F_k = fluid loads for X_k taken as accelerations      (m solves, by the coupler's fluid)
             Rayleigh-Ritz: K_r = X^T K X,  M_r = X^T M X - X^T F   (A_r = -X^T F, symmetrised)
             K_r q = w^2 M_r q  ->  Ritz values w_i^2 and vectors Z = X Q
             X_{k+1} = orth_M( (K - s M)^-1 (M Z - F Q) )            (one inverse iteration of (M + A) Z)

The Ritz values are upper bounds that decrease monotonically; mode i converges like (w_i / w_{m+1})^2 per
iteration. Each step also returns the Ritz values of the leading (count + m) / 2 basis vectors: where they
already agree with the full basis's, more vectors would change nothing and the coupler can stop after one
fluid pass. Starting from the vacuum modes is what makes it fast: where the added mass is nearly
proportional to the structural mass (a uniform pipe) the first Rayleigh-Ritz is already close.

Structure solvers give this class their K, M (sparse, DOF space) and the map between DOF vectors and
interface shapes (n, 6) per node; the coupler only ever sees interface shapes and small matrices.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from coupler.solver_api import MODE_DIRECTIONS
from structure_solver.timoshenko.eigen import Modes, dominant_direction, natural_modes, translational_shares

SHIFT = -1.0       # rad^2/s^2: (K - SHIFT M) is positive definite even with rigid-body modes (eigen.py)


class WetModalSubspace:
    """K, M: sparse (ndof, ndof). to_interface(X (ndof, k)) -> (k, n, 6); from_interface(L (k, n, 6)) ->
    (ndof, k) (the loads as DOF force vectors: the transpose of to_interface); subspace: basis size m."""

    def __init__(self, K, M, to_interface: Callable, from_interface: Callable, subspace: int):
        self.K, self.M = K.tocsr(), M.tocsr()
        self.to_interface, self.from_interface = to_interface, from_interface
        self.vacuum = natural_modes(K, M, int(min(subspace, K.shape[0])))
        self.X = self.vacuum.shapes.copy()
        self._lu = spla.splu((self.K - SHIFT * self.M).tocsc())

    def start(self) -> dict[str, np.ndarray]:
        return {"basis": self.to_interface(self.X), "vacuum_frequencies_hz": self.vacuum.frequencies_hz.copy()}

    def step(self, loads: np.ndarray, count: int) -> dict[str, np.ndarray]:
        X, K, M = self.X, self.K, self.M
        m = X.shape[1]
        F = self.from_interface(np.asarray(loads, dtype=float))          # (ndof, m): F = -A X
        if F.shape != X.shape:
            raise ValueError(f"wet modes: loads for {F.shape[1]} basis vectors, expected {m}")
        K_r = X.T @ (K @ X)
        M_r = X.T @ (M @ X)
        A_r = -(X.T @ F)
        # A is symmetric (potential flow: Green's reciprocity); the discrete operator is to round-off or to the
        # fluid solver's tolerance, and Rayleigh-Ritz needs a symmetric pencil
        asymmetry = float(np.linalg.norm(A_r - A_r.T) / max(np.linalg.norm(A_r), 1e-300))
        A_r = 0.5 * (A_r + A_r.T)
        K_r = 0.5 * (K_r + K_r.T)
        M_r = 0.5 * (M_r + M_r.T)
        lam, Q = sla.eigh(K_r, M_r + A_r)
        count = int(min(count, m))
        # the same Rayleigh-Ritz on the leading part of the basis: its Ritz values bound the full basis's from
        # above, and how far apart they are estimates what more basis vectors would still change
        nested = max(count, (count + m) // 2)
        lam_nested = sla.eigh(K_r[:nested, :nested], (M_r + A_r)[:nested, :nested], eigvals_only=True)
        Z = X @ Q                                                      # (M + A)-orthonormal Ritz vectors
        # next basis: one inverse iteration (K - s M)^-1 (M + A) Z, M-orthonormalised
        Y = self._lu.solve(M @ Z - F @ Q)
        self.X = _m_orthonormal(Y, M)
        shapes_dof = Z[:, :count] / np.sqrt(np.einsum("ik,ik->k", Z[:, :count], M @ Z[:, :count]))
        big = np.argmax(np.abs(shapes_dof), axis=0)
        shapes_dof = shapes_dof * np.sign(shapes_dof[big, np.arange(count)])
        shares = translational_shares(Modes(np.zeros(count), shapes_dof), M)
        coefficients = self.vacuum.shapes.T @ (M @ shapes_dof)        # in the M-orthonormal vacuum modes
        weights = coefficients**2 / np.maximum(np.sum(coefficients**2, axis=0), 1e-300)
        omega2 = np.clip(lam[:count], 0.0, None)
        return {"frequencies_hz": np.sqrt(omega2) / (2 * np.pi),
                "nested_frequencies_hz": np.sqrt(np.clip(lam_nested[:count], 0.0, None)) / (2 * np.pi),
                "shapes": self.to_interface(shapes_dof),
                "translational_shares": shares,
                "direction": np.array([MODE_DIRECTIONS.index(d) for d in dominant_direction(shares)]),
                "vacuum_mode": np.argmax(weights, axis=0).astype(np.int64) + 1,
                "vacuum_share": np.max(weights, axis=0),
                "modal_added_mass": A_r,
                "added_mass_asymmetry": np.asarray(asymmetry),
                "basis": self.to_interface(self.X)}


def _m_orthonormal(Y: np.ndarray, M) -> np.ndarray:
    """M-orthonormal basis of the columns of Y (Cholesky of the Gram matrix, twice for round-off)."""
    for _ in range(2):
        gram = Y.T @ (M @ Y)
        gram = 0.5 * (gram + gram.T)
        L = np.linalg.cholesky(gram)
        Y = sla.solve_triangular(L, Y.T, lower=True).T
    return Y
