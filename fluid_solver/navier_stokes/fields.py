"""Field output for ParaView: XDMF (temporal collection) + one HDF5 file, on the fluid's root rank.

Written below results_dir/fluid/: `fields.h5` (group per output step: velocity at cell centres (3)
[m/s], pressure [Pa], vorticity magnitude [1/s]) and `fields.xdmf`, rewritten after every output so an
interrupted run stays readable. The mesh is a 3DCoRectMesh (origin, spacing); XDMF orders axes z, y, x,
so arrays are written transposed to (nz, ny, nx).
"""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np


def cell_velocity(faces) -> np.ndarray:
    """(nx, ny, nz, 3) cell-centre velocity [m/s] from the full face arrays (convention shapes)."""
    u, v, w = faces
    return np.stack([0.5 * (u[1:] + u[:-1]), 0.5 * (v[:, 1:] + v[:, :-1]), 0.5 * (w[:, :, 1:] + w[:, :, :-1])],
                    axis=-1)


def vorticity_magnitude(uc: np.ndarray, dx) -> np.ndarray:
    """|curl u| [1/s] at cell centres by central differences (one-sided at the domain faces)."""
    def grad(c, axis):
        if uc.shape[axis] < 2:
            return np.zeros(uc.shape[:3])
        return np.gradient(uc[..., c], dx[axis], axis=axis)
    wx = grad(2, 1) - grad(1, 2)
    wy = grad(0, 2) - grad(2, 0)
    wz = grad(1, 0) - grad(0, 1)
    return np.sqrt(wx * wx + wy * wy + wz * wz)


class FieldWriter:
    def __init__(self, folder, x0, dx, cells):
        self.folder = Path(folder)
        self.x0, self.dx, self.cells = np.asarray(x0), np.asarray(dx), tuple(cells)
        self.h5_path = self.folder / "fields.h5"
        self.xdmf_path = self.folder / "fields.xdmf"
        self.times: list[tuple[float, str]] = []

    def write(self, t: float, step: int, faces, pressure) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        uc = cell_velocity(faces)
        vort = vorticity_magnitude(uc, self.dx)
        name = f"step_{step:08d}"
        with h5py.File(self.h5_path, "a", locking=False) as f:     # a reader (ParaView) may hold it open
            if name in f:
                del f[name]
            g = f.create_group(name)
            g.attrs["time"] = t
            g["velocity"] = np.ascontiguousarray(uc.transpose(2, 1, 0, 3))
            g["pressure"] = np.ascontiguousarray(pressure.transpose(2, 1, 0))
            g["vorticity_magnitude"] = np.ascontiguousarray(vort.transpose(2, 1, 0))
        self.times = [(tt, n) for tt, n in self.times if n != name] + [(t, name)]
        self._write_xdmf()

    def _write_xdmf(self) -> None:
        nx, ny, nz = self.cells
        nodes = f"{nz + 1} {ny + 1} {nx + 1}"
        cells = f"{nz} {ny} {nx}"
        origin = " ".join(repr(float(v)) for v in self.x0[::-1])
        spacing = " ".join(repr(float(v)) for v in self.dx[::-1])
        h5 = self.h5_path.name
        grids = []
        for t, name in self.times:
            grids.append(f"""      <Grid Name="{name}" GridType="Uniform">
        <Time Value="{t!r}"/>
        <Topology TopologyType="3DCoRectMesh" Dimensions="{nodes}"/>
        <Geometry GeometryType="ORIGIN_DXDYDZ">
          <DataItem Dimensions="3" Format="XML">{origin}</DataItem>
          <DataItem Dimensions="3" Format="XML">{spacing}</DataItem>
        </Geometry>
        <Attribute Name="velocity" AttributeType="Vector" Center="Cell">
          <DataItem Dimensions="{cells} 3" NumberType="Float" Precision="8" Format="HDF">{h5}:/{name}/velocity</DataItem>
        </Attribute>
        <Attribute Name="pressure" AttributeType="Scalar" Center="Cell">
          <DataItem Dimensions="{cells}" NumberType="Float" Precision="8" Format="HDF">{h5}:/{name}/pressure</DataItem>
        </Attribute>
        <Attribute Name="vorticity_magnitude" AttributeType="Scalar" Center="Cell">
          <DataItem Dimensions="{cells}" NumberType="Float" Precision="8" Format="HDF">{h5}:/{name}/vorticity_magnitude</DataItem>
        </Attribute>
      </Grid>""")
        text = ('<?xml version="1.0" ?>\n<Xdmf Version="3.0">\n  <Domain>\n'
                '    <Grid Name="fluid" GridType="Collection" CollectionType="Temporal">\n'
                + "\n".join(grids) + "\n    </Grid>\n  </Domain>\n</Xdmf>\n")
        tmp = self.xdmf_path.with_suffix(".xdmf.tmp")
        tmp.write_text(text)
        tmp.replace(self.xdmf_path)
