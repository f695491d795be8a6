"""Flow-only runs through the normal CLI (`structure: {solver: none}`): probes in history.h5, fields; one
Taylor-Green run on 1 rank is the reference of the probe/field checks and of the 2-rank run."""
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from fluid_cases import GHIA
from tests.conftest import run_fsi

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.mpi, pytest.mark.skipif(shutil.which("mpiexec") is None, reason="no mpiexec")]


def fsi_run(case, out, *sets):
    proc = run_fsi("run", ROOT / "cases" / "verification" / case, "--output", out,
                   *[a for s in sets for a in ("--set", s)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return h5py.File(out / "history.h5", "r")


@pytest.fixture(scope="module")
def taylor_green(tmp_path_factory):
    """The case to t = 0.25 s (20 steps) on 1 rank, fields every 5 steps: (results folder, history)."""
    out = tmp_path_factory.mktemp("taylor_green")
    return out, fsi_run("taylor_green.yaml", out, "time.end=0.25", "output.fields_interval=5")


def test_taylor_green_case_probes_and_fields(taylor_green):
    tmp_path, h = taylor_green
    t = h["time"][:]
    vel = h["fluid/probes/quarter/velocity"][:]
    assert vel.shape == (20, 3) and np.allclose(t[-1], 0.25)
    # exact v at (pi/2, pi/4): sin x cos y e^(-2 nu t); 32^2: interpolation + discretisation error ~1 %
    exact = np.cos(np.pi / 4) * np.exp(-0.1 * t)
    assert np.abs(vel[:, 1] - exact).max() < 0.015 * exact.max()
    # fields: XDMF temporal collection pointing at datasets that exist, with the right shapes
    xdmf = ET.parse(tmp_path / "fluid" / "fields.xdmf").getroot()
    items = [d for d in xdmf.iter("DataItem") if d.get("Format") == "HDF"]
    assert len(items) == 5 * 3          # steps 0, 5, 10, 15, 20 x (velocity, pressure, vorticity)
    with h5py.File(tmp_path / "fluid" / "fields.h5", "r") as f:
        for item in items:
            path = item.text.split(":", 1)[1]
            dims = tuple(int(x) for x in item.get("Dimensions").split())
            assert f[path].shape == dims
        vort = f["step_00000020/vorticity_magnitude"][0]
        # |omega| = 2 U k |cos x cos y| e^(-2 nu t): peak 2 e^(-0.05) sampled at cell centres
        assert abs(vort.max() / (2 * np.exp(-0.05)) - 1.0) < 0.02


def test_cavity_re100_through_the_cli(tmp_path):
    # the case file's 32^2 run to t = 30 s (steady); same tolerance argument as tests/fluid/test_cavity.py
    h = fsi_run("cavity_re100.yaml", tmp_path)
    for name, ref in GHIA[100].items():
        vel = h[f"fluid/probes/{name}/velocity"][-1]
        value = vel[0] if name.startswith("u") else vel[1]
        assert abs(value - ref) < 0.006, (name, value, ref)


def test_two_fluid_ranks_through_the_cli_match_one(taylor_green, tmp_path):
    # against the first 10 steps of the 1-rank run (a step does not depend on time.end)
    one_folder, one = taylor_green
    two = fsi_run("taylor_green.yaml", tmp_path / "two", "time.end=0.125", "output.fields_interval=5",
                  "fluid.ranks=2")
    a, b = one["fluid/probes/quarter/velocity"][:10], two["fluid/probes/quarter/velocity"][:]
    assert a.shape == b.shape == (10, 3)
    assert np.abs(a - b).max() < 1e-10          # solver tolerance (rtol 1e-10); measured 4e-15
    # the fields gathered from two slabs are the one-rank fields
    with h5py.File(one_folder / "fluid" / "fields.h5", "r") as f1, \
            h5py.File(tmp_path / "two" / "fluid" / "fields.h5", "r") as f2:
        assert sorted(f2) == ["step_00000000", "step_00000005", "step_00000010"] and set(f2) <= set(f1)
        for name in ("velocity", "pressure", "vorticity_magnitude"):
            x, y = f1[f"step_00000010/{name}"][:], f2[f"step_00000010/{name}"][:]
            assert np.abs(x - y).max() < 1e-10 * max(1.0, np.abs(x).max())


def test_structure_without_immersed_boundary_gets_zero_loads(tmp_path):
    case = tmp_path / "osc_ns.yaml"
    case.write_text("""\
case: osc_ns
time: {dt: 0.01, end: 0.1}
coupling: {scheme: implicit, max_iterations: 5}
fluid:
  solver: navier_stokes
  density: 1000.0
  viscosity: 1.0e-3
  domain: {lower: [-0.5, -0.5, -0.5], upper: [0.5, 0.5, 0.5]}
  base_cells: [8, 8, 8]
  boundaries: {x_min: outflow, x_max: outflow, y_min: wall, y_max: outflow, z_min: outflow, z_max: outflow}
  probes: [{name: c, point: [0.0, 0.0, 0.0]}]
structure:
  solver: oscillator
  mass: 7.3
  stiffness: 2900.0
  initial_displacement: [0.01, 0, 0]
output: {dir: results/osc_ns}
""")
    proc = run_fsi("run", case, "--output", tmp_path / "out")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with h5py.File(tmp_path / "out" / "history.h5", "r") as h:
        assert h["time"].shape == (10,)
        assert np.all(h["interface/force_total"][:] == 0.0)
        assert np.allclose(h["fluid/probes/c/velocity"][:], 0.0)      # fluid at rest stays at rest
    log = (tmp_path / "out" / "log.txt").read_text()
    assert "no fluid.immersed_boundary in the case" in log
