"""The IB projection's local patch operator: the couplings of its Schur complement between patches a few
lattice cubes apart, found by probing, factorised as the fine level of a two-level preconditioner
(docs/fsi.md "A two-level preconditioner for the IB projection").

Why: after the breathing deflation (ib_deflation.py) GMRES still converged by a steady 0.66-0.68 per
iteration on the seed spool, 21-27 iterations for the first coupling iteration of a step. The Ritz values
spread over 0.0105-0.327 and the slow eigenvectors are rough patterns on small and large patches: a local
property of the operator (the kernels' overlap and the pressure's near field), which a coarse space of
smooth patterns cannot reach. The local operator holds exactly that part.

Probing (Curtis, Powell & Reid 1974): the patches whose lattice cubes are congruent modulo `colours` on
every axis share one probe vector (one apply of A, i.e. one pressure solve, per colour and component).
With colours = 2 radius + 1, the patches within `radius` cubes (Chebyshev distance) of a patch all have
different colours, so each probe's response there belongs to one patch; it is polluted only by the patches
of the same colour `colours` cubes away and more, through the pressure's dipole field (decaying as r^-3).
Measured on the seed spool (first try of step 3, 13 719 patches): radius 1 (27 probes) 17 iterations,
radius 2 (125 probes, 26 s) 8, radius 3 (343 probes, 63 s) 7, against 21 with the deflation alone.

The two-level preconditioner (ADEF1; Tang, Nabben, Vuik & Erlangga 2009, "Comparison of two-level
preconditioners derived from deflation, domain decomposition and multigrid methods"): with the coarse
space U of the deflation, T = U* A U and Q = U T^-1 U*,

    M^-1 v = L^-1 (v - A Q v) + Q v

where L is the local operator and A Q v = (A U) T^-1 U* v reuses the A U of the deflation's build. Q solves
the coarse space exactly (each beam node's breathing, where L alone is far from A because A is nearly
singular there, and its translations, where a coupling iteration's start residual lies), and L^-1 takes
the rough rest. As a right preconditioner GMRES still minimises A's own residual. In the seed spool's
coupled run the first try of a step took 7.3 GMRES iterations instead of 26.8.
"""
from __future__ import annotations

import logging
import time

import numpy as np

from .ib_deflation import BUILD_RTOL

log = logging.getLogger(__name__)


def lattice_offsets(radius: int) -> np.ndarray:
    """(k, 3) the integer offsets of Chebyshev distance <= radius."""
    r = np.arange(-radius, radius + 1)
    return np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)


class LocalPatchOperator:
    """matrix: the probed local operator (scipy CSC) on the flat patch unknowns; factorised with SuperLU."""

    def __init__(self, matrix):
        from scipy.sparse.linalg import splu

        self.matrix = matrix.tocsc()
        self._lu = splu(self.matrix)

    @classmethod
    def probe(cls, projection, radius: int, rtol: float = BUILD_RTOL) -> "LocalPatchOperator":
        """The local operator of `projection`'s Galerkin operator R* A R (without the viscous step's H^-1,
        as the deflation) at the body's points now: (2 radius + 1)^3 applies of A per component."""
        from scipy import sparse

        patches = projection.patches
        if patches.cubes is None:
            raise ValueError("the local patch operator needs force patches in lattice cubes (force_spacing > 0)")
        n = patches.count
        components = 1 if projection.normals is not None else 3
        colours = 2 * radius + 1
        # lattice coordinates shifted so that every neighbour's coordinates stay >= 0: one integer code each
        cubes = patches.cubes - patches.cubes.min(axis=0) + radius
        extent = cubes.max(axis=0) + radius + 1

        def code(c):
            return (c[..., 0] * extent[1] + c[..., 1]) * extent[2] + c[..., 2]

        codes = code(cubes)
        order = np.argsort(codes)
        sorted_codes = codes[order]
        colour = ((cubes[:, 0] % colours) * colours + cubes[:, 1] % colours) * colours + cubes[:, 2] % colours
        active = patches.weights > 0
        # responses[c, j] (n, components): R* A R of the probe of colour c in component j
        responses = np.zeros((colours ** 3, components, n, components))
        for c in range(colours ** 3):
            for j in range(components):
                probe = np.zeros((n, components))
                probe[(colour == c) & active, j] = 1.0
                probe = probe[:, 0] if components == 1 else probe
                image = patches.mean(projection.apply(patches.to_points(probe), inner_rtol=rtol))
                responses[c, j] = image.reshape(n, components)
        rows, columns, values = [], [], []
        for offset in lattice_offsets(radius):
            wanted = code(cubes + offset)
            at = np.clip(np.searchsorted(sorted_codes, wanted), 0, n - 1)
            p = np.nonzero((sorted_codes[at] == wanted) & active)[0]        # patches with that neighbour
            q = order[at[p]]
            p, q = p[active[q]], q[active[q]]
            for j in range(components):                                     # q's component j -> p's i
                for i in range(components):
                    rows.append(p * components + i)
                    columns.append(q * components + j)
                    values.append(responses[colour[q], j, p, i])
        idle = np.nonzero(~active)[0]                    # patches with no point inside: identity
        for i in range(components):
            rows.append(idle * components + i)
            columns.append(idle * components + i)
            values.append(np.ones(idle.size))
        size = n * components
        matrix = sparse.csc_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(columns))),
                                   shape=(size, size))
        return cls(matrix)

    def solve(self, values: np.ndarray) -> np.ndarray:
        """L^-1 values (patch shape)."""
        return self._lu.solve(np.ravel(values)).reshape(values.shape)

    # -- checkpoint ---------------------------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        m = self.matrix
        return {"data": m.data, "indices": m.indices, "indptr": m.indptr, "shape": np.array(m.shape)}

    @classmethod
    def from_state(cls, state: dict) -> "LocalPatchOperator":
        from scipy import sparse

        return cls(sparse.csc_matrix((state["data"], state["indices"], state["indptr"]),
                                     shape=tuple(int(s) for s in state["shape"])))


class TwoLevelPreconditioner:
    """ADEF1 (see the module text): deflation: the BreathingDeflation (its basis U, T and A U); local: the
    LocalPatchOperator."""

    def __init__(self, deflation, local: LocalPatchOperator):
        if deflation.image is None:
            raise ValueError("the two-level preconditioner needs the deflation's A U")
        self.deflation, self.local = deflation, local
        self._coarse_inverse = np.linalg.inv(deflation.coarse)

    def __call__(self, values: np.ndarray) -> np.ndarray:
        d = self.deflation
        v = np.ravel(values)
        coarse = self._coarse_inverse @ (d.basis.T @ (d.weights * v))           # T^-1 U* v
        rest = v - d.image @ coarse                                            # v - A Q v
        return (self.local.solve(rest) + d.basis @ coarse).reshape(values.shape)


def build_local_operator(projection, radius: int, comm=None) -> LocalPatchOperator:
    """LocalPatchOperator.probe, timed in the log on rank 0 of `comm` (None: serial)."""
    start = time.perf_counter()
    local = LocalPatchOperator.probe(projection, radius)
    if comm is None or comm.Get_rank() == 0:
        log.info("IB projection: local patch operator, radius %d: %d patches, %d couplings, %d probes, %.1f s",
                 radius, projection.patches.count, local.matrix.nnz,
                 (2 * radius + 1) ** 3 * (1 if projection.normals is not None else 3), time.perf_counter() - start)
    return local
