"""Files of `fsi modes --wet`: wet_modes.json, wet_modes.vtu (ParaView), wet_modes.png, and the table."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


def write_wet_modes(folder, result, interface) -> dict:
    """Write the three files (each atomically: a reader never sees half a file); returns the summary."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    summary = result.summary()
    _atomic(folder / "wet_modes.json", lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"))
    _atomic(folder / "wet_modes.vtu", lambda p: write_vtu(p, interface, result))
    _atomic(folder / "wet_modes.png", lambda p: plot_shapes(p, interface, result))
    return summary


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    write(tmp)
    os.replace(tmp, path)


def write_vtu(path, interface, result) -> None:
    """Line mesh of the interface nodes; point data wet_mode_<k> (displacement, m per unit modal
    coordinate) and wet_mode_<k>_rotation; field data frequencies_hz and vacuum_mode (ParaView shows both
    in its Information panel)."""
    import meshio

    point_data = {}
    for k in range(result.frequencies_hz.size):
        point_data[f"wet_mode_{k + 1}"] = np.ascontiguousarray(result.shapes[k, :, 0:3])
        point_data[f"wet_mode_{k + 1}_rotation"] = np.ascontiguousarray(result.shapes[k, :, 3:6])
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    cells = [("line", elements)] if len(elements) else [("vertex", np.arange(interface.n_nodes)[:, None])]
    mesh = meshio.Mesh(points=np.asarray(interface.coordinates, dtype=float), cells=cells, point_data=point_data)
    meshio.write(str(path), mesh, file_format="vtu")
    add_field_data(path, {"frequencies_hz": np.asarray(result.frequencies_hz, dtype=float),
                          "vacuum_mode": np.asarray(result.vacuum_mode, dtype=float)})


def add_field_data(path, arrays: dict) -> None:
    """Put whole-dataset arrays into a .vtu as VTK FieldData (meshio writes point and cell data only)."""
    import xml.etree.ElementTree as ET

    tree = ET.parse(path)
    grid = tree.getroot().find("UnstructuredGrid")
    field = ET.Element("FieldData")
    for name, values in arrays.items():
        values = np.asarray(values, dtype=np.float64).ravel()
        array = ET.SubElement(field, "DataArray", type="Float64", Name=name, NumberOfTuples=str(values.size),
                              format="ascii")
        array.text = " ".join(repr(float(v)) for v in values)
    grid.insert(0, field)
    tree.write(path, xml_declaration=True, encoding="utf-8")


def plot_shapes(path, interface, result) -> None:
    """Every wet mode's shape over the undeformed interface, all panels on the same equal axes, the largest
    displacement drawn at 15 % of the structure's size (the scale is printed in each panel)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.asarray(interface.coordinates, dtype=float)
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    count = result.frequencies_hz.size
    cols = 4 if count > 6 else 3
    rows = max(1, -(-count // cols))
    size = float(np.ptp(x, axis=0).max()) or 1.0
    lo, hi = x.min(axis=0) - 0.2 * size, x.max(axis=0) + 0.2 * size
    fig = plt.figure(figsize=(3.6 * cols, 3.2 * rows))
    for k in range(count):
        shape = result.shapes[k, :, 0:3]
        peak = max(float(np.abs(shape).max()), 1e-300)
        scale = 0.15 * size / peak
        y = x + scale * shape
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        for a, b in elements:
            ax.plot(x[[a, b], 0], x[[a, b], 2], x[[a, b], 1], color="0.65", lw=0.8, ls="--")
            ax.plot(y[[a, b], 0], y[[a, b], 2], y[[a, b], 1], color="C0", lw=1.6)
        if not len(elements):
            ax.scatter(y[:, 0], y[:, 2], y[:, 1], color="C0")
        ax.set_title(f"wet {k + 1}: {result.frequencies_hz[k]:.4g} Hz ({result.dominant_direction[k]}, "
                     f"vac. {result.vacuum_mode[k]})\nshape x {scale:.3g}", fontsize=8)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[2], hi[2])
        ax.set_zlim(lo[1], hi[1])
        ax.set_box_aspect((hi[0] - lo[0], hi[2] - lo[2], hi[1] - lo[1]))
        ax.set_xlabel("X [m]", fontsize=7)
        ax.set_ylabel("Z [m]", fontsize=7)
        ax.set_zlabel("Y [m]", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.view_init(elev=22, azim=-60)
    fig.suptitle("wet natural modes (undeformed: dashed; mass-normalised shapes, scale per panel)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def format_table(summary: dict) -> str:
    lines = ["mode  vacuum [Hz]  wet [Hz]  ratio  direction  vacuum mode (share)"]
    vacuum = summary["vacuum_frequencies_hz"]
    for i, m in enumerate(summary["modes"]):
        lines.append(f"{i + 1:4d}  {vacuum[m['vacuum_mode'] - 1]:11.4f}  {m['frequency_hz']:8.4f}  "
                     f"{m['frequency_ratio']:5.3f}  {m['dominant_direction']:>9s}  "
                     f"{m['vacuum_mode']:3d} ({m['vacuum_share']:.2f})")
    fluid = summary.get("fluid", {})
    lines.append(f"fluid: {fluid.get('solves', 0)} added-mass solves in {fluid.get('wall_time_s', 0):.2f} s; "
                 f"{summary['subspace_iterations']} subspace iterations")
    return "\n".join(lines)
