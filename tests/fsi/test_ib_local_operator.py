"""The IB projection's local patch operator and two-level preconditioner (ib_local_operator.py), on
operators known exactly: probing recovers a local operator to round-off, the pollution from beyond the
radius is what the colouring predicts, and ADEF1 is exact on the coarse space and with an exact local
operator."""
import numpy as np
import pytest

from fluid_solver.navier_stokes.ib_deflation import BreathingDeflation
from fluid_solver.navier_stokes.ib_local_operator import (LocalPatchOperator, TwoLevelPreconditioner,
                                                          lattice_offsets)
from fluid_solver.navier_stokes.ib_projection import ForcePatches

SPACING = 0.015            # m, the patches' lattice


def _shell_points(rng):
    """Points on a sphere's shell, 1-3 per lattice cube (patches of unequal volume, like a body's)."""
    directions = rng.standard_normal((900, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    return 0.1 * directions + np.array([0.3, 0.2, 0.25])


class FakeProjection:
    """The interface probe() uses (patches, normals, apply), with A given as a dense patch matrix: apply
    returns A z at every point of each patch (so the patch mean gives A z back)."""

    def __init__(self, patches, matrix, components):
        self.patches, self.matrix = patches, matrix
        self.normals = np.ones((patches.index.size, 3)) if components == 1 else None
        self.applies = 0

    def apply(self, x_points, inner_rtol=None):
        self.applies += 1
        n = self.patches.count
        z = self.patches.mean(x_points).reshape(-1)
        image = (self.matrix @ z).reshape(n, -1)
        return image[self.patches.index].reshape(x_points.shape)


def _chebyshev(cubes):
    return np.abs(cubes[:, None, :] - cubes[None, :, :]).max(axis=2)


def _operator(patches, components, reach, rng):
    """A nonsymmetric dense operator with couplings up to Chebyshev distance `reach` (in cubes)."""
    n = patches.count
    near = np.kron(_chebyshev(patches.cubes) <= reach, np.ones((components, components)))
    matrix = rng.uniform(-0.1, 0.1, (n * components,) * 2) * near
    return matrix + np.eye(n * components) * (1.0 + rng.uniform(0, 1, n * components))


@pytest.mark.parametrize("components", [1, 3])
def test_probing_recovers_a_local_operator_exactly(components):
    rng = np.random.default_rng(7)
    points = _shell_points(rng)
    patches = ForcePatches.in_cubes(points, rng.uniform(0.5, 1.5, len(points)), SPACING)
    assert patches.count < len(points)                          # several points share a cube
    matrix = _operator(patches, components, 2, rng)
    projection = FakeProjection(patches, matrix, components)
    local = LocalPatchOperator.probe(projection, radius=2)
    assert projection.applies == 125 * components               # one per colour and component
    # to round-off: the patch mean (sum w y / sum w) of a value repeated over the patch's points
    np.testing.assert_allclose(local.matrix.toarray(), matrix, rtol=0, atol=1e-14)
    v = rng.standard_normal(patches.count * components).reshape((patches.count,) + ((components,) if components > 1 else ()))
    np.testing.assert_allclose(matrix @ local.solve(v).ravel(), v.ravel(), atol=1e-12)
    again = LocalPatchOperator.from_state(local.state())          # the checkpoint's round trip
    np.testing.assert_array_equal(again.solve(v), local.solve(v))


def test_couplings_beyond_the_radius_pollute_only_through_the_same_colour():
    """Radius 1 (colours 3) of an operator reaching 3 cubes: each probed coupling p <- q is the true one plus
    the couplings of p with the other patches of q's colour, which are >= 3 cubes from q."""
    rng = np.random.default_rng(11)
    points = _shell_points(rng)
    patches = ForcePatches.in_cubes(points, np.ones(len(points)), SPACING)
    matrix = _operator(patches, 1, 3, rng)
    local = LocalPatchOperator.probe(FakeProjection(patches, matrix, 1), radius=1)
    probed = local.matrix.toarray()
    distance = _chebyshev(patches.cubes)
    assert np.all(probed[distance > 1] == 0.0)
    cubes = patches.cubes - patches.cubes.min(axis=0)
    colour = ((cubes[:, 0] % 3) * 3 + cubes[:, 1] % 3) * 3 + cubes[:, 2] % 3
    same_colour = colour[:, None] == colour[None, :]
    p, q = np.nonzero(distance <= 1)
    expected = np.zeros_like(matrix)
    expected[p, q] = np.einsum("ij,ij->i", matrix[p], same_colour[q])          # sum over q's colour
    np.testing.assert_allclose(probed, expected, atol=1e-15)
    assert np.abs(probed - matrix * (distance <= 1)).max() > 0.0                    # polluted, as predicted


def test_lattice_offsets():
    offsets = lattice_offsets(2)
    assert offsets.shape == (125, 3) and np.abs(offsets).max() == 2
    assert len({tuple(o) for o in offsets}) == 125


def _two_level(rng, local_matrix=None):
    n, k = 60, 5
    w = rng.uniform(0.5, 2.0, n)
    B = rng.standard_normal((n, n))
    A = B @ B.T / n + np.eye(n)                                   # an SPD operator
    U = np.linalg.qr(np.sqrt(w)[:, None] * rng.standard_normal((n, k)))[0] / np.sqrt(w)[:, None]  # w-orthonormal
    AU = A @ U
    deflation = BreathingDeflation(U, w, U.T @ (w[:, None] * AU), 1.0, AU)
    from scipy import sparse

    L = sparse.csc_matrix(np.diag(np.diag(A)) if local_matrix is None else local_matrix(A))
    return A, U, TwoLevelPreconditioner(deflation, LocalPatchOperator(L))


def test_the_two_level_preconditioner_solves_the_coarse_space_exactly():
    rng = np.random.default_rng(5)
    A, U, M = _two_level(rng)                   # local operator: A's diagonal only
    c = rng.standard_normal(U.shape[1])
    np.testing.assert_allclose(M(A @ (U @ c)), U @ c, atol=1e-12)


def test_with_the_exact_local_operator_it_is_the_inverse():
    rng = np.random.default_rng(6)
    A, _, M = _two_level(rng, local_matrix=lambda A: A)
    v = rng.standard_normal(A.shape[0])
    np.testing.assert_allclose(M(A @ v), v, atol=1e-10)


def test_it_needs_the_deflations_image():
    rng = np.random.default_rng(8)
    from scipy import sparse

    deflation = BreathingDeflation(np.eye(4)[:, :1], np.ones(4), np.eye(1), 1.0)
    with pytest.raises(ValueError, match="A U"):
        TwoLevelPreconditioner(deflation, LocalPatchOperator(sparse.identity(4, format="csc") * rng.uniform(1, 2)))
