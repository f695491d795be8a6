"""Tagging near Lagrangian points (against brute force), Berger-Rigoutsos properties, hierarchy build."""
import numpy as np
import pytest

from fluid_solver.navier_stokes.amr import boxes as bx
from fluid_solver.navier_stokes.amr import tagging
from fluid_solver.navier_stokes.amr.clustering import berger_rigoutsos, efficiencies
from fluid_solver.navier_stokes.amr.hierarchy import balance, build_hierarchy
from fluid_solver.navier_stokes.amr.tagging import (buffer_tags, surface_radius, surface_tags, tag_near_points,
                                                   tag_vorticity)

X0 = np.array([-1.0, -0.5, 0.0])
CELLS = np.array([40, 24, 8])
DX = np.array([2.0, 1.0, 0.25]) / CELLS          # anisotropic spacing on purpose


def circle(n=60, r=0.3, centre=(0.1, 0.0, 0.125)):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t), np.full(n, centre[2])], axis=1)


@pytest.mark.parametrize("norm,p", [("max", np.inf), ("euclidean", 2)])
def test_tag_near_points_matches_brute_force(norm, p):
    pts = circle()
    radius = 0.08
    tags = tag_near_points(pts, X0, DX, CELLS, radius, norm)
    idx = np.argwhere(np.ones(CELLS, dtype=bool))
    centres = X0 + (idx + 0.5) * DX
    d = np.linalg.norm(centres[:, None, :] - pts[None], ord=p, axis=2).min(axis=1)
    expect = idx[d <= radius]
    assert np.array_equal(np.unique(tags, axis=0), expect)


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_painted_boxes_equal_the_sparse_kdtree_tags(periodic, seed):
    """The max norm's dense painting of per-point index boxes gives the sparse dilation + cKDTree path's
    tags exactly, also with periodic images, points outside the domain and a radius wider than a period."""
    rng = np.random.default_rng(seed)
    pts = X0 + rng.uniform(-0.1, 1.1, (50, 3)) * CELLS * DX           # some beyond the domain's faces
    for radius in (0.03, 0.08, 0.4):                                   # 0.4 > the z period (0.25)
        dense = tag_near_points(pts, X0, DX, CELLS, radius, "max", periodic)
        images = tagging.periodic_point_images(pts, X0, CELLS * DX, radius, periodic)
        sparse = tagging._near_points_sparse(images, X0, DX, CELLS, radius, "max")
        assert dense.shape[0] > 0
        assert np.array_equal(dense, sparse)


def test_dense_painting_falls_back_to_the_sparse_path_for_huge_bounding_boxes(monkeypatch):
    pts = circle()
    expect = tag_near_points(pts, X0, DX, CELLS, 0.08, "max")
    monkeypatch.setattr(tagging, "DENSE_TAG_BOX_CELLS", 10)
    assert tagging._painted_boxes(pts, X0, DX, CELLS, 0.08) is None
    assert np.array_equal(tag_near_points(pts, X0, DX, CELLS, 0.08, "max"), expect)


def test_surface_radius_covers_kernel_support_and_buffer():
    h = np.array([0.01, 0.01, 0.01])
    assert surface_radius(h, 1.5, 4) == pytest.approx(0.06)       # (1.5 + 0.5 + 4) h


def test_vorticity_and_buffer():
    w = np.zeros((6, 5, 4))
    w[2, 3, 1] = 2.0
    t = tag_vorticity(w, 1.0, offset=(10, 0, 0))
    assert np.array_equal(t, [[12, 3, 1]])
    b = buffer_tags(t, 1, (20, 5, 4))
    assert b.shape[0] == 27
    edge = buffer_tags([[0, 4, 3]], 1, (20, 5, 4))          # clipped at the index-space faces
    assert edge.shape[0] == 2 * 2 * 2 and edge.min() >= 0 and edge[:, 1].max() == 4


