"""The Navier-Stokes added-mass operator (fluid_solver/navier_stokes/added_mass.py) against potential flow
(docs/references.md §3, §7, docs/wet_modes.md).

Quasi-2D cylinder (D = 0.02 m) in a square box of side 8 D with slip walls, periodic along its axis,
no_penetration (the potential-flow limit of the impulsive start). Exact bracket: the cylinder in a
concentric circular container of radius b has C_a = (b^2 + a^2)/(b^2 - a^2), and C_a decreases as the
container grows (Kelvin's minimum energy), so the square lies between the inscribed (b = 4 D: 1.0317) and
circumscribed (b = 5.66 D: 1.0157) circles. Measured with the default retraction 0.3 h and force patches:
C_a = 1.0796, 1.0253, 1.0062 at D/h = 8, 16, 32 (docs/wet_modes.md); D/h = 16 is asserted inside the
bracket.
"""
import numpy as np
import pytest

from fsi_cases import ROOT, cylinder_case, refined_overrides
from fluid_solver.navier_stokes.participant import NavierStokesParticipant

INSCRIBED, CIRCUMSCRIBED = (16 + 0.25) / (16 - 0.25), (32 + 0.25) / (32 - 0.25)


def _operator(cells_per_diameter, extra=()):
    case, structure = cylinder_case(cells_per_diameter, 100,
                                    extra=["fluid.immersed_boundary.constraint=no_penetration", *extra])
    fluid = NavierStokesParticipant(case["fluid"], case_dir=ROOT)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    D = case["structure"]["section"]["outer_diameter"]
    displaced = case["fluid"]["density"] * np.pi * D**2 / 4 * case["fluid"]["domain"]["upper"][2]
    return fluid, structure.interface().n_nodes, displaced


def _translations(n):
    a = np.zeros((2, n, 6))
    a[0, :, 0] = 1.0
    a[1, :, 1] = 1.0
    return a


@pytest.fixture(scope="module")
def cylinder16():
    """The D/h = 16 operator, shared by the tests below (its set-up is most of their cost)."""
    return _operator(16)


def test_cylinder_in_a_square_box_has_the_potential_flow_added_mass(cylinder16):
    fluid, n, displaced = cylinder16
    before = fluid.added_mass_statistics().get("right_hand_sides", 0)
    loads = fluid.added_mass_loads(_translations(n))
    c_x, c_y = -loads[0, :, 0].sum() / displaced, -loads[1, :, 1].sum() / displaced
    assert CIRCUMSCRIBED <= c_x <= INSCRIBED, c_x                 # measured 1.0253
    assert c_y == pytest.approx(c_x, rel=1e-3)                    # the square's symmetry, on 102 points
    # no cross-coupling, up to the force patches' lattice, which does not share the square's symmetry:
    # measured 7.1e-5 of the displaced mass (1e-15 with one unknown per point)
    assert abs(loads[0, :, 1].sum()) < 1e-3 * displaced
    stats = fluid.added_mass_statistics()
    assert stats["right_hand_sides"] == before + 2 and stats["solves"] >= 2 and stats["cells"] == 128 * 128 * 2
    # linear: twice the acceleration, twice the loads; the same answer on every call (a pure function)
    again = fluid.added_mass_loads(2.0 * _translations(n))
    assert np.allclose(again, 2.0 * loads, rtol=1e-5, atol=1e-9 * displaced)


def test_a_pressure_solve_to_a_velocity_tolerance_meets_it_on_a_field_whose_divergence_cancels(cylinder16):
    """ConstrainedProjection.project(velocity_tolerance=): a divergence-free field of velocity scale U plus
    1e-4 of a force field (the start u* + S C^T x0 of a step, whose divergence nearly cancels) needs its
    pressure only to 1e-6 U at the points, and a tolerance relative to its small right-hand side asks for
    far more. Measured: 4 multigrid iterations instead of 12, the velocity error 0.035 of the tolerance
    (the residual-to-error conversion is an estimate, conservative here)."""
    fluid, n, _ = cylinder16
    fluid.added_mass_loads(_translations(n))
    projection = fluid._added_mass.projection
    patches, ksp = projection.patches, projection.grid.pressure_ksp
    rng = np.random.default_rng(5)
    shape = (patches.count,) if projection.normals is not None else (patches.count, 3)
    base = [v.duplicate() for v in projection.solver.u]
    for d, values in enumerate(projection.spread(patches.to_points(rng.standard_normal(shape)))):
        base[d].setArray(values)
    projection.project(base, inner_rtol=1e-13)                  # divergence free: P S C^T x
    scale = projection.norm(patches.mean(projection.interpolate(base)))
    small = patches.to_points(1e-4 * rng.standard_normal(shape))
    exact = projection.apply(small, base=base, inner_rtol=1e-13)
    tolerance = 1e-6 * scale
    relative = projection.apply(small, base=base, inner_rtol=1e-8)
    iterations_relative = ksp.iterations
    velocity = projection.apply(small, base=base, inner_rtol=1e-8, velocity_tolerance=tolerance)
    iterations_velocity = ksp.iterations
    assert projection.norm(patches.mean(velocity - exact)) <= tolerance
    assert projection.norm(patches.mean(relative - exact)) <= tolerance
    assert iterations_velocity < iterations_relative / 2, (iterations_velocity, iterations_relative)
    # the conversion does not depend on the pattern much: another random pattern's right-hand side per m/s
    # (measured 0.84-0.92 of c on these 64 patches; +-3 % over a step's Krylov directions on the seed spool)
    ratio = projection.divergence_ratio(rng.standard_normal(shape)) / projection.divergence_per_velocity()
    assert 0.75 <= ratio <= 1.25, ratio
    for v in base:
        v.destroy()


