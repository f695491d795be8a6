"""Field output of the composite (AMR) grid for ParaView: one HDF5 file per output + one XDMF file.

The AMR counterpart of `fields.py` (same field names and units: velocity at cell centres [m/s], pressure
[Pa], vorticity magnitude [1/s]; same axis convention). The fields are vectors over the leaf cells
(`LeafNumbering`), the velocity comes from the composite MAC face unknowns (`cell_velocity_csr`).

Written below `folder` (the caller's results_dir/fluid/), on one rank with the global leaf vectors:
- `fields_{step:06d}.h5`, one per output, because the leaf boxes change at every regrid. It holds
  attrs `time`, `step`; datasets `x0` (3,), `dx` (levels, 3), `boxes` (nb, 2, 3) and `box_level` (nb,)
  (the leaf boxes in level indices, lo and hi inclusive); and per leaf box b a group `box{b}` (attrs
  `level`, `lo`, `hi`, `origin`, `spacing`) with one dataset per field plus `level` (int32 per cell).
- `fields.xdmf`: a temporal collection of spatial collections, one 3DCoRectMesh (ORIGIN_DXDYDZ) per leaf
  box, origin x0 + lo dx_level, spacing dx_level, cell-centred attributes and `<Information Name="level">`.
  It is rewritten (tmp + replace) after every output, so an interrupted run leaves a valid file. Leaf
  boxes do not overlap, so ParaView shows the composite field directly (colour by `level` to see levels).

Axis order, as in `fields.py`: XDMF lists dimensions, origin and spacing slowest axis first (z, y, x), so
a box of (nx, ny, nz) cells is stored transposed, as (nz, ny, nx) or (nz, ny, nx, 3) (components still
u, v, w). `box_values` gives a box's values in (nx, ny, nz[, 3]) order; `h5_box_values` reads one back in
that order.
"""
from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import scipy.sparse as sp

from . import boxes as bx
from .composite_mac import CompositeMAC
from .hierarchy import AMRHierarchy
from .leaves import LeafNumbering

XDMF_NAME = "fields.xdmf"


def h5_name(step: int) -> str:
    return f"fields_{step:06d}.h5"


# -- composite cell-centred quantities ---------------------------------------------------------------------
def cell_velocity_csr(mac: CompositeMAC, d: int, rank: int | None = None) -> sp.csr_matrix:
    """(leaf cells, or those `rank` owns) x (face unknowns of d), dimensionless: the cell-centred velocity
    component d = mean of the cell's two faces along d. A face that is not an unknown (a coarse face whose
    other side is covered by the finer level) is the mean of its 4 fine faces, as in
    `CompositeMAC.divergence_flux_csr`. Exact for velocity fields linear in space."""
    lv, h = mac.leaves, mac.h
    start, stop = (0, lv.n) if rank is None else lv.rank_ranges[rank]
    t1, t2 = [a for a in range(3) if a != d]
    R, C, V = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)], [np.zeros(0)]
    for l in range(h.n_levels):
        idx, me = lv.leaf_cells(l, rank)
        if me.size == 0:
            continue
        for shift in (0, 1):
            f = idx.copy()
            f[:, d] += shift
            num = mac.lookup(l, d, f)
            ok = num >= 0
            R.append(me[ok]); C.append(num[ok]); V.append(np.full(int(ok.sum()), 0.5))
            miss = np.nonzero(~ok)[0]
            if miss.size == 0:
                continue
            for o1 in (0, 1):
                for o2 in (0, 1):
                    ff = 2 * f[miss]
                    ff[:, t1] += o1
                    ff[:, t2] += o2
                    nf = mac.lookup(l + 1, d, ff) if l + 1 < h.n_levels else np.full(miss.size, -1)
                    if np.any(nf < 0):
                        raise ValueError("fine faces of a covered coarse face are not unknowns")
                    R.append(me[miss]); C.append(nf); V.append(np.full(miss.size, 0.125))
    r, c, v = (np.concatenate(x) for x in (R, C, V))
    A = sp.csr_matrix((v, (r - start, c)), shape=(int(stop - start), mac.n_faces(d)))
    A.sum_duplicates()
    return A


def cell_velocity(mac: CompositeMAC, faces) -> np.ndarray:
    """(leaves.n, 3) cell-centre velocity [m/s] from the face unknowns faces[d] (mac.n_faces(d),)."""
    return np.stack([cell_velocity_csr(mac, d) @ np.asarray(faces[d], float) for d in range(3)], axis=1)


def _level_box_cells(h: AMRHierarchy, l: int):
    boxes = h.levels[l].boxes
    sizes = bx.volume(boxes)
    cells = np.concatenate([bx.cells_of(b) for b in boxes]) if boxes.shape[0] else np.zeros((0, 3), np.int64)
    return boxes, np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64), cells


