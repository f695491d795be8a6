"""Projection, boundary conditions, free-stream preservation, options pass-through (small 3D grids)."""
import numpy as np
import pytest

from fluid_cases import PERIODIC, taylor_green_config
from fluid_solver.navier_stokes import NavierStokesSolver, UnstableStepError


def box(cells=(8, 6, 5), boundaries=None, **extra):
    cfg = dict(domain={"lower": [0, 0, 0], "upper": [1.0, 0.75, 0.5]}, base_cells=list(cells),
               boundaries=boundaries or {}, density=1000.0, viscosity=1e-2,
               linear_solvers={"pressure": "-ksp_rtol 1e-12"})
    cfg.update(extra)
    return cfg


def randomise(s, seed=0, amplitude=1.0):
    rng = np.random.default_rng(seed)
    for d in range(3):
        a = amplitude * rng.standard_normal(s.discretisation.layout.n_owned_faces(d))
        a[s.discretisation.dir_mask[d]] = s.discretisation.dir_val[d][s.discretisation.dir_mask[d]]
        s.u[d].setArray(a)


MIXED = {"x_min": {"type": "inflow", "velocity": [0.3, 0.1, 0.0]}, "x_max": "outflow",
         "y_min": "wall", "y_max": {"type": "wall", "velocity": [0.5, 0.0, 0.2]},
         "z_min": "slip", "z_max": "outflow"}


@pytest.mark.parametrize("boundaries", [{}, PERIODIC, MIXED,
                                        {**PERIODIC, "y_min": "slip", "y_max": "slip"}])
def test_divergence_after_projection_is_at_solver_tolerance(boundaries):
    s = NavierStokesSolver(box(boundaries=boundaries))
    randomise(s)                            # strongly non-solenoidal O(1) start, |D u| ~ 10 1/s
    before = np.abs(s.divergence()).max()
    s.step(1e-3)
    after = s.max_divergence()
    # rtol 1e-12 on a residual of size ~|D u*| (cond ~ h^-2 = 1e2 on this grid)
    assert after < 1e-9 * before, (before, after)


@pytest.mark.parametrize("scheme", ["barton", "van_leer", "superbee", "central"])
def test_free_stream_is_preserved_periodic(scheme):
    U = [0.7, -0.3, 0.2]
    s = NavierStokesSolver(box(boundaries=PERIODIC, advection=scheme,
                               initial_condition={"type": "uniform", "velocity": U}))
    for _ in range(5):
        s.step(0.05)
    for d in range(3):
        assert np.abs(s.u[d].getArray() - U[d]).max() < 1e-12
    assert np.abs(s.p.getArray()).max() < 1e-10


def test_free_stream_through_inflow_outflow_slip_channel():
    U = [0.8, 0.0, 0.0]
    bcs = {"x_min": {"type": "inflow", "velocity": U}, "x_max": "outflow",
           "y_min": "slip", "y_max": "slip", "z_min": "slip", "z_max": "slip"}
    s = NavierStokesSolver(box(boundaries=bcs, initial_condition={"type": "uniform", "velocity": U}))
    for _ in range(5):
        s.step(0.02)
    assert np.abs(s.u[0].getArray() - U[0]).max() < 1e-12
    assert np.abs(s.u[1].getArray()).max() < 1e-12 and np.abs(s.u[2].getArray()).max() < 1e-12


def test_channel_outflow_carries_the_inflow_mass_flux():
    bcs = {"x_min": {"type": "inflow", "velocity": [1.0, 0, 0]}, "x_max": "outflow",
           "y_min": "wall", "y_max": "wall", "z_min": "periodic", "z_max": "periodic"}
    s = NavierStokesSolver(box(cells=(12, 6, 2), boundaries=bcs))
    for _ in range(10):
        s.step(0.02)
    u = s.u[0].getArray().reshape(s.discretisation.layout.faces(0))
    assert abs(u[-1].mean() - 1.0) < 1e-12       # discrete mass conservation, exact to rounding
    assert abs(u[0].mean() - 1.0) == 0.0 and np.all(u[0] == 1.0)
    # no-slip walls slow the flow next to them and speed up the core
    assert u[-1][0, :].mean() < 1.0 < u[-1][3, :].mean()


def test_moving_lid_drags_the_fluid():
    bcs = {"x_min": "wall", "x_max": "wall", "y_min": "wall", "y_max": {"type": "wall", "velocity": [1, 0, 0]},
           "z_min": "wall", "z_max": "wall"}
    # nu = 0.1 m^2/s: in 0.05 s the lid's shear layer (sqrt(nu t) = 0.07 m) covers the top cells (h = 0.1 m)
    s = NavierStokesSolver(box(boundaries=bcs, density=1.0, viscosity=0.1))
    for _ in range(5):
        s.step(0.01)
    u = s.u[0].getArray().reshape(s.discretisation.layout.faces(0))
    assert 0.1 < u[1:-1, -1].mean() < 1.0 and np.all(u[0] == 0.0) and np.all(u[-1] == 0.0)