def test_the_operator_is_symmetric(cylinder16):
    """Green's reciprocity: the work of shape i's loads on shape j equals that of j's on i. Two shapes that
    couple (x translation, and a tilt about y: x velocity growing along the axis)."""
    fluid, n, displaced = cylinder16
    z = np.linspace(0.0, 1.0, n)
    shapes = np.zeros((2, n, 6))
    shapes[0, :, 0] = 1.0
    shapes[1, :, 0] = z
    loads = fluid.added_mass_loads(shapes)
    work = -np.einsum("inc,jnc->ij", shapes, loads)
    assert work[0, 1] == pytest.approx(work[1, 0], rel=1e-5)
    assert np.all(np.linalg.eigvalsh(0.5 * (work + work.T)) > 0)


def test_one_refined_level_gives_the_uniform_grids_operator(cylinder16):
    """Base D/h = 8 plus one level (D/h = 16 at the body) against the uniform D/h = 16 grid: the kernels sit
    on the finest level, so only the far field differs (measured: 5e-5 relative)."""
    uniform, n, displaced = cylinder16
    refined, _, _ = _operator(16, refined_overrides(16, levels=1))
    a = _translations(n)[:1]
    c_uniform = -uniform.added_mass_loads(a)[0, :, 0].sum() / displaced
    c_refined = -refined.added_mass_loads(a)[0, :, 0].sum() / displaced
    assert c_refined == pytest.approx(c_uniform, rel=5e-4)
    assert refined.added_mass_statistics()["cells"] < 0.3 * uniform.added_mass_statistics()["cells"]


def test_a_fluid_without_a_body_has_no_operator():
    from coupler.solver_api import AddedMassUnsupported, InterfaceDescription

    case, _ = cylinder_case(8, 100)
    fluid = NavierStokesParticipant(case["fluid"], case_dir=ROOT)
    fluid.initialize(InterfaceDescription.empty(), np.zeros((0, 12)))
    with pytest.raises(AddedMassUnsupported, match="immersed body"):
        fluid.added_mass_loads(np.zeros((1, 0, 6)))


def test_cylinder_near_the_seabed_has_the_exact_potential_flow_added_mass():
    """e/D = 0.25 above a wall, D/h = 16, box 12 D: exact (bipolar coordinates) 1.2588, DNV-RP-F105 1.3911.
    Measured 1.2557 (-0.24 %; the sweep e/D = 0.1...2 is within 0.41 %, benchmarks/verify_wall_added_mass.py).
    Bound 1 %: the far-field check at e/D = 4 shows the box and the immersed boundary together add +0.9 %."""
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from verify_wall_added_mass import dnv_added_mass, exact_added_mass, operator_added_mass

    # the closed form against the successive images summed directly (each doublet's image in the mirror
    # cylinder: at the inverse point, strength times (a / distance)^2), and the first image far away
    for gap in (0.01, 0.25, 1.0):
        d, position, strength, total = 0.5 + gap, 0.0, 1.0, 0.0
        while strength > 1e-17:
            distance = 2 * d - position
            position, strength = 0.25 / distance, strength * (0.5 / distance) ** 2
            total += strength
        assert exact_added_mass(gap) == pytest.approx(1 + 2 * total, rel=1e-12)
    assert exact_added_mass(5.0) == pytest.approx(1 + 0.5 / (1 + 2 * 5.0) ** 2, rel=1e-4)
    normal, _, _ = operator_added_mass(0.25, 16)
    assert normal == pytest.approx(exact_added_mass(0.25), rel=1e-2)
    assert dnv_added_mass(0.25) > 1.1 * exact_added_mass(0.25)


@pytest.mark.parametrize("levels, bound", [(2, 0.03), (3, 0.01)])
def test_sphere_has_the_potential_flow_added_mass(tmp_path, levels, bound):
    """C_a = 1/2 in unbounded fluid (docs/references.md §7); the 8 D box with slip walls raises it by
    O((D/L)^3), ~0.1 %. Base D/h = 2 plus 2 or 3 levels (D/h = 8, 16 at the sphere). Measured with force
    patches: 0.4985 and 0.4984 (-0.3 %; one unknown per point gave 0.5123 and 0.5005); the bounds are 3 % and
    1 %, the immersed boundary's effective-surface error at these resolutions."""
    from coupler.case import load_case
    from coupler.registry import solver_factory
    from coupler.solver_api import SolverContext
    from sphere_case import sphere_case

    D = 0.1
    case = load_case(sphere_case(tmp_path, D, levels))
    context = SolverContext(case.data, case.dir, None)
    structure = solver_factory("structure", "prescribed")(context)
    fluid = solver_factory("fluid", "navier_stokes")(context)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    a = np.zeros((1, structure.interface().n_nodes, 6))
    a[0, :, 0] = 1.0
    loads = fluid.added_mass_loads(a)
    c_a = -loads[0, :, 0].sum() / (1000.0 * np.pi * D**3 / 6)
    assert c_a == pytest.approx(0.5, rel=bound), c_a
    assert abs(loads[0, :, 1].sum()) < 1e-3 * abs(loads[0, :, 0].sum())


