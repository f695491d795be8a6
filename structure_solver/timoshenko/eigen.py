"""Natural frequencies and mass-normalised mode shapes of K x = omega^2 M x.

Both paths work on the inverted pencil around a small negative shift sigma (so rigid-body modes at omega = 0
are allowed and K - sigma M is positive definite): mu = 1/(omega^2 - sigma) of (M, K - sigma M). Solving
(K, M) directly is not an option: stiff support springs (1e10 N/m and more) and tiny rotary masses make its
largest eigenvalue ~1e17, and a dense solver's absolute error eps*lambda_max would swamp the low modes we
want. Small systems use LAPACK's dense symmetric solver on (M, K - sigma M); larger ones ARPACK in
shift-invert mode with one sparse LU of K - sigma M.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

DENSE_LIMIT = 900  # DOFs up to which the dense solver is faster and more robust than ARPACK


@dataclass
class Modes:
    omega: np.ndarray      # (k,) circular frequencies [rad/s], ascending
    shapes: np.ndarray     # (ndof, k) mass-normalised: shapes.T M shapes = I

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)


def natural_modes(K, M, count: int, shift: float = -1.0) -> Modes:
    """The `count` lowest modes of (K, M) (sparse matrices). `shift` [rad^2/s^2] is the shift-invert point."""
    n = K.shape[0]
    count = int(min(count, n))
    if n <= DENSE_LIMIT or count >= n - 1:
        mu, vec = sla.eigh(M.toarray(), (K - shift * M).toarray(), subset_by_index=[n - count, n - 1])
        lam = shift + 1.0 / mu
    else:
        lu = spla.splu((K - shift * M).tocsc())
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
        # deterministic start vector: results must not depend on a random seed
        v0 = np.linspace(1.0, 2.0, n)
        lam, vec = spla.eigsh(K, k=count, M=M, sigma=shift, OPinv=op, which="LM", v0=v0, tol=1e-12)
    order = np.argsort(lam)
    lam, vec = lam[order], vec[:, order]
    # normalise (eigsh returns M-orthonormal vectors already; renormalise for round-off) and fix the sign so the
    # largest component is positive (reproducible output)
    vec = vec / np.sqrt(np.einsum("ik,ik->k", vec, M @ vec))
    big = np.argmax(np.abs(vec), axis=0)
    vec = vec * np.sign(vec[big, np.arange(vec.shape[1])])
    return Modes(np.sqrt(np.clip(lam, 0.0, None)), vec)


def translational_shares(modes: Modes, M) -> np.ndarray:
    """(k, 3) share of each mode's kinetic energy in global x, y, z translation [-] (rows sum to <= 1)."""
    n = modes.shapes.shape[0]
    out = np.zeros((modes.shapes.shape[1], 3))
    for d in range(3):
        mask = np.zeros(n)
        mask[d::6] = 1.0
        part = modes.shapes * mask[:, None]
        out[:, d] = np.einsum("ik,ik->k", part, M @ part)
    return out


def dominant_direction(shares: np.ndarray) -> list[str]:
    """'x', 'y' or 'z' of the largest translational share, or 'torsion' when translation carries < 10 %."""
    labels = np.array(["x", "y", "z"])[np.argmax(shares, axis=1)].tolist()
    return [lab if shares[i].sum() >= 0.1 else "torsion" for i, lab in enumerate(labels)]
