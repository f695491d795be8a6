"""The IB projection (fluid_solver/navier_stokes/ib_projection.py; `forcing: projection`, the default): the
velocity after the step meets the body's constraint and is divergence free at any diffusion number, and
the oscillating cylinder's forces with no immersed-boundary key set match the exact Stokes solution
(docs/fsi.md "The IB projection")."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fsi_cases import cylinder_participant, run_prescribed
from stokes_reference import fit_force, stokes_coefficients, unbounded

D, F, A, RHO = 0.02, 0.05, 2.0e-4, 1000.0          # the verification case's cylinder and motion
SPEED = A * 2.0 * np.pi * F                          # body speed amplitude [m/s]


def defaults_cylinder(cells_per_diameter, steps_per_period, beta, extra=(), box_diameters=8.0):
    """The oscillating cylinder (square box of slip walls, side box_diameters D) at Stokes number beta with
    the immersed boundary's defaults: the case file's own IB keys replaced by the surface alone."""
    nu = D * D * F / beta
    return cylinder_participant(cells_per_diameter, ["fluid.immersed_boundary={surface: generated}",
                                                     f"fluid.viscosity={nu * RHO}"] + list(extra), steps_per_period,
                                box_diameters=box_diameters)


def unbounded_coefficients(cells_per_diameter, steps_per_period, beta, extra=()):
    """(C_a, damping) of the unbounded fluid from runs in the 8 D and 16 D boxes (stokes_reference.unbounded),
    and the 16 D run's force history."""
    values = []
    for box in (8.0, 16.0):
        case, structure, fluid = defaults_cylinder(cells_per_diameter, steps_per_period, beta, extra, box)
        t, force = run_prescribed(fluid, structure, 2 * steps_per_period, case["time"]["dt"])
        L = case["structure"]["geometry"]["points"][1][2]
        values.append((np.asarray(fit_force(t, force[:, 0], A, F, RHO, D, L)), force))
    (small, _), (large, force) = values
    return unbounded(small, large, 2.0), force


def slip_after_steps(steps_per_period, beta, steps, extra=()):
    """Per step: (RMS, max) over the points of |U - J u^{n+1}| / SPEED, and max |D u| h / SPEED."""
    case, structure, fluid = defaults_cylinder(16, steps_per_period, beta, extra)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    dt = case["time"]["dt"]
    h = D / 16
    out = []
    for step in range(steps):
        fluid.begin_step(step * dt, dt)
        structure.begin_step(step * dt, dt)
        fluid.solve(structure.solve(None))
        fluid.commit()
        structure.commit()
        body = fluid.body
        faces = [fluid.solver.u[d].getArray(readonly=True) for d in range(3)]
        slip = np.linalg.norm(body.velocities - body.operators.interpolate(faces), axis=1) / SPEED
        out.append((float(np.sqrt(np.mean(slip**2))), float(slip.max()),
                    fluid.solver.max_divergence() * h / SPEED))
    return np.asarray(out), case["time"]["dt"] * (D * D * F / beta) / h**2


def test_the_velocity_after_the_step_meets_the_body_at_unit_diffusion_number():
    # D/h = 16, beta = 10, 25 steps per period: nu dt / h^2 = 1.02. The constraint holds patch by patch
    # (1.5 h cubes, projection_rtol 1e-3), so single points keep a small slip.
    # Measured: RMS slip 1.45 % on the first step (the body starts at full speed from rest, SBDF1), then
    # 0.33-0.52 %; the largest single point 4.9 % on the first step, 0.6-1.9 % after.
    slip, diffusion_number = slip_after_steps(25, 10.0, 8)
    assert diffusion_number == pytest.approx(1.024, rel=1e-3)
    assert slip[1:, 0].max() <= 0.01, slip               # RMS slip <= 1 % of the body speed
    assert slip[0, 0] <= 0.02 and slip[:, 1].max() <= 0.06, slip
    assert slip[:, 2].max() <= 1e-8, slip                 # and divergence free (pressure KSP tolerance)
    # multi-direct forcing (N_f = 10, the old verification setting) at the same step: the projection
    # after it takes part of the forcing away
    direct, _ = slip_after_steps(25, 10.0, 8, ["fluid.immersed_boundary.forcing=direct",
                                               "fluid.immersed_boundary.forcing_iterations=10"])
    assert direct[:, 0].max() > 5 * slip[:, 0].max(), (direct, slip)


@pytest.mark.parametrize("beta, steps_per_period", [(20.0, 25), (50.0, 50)])
def test_default_settings_give_the_stokes_added_mass_and_damping(beta, steps_per_period):
    # D/h = 16, 2 periods, fit over the second, extrapolated to the unbounded fluid of the exact solution:
    # beta = 20 at nu dt/h^2 = 0.51 (Stokes layer 2.0 h), beta = 50 at 0.10 (1.28 h, where the layer
    # correction does most: without it the damping is -13 %). Measured: C_a +0.4 % / +0.4 %, damping
    # -1.9 % / -4.5 % (the table in docs/fsi.md). The bounds: C_a within 2 %, damping within 5 %.
    ca_exact, damping_exact = stokes_coefficients(D, F, D * D * F / beta)
    (ca, damping), force = unbounded_coefficients(16, steps_per_period, beta)
    assert abs(ca / ca_exact - 1.0) < 0.02, (ca, ca_exact)
    assert abs(damping / damping_exact - 1.0) < 0.05, (damping, damping_exact)
    # lift: the force patches' lattice does not share the cylinder's symmetry (the operator's x-y coupling
    # is 7e-5 of C_a, docs/wet_modes.md); measured 9e-5 of the in-line force amplitude
    assert np.abs(force[:, 1:]).max() < 3e-4 * np.abs(force[:, 0]).max()