def vorticity_magnitude(leaves: LeafNumbering, uc: np.ndarray) -> np.ndarray:
    """(leaves.n,) |curl u| [1/s] from the cell-centred composite velocity uc (leaves.n, 3).

    Per box of each level (`hierarchy.levels[l].boxes`, not the leaf boxes, so thin leaf slabs at an
    interface still have neighbours): the box is filled with the level's cell values, covered cells taking
    the mean of their children (`LeafNumbering.value_stencil`), then `np.gradient` with the level's
    spacing differentiates it: central differences inside the box, one-sided (first order) at the box's
    faces, zero along an axis on which the box is one cell thick (as `fields.vorticity_magnitude` does at
    the domain faces). There is no ghost exchange across box edges or coarse-fine interfaces, so the values
    are first order in the cells along box faces. Exact for linear velocity fields."""
    uc = np.asarray(uc, float).reshape(leaves.n, 3)
    h = leaves.h
    out = np.zeros(leaves.n)
    for l in range(h.n_levels):
        boxes, offs, cells = _level_box_cells(h, l)
        if cells.shape[0] == 0:
            continue
        r, c, w = leaves.value_stencil(l, cells)
        S = sp.csr_matrix((w, (r, c)), shape=(cells.shape[0], leaves.n))
        vals = S @ uc
        num = leaves.lookup(l, cells)
        dx = h.levels[l].dx
        for b in range(boxes.shape[0]):
            n = tuple(int(k) for k in boxes[b, 1] - boxes[b, 0] + 1)
            v = vals[offs[b]:offs[b + 1]].reshape(n + (3,))

            def grad(comp, axis):
                if n[axis] < 2:
                    return np.zeros(n)
                return np.gradient(v[..., comp], dx[axis], axis=axis)
            wx = grad(2, 1) - grad(1, 2)
            wy = grad(0, 2) - grad(2, 0)
            wz = grad(1, 0) - grad(0, 1)
            mag = np.sqrt(wx * wx + wy * wy + wz * wz).ravel()
            nb = num[offs[b]:offs[b + 1]]
            leaf = nb >= 0
            out[nb[leaf]] = mag[leaf]
    return out


def state_fields(mac: CompositeMAC, faces, pressure, vorticity: bool = True) -> dict:
    """The fields `fields.FieldWriter` writes, on the composite grid: {"velocity" (n, 3) [m/s],
    "pressure" (n,) [Pa], "vorticity_magnitude" (n,) [1/s]}, from face unknowns faces[d] and the leaf
    pressure vector. Pass the result to `AMRFieldWriter.write`."""
    uc = cell_velocity(mac, faces)
    out = {"velocity": uc, "pressure": np.asarray(pressure, float).reshape(mac.leaves.n)}
    if vorticity:
        out["vorticity_magnitude"] = vorticity_magnitude(mac.leaves, uc)
    return out


# -- per-box values ----------------------------------------------------------------------------------------
def box_values(leaves: LeafNumbering, values: np.ndarray, b: int) -> np.ndarray:
    """Leaf box b's part of a leaf vector (leaves.n,) or (leaves.n, k) as (nx, ny, nz) or (nx, ny, nz, k):
    the numbering runs over each leaf box contiguously in C order (last axis fastest)."""
    n = tuple(int(k) for k in leaves.boxes[b, 1] - leaves.boxes[b, 0] + 1)
    part = np.asarray(values)[leaves.offsets[b]:leaves.offsets[b + 1]]
    return part.reshape(n + part.shape[1:])


def _to_file(a: np.ndarray) -> np.ndarray:
    """(nx, ny, nz[, k]) -> (nz, ny, nx[, k]), the XDMF order."""
    return np.ascontiguousarray(np.swapaxes(a, 0, 2))


def h5_box_values(path, b: int, name: str) -> np.ndarray:
    """Read dataset `box{b}/<name>` of an output file back in (nx, ny, nz[, k]) order."""
    with h5py.File(path, "r") as f:
        return np.swapaxes(f[f"box{b}/{name}"][...], 0, 2)


def _number_type(dtype) -> tuple:
    if np.issubdtype(dtype, np.integer):
        return "Int", dtype.itemsize
    return "Float", dtype.itemsize


