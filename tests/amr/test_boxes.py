"""Box algebra: exact integer identities checked against dense rasterisation on small index spaces."""
import numpy as np
import pytest

from fluid_solver.navier_stokes.amr import boxes as bx

DOM = np.array([[0, 0, 0], [11, 9, 7]])


def raster(boxes, dom=DOM):
    m = np.zeros(dom[1] - dom[0] + 1, dtype=int)
    for b in bx.as_boxes(boxes):
        c = bx.intersect(b, dom)[0]
        if np.all(c[1] >= c[0]):
            m[tuple(slice(c[0, a] - dom[0, a], c[1, a] - dom[0, a] + 1) for a in range(3))] += 1
    return m


def random_boxes(rng, n, dom=DOM):
    lo = rng.integers(dom[0], dom[1] + 1, size=(n, 3))
    ext = rng.integers(0, 5, size=(n, 3))
    return np.stack([lo, np.minimum(lo + ext, dom[1])], axis=1)


def test_volume_refine_coarsen_grow():
    b = np.array([[1, 2, 3], [4, 2, 6]])
    assert bx.volume(b)[0] == 4 * 1 * 4
    r = bx.refine(b)
    assert bx.volume(r)[0] == 8 * bx.volume(b)[0]
    assert np.array_equal(bx.coarsen(r), b[None])
    assert np.array_equal(bx.coarsen(np.array([[-3, -1, 0], [-1, 1, 1]])), [[[-2, -1, 0], [-1, 0, 0]]])
    assert np.array_equal(bx.grow(b, 1), [[[0, 1, 2], [5, 3, 7]]])
    assert bx.volume(bx.grow(b, [0, -1, 0]))[0] == 0        # shrinking below one cell empties it


@pytest.mark.parametrize("seed", range(5))
def test_difference_and_complement_are_exact(seed):
    rng = np.random.default_rng(seed)
    a = bx.difference(random_boxes(rng, 1, DOM) * 0 + DOM, [])      # the domain as one box
    cutters = random_boxes(rng, 6)
    comp = bx.complement(cutters, DOM)
    assert bx.are_disjoint(comp)
    assert np.array_equal(raster(comp), (raster(cutters) == 0).astype(int))
    pieces = bx.difference(a, cutters)
    assert np.array_equal(raster(pieces), raster(comp))
    assert bx.union_volume(cutters) == int((raster(cutters) > 0).sum())


def test_intersect_all_and_contains():
    rng = np.random.default_rng(7)
    a, b = random_boxes(rng, 5), random_boxes(rng, 4)
    inter, ia, ib = bx.intersect_all(a, b)
    for k in range(inter.shape[0]):
        assert np.array_equal(raster(inter[k]), raster(a[ia[k]]) * raster(b[ib[k]]))
    n_pairs = sum(int((raster(a[i]) * raster(b[j])).sum() > 0) for i in range(5) for j in range(4))
    assert inter.shape[0] == n_pairs
    idx = np.argwhere(np.ones(DOM[1] + 1, dtype=bool))
    assert np.array_equal(bx.contains_points(a, idx), raster(a).ravel() > 0)
    assert np.array_equal(bx.cells_of(a[0]), np.argwhere(raster(a[0]) > 0))   # C order


def test_nesting_region_and_enforcement():
    dom = np.array([[0, 0, 0], [15, 15, 3]])
    coarse = np.array([[[4, 4, 0], [11, 11, 3]]])          # level 1 touching z faces of the domain
    region = bx.nesting_region(coarse, dom, width=1)
    # one cell in from the sides, but up to the domain in z
    assert np.array_equal(raster(region, dom), raster(np.array([[5, 5, 0], [10, 10, 3]]), dom))
    fine = np.array([[[6, 6, 0], [25, 13, 7]]])            # pokes out of the coarse level in x
    with pytest.raises(ValueError):
        bx.check_nesting(fine, coarse, dom)
    fixed = bx.enforce_nesting(fine, coarse, dom)
    bx.check_nesting(fixed, coarse, dom)
    assert np.array_equal(fixed, [[[10, 10, 0], [21, 13, 7]]])    # refined region x, y in [10, 21]
    with pytest.raises(ValueError):                          # not aligned to coarse cells
        bx.check_nesting(np.array([[[11, 11, 0], [13, 13, 7]]]), coarse, dom)
