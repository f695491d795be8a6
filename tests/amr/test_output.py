"""AMR field output: composite cell-centred velocity (exact for linear fields, also at coarse-fine
interfaces), vorticity, and the HDF5 + XDMF files (every box's datasets, the XDMF geometry and references,
a regrid between two outputs)."""
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from fluid_solver.navier_stokes.amr import boxes as bx
from fluid_solver.navier_stokes.amr.composite_mac import CompositeMAC
from fluid_solver.navier_stokes.amr.composite_poisson import CompositePoisson
from fluid_solver.navier_stokes.amr.hierarchy import AMRHierarchy, build_hierarchy
from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
from fluid_solver.navier_stokes.amr.output import (AMRFieldWriter, box_values, cell_velocity, cell_velocity_csr,
                                                   h5_box_values, state_fields, vorticity_magnitude)
from fluid_solver.navier_stokes.boundary import Boundaries

A = np.array([0.3, -0.2, 0.1])
B = np.array([[0.5, 2.0, -1.0], [1.5, -0.7, 0.4], [-0.8, 0.9, 0.2]])   # u_d = A[d] + B[d] . x


def two_levels():
    """A fine box with coarse-fine interfaces on all six sides, base 8 x 6 x 4."""
    return AMRHierarchy.from_boxes([0, 0, 0], [1.0, 0.75, 0.5], [8, 6, 4], [np.array([[4, 2, 2], [11, 9, 5]])])


def three_levels():
    return AMRHierarchy.from_boxes([0, 0, 0], [1, 1, 1], [8, 8, 8],
                                   [np.array([[4, 2, 4], [11, 11, 13]]), np.array([[12, 8, 12], [19, 15, 21]])])


def ring(n_ranks=2):
    """Berger-Rigoutsos boxes on tags around a circle, base 16 x 16 x 2, 2 ranks."""
    i, j, k = np.meshgrid(np.arange(16), np.arange(16), np.arange(2), indexing="ij")
    tags = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    r = np.hypot((tags[:, 0] + 0.5) / 16 - 0.5, (tags[:, 1] + 0.5) / 16 - 0.5)
    return build_hierarchy([0, 0, 0], [1, 1, 0.125], [16, 16, 2], [tags[(r > 0.2) & (r < 0.3)]],
                           efficiency=0.7, n_ranks=n_ranks)


def build(h):
    lv = LeafNumbering(h)
    return lv, CompositeMAC(CompositePoisson(lv, Boundaries({})))


def linear_faces(mac):
    return [A[d] + mac.face_centres(d) @ B[d] for d in range(3)]


def interface_rows(M):
    """Rows that read the 4 fine faces of a covered coarse face (5 or more nonzeros)."""
    return np.diff(M.indptr) > 2


@pytest.mark.parametrize("make", [two_levels, three_levels, ring])
def test_cell_velocity_exact_for_linear_fields(make):
    h = make()
    lv, mac = build(h)
    x = lv.centres()
    faces = linear_faces(mac)
    n_interface = 0
    for d in range(3):
        M = cell_velocity_csr(mac, d)
        assert M.shape == (lv.n, mac.n_faces(d))
        assert np.allclose(M.sum(axis=1), 1.0, atol=1e-14)           # a mean: rows sum to 1
        err = np.abs(M @ faces[d] - (A[d] + x @ B[d]))
        assert err.max() < 1e-12
        n_interface += int(interface_rows(M).sum())
        if h.n_ranks > 1:                                            # per-rank rows stack to all rows
            for r in range(h.n_ranks):
                lo, hi = lv.rank_ranges[r]
                assert abs(cell_velocity_csr(mac, d, rank=r) - M[lo:hi]).max() == 0
    assert n_interface > 0                                           # the coarse-fine rule was exercised
    uc = cell_velocity(mac, faces)
    assert np.abs(uc - (A + x @ B.T)).max() < 1e-12


@pytest.mark.parametrize("make", [two_levels, three_levels, ring])
def test_vorticity_exact_for_linear_fields(make):
    lv, mac = build(make())
    uc = cell_velocity(mac, linear_faces(mac))
    curl = np.array([B[2, 1] - B[1, 2], B[0, 2] - B[2, 0], B[1, 0] - B[0, 1]])
    w = vorticity_magnitude(lv, uc)
    assert w.shape == (lv.n,)
    assert np.abs(w - np.linalg.norm(curl)).max() < 1e-10


def _dims(text):
    return tuple(int(v) for v in text.split())


def _floats(text):
    return np.array([float(v) for v in text.split()])


