"""The Navier-Stokes participant with the immersed boundary, in process (no MPI launcher): coupling
iterations that are functions of (saved state, input) to the IB projection's tolerance, conservation of the loads, a free stream, and the direct forcing's oscillating-cylinder
added mass against the exact Stokes solution at two resolutions (the default IB projection's:
test_ib_projection.py)."""
from pathlib import Path

import numpy as np

from fluid_solver.navier_stokes.participant import NavierStokesParticipant, build
from fsi_cases import DIRECT_FORCING, cylinder_case, run_prescribed
from stokes_reference import fit_force, stokes_coefficients

ROOT = Path(__file__).resolve().parents[2]


def cylinder(cells_per_diameter, steps_per_period, box_diameters=8.0, extra=()):
    return cylinder_case(cells_per_diameter, steps_per_period, box_diameters, extra)


def test_coupling_iterations_are_pure_to_the_projection_tolerance_and_loads_conserve_force_and_moment():
    case, structure = cylinder(8, 25, box_diameters=4.0)
    fluid = NavierStokesParticipant(case["fluid"])
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    dt = case["time"]["dt"]
    rho = case["fluid"]["density"]
    rtol = fluid.forcing.rtol                          # 1e-3 outside a coupling (immersed_forcing.py)
    for step in range(3):
        fluid.begin_step(step * dt, dt)
        structure.begin_step(step * dt, dt)
        kin = structure.solve(None)
        first = fluid.solve(kin)
        state = [v.getArray().copy() for v in fluid.solver.u]
        other = fluid.solve(kin * 0.5)                 # another iterate, then the first one again
        again = fluid.solve(kin)
        assert np.abs(other - first).max() > 1e-3 * np.abs(first).max()
        # each try starts from the last one's force (immersed_forcing.warm_start), so the same input comes
        # back to within the constraint's tolerance, not bit for bit (measured: 1.2e-5 to 5.3e-5 of the load)
        iterations = fluid.forcing.last_iterations
        np.testing.assert_allclose(again, first, rtol=0, atol=rtol * np.abs(first).max())
        # the same input once more starts from a force that meets the constraint to about its tolerance, with
        # no pressure solve to find that out (measured: 1-2 Krylov iterations against 6-7)
        repeat = fluid.solve(kin)
        assert fluid.forcing.last_iterations < iterations
        np.testing.assert_allclose(repeat, again, rtol=0, atol=rtol * np.abs(first).max())
        fluid.commit()
        structure.commit()
    body = fluid.body
    F_L = fluid.lagrangian_force           # the IB's point forces, the thin-layer correction applied
    assert fluid.layer is not None and np.abs(F_L - body.last_result.lagrangian_force).max() > 0
    dV = body.operators.lagrangian_volume
    # total force: -rho sum F_L dV_L + rho V dv/dt of the internal fluid, with the fluid's BDF2 weights
    a0, a1, a2 = 1.5 / dt, -2.0 / dt, 0.5 / dt
    v = [structure.kinematics_at(t)[0, 6] for t in (3 * dt, 2 * dt, dt)]
    D, L = 0.02, case["structure"]["geometry"]["points"][1][2]
    internal = rho * np.pi * D**2 / 4 * L * (a0 * v[0] + a1 * v[1] + a2 * v[2])
    total_ib = -rho * (F_L * dV[:, None]).sum(axis=0)
    scale = np.abs(total_ib).max()
    np.testing.assert_allclose(repeat[:, 0:3].sum(axis=0), total_ib + [internal, 0, 0], rtol=0, atol=1e-12 * scale)
    # total moment about the origin: sum x_L x (-rho F_L dV_L) (the internal fluid's moment about the
    # origin is x_c x F_internal, with x_c on the z axis offset by the displacement)
    x_c = np.array([structure.kinematics_at(3 * dt)[0, 0], 0.0, 0.5 * L])
    moment = np.cross(body.positions, -rho * F_L * dV[:, None]).sum(axis=0) + np.cross(x_c, [internal, 0, 0])
    node_x = structure.interface().coordinates + kin[:, 0:3]
    total_moment = repeat[:, 3:6].sum(axis=0) + np.cross(node_x, repeat[:, 0:3]).sum(axis=0)
    np.testing.assert_allclose(total_moment, moment, rtol=0, atol=1e-12 * scale * L)