def blob_tags(seed=0):
    """Two separated tagged regions plus an L-shape: holes and inflections for BR to find."""
    rng = np.random.default_rng(seed)
    m = np.zeros((48, 40, 6), dtype=bool)
    m[2:12, 3:20, :] = True
    m[30:46, 25:38, 1:5] = True
    m[14:28, 5:9, :] = True
    m[rng.integers(0, 48, 30), rng.integers(0, 40, 30), rng.integers(0, 6, 30)] = True   # scattered cells
    return np.argwhere(m), m


@pytest.mark.parametrize("eff", [0.5, 0.7, 0.9])
def test_berger_rigoutsos_covers_disjoint_efficient(eff):
    tags, m = blob_tags()
    boxes = berger_rigoutsos(tags, efficiency=eff, min_size=2)
    assert bx.are_disjoint(boxes)
    assert bx.contains_points(boxes, tags).all()
    e = efficiencies(boxes, tags)
    n = bx.shape(boxes)
    minimal = np.all(n < 4, axis=1)          # min_size 2: no cut can leave both halves >= 2 cells
    assert np.all((e >= eff) | minimal), (e[(e < eff)], n[e < eff])
    assert bx.volume(boxes).sum() < tags.shape[0] / eff * 1.5     # overall no worse than the threshold
    print(f"eff {eff}: {boxes.shape[0]} boxes, {bx.volume(boxes).sum()} cells for {tags.shape[0]} tags")


def test_berger_rigoutsos_max_size_and_exact_rectangles():
    m = np.zeros((30, 20, 4), dtype=bool)
    m[0:10, 0:20, :] = True
    m[20:30, 0:20, :] = True
    tags = np.argwhere(m)
    boxes = berger_rigoutsos(tags, 0.9)
    assert boxes.shape[0] == 2 and bx.volume(boxes).sum() == tags.shape[0]   # the hole is found
    boxes = berger_rigoutsos(tags, 0.9, max_size=8)
    assert np.all(bx.shape(boxes) <= 8) and bx.volume(boxes).sum() == tags.shape[0]


def test_balance_by_cell_count():
    boxes = np.array([[[0, 0, 0], [63, 31, 1]], [[64, 0, 0], [71, 7, 1]], [[80, 0, 0], [87, 15, 1]]])
    for n_ranks in (1, 2, 3, 5):
        b, r = balance(boxes, n_ranks)
        assert bx.volume(b).sum() == bx.volume(boxes).sum() and bx.are_disjoint(b)
        assert np.all(b[:, 0] % 2 == 0) and np.all((b[:, 1] + 1) % 2 == 0)    # still refined coarse cells
        load = np.bincount(r, weights=bx.volume(b), minlength=n_ranks)
        assert load.max() <= 1.25 * load.mean(), load
        assert np.all(np.diff(r) >= 0)                    # grouped by rank


def test_build_hierarchy_from_surface_points():
    """Three levels around a circle (the IB surface): nested, tags covered, far fewer cells than uniform."""
    base = np.array([32, 32, 2])
    lower, upper = np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0 / 16])
    pts = circle(200, 0.2, (0.45, 0.5, 1.0 / 32))
    levels, buffer = 2, 2
    finest_dx = (upper - lower) / (base * 2 ** levels)
    tags = surface_tags(pts, lower, (upper - lower) / base, base, levels, 1.5, buffer)
    h = build_hierarchy(lower, upper, base, tags, efficiency=0.7, n_ranks=2)
    h.check()
    assert h.n_levels == 3
    # every finest-level cell within the kernel support + buffer of a point is on the finest level
    need = tag_near_points(pts, lower, finest_dx, base * 4, surface_radius(finest_dx, 1.5, buffer))
    assert bx.contains_points(h.levels[2].boxes, need).all()
    counts = h.cell_counts()
    uniform = int(np.prod(base * 4))
    assert sum(counts) < 0.5 * uniform
    per_rank = h.rank_cells()
    assert np.all(per_rank.max(axis=1) <= 1.25 * per_rank.mean(axis=1))
    print("cells per level", counts, "uniform finest", uniform, "per rank", per_rank.tolist())