def check_output(folder, grid, step, t, lv, h, fields):
    """Every box of one spatial collection against the leaf vectors and the HDF5 file."""
    assert grid.get("CollectionType") == "Spatial"
    assert float(grid.find("Time").get("Value")) == t
    boxes = grid.findall("Grid")
    assert len(boxes) == lv.boxes.shape[0]
    path = folder / f"fields_{step:06d}.h5"
    centres, total = [], 0
    with h5py.File(path, "r") as f:
        assert f.attrs["step"] == step and f.attrs["time"] == t
        assert np.array_equal(f["boxes"][...], lv.boxes)
        for b, g in enumerate(boxes):
            lvl = int(lv.box_level[b])
            n = lv.boxes[b, 1] - lv.boxes[b, 0] + 1
            assert g.get("Name") == f"box{b}"
            assert int(g.find("Information[@Name='level']").get("Value")) == lvl
            topo = g.find("Topology")
            assert topo.get("TopologyType") == "3DCoRectMesh"
            assert _dims(topo.get("Dimensions")) == tuple(n[::-1] + 1)        # nodes, z y x
            geo = g.find("Geometry")
            assert geo.get("GeometryType") == "ORIGIN_DXDYDZ"
            origin, spacing = (_floats(e.text)[::-1] for e in geo.findall("DataItem"))
            dx = h.levels[lvl].dx
            assert np.allclose(origin, h.x0 + lv.boxes[b, 0] * dx, rtol=0, atol=1e-15)
            assert np.allclose(spacing, dx, rtol=0, atol=1e-15)
            grp = f[f"box{b}"]
            assert grp.attrs["level"] == lvl and np.allclose(grp.attrs["origin"], origin)
            names = set()
            for att in g.findall("Attribute"):
                assert att.get("Center") == "Cell"
                item = att.find("DataItem")
                fname, dset = item.text.strip().split(":")
                assert (folder / fname).exists() and fname == path.name
                assert dset == f"/box{b}/{att.get('Name')}"
                data = f[dset]
                assert _dims(item.get("Dimensions")) == data.shape
                assert data.shape[:3] == tuple(n[::-1])
                names.add(att.get("Name"))
            assert names == set(fields) | {"level"}
            assert np.all(grp["level"][...] == lvl)
            for name, a in fields.items():
                ref = box_values(lv, a, b)
                assert ref.shape == tuple(n) + a.shape[1:]
                assert np.array_equal(np.swapaxes(grp[name][...], 0, 2), ref)
                assert g.find(f"Attribute[@Name='{name}']").get("AttributeType") == \
                    ("Scalar" if a.ndim == 1 else "Vector")
            ii = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), axis=-1).reshape(-1, 3)
            centres.append(origin + (ii + 0.5) * spacing)              # C order over (x, y, z)
            total += int(np.prod(n))
    assert total == lv.n
    # the boxes, read from the XDMF geometry alone, are exactly the leaf cells in numbering order
    assert np.allclose(np.concatenate(centres), lv.centres(), rtol=0, atol=1e-14)
    for name, a in fields.items():
        assert np.array_equal(np.concatenate([h5_box_values(path, b, name).reshape(-1, *a.shape[1:])
                                              for b in range(lv.boxes.shape[0])]), a)


def test_writer_two_outputs_and_a_regrid(tmp_path):
    folder = tmp_path / "fluid"
    h1 = two_levels()
    lv1, mac1 = build(h1)
    f1 = state_fields(mac1, linear_faces(mac1), lv1.centres()[:, 0] * 10.0)
    w = AMRFieldWriter(folder, h1, lv1, mac1)
    w.write(0.0, 0, f1)
    assert (folder / "fields.xdmf").exists() and not (folder / "fields.xdmf.tmp").exists()
    ET.parse(folder / "fields.xdmf")                                  # valid after the first output

    h2 = ring()                                                         # a regrid: a different hierarchy
    lv2, mac2 = build(h2)
    f2 = state_fields(mac2, linear_faces(mac2), np.arange(lv2.n, dtype=float))
    f2["rank"] = np.repeat(lv2.box_rank, bx.volume(lv2.boxes))          # an integer field
    w.set_grid(h2, lv2, mac2)
    w.write(0.25, 7, f2)

    assert sorted(p.name for p in folder.iterdir()) == ["fields.xdmf", "fields_000000.h5", "fields_000007.h5"]
    root = ET.parse(folder / "fields.xdmf").getroot()
    temporal = root.find("Domain/Grid")
    assert temporal.get("CollectionType") == "Temporal"
    outputs = temporal.findall("Grid")
    assert len(outputs) == 2
    check_output(folder, outputs[0], 0, 0.0, lv1, h1, f1)
    check_output(folder, outputs[1], 7, 0.25, lv2, h2, f2)
    assert outputs[1].find("Grid/Attribute[@Name='rank']/DataItem").get("NumberType") == "Int"
    assert sorted(set(int(v) for v in lv2.box_level)) == [0, 1]

    # rewriting a step replaces its file and its XDMF entry
    f2b = {k: (v * 2 if k != "rank" else v) for k, v in f2.items()}
    w.write(0.25, 7, f2b)
    outputs = ET.parse(folder / "fields.xdmf").getroot().findall("Domain/Grid/Grid")
    assert [o.get("Name") for o in outputs] == ["step_000000", "step_000007"]
    check_output(folder, outputs[1], 7, 0.25, lv2, h2, f2b)


def test_writer_rejects_bad_fields(tmp_path):
    h = two_levels()
    lv, mac = build(h)
    w = AMRFieldWriter(tmp_path, h, lv, mac)
    with pytest.raises(ValueError):
        w.write(0.0, 0, {"pressure": np.zeros(lv.n + 1)})
    with pytest.raises(ValueError):
        w.write(0.0, 0, {"level": np.zeros(lv.n)})
    with pytest.raises(ValueError):
        w.set_grid(ring(), lv, mac)