def test_free_stream_a_body_moving_with_a_uniform_stream_feels_no_force():
    # fully periodic box, fluid in uniform motion U, the body translating at U (operators rebuilt every
    # step): the kernels interpolate a uniform field exactly (partition of unity), so the forcing and the
    # loads vanish and the stream stays uniform, to round-off
    case, structure = cylinder(8, 25, box_diameters=4.0, extra=[
        f"fluid.boundaries.{f}=periodic" for f in ("x_min", "x_max", "y_min", "y_max")] + [
        "fluid.initial_condition.type=uniform", "fluid.initial_condition.velocity=[0.001, 0.0005, 0.0]"])
    U = np.array([0.001, 0.0005, 0.0])
    fluid = NavierStokesParticipant(case["fluid"])
    interface = structure.interface()
    kin0 = np.zeros((interface.n_nodes, 12))
    kin0[:, 6:9] = U
    fluid.initialize(interface, kin0)
    dt = case["time"]["dt"]
    builds = fluid.body.operator_builds
    for step in range(4):
        fluid.begin_step(step * dt, dt)
        kin = kin0.copy()
        kin[:, 0:3] = U * (step + 1) * dt
        loads = fluid.solve(kin)
        fluid.commit()
        # scale: the force that would stop the internal fluid in one step, rho V |U| / dt
        scale = 1000.0 * np.pi * 0.02**2 / 4 * 0.0025 * np.linalg.norm(U) / dt
        assert np.abs(loads).max() < 1e-10 * scale
    assert fluid.body.operator_builds == builds + 4        # the points moved: operators rebuilt each step
    for d in range(3):
        np.testing.assert_allclose(fluid.solver.u[d].getArray(), U[d], rtol=0, atol=1e-13)


def test_direct_forcing_added_mass_converges_towards_stokes():
    # `forcing: direct` (the IB projection's verification is test_ib_projection.py). beta = 20, KC = 0.063
    # in an 8D box with slip walls, 100 steps per period, N_f = 10, 2 periods, fit over the second. Exact: C_a = 1.5062, -Im G = 0.5663 (+1.6..3.2 % confinement on the potential part).
    # Direct-forcing IB is first order in h: measured C_a errors +16.6 % (D/h = 8) and +6.9 % (D/h = 16),
    # order 1.3 (docs/fsi.md): assert the error at least 1.8x smaller on the finer grid (order > 0.85) and
    # below 8.5 %.
    ca_exact, damping_exact = stokes_coefficients(0.02, 0.05, 1.0e-6)
    errors = []
    for cpd in (8, 16):
        case, structure = cylinder(cpd, 100, extra=DIRECT_FORCING)
        fluid = build(type("Context", (), {"case": case.data, "comm": None, "results_dir": None, "case_dir": ROOT})())
        dt = case["time"]["dt"]
        t, F = run_prescribed(fluid, structure, 200, dt)
        L = case["structure"]["geometry"]["points"][1][2]
        ca, damping = fit_force(t, F[:, 0], 2.0e-4, 0.05, 1000.0, 0.02, L)
        errors.append(ca / ca_exact - 1.0)
        assert np.abs(F[:, 1:]).max() < 1e-6 * np.abs(F[:, 0]).max()        # symmetric: no lift
        # damping: measured -10.7 % (D/h = 8) and +1.1 % (16); the Stokes layer is 1 and 2 cells thick
        assert abs(damping / damping_exact - 1.0) < 0.15
    assert errors[1] < 0.085 and errors[0] / errors[1] > 1.8, errors