def test_petsc_options_from_the_case_reach_the_solvers():
    cfg = taylor_green_config(16, linear_solvers={"pressure": "-ksp_type gmres -pc_type hypre -ksp_rtol 1e-9",
                                                  "velocity": "-ksp_type bcgs -pc_type sor"})
    s = NavierStokesSolver(cfg)
    info = s.step(0.05)
    assert s.discretisation.pressure_ksp.ksp.getType() == "gmres" and s.discretisation.pressure_ksp.ksp.getPC().getType() == "hypre"
    assert s.discretisation.pressure_ksp.ksp.getTolerances()[0] == pytest.approx(1e-9)
    vel = next(iter(s._helmholtz.values()))[0].ksp
    assert vel.getType() == "bcgs" and vel.getPC().getType() == "sor"
    assert info["pressure_iterations"] > 0 and info["pressure_residual"] >= 0.0


def test_helmholtz_setup_is_reused_across_steps():
    s = NavierStokesSolver(taylor_green_config(16))
    s.step(0.05)                                       # SBDF1 start: its own operator
    first = s.helmholtz_solvers(1.0 / 0.05)
    kept = []
    for _ in range(3):
        s.step(0.05)
        kept.append(s.helmholtz_solvers(1.5 / 0.05)[0])
    assert kept[0] is kept[1] is kept[2]               # one SBDF2 operator, set up once, for all steps
    assert len(s._helmholtz) == 1 and first[0] not in s._helmholtz.values()   # the start-up one is freed
    s.step(0.04)                                       # variable step: new a0, new operator
    assert len(s._helmholtz) == 2


def test_unstable_step_fails_clearly():
    s = NavierStokesSolver(taylor_green_config(16))
    with pytest.raises(UnstableStepError, match="CFL"):
        s.step(5.0)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="periodic"):
        NavierStokesSolver(box(boundaries={"x_min": "periodic"}))
    with pytest.raises(ValueError, match="unknown type"):
        NavierStokesSolver(box(boundaries={"x_min": "open"}))
    with pytest.raises(ValueError, match="refinement.levels > 0"):     # the uniform grid does not refine silently
        NavierStokesSolver(box(), points=np.zeros((1, 3)))
    inlet = {"x_end": 0.1, "max_velocity": 1.5, "walls": [0.0, 1.0]}
    with pytest.raises(ValueError, match="uniform grids only"):
        NavierStokesSolver(box(refinement={"levels": 1}, inlet_profile=inlet))


def test_taylor_green_pressure_incremental():
    # incremental projection with the exact initial pressure: p is second order as well; 32^2, 32 steps
    s = NavierStokesSolver(taylor_green_config(32))
    for _ in range(32):
        s.step(1.0 / 32)
    _, p_exact = s.taylor_green(s.t, *s.tg)
    p = s.p.getArray()
    err = np.abs((p - p.mean()) - (p_exact - p_exact.mean())).max()
    assert err < 0.01 * np.abs(p_exact).max() * 4        # |p| ~ 0.5; measured error below 2 %


def test_body_forcing_hook_acts_on_u_star_before_the_projection():
    # the immersed-boundary hook: a callback may modify u* before the projection; a body force f [m/s^2]
    # enters the implicit system a0 u* = ... + f, i.e. adds f / a0 to u*. BDF schemes integrate a constant
    # force exactly, so a uniform flow must gain exactly f t.
    calls = []

    def forcing(solver, u_star, dt, a0):
        calls.append((dt, a0))
        ux = solver.discretisation.face_array(u_star[0], 0)     # numpy view, owned face-box shape
        assert ux.shape == solver.discretisation.owned_face_box(0)[1]
        ux += 2.0 / a0                           # f = 2 m/s^2 along x
        u_star[1].array[:] += 0.1 * np.random.default_rng(len(calls)).standard_normal(u_star[1].getLocalSize())

    cfg = box(boundaries=PERIODIC, initial_condition={"type": "uniform", "velocity": [0.5, 0, 0]})
    s = NavierStokesSolver(cfg, body_forcing=forcing)
    for _ in range(3):
        s.step(0.01)
    assert [c[0] for c in calls] == [0.01] * 3 and calls[0][1] == pytest.approx(100.0)    # SBDF1: a0 = 1/dt
    assert calls[1][1] == pytest.approx(1.5 / 0.01)                                        # SBDF2: 3/(2 dt)
    # the uniform part survives the projection, the random v part is projected to divergence-free
    # to the velocity solver tolerance (rtol 1e-10 of |rhs| ~ 0.5 sqrt(n_faces)): measured 9e-12
    assert np.abs(s.u[0].getArray().mean() - (0.5 + 3 * 0.01 * 2.0)) < 1e-9
    assert s.max_divergence() < 1e-9


def test_public_helmholtz_accessor_solves_the_predictor_operator():
    # H_d = I - (nu/a0) L_d with identity rows on Dirichlet faces: a constant increment stays constant in a
    # periodic box, and the solver objects are those the step uses
    s = NavierStokesSolver(taylor_green_config(16))
    s.step(0.05)
    a0 = 1.0 / 0.05
    solvers = s.helmholtz_solvers(a0)
    assert solvers is s._helmholtz[a0]
    rhs = s.u[0].duplicate()
    rhs.set(0.3)
    x = rhs.duplicate()
    solvers[0].solve(rhs, x)
    assert np.allclose(x.getArray(), 0.3, atol=1e-10)
