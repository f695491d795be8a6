"""The fields open in ParaView: its own readers (XDMF 2 and 3, VTU, PVD; in a separate process,
tests/outputs/paraview_probe.py) read the fluid fields on a uniform and a refined grid, the beam's time
series and the mode files, with the names, sizes, values and times the writers were given. The fluid
fields also through VTK's vtkXdmf3Reader from plain Python (the README's call for scripts: meshio's XDMF
readers, `meshio.read` and `meshio.xdmf.TimeSeriesReader`, take explicit unstructured topologies only)."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from coupler.case import load_case
from coupler.solver_api import SolverContext
from tests.conftest import PYTHON, REPO, clean_env

PROBE = Path(__file__).with_name("paraview_probe.py")
CANTILEVER = REPO / "cases" / "verification" / "cantilever_strip_theory.yaml"


def paraview_read(*kind_and_paths):
    proc = subprocess.run([PYTHON, str(PROBE), *map(str, kind_and_paths)], capture_output=True, text=True,
                          env=clean_env(), timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def cell_centres(block):
    """(cells, 3) centres of an image-data block in VTK's order (x fastest)."""
    n = np.array(block["dims"]) - 1
    k, j, i = np.meshgrid(*(np.arange(m) for m in n[::-1]), indexing="ij")
    ijk = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    return np.array(block["origin"]) + (ijk + 0.5) * np.array(block["spacing"])


def pressure_field(x, t):
    return (1.0 + t) * (x @ np.array([1.0, 2.0, 3.0]))


def test_uniform_grid_fields(tmp_path):
    from fluid_solver.navier_stokes.fields import FieldWriter

    cells, x0, dx = (4, 3, 2), np.array([0.5, -1.0, 0.0]), np.array([0.25, 0.5, 1.0])
    writer = FieldWriter(tmp_path, x0, dx, cells)
    times = [0.0, 0.5, 1.25]
    i, j, k = np.meshgrid(*(np.arange(n) for n in cells), indexing="ij")
    centres = x0 + (np.stack([i, j, k], axis=-1) + 0.5) * dx
    for step, t in enumerate(times):
        faces = (np.full((5, 3, 2), 1.0 + t), np.full((4, 4, 2), -t), np.zeros((4, 3, 3)))
        writer.write(t, 10 * step, faces, pressure_field(centres.reshape(-1, 3), t).reshape(cells))
    for result in paraview_read("xdmf", tmp_path / "fields.xdmf", "xdmf3", tmp_path / "fields.xdmf",
                                "vtk-xdmf3", tmp_path / "fields.xdmf"):
        assert result["times"] == times                      # a time series ParaView animates
        for t, (block,) in zip(times, result["steps"]):
            assert block["cells"] == 24 and block["dims"] == [5, 4, 3]
            assert np.allclose(block["origin"], x0) and np.allclose(block["spacing"], dx)
            assert set(block["cell"]) == {"velocity", "pressure", "vorticity_magnitude"}
            assert np.allclose(block["cell"]["velocity"], [1.0 + t, -t, 0.0])
            assert np.allclose(block["cell"]["pressure"], pressure_field(cell_centres(block), t))
            assert np.allclose(block["cell"]["vorticity_magnitude"], 0.0)


def test_refined_grid_fields(tmp_path):
    from fluid_solver.navier_stokes.amr.hierarchy import AMRHierarchy
    from fluid_solver.navier_stokes.amr.leaves import LeafNumbering
    from fluid_solver.navier_stokes.amr.output import AMRFieldWriter

    h = AMRHierarchy.from_boxes([0, 0, 0], [1.0, 0.75, 0.5], [8, 6, 4], [np.array([[4, 2, 2], [11, 9, 5]])])
    leaves = LeafNumbering(h)
    writer = AMRFieldWriter(tmp_path, h, leaves)
    x = leaves.centres()
    times = [0.1, 0.3]
    for step, t in enumerate(times):
        writer.write(t, step + 1, {"pressure": pressure_field(x, t), "velocity": np.tile([t, 0.0, 1.0], (leaves.n, 1))})
    for result in paraview_read("xdmf", tmp_path / "fields.xdmf", "xdmf3", tmp_path / "fields.xdmf",
                                "vtk-xdmf3", tmp_path / "fields.xdmf"):
        assert np.allclose(result["times"], times)
        for t, blocks in zip(times, result["steps"]):
            assert len(blocks) == leaves.boxes.shape[0]
            assert sum(b["cells"] for b in blocks) == leaves.n         # the leaves, each cell once
            assert {tuple(np.round(b["spacing"], 12)) for b in blocks} == {(0.125,) * 3, (0.0625,) * 3}
            for b in blocks:
                assert set(b["cell"]) == {"level", "pressure", "velocity"}
                level = np.array(b["cell"]["level"])
                assert np.all(level == (0 if b["spacing"][0] == 0.125 else 1))
                assert np.allclose(b["cell"]["pressure"], pressure_field(cell_centres(b), t))
                assert np.allclose(b["cell"]["velocity"], [t, 0.0, 1.0])


def test_beam_series_and_mode_files(tmp_path):
    from structure_solver.timoshenko.modes import run_modes
    from structure_solver.timoshenko.participant import TimoshenkoStructure

    case = load_case(CANTILEVER, ["output.fields_interval=2", "structure.modes=0"])
    beam = TimoshenkoStructure(SolverContext(case.data, case.dir, tmp_path))
    dt, states = case["time"]["dt"], []
    for step in range(4):
        beam.begin_step(step * dt, dt)
        beam.solve(np.zeros((beam.beam.n_nodes, 6)))
        beam.commit()
        states.append(beam.state.u.reshape(-1, 6)[:, :3].copy())
    modes = run_modes(SolverContext(case.data, case.dir, tmp_path), tmp_path / "modes_out")
    f = np.array(modes["frequencies_hz"])

    series, vtu, mode_series = paraview_read("pvd", tmp_path / "structure" / "beam.pvd",
                                             "vtu", tmp_path / "modes_out" / "modes.vtu",
                                             "pvd", tmp_path / "modes_out" / "modes.pvd")
    assert np.allclose(series["times"], [2 * dt, 4 * dt])
    for (block,), u in zip(series["steps"], (states[1], states[3])):
        assert block["points"] == beam.beam.n_nodes and block["cells"] == beam.beam.elements.shape[0]
        assert set(block["point"]) == {"displacement", "rotation", "velocity"}
        assert np.allclose(block["coordinates"], beam.beam.nodes)
        assert np.allclose(block["point"]["displacement"], u) and np.abs(u).max() > 0
    (block,) = vtu["steps"][0]
    assert np.allclose(block["field"]["frequencies_hz"], f) and f.size == 12      # structure.modes 0: 12
    numbers = range(1, f.size + 1)
    assert {f"mode_{k}" for k in numbers} | {f"mode_{k}_rotation" for k in numbers} == set(block["point"])
    assert mode_series["times"] == list(map(float, numbers))
    for k, (block,) in enumerate(mode_series["steps"]):
        assert np.allclose(block["field"]["frequency_hz"], f[k]) and block["field"]["mode"] == [k + 1]
        assert np.allclose(block["point"]["displacement"], vtu["steps"][0][0]["point"][f"mode_{k + 1}"])
