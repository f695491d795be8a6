"""The participant wrapper: pure-function coupling iterations, zero loads, probe rows, fields."""
import numpy as np

from coupler.solver_api import InterfaceDescription
from fluid_cases import cavity_config
from fluid_solver.navier_stokes.participant import NavierStokesParticipant


def interface(n):
    return InterfaceDescription(np.zeros((n, 3)), np.arange(n), np.ones(n), np.full(n, 0.1))


def test_repeated_solves_of_a_step_start_from_the_saved_state(tmp_path):
    p = NavierStokesParticipant(cavity_config(16, 100), results_dir=tmp_path, fields_interval=2)
    p.initialize(interface(3), np.zeros((3, 12)))
    rows = []
    for step in range(3):
        p.begin_step(step * 0.05, 0.05)
        loads = p.solve(np.zeros((3, 12)))
        first = [v.getArray().copy() for v in p.solver.u]
        for _ in range(2):                       # coupling iterations: identical results each time
            loads_again = p.solve(np.zeros((3, 12)))
            for d in range(3):
                assert np.array_equal(first[d], p.solver.u[d].getArray())
        assert loads.shape == (3, 6) and not loads.any() and not loads_again.any()   # no IB yet: zero loads
        rows.append(p.commit())
    assert p.solver.steps == 3 and np.isclose(p.solver.t, 0.15)
    r = rows[-1]
    assert r["fluid/probes/u_0.9766/velocity"].shape == (3,) and r["fluid/probes/u_0.5/pressure"].shape == ()
    assert r["fluid/probes/u_0.9766/velocity"][0] > 0.1       # the lid drags the top of the centre line
    summary = p.finalize("completed")
    assert summary["fluid_solver"]["steps"] == 3
    assert (tmp_path / "fluid" / "fields.xdmf").exists()


def test_sbdf2_history_is_restored_too():
    # a step re-solved after restore must use the same u^{n-1}, N(u^{n-1}) as the first attempt
    a = NavierStokesParticipant(cavity_config(16, 100))
    b = NavierStokesParticipant(cavity_config(16, 100))
    for p in (a, b):
        p.initialize(interface(0), np.zeros((0, 12)))
    for step in range(3):
        for p in (a, b):
            p.begin_step(step * 0.05, 0.05)
            p.solve(np.zeros((0, 12)))
        b.solve(np.zeros((0, 12)))               # b iterates twice, a once
        for p in (a, b):
            p.commit()
    for d in range(3):
        assert np.array_equal(a.solver.u[d].getArray(), b.solver.u[d].getArray())
