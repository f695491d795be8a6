"""The timoshenko participant and `fsi modes` outputs on the seed case (library API, no MPI)."""
import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from coupler.case import CaseError, load_case
from coupler.solver_api import SolverContext
from structure_solver.timoshenko.participant import build

ROOT = Path(__file__).resolve().parents[2]
SPOOL = ROOT / "cases" / "spool_pluck.yaml"
PHI = 0.27305


@pytest.fixture(scope="module")
def spool_case():
    return load_case(SPOOL).data


def _solver(case, results=None, **structure):
    case = copy.deepcopy(case)
    case["structure"].update(structure)
    return build(SolverContext(case, SPOOL.parent, results))


def test_spool_geometry_is_the_seed_length(spool_case):
    """Total centre-line length 123.5 phi (the bends included), supports at the seabed hubs."""
    solver = _solver(spool_case, modes=0)
    assert abs(solver.beam.centre_line.length / (123.5 * PHI) - 1) < 1e-6
    assert solver.beam.lengths.max() <= 0.25 + 1e-12


def test_interface_description(spool_case):
    solver = _solver(spool_case, modes=0)
    iface = solver.interface()
    n = solver.beam.n_nodes
    assert iface.coordinates.shape == (n, 3) and iface.elements.shape == (n - 1, 2)
    assert abs(iface.tributary_lengths.sum() - solver.beam.lengths.sum()) < 1e-12
    np.testing.assert_allclose(iface.outer_diameters, PHI + 2 * 0.032766)
    # steel + coating + oil [kg/m]
    m = (7850 * math.pi / 4 * (PHI ** 2 - 0.23017 ** 2) + 1100 * math.pi / 4 * ((PHI + 2 * 0.032766) ** 2 - PHI ** 2)
         + 850 * math.pi / 4 * 0.23017 ** 2)
    np.testing.assert_allclose(iface.mass_per_length, m, rtol=1e-12)


def test_initial_kinematics_is_the_static_state(spool_case):
    solver = _solver(spool_case, modes=0)
    kin = solver.initial_kinematics()
    beam = solver.beam
    np.testing.assert_array_equal(kin[:, :6].ravel(), beam.static_displacement)
    assert np.all(kin[:, 6:] == 0)
    # equilibrium: K q = W to round-off, and the structure sags under its submerged weight
    assert np.linalg.norm(beam.K @ beam.static_displacement - beam.W) < 1e-9 * np.linalg.norm(beam.W)
    assert kin[:, 1].min() < -1e-3


@pytest.mark.parametrize("integrator", ["newmark", "generalized_alpha", "modal_rkf45"])
def test_solve_is_a_pure_function_of_saved_state_and_loads(spool_case, integrator):
    """Coupling iterations: solve(L1), solve(L2), solve(L1) -> the third equals the first bit for bit; and
    two fresh solvers fed the same loads give identical histories."""
    rng = np.random.default_rng(0)
    histories = []
    for _ in range(2):
        solver = _solver(spool_case, modes=0, integrator=integrator)
        n = solver.beam.n_nodes
        out = []
        for step in range(3):
            solver.begin_step(step * 0.01, 0.01)
            l1 = np.random.default_rng(step).normal(size=(n, 6))
            k1 = solver.solve(l1)
            solver.solve(rng.normal(size=(n, 6)))
            k3 = solver.solve(l1)
            np.testing.assert_array_equal(k1, k3)
            solver.commit()
            out.append(k3)
        histories.append(np.array(out))
    np.testing.assert_array_equal(histories[0], histories[1])


def test_fluid_loads_act_on_the_node_dofs(spool_case):
    """With a huge dt Newmark tends to the static answer: u = K^-1 (W + fluid loads), so forces and moments
    applied as (n, 6) loads must land on each node's 6 DOFs in global axes (relative to 1e-6: the inertia
    terms scale as 1/dt^2 = 1e-12 relative to K)."""
    solver = _solver(spool_case, modes=0, damping={"mass": 0.0, "stiffness": 0.0})
    beam = solver.beam
    loads = np.zeros((beam.n_nodes, 6))
    loads[40] = [100.0, -200.0, 300.0, 10.0, -20.0, 30.0]
    solver.begin_step(0.0, 1.0e6)
    kin = solver.solve(loads)
    expected = __import__("scipy.sparse.linalg", fromlist=["spsolve"]).spsolve(beam.K.tocsc(), beam.W + loads.ravel())
    du, de = kin[:, :6].ravel() - beam.static_displacement, expected - beam.static_displacement
    assert np.linalg.norm(du - de) < 1e-6 * np.linalg.norm(de)


def test_commit_rows_and_impulse(spool_case):
    """Rows: probe displacement (total, from the undeformed geometry), applied load, energy. The impulse
    delivered (sum of the load rows x dt) equals force x duration whether the pulse is one step or shorter."""
    for duration, dt in ((0.01, 0.01), (0.003, 0.01), (0.0, 0.005)):
        case = copy.deepcopy(spool_case)
        case["structure"]["loads"][0]["duration"] = duration
        solver = _solver(case, modes=0)
        zero = np.zeros((solver.beam.n_nodes, 6))
        rows = []
        for step in range(5):
            solver.begin_step(step * dt, dt)
            kin = solver.solve(zero)
            rows.append(solver.commit())
        probe = solver.beam.probes["probe"]
        # the first commit also gives the static state the total displacement includes, once
        assert set(rows[0]) == {"probes/probe/displacement", "loads/pluck", "structure/energy",
                                "static/probes/probe/displacement"}
        assert all(set(r) == set(rows[0]) - {"static/probes/probe/displacement"} for r in rows[1:])
        np.testing.assert_array_equal(rows[0]["static/probes/probe/displacement"],
                                      solver.beam.static_displacement.reshape(-1, 6)[probe, :3])
        np.testing.assert_array_equal(rows[-1]["probes/probe/displacement"], kin[probe, :3])
        impulse = sum(r["loads/pluck"] for r in rows) * dt
        np.testing.assert_allclose(impulse, 1e3 * (duration or dt), rtol=1e-12)
        assert rows[-1]["structure/energy"] > 0