def test_the_hat_kernel_without_the_layer_correction_keeps_its_measured_damping(caplog):
    # The linear hat before the layer correction (layer_correction: none), as docs/fsi.md's hat2 table was
    # measured: beta = 50 at D/h = 16 (layer 1.28 h), 50 steps per period, 8 D box, fit over the second
    # period. Measured there: C_a +2.0 %, damping -2.4 % (Roma's kernel uncorrected: -10.6 %); the bounds
    # are the box's own figures +-1 % (the box is not extrapolated here: this checks the documented
    # option, not the defaults).
    beta = 50.0
    ca_exact, damping_exact = stokes_coefficients(D, F, D * D * F / beta)
    case, structure, fluid = defaults_cylinder(16, 50, beta, ["fluid.immersed_boundary.kernel=hat2",
                                                              "fluid.immersed_boundary.layer_correction=none"])
    with caplog.at_level("INFO", logger="fluid_solver.navier_stokes.participant"):
        t, force = run_prescribed(fluid, structure, 100, case["time"]["dt"])
    assert fluid.body.kernel.name == "hat2" and fluid.layer is None
    L = case["structure"]["geometry"]["points"][1][2]
    ca, damping = fit_force(t, force[:, 0], A, F, RHO, D, L)
    assert abs(ca / ca_exact - 1.0 - 0.020) < 0.01, (ca, ca_exact)
    assert abs(damping / damping_exact - 1.0 + 0.024) < 0.01, (damping, damping_exact)
    # without the correction the start-up report gives the two-cell limit and says the damping is low
    (record,) = [r for r in caplog.records if "Stokes layer" in r.getMessage()]
    assert "nu/(4 pi h^2)" in record.getMessage() and "without the layer correction" in record.getMessage()


@pytest.mark.parametrize("beta, cells, warns", [(100.0, 8, True), (10.0, 16, False)])
def test_an_unresolved_stokes_layer_is_reported_at_start(beta, cells, warns, caplog):
    # With the layer correction (the default) f_h = nu / (pi h^2): the frequency up to which the Stokes
    # layer is a cell thick. beta = 100 at D/h = 8 (delta = 0.45 h at the motion's frequency) warns; beta =
    # 10 at D/h = 16 (2.85 h) does not.
    case, structure, fluid = defaults_cylinder(cells, 25, beta)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    with caplog.at_level("INFO", logger="fluid_solver.navier_stokes.participant"):
        fluid.begin_step(0.0, case["time"]["dt"])
    records = [r for r in caplog.records if "Stokes layer" in r.getMessage()]
    assert len(records) == 1
    h = D / cells
    f_h = (D * D * F / beta) / (np.pi * h * h)
    assert f"{f_h:.4g} Hz" in records[0].getMessage()
    assert (records[0].levelname == "WARNING") == warns
    if warns:
        message = records[0].getMessage()
        assert "fluid.refinement.levels" in message and "constraint: no_penetration" in message
        # the levels that make h <= delta at the time step's frequency 1/(20 dt): 1.25 f here, 2 levels
        f_dt = 1.0 / (20.0 * case["time"]["dt"])
        h_dt = np.sqrt((D * D * F / beta) / (np.pi * f_dt))
        assert int(np.ceil(np.log2(h / h_dt))) == 2
        assert f"h <= {h_dt:.3g} m, 2 more level(s)" in message


def test_the_step_responds_to_the_interface_velocity_with_the_added_mass_operator():
    # The coupling sees the fluid through d(loads)/d(interface velocity). With the IB projection one step's
    # response along the cantilever's first vacuum mode is the impulsive added-mass operator's, -a0 M_a
    # (measured ratio 1.037 on the first step, SBDF1, and 1.025 after: the step's force also goes through
    # the implicit viscous operator). Multi-direct forcing gave -0.42: the wrong sign (docs/fsi.md).
    from coupler.case import load_case
    from coupler.registry import solver_factory
    from coupler.solver_api import SolverContext

    case = load_case(Path(__file__).resolve().parents[2] / "cases" / "verification" / "cantilever_still_water.yaml",
                     ["fluid.immersed_boundary.constraint=no_penetration", "fluid.base_cells=[32, 32, 24]"])
    context = SolverContext(case.data, case.dir, None)
    structure = solver_factory("structure", "timoshenko")(context)
    fluid = solver_factory("fluid", "navier_stokes")(context)
    rest = structure.initial_kinematics()
    fluid.initialize(structure.interface(), rest)
    mode = structure.wet_modes_start(1)["basis"][0]                  # (n, 6) vacuum mode 1
    operator = -fluid.added_mass_loads(mode[None])[0]                # M_a mode
    dt = case["time"]["dt"]
    ratios = []
    for step in range(2):
        fluid.begin_step(step * dt, dt)
        a0 = fluid.acceleration_per_velocity()
        at_rest = fluid.solve(rest)
        moved = rest.copy()
        moved[:, 6:12] += 1e-4 * mode                                  # velocity and angular velocity
        response = (fluid.solve(moved) - at_rest) / 1e-4
        ratios.append(float(np.sum(mode * response) / np.sum(mode * -a0 * operator)))
        fluid.solve(rest)
        fluid.commit()
    assert ratios[0] == pytest.approx(1.0, abs=0.06) and ratios[1] == pytest.approx(1.0, abs=0.06), ratios