class AMRFieldWriter:
    """Writes leaf-cell fields of the composite grid (see the module docstring for the files).

    write(t, step, cell_fields) takes {name: (leaves.n,) or (leaves.n, 3) array}, e.g. `state_fields(...)`.
    After a regrid call set_grid(hierarchy, leaves, mac) before the next write; earlier outputs keep the
    grid they were written on."""

    def __init__(self, folder, hierarchy: AMRHierarchy, leaves: LeafNumbering, mac: CompositeMAC | None = None):
        self.folder = Path(folder)
        self.xdmf_path = self.folder / XDMF_NAME
        self.outputs: list[tuple[float, int, str]] = []     # (time, step, XML of its spatial collection)
        self.set_grid(hierarchy, leaves, mac)

    def set_grid(self, hierarchy: AMRHierarchy, leaves: LeafNumbering, mac: CompositeMAC | None = None) -> None:
        """Use a new hierarchy (after a regrid) for the following outputs."""
        if leaves.h is not hierarchy:
            raise ValueError("leaves is not the numbering of this hierarchy")
        if mac is not None and mac.leaves is not leaves:
            raise ValueError("mac is not built on these leaves")
        self.h, self.leaves, self.mac = hierarchy, leaves, mac

    def h5_path(self, step: int) -> Path:
        return self.folder / h5_name(step)

    def write(self, t: float, step: int, cell_fields: dict) -> None:
        lv, h = self.leaves, self.h
        fields = {}
        for name, a in cell_fields.items():
            a = np.asarray(a)
            if name == "level" or "/" in name or not name:
                raise ValueError(f"field name {name!r} is reserved or invalid")
            if a.shape[0] != lv.n or a.ndim not in (1, 2):
                raise ValueError(f"field {name!r}: shape {a.shape}, expected ({lv.n},) or ({lv.n}, k)")
            fields[name] = a if np.issubdtype(a.dtype, np.integer) else a.astype(np.float64)
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.h5_path(step)
        tmp = path.with_name(path.name + ".tmp")
        dx_levels = np.stack([lev.dx for lev in h.levels])
        with h5py.File(tmp, "w") as f:
            f.attrs["time"] = float(t)
            f.attrs["step"] = int(step)
            f["x0"] = np.asarray(h.x0, float)
            f["dx"] = dx_levels
            f["boxes"] = lv.boxes
            f["box_level"] = lv.box_level
            for b in range(lv.boxes.shape[0]):
                lvl = int(lv.box_level[b])
                g = f.create_group(f"box{b}")
                g.attrs["level"] = lvl
                g.attrs["lo"] = lv.boxes[b, 0]
                g.attrs["hi"] = lv.boxes[b, 1]
                g.attrs["origin"] = h.x0 + lv.boxes[b, 0] * dx_levels[lvl]
                g.attrs["spacing"] = dx_levels[lvl]
                n = tuple(int(k) for k in lv.boxes[b, 1] - lv.boxes[b, 0] + 1)
                g["level"] = np.full(n[::-1], lvl, dtype=np.int32)
                for name, a in fields.items():
                    g[name] = _to_file(box_values(lv, a, b))
        os.replace(tmp, path)
        xml = self._collection_xml(t, step, fields)
        self.outputs = [o for o in self.outputs if o[1] != step] + [(float(t), int(step), xml)]
        self._write_xdmf()

    def _collection_xml(self, t: float, step: int, fields: dict) -> str:
        lv, h = self.leaves, self.h
        h5 = h5_name(step)
        grids = []
        for b in range(lv.boxes.shape[0]):
            lvl = int(lv.box_level[b])
            dx = h.levels[lvl].dx
            n = lv.boxes[b, 1] - lv.boxes[b, 0] + 1
            origin = h.x0 + lv.boxes[b, 0] * dx
            nodes = f"{n[2] + 1} {n[1] + 1} {n[0] + 1}"
            cells = f"{n[2]} {n[1]} {n[0]}"
            org = " ".join(repr(float(v)) for v in origin[::-1])
            spc = " ".join(repr(float(v)) for v in dx[::-1])
            attrs = [f"""          <Attribute Name="level" AttributeType="Scalar" Center="Cell">
            <DataItem Dimensions="{cells}" NumberType="Int" Precision="4" Format="HDF">{h5}:/box{b}/level</DataItem>
          </Attribute>"""]
            for name, a in fields.items():
                kind, prec = _number_type(a.dtype)
                if a.ndim == 1:
                    atype, dims = "Scalar", cells
                else:
                    atype = "Vector" if a.shape[1] == 3 else "Matrix"
                    dims = f"{cells} {a.shape[1]}"
                attrs.append(f"""          <Attribute Name="{name}" AttributeType="{atype}" Center="Cell">
            <DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{prec}" Format="HDF">{h5}:/box{b}/{name}</DataItem>
          </Attribute>""")
            grids.append(f"""        <Grid Name="box{b}" GridType="Uniform">
          <Information Name="level" Value="{lvl}"/>
          <Topology TopologyType="3DCoRectMesh" Dimensions="{nodes}"/>
          <Geometry GeometryType="ORIGIN_DXDYDZ">
            <DataItem Dimensions="3" Format="XML">{org}</DataItem>
            <DataItem Dimensions="3" Format="XML">{spc}</DataItem>
          </Geometry>
""" + "\n".join(attrs) + "\n        </Grid>")
        return (f'      <Grid Name="step_{step:06d}" GridType="Collection" CollectionType="Spatial">\n'
                f'        <Time Value="{float(t)!r}"/>\n' + "\n".join(grids) + "\n      </Grid>")

    def _write_xdmf(self) -> None:
        body = "\n".join(xml for _, _, xml in self.outputs)
        text = ('<?xml version="1.0" ?>\n<Xdmf Version="3.0">\n  <Domain>\n'
                '    <Grid Name="fluid" GridType="Collection" CollectionType="Temporal">\n'
                + body + "\n    </Grid>\n  </Domain>\n</Xdmf>\n")
        tmp = self.xdmf_path.with_suffix(".xdmf.tmp")
        tmp.write_text(text)
        tmp.replace(self.xdmf_path)