def test_nan_loads_are_reported(spool_case):
    solver = _solver(spool_case, modes=0)
    solver.begin_step(0.0, 0.01)
    bad = np.zeros((solver.beam.n_nodes, 6))
    bad[3, 1] = np.nan
    with pytest.raises(FloatingPointError, match="NaN"):
        solver.solve(bad)


def test_modes_json_written_at_start(spool_case, tmp_path):
    _solver(spool_case, tmp_path, modes=12)
    data = json.loads((tmp_path / "modes.json").read_text())
    f = data["frequencies_hz"]
    assert len(f) == 12 and np.all(np.diff(f) > 0) and f[0] > 0
    assert [m["frequency_hz"] for m in data["modes"]] == f
    assert {m["dominant_direction"] for m in data["modes"]} <= {"x", "y", "z", "torsion"}


def test_run_modes_writes_paraview_and_figure(spool_case, tmp_path, capsys):
    """`fsi modes`: >= 11 ascending frequencies, modes.vtu with one point-data field per mode, modes.png."""
    import meshio

    from structure_solver.timoshenko.modes import run_modes

    summary = run_modes(SolverContext(spool_case, SPOOL.parent, tmp_path), tmp_path)
    f = summary["frequencies_hz"]
    assert len(f) >= 11 and np.all(np.diff(f) > 0)
    assert json.loads((tmp_path / "modes.json").read_text()) == summary
    mesh = meshio.read(tmp_path / "modes.vtu")
    assert mesh.point_data["mode_1"].shape == (mesh.points.shape[0], 3)
    assert f"mode_{len(f)}" in mesh.point_data
    assert (tmp_path / "modes.png").stat().st_size > 10_000
    table = capsys.readouterr().out
    assert "frequency [Hz]" in table and f"{f[0]:.4f}" in table


def test_out_of_plane_and_in_plane_modes_both_present(spool_case):
    """A planar jumper has modes out of its plane (Z) and in it (X-Y); the lowest is out of plane."""
    from structure_solver.timoshenko.eigen import dominant_direction, natural_modes, translational_shares

    solver = _solver(spool_case, modes=0)
    modes = natural_modes(solver.beam.K, solver.beam.M, 12)
    directions = dominant_direction(translational_shares(modes, solver.beam.M))
    assert directions[0] == "z" and {"x", "y", "z"} <= set(directions)


def test_case_check_names_a_point_off_the_structure(tmp_path):
    text = SPOOL.read_text().replace("- {name: probe, point: [16.0, 5.946808, 0.0]}",
                                     "- {name: probe, point: [16.0, 7.0, 0.0]}")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(CaseError, match=r"structure\.probes\[0\]\.point.*not on the structure"):
        load_case(bad)


def test_schema_rejects_unknown_keys_with_a_hint(tmp_path):
    text = SPOOL.read_text().replace("  integrator: newmark", "  integrater: newmark")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(CaseError, match="did you mean 'integrator'"):
        load_case(bad)


@pytest.mark.parametrize("integrator", ["newmark", "modal_rkf45"])
def test_restart_from_checkpoint_continues_identically(spool_case, integrator):
    """10 steps straight vs 5 steps, checkpoint, a fresh solver restarted, 5 more steps: identical rows."""
    def run(solver, steps, first=0):
        zero = np.zeros((solver.beam.n_nodes, 6))
        rows = []
        for n in range(first, first + steps):
            solver.begin_step(n * 0.01, 0.01)
            solver.solve(zero)
            rows.append(solver.commit()["probes/probe/displacement"])
        return np.array(rows)

    straight = run(_solver(spool_case, modes=0, integrator=integrator), 10)
    first = _solver(spool_case, modes=0, integrator=integrator)
    head = run(first, 5)
    saved = first.checkpoint()
    second = _solver(spool_case, modes=0, integrator=integrator)
    second.restart(saved)
    tail = run(second, 5, first=5)
    np.testing.assert_array_equal(np.vstack([head, tail]), straight)


def test_fields_for_paraview(spool_case, tmp_path):
    """Every output.fields_interval steps a VTU with displacement/rotation/velocity, listed in beam.pvd."""
    import meshio

    case = copy.deepcopy(spool_case)
    case["output"]["fields_interval"] = 2
    solver = _solver(case, tmp_path, modes=0)
    zero = np.zeros((solver.beam.n_nodes, 6))
    for n in range(4):
        solver.begin_step(n * 0.01, 0.01)
        solver.solve(zero)
        solver.commit()
    mesh = meshio.read(tmp_path / "structure" / "beam_000004.vtu")
    np.testing.assert_array_equal(mesh.point_data["displacement"], solver.state.u.reshape(-1, 6)[:, :3])
    pvd = (tmp_path / "structure" / "beam.pvd").read_text()
    assert 'file="beam_000002.vtu"' in pvd and 'timestep="0.04"' in pvd