def test_breathing_deflation_and_the_two_level_preconditioner_keep_the_answer_and_save_iterations():
    """One refined level (GMRES): the operator deflates one breathing pattern per beam node
    (ib_deflation.py) and, by default, takes the two-level preconditioner: the coarse space with the
    nodes' translations too, and the local patch operator of radius 2 (ib_local_operator.py). The
    deflation's basis is orthonormal in the patches' volume-weighted inner product, its M^-1 is the
    identity on the complement and lam T^-1 on the coarse space; the x-translation loads are the
    unpreconditioned solve's to the operator's tolerance, in fewer iterations with each (measured: 3
    two-level, 6 deflation alone, 10 plain; loads within 7.4e-6 and 9.5e-6 of the largest at rtol 1e-4.
    The seed spool's first IB projection of a step in the coupled run: 7.3 two-level, 26.8 deflation
    alone, docs/fsi.md)."""
    fluid, n, displaced = _operator(16, refined_overrides(16, levels=1))
    a = _translations(n)[:1]
    two_level = fluid.added_mass_loads(a)
    operator = fluid._added_mass
    its_two_level = operator.iterations[-1]
    projection = operator.projection
    assert projection.deflation is not None and projection.local is not None
    assert projection.deflation.image.shape == projection.deflation.basis.shape
    # the breathing deflation alone (what local_radius 0 builds)
    from fluid_solver.navier_stokes.ib_deflation import BreathingDeflation

    projection.local = None
    deflation = projection.deflation = BreathingDeflation.build(projection, fluid.body.interface_map)
    U, w = deflation.basis, deflation.weights
    np.testing.assert_allclose(U.T @ (w[:, None] * U), np.eye(U.shape[1]), atol=1e-10)
    rng = np.random.default_rng(3)
    v = rng.standard_normal(w.size)
    outside = v - U @ (U.T @ (w * v))
    np.testing.assert_allclose(deflation(outside), outside, atol=1e-12 * np.abs(outside).max())
    c = rng.standard_normal(U.shape[1])
    expected = U @ (deflation.reference * np.linalg.solve(deflation.coarse, c))
    np.testing.assert_allclose(deflation(U @ c), expected, atol=1e-10 * np.abs(expected).max())
    deflated = operator.loads(a)
    its_deflated = operator.iterations[-1]
    projection.deflation = None
    plain = operator.loads(a)
    its_plain = operator.iterations[-1]
    assert its_two_level < its_deflated < its_plain, (its_two_level, its_deflated, its_plain)
    scale = np.abs(plain[0, :, 0]).max()
    np.testing.assert_allclose(deflated, plain, rtol=0, atol=operator.rtol * scale)
    np.testing.assert_allclose(two_level, plain, rtol=0, atol=operator.rtol * scale)


def test_the_time_steps_ib_projection_takes_the_added_mass_operators_preconditioner():
    """A refined grid with the added-mass operator made first (the coupler's initial Jacobian): the first
    step's IB projection takes its deflation and local patch operator (the same Schur complement on the same
    patches, both assigned at rest) instead of probing them again, holds its constraint with them, and
    checkpoints them; an offer from another grid is not taken."""
    from fsi_cases import run_prescribed

    case, structure = cylinder_case(16, 100, extra=["fluid.immersed_boundary.constraint=no_penetration",
                                                    *refined_overrides(16, levels=1)])
    fluid = NavierStokesParticipant(case["fluid"], case_dir=ROOT)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    fluid.added_mass_loads(_translations(structure.interface().n_nodes)[:1])
    made = fluid._added_mass.projection
    run_prescribed(fluid, structure, 2, case["time"]["dt"], initialize=False)
    stepping = fluid.forcing.projection_for(fluid.solver)
    assert stepping is not made
    assert stepping.deflation is made.deflation and stepping.local is made.local
    assert fluid.forcing.last_residual <= fluid.forcing.rtol
    state = fluid.forcing.preconditioner_state()
    np.testing.assert_array_equal(state["ib_local_data"], made.local.matrix.data)
    # an offer made on another grid (a regrid in between) is declined: the projection makes its own
    fluid.forcing.offer_preconditioner(fluid.solver, made)
    grid, index, deflation, local = fluid.forcing._offered_preconditioner
    fluid.forcing._offered_preconditioner = ((grid[0], grid[1] - 1), index, deflation, local)
    assert not fluid.forcing._adopt_offered(stepping)
