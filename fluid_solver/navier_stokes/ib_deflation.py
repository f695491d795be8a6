"""Deflation of the IB projection's breathing modes: the preconditioner of its Krylov solve on a beam body
(docs/fsi.md "The IB projection", cost).

Why: a force pattern that pushes the surface out (or in) all round a section changes the volume the body
encloses, which the incompressible flow outside cannot follow; the projection removes most of its field,
so the Schur complement A = C J P S C^T is small on it. On the seed spool (no_penetration, 13 719 patches,
139 beam nodes) the Rayleigh quotient of A is 0.12 on a random patch vector, 0.049 on one node's
breathing hat and 0.00095 on the whole body's, and GMRES took 106 iterations from the cold start to 1e-6.

The coarse space U: one breathing pattern per beam node (the node's shape function at the points, along
the normal), made orthonormal in the dV_L-weighted patch inner product. With T = U* A U (k applies of A,
once per grid) and a reference eigenvalue lam (the Rayleigh quotient of a fixed random vector), the right
preconditioner of Erhel, Burrage & Pohl (1996, "Restarted GMRES preconditioned by deflation")

    M^-1 v = v + U (lam T^-1 - I) U* v

moves A's eigenvalues on span U to about lam and leaves the rest; for a right preconditioner GMRES still
minimises A's own residual, and a stale T (the points have moved since) only makes it a slightly worse
preconditioner. Measured on the spool: 28 GMRES iterations instead of 106 for the same residual.
"""
from __future__ import annotations

import numpy as np

#: at most this many coarse vectors (longer bodies: the nodes' shape functions summed in runs of nodes)
MAX_COARSE_VECTORS = 200
#: Gram eigenvalues below this fraction of the largest are dropped (a node whose points all lie outside)
GRAM_CUTOFF = 1.0e-10
#: the pressure solves that build a preconditioner (A U here, the probes of ib_local_operator.py) stop at
#: this relative tolerance: a preconditioner need not be exact (GMRES minimises A's own residual). On the
#: seed spool the IB projection's own 1e-8 made its preconditioner's build (up to 556 coarse vectors and
#: 125 probes) take 209 s, 114 s at 1e-4
BUILD_RTOL = 1.0e-4
#: the seed of the random vector whose Rayleigh quotient is the reference eigenvalue (same on every rank)
REFERENCE_SEED = 20261217


def unknowns_shape(projection) -> tuple:
    """The patch unknowns' shape: (patches,) normal components, or (patches, 3)."""
    count = projection.patches.count
    return (count,) if projection.normals is not None else (count, 3)


def flat_weights(projection) -> np.ndarray:
    """The patch volumes [m^3] for each unknown, flat."""
    return np.broadcast_to(projection.patch_weights(), unknowns_shape(projection)).ravel()


def node_shape_functions(interface_map):
    """(points, nodes) sparse: each point's beam shape functions N_a, N_b on its element's two nodes
    (immersed_boundary.mapping.BeamSurfaceMap)."""
    from scipy import sparse

    n_points = interface_map.weight_first.shape[0]
    rows = np.concatenate([np.arange(n_points)] * 2)
    values = np.concatenate([interface_map.weight_first[:, 0], interface_map.weight_second[:, 0]])
    columns = np.concatenate([interface_map.first, interface_map.second])
    return sparse.csr_matrix((values, (rows, columns)), shape=(n_points, interface_map.n_nodes))


def rest_normals(interface_map) -> np.ndarray:
    """(points, 3) the points' outward normals with the beam at rest."""
    return interface_map.point_normals(np.zeros((interface_map.n_nodes, 12)))


