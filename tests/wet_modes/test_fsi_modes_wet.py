"""`fsi modes CASE --wet` as a user runs it: an MPMD job of the case's three roles (coupler/wet_modes_run.py),
its files, and its input errors (exit 2, the file, line and key named, nothing written)."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_fsi

ROOT = Path(__file__).resolve().parents[2]
VERIFICATION = ROOT / "cases" / "verification"

pytestmark = pytest.mark.mpi


def test_strip_theory_wet_modes_through_the_mpmd_job(tmp_path):

    out = tmp_path / "wet"
    proc = run_fsi("modes", VERIFICATION / "cantilever_strip_theory.yaml", "--wet", "--output", out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "wet_modes.json").read_text())
    f = summary["frequencies_hz"]
    assert f == sorted(f) and len(f) == 6
    assert f[0] == pytest.approx(2.5621, rel=1e-4)                # the case file's expected in-water value
    mode = summary["modes"][0]
    assert set(mode) >= {"frequency_hz", "dominant_direction", "vacuum_mode", "frequency_ratio"}
    assert mode["dominant_direction"] in ("y", "z") and mode["vacuum_mode"] in (1, 2)
    assert mode["frequency_ratio"] == pytest.approx(0.82916, rel=1e-4)
    assert len(summary["vacuum_frequencies_hz"]) == 14 and summary["method"]
    assert np.asarray(summary["modal_added_mass"]).shape == (14, 14)
    assert summary["fluid"]["solves"] >= 14 and "wall_time_s" in summary["fluid"]
    import meshio

    mesh = meshio.read(out / "wet_modes.vtu")
    assert mesh.points.shape == (42, 3)
    assert np.allclose(mesh.field_data["frequencies_hz"], f)
    assert mesh.point_data["wet_mode_1"].shape == (42, 3)
    assert (out / "wet_modes.png").stat().st_size > 10_000
    assert "wet [Hz]" in proc.stdout


def test_navier_stokes_wet_mode_on_two_ranks_equals_the_serial_library_call(tmp_path):
    """The quasi-2D cantilever in still water (slip planes at both ends: uniform added mass per length, so
    f_wet = f_vac sqrt(m / (m + m_a)) with the fluid's own m_a), no_penetration, coarsened to D/h = 5 (32 x
    32 x 24 cells) and one mode from a 2-vector basis to keep it quick: the MPMD job on 2 fluid ranks, the
    in-process serial call, and the formula with the operator's C_a agree. (At the case's D/h = 7.5 the
    operator's C_a is 1.175, inside a 6.4 D box whose exact potential value lies in 1.025...1.05.)"""
    from coupler.case import load_case
    from coupler.wet_modes import run_wet_modes

    overrides = ["fluid.immersed_boundary.constraint=no_penetration", "fluid.base_cells=[32, 32, 24]",
                 "wet_modes.modes=1", "wet_modes.subspace=2"]
    case_file = VERIFICATION / "cantilever_still_water.yaml"
    out = tmp_path / "wet"
    proc = run_fsi("modes", case_file, "--wet", "--output", out, *[f"--set={o}" for o in overrides],
                   "--set", "fluid.ranks=2", timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    parallel = json.loads((out / "wet_modes.json").read_text())
    assert parallel["fluid"]["ranks"] == 2
    serial = run_wet_modes(load_case(case_file, overrides), None, log=lambda line: None)
    assert np.allclose(parallel["frequencies_hz"], serial.frequencies_hz, rtol=1e-6)
    # the formula: m = 11.184 kg/m (case file), C_a of the operator's own. The basis is the degenerate pair
    # of bending modes (equal vacuum frequencies), so the lowest wet mode belongs to the largest eigenvalue
    # mu of their modal added-mass matrix (fractions of the modal mass): f_wet / f_vac = 1 / sqrt(1 + mu).
    # (Its two eigenvalues differ by 4 % at this D/h = 5: the force patches' lattice; docs/wet_modes.md.)
    mu = np.linalg.eigvalsh(0.5 * (serial.modal_added_mass + serial.modal_added_mass.T)).max()
    ratio = serial.frequency_ratio[0]
    assert ratio == pytest.approx(1.0 / math.sqrt(1.0 + mu), rel=1e-4)
    c_a = mu * 11.184 / (1000.0 * math.pi * 0.1**2 / 4)
    assert 1.0 < c_a < 1.5, c_a              # confinement raises it, the coarse IB's thick surface too


@pytest.mark.parametrize("structure", ["prescribed", "none"])
def test_a_case_without_a_modal_structure_is_refused(tmp_path, structure):

    out = tmp_path / "never"
    case = tmp_path / "case.yaml"
    text = (VERIFICATION / "cantilever_strip_theory.yaml").read_text()
    if structure == "prescribed":
        text = text.split("structure:")[0] + ("structure:\n  solver: prescribed\n  geometry: {points: [[0, 0, 0], "
                                              "[1, 0, 0]], element_length: 0.2}\n  section: {outer_diameter: 0.1}\n"
                                              "  motion: {amplitude: [0.001, 0, 0], frequency: 1.0}\n"
                                              "output: {dir: results/x}\n")
    else:
        text = text.split("fluid:")[0] + "fluid: {solver: none}\nstructure: {solver: none}\noutput: {dir: results/x}\n"
    case.write_text(text)
    proc = run_fsi("modes", case, "--wet", "--output", out)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"{case}:" in proc.stderr and "structure.solver" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
