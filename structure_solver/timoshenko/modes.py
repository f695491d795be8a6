"""`fsi modes`: eigen-analysis of the structure in vacuum.

Writes into the output folder: `modes.json` (docs/design.md §5: `frequencies_hz` ascending, `modes` list of
{`frequency_hz`, `dominant_direction`}, plus translational shares), `modes.vtu` (ParaView: point data
`mode_<k>` displacement and `mode_<k>_rotation` per mode, mass normalised; field data `frequencies_hz`),
`modes.pvd` + `modes/mode_<k>.vtu` (the same shapes as a series ParaView steps through: "time" = mode number,
point data `displacement` and `rotation`, field data `frequency_hz` and `mode`), `modes.png` (every mode
shape over the undeformed structure, equal axes, amplitude scale stated; the seed paper's Figure 5), and
prints a table.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from structure_solver.timoshenko.eigen import Modes, dominant_direction, natural_modes, translational_shares


def compute_modes(beam, count: int) -> Modes:
    return natural_modes(beam.K, beam.M, count)


def modes_summary(beam, modes: Modes) -> dict:
    """The modes.json content."""
    shares = translational_shares(modes, beam.M)
    directions = dominant_direction(shares)
    f = modes.frequencies_hz
    return {
        "frequencies_hz": [float(x) for x in f],
        "modes": [{"frequency_hz": float(f[i]), "dominant_direction": directions[i],
                   "translational_share": {"x": float(shares[i, 0]), "y": float(shares[i, 1]),
                                           "z": float(shares[i, 2])}}
                  for i in range(f.size)],
        "nodes": int(beam.n_nodes),
        "elements": int(beam.elements.shape[0]),
        "note": "structure in vacuum: mass of steel, coating and contents; no added mass",
    }


def write_modes_json(path, summary: dict) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(summary, indent=2) + "\n")


def write_vtu(path, nodes, elements, point_data: dict, field_data: dict | None = None) -> None:
    """Line mesh with point data (ParaView), via meshio; `field_data` (name -> 1-D float array) becomes the
    VTK FieldData of the grid (meshio writes point and cell data only)."""
    import meshio

    meshio.write(str(path), meshio.Mesh(points=np.asarray(nodes, float),
                                        cells=[("line", np.asarray(elements, np.int64))],
                                        point_data=point_data), file_format="vtu")
    if field_data:
        from coupler.wet_modes_output import add_field_data

        add_field_data(path, field_data)


def write_pvd(path, entries) -> None:
    """ParaView collection `path` of (time value, file name relative to its folder)."""
    lines = "\n".join(f'    <DataSet timestep="{t:.9g}" part="0" file="{f}"/>' for t, f in entries)
    Path(path).write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                          f"  <Collection>\n{lines}\n  </Collection>\n</VTKFile>\n")


def write_mode_files(out, beam, modes: Modes) -> None:
    """modes.vtu (every shape, frequencies as field data) and the series modes.pvd + modes/mode_<k>.vtu."""
    out = Path(out)
    f = modes.frequencies_hz
    write_vtu(out / "modes.vtu", beam.nodes, beam.elements, mode_point_data(beam, modes),
              {"frequencies_hz": f})
    (out / "modes").mkdir(exist_ok=True)
    entries = []
    for k in range(modes.shapes.shape[1]):
        shape = modes.shapes[:, k].reshape(-1, 6)
        name = f"mode_{k + 1}.vtu"
        write_vtu(out / "modes" / name, beam.nodes, beam.elements,
                  {"displacement": shape[:, :3].copy(), "rotation": shape[:, 3:].copy()},
                  {"frequency_hz": f[k:k + 1], "mode": np.array([k + 1.0])})
        entries.append((k + 1, f"modes/{name}"))
    write_pvd(out / "modes.pvd", entries)


def mode_point_data(beam, modes: Modes) -> dict:
    data = {}
    for k in range(modes.shapes.shape[1]):
        shape = modes.shapes[:, k].reshape(-1, 6)
        data[f"mode_{k + 1}"] = shape[:, :3].copy()
        data[f"mode_{k + 1}_rotation"] = shape[:, 3:].copy()
    return data


#: drawn amplitude of a mode shape (max |u| = 1) as a share of the structure's largest extent
AMPLITUDE = 0.15


def plot_modes(path, beam, modes: Modes, summary: dict, count: int | None = None) -> None:
    """The first `count` (default: every) mode shape in 3D views over the undeformed centre line, all on
    the same equal-scaled axes; each shape normalised to max |u| = 1 and drawn at AMPLITUDE x the
    structure's size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    count = modes.shapes.shape[1] if count is None else min(count, modes.shapes.shape[1])
    cols = min(4, max(count, 1))
    rows = max(1, -(-count // cols))
    fig = plt.figure(figsize=(4.2 * cols, 3.6 * rows))
    x = beam.nodes
    size = float(np.ptp(x, axis=0).max()) or 1.0
    for k in range(count):
        shape = modes.shapes[:, k].reshape(-1, 6)[:, :3]
        scale = AMPLITUDE * size / max(float(np.abs(shape).max()), 1e-300)
        y = x + scale * shape
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        ax.plot(x[:, 0], x[:, 2], x[:, 1], color="0.6", lw=1.0, ls="--")
        ax.plot(y[:, 0], y[:, 2], y[:, 1], color="C0", lw=1.8)
        ax.set_title(f"mode {k + 1}: {summary['frequencies_hz'][k]:.3f} Hz "
                     f"({summary['modes'][k]['dominant_direction']})", fontsize=9)
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Z [m]")
        ax.set_zlabel("Y [m]")
        ax.view_init(elev=22, azim=-60)
        lo, hi = x.min(axis=0) - 0.2 * size, x.max(axis=0) + 0.2 * size
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[2], hi[2])
        ax.set_zlim(lo[1], hi[1])
        ax.set_box_aspect((hi[0] - lo[0], hi[2] - lo[2], hi[1] - lo[1]))
    fig.suptitle(f"natural modes in vacuum (undeformed: dashed). Amplitude scale: each shape normalised to "
                 f"max |u| = 1, drawn as {AMPLITUDE:g} x {size:.3g} m = {AMPLITUDE * size:.3g} m; "
                 "equal axes [m]", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def format_table(summary: dict) -> str:
    lines = ["mode  frequency [Hz]  direction  share x  share y  share z"]
    for i, m in enumerate(summary["modes"]):
        s = m["translational_share"]
        lines.append(f"{i + 1:4d}  {m['frequency_hz']:14.4f}  {m['dominant_direction']:>9s}  "
                     f"{s['x']:7.3f}  {s['y']:7.3f}  {s['z']:7.3f}")
    return "\n".join(lines)


def run_modes(context, output_dir) -> dict:
    """Eigen-analysis of the case's structure; writes modes.json, modes.vtu, modes.png into `output_dir`,
    prints the table and returns the modes.json content. `context` is a `coupler.solver_api.SolverContext`
    (or anything with a `.case` dict)."""
    from structure_solver.timoshenko.model import Beam, resolve_structure

    beam = Beam.from_case(context.case)
    count = int(resolve_structure(context.case)["modes"]) or 12
    modes = compute_modes(beam, count)
    summary = modes_summary(beam, modes)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_modes_json(out / "modes.json", summary)
    write_mode_files(out, beam, modes)
    plot_modes(out / "modes.png", beam, modes, summary)
    print(format_table(summary))
    return summary