class BreathingDeflation:
    """basis: U (patch unknowns x k), orthonormal in the weighted patch inner product; weights: the
    patches' (patch shape of the unknowns); coarse: T = U* A U (k, k); reference: lam; image: A U (patch
    unknowns x k, kept for the two-level preconditioner, ib_local_operator.py; None: not known)."""

    def __init__(self, basis: np.ndarray, weights: np.ndarray, coarse: np.ndarray, reference: float,
                 image: np.ndarray | None = None):
        self.basis = basis
        self.weights = weights
        self.coarse = np.asarray(coarse, dtype=float)
        self.reference = float(reference)
        self.image = None if image is None else np.asarray(image, dtype=float)
        k = self.coarse.shape[0]
        self._shift = self.reference * np.linalg.inv(self.coarse) - np.eye(k)

    @staticmethod
    def coarse_basis(projection, interface_map, translations: bool = False) -> np.ndarray:
        """U: the breathing pattern of each group of beam nodes at the patches, weighted-orthonormal: the
        nodes' shape functions at the points (interface_map: the body's BeamSurfaceMap), along the rest
        configuration's outward normals for no_slip, whose unknowns are vectors. translations: also the
        group's three translations (their normal components for no_penetration), the beam's own motion,
        in which the start residual of a coupling iteration lies (docs/fsi.md)."""
        patches = projection.patches
        active = np.ravel(projection.mask)
        node_weights = node_shape_functions(interface_map)
        normals = rest_normals(interface_map)
        n_nodes = node_weights.shape[1]
        groups = np.arange(n_nodes) * min(n_nodes, MAX_COARSE_VECTORS) // n_nodes
        if projection.normals is not None:          # normal unknowns: 1, n_x, n_y, n_z times the hat
            shapes = [np.ones(len(normals))] + ([normals[:, k] for k in range(3)] if translations else [])
        else:                                       # vector unknowns: n, e_x, e_y, e_z times the hat
            shapes = [normals] + ([np.eye(3)[k][None, :] for k in range(3)] if translations else [])
        columns = []
        for g in range(int(groups[-1]) + 1):
            hat = np.asarray(node_weights[:, groups == g].sum(axis=1)).ravel() * active
            for shape in shapes:
                pattern = hat * shape if shape.ndim == 1 else hat[:, None] * shape
                columns.append(patches.mean(pattern).ravel())
        Z = np.stack(columns, axis=1)
        w = flat_weights(projection)
        gram = Z.T @ (w[:, None] * Z)
        values, vectors = np.linalg.eigh(gram)
        keep = values > GRAM_CUTOFF * max(values.max(initial=0.0), 1e-300)
        return Z @ (vectors[:, keep] / np.sqrt(values[keep]))

    @classmethod
    def build(cls, projection, interface_map, translations: bool = False):
        """The deflation for `projection`'s operator (without the viscous step's H^-1: a preconditioner
        need not be exact) at the body's current points: k + 1 applies of A (k pressure solves for T, one
        for the reference eigenvalue). translations: see `coarse_basis`."""
        patches = projection.patches
        shape = unknowns_shape(projection)
        U = cls.coarse_basis(projection, interface_map, translations)
        w = flat_weights(projection)

        def operator(v):
            return patches.mean(projection.apply(patches.to_points(v.reshape(shape)), inner_rtol=BUILD_RTOL)).ravel()

        AU = np.stack([operator(U[:, j]) for j in range(U.shape[1])], axis=1)
        coarse = U.T @ (w[:, None] * AU)
        # A U kept in single precision (the solves that made it stop at 1e-4): a checkpoint holds it so, at
        # half the size (57 MB per rank on the seed spool in double), and the run continues bit for bit
        AU = AU.astype(np.float32).astype(float)
        probe = np.random.default_rng(REFERENCE_SEED).standard_normal(w.size) * (w > 0)
        reference = float(probe @ (w * operator(probe)) / max(float(probe @ (w * probe)), 1e-300))
        return cls(U, w, coarse, reference, AU)

    @classmethod
    def restored(cls, projection, interface_map, coarse, reference, image=None, translations: bool = False):
        """The deflation of a checkpoint: the basis made again (it depends on the patches only), T, lam and
        A U as saved, so a restarted run continues bit for bit."""
        U = cls.coarse_basis(projection, interface_map, translations)
        return cls(U, flat_weights(projection), coarse, reference, image)

    def __call__(self, values: np.ndarray) -> np.ndarray:
        """M^-1 values (patch shape)."""
        v = values.ravel()
        return (v + self.basis @ (self._shift @ (self.basis.T @ (self.weights * v)))).reshape(values.shape)
