"""Multi-direct forcing (Wang, Fan & Luo 2008) on a box at rest with a body moving at U."""
import numpy as np
import pytest

from ib_beams import straight_beam
from fluid_solver.immersed_boundary import (BoxOperators, ImmersedBody, StaggeredBox, generate_surface,
                                            multi_direct_forcing, surface_motion)

DT = 1e-3   # s; the forcing reaches the same corrected velocity for any dt (F_L scales with 1/dt)


def moving_cylinder(kernel):
    """Quasi-2D cylinder D = 0.3 m (D/h = 7.2) spanning a periodic box at rest, moving at (0.7, -0.2, 0) m/s."""
    box = StaggeredBox.uniform([0, 0, 0], [1, 1, 0.25], [24, 24, 6], (True, True, True))
    interface = straight_beam([0.5, 0.5, 0.0], [0.5, 0.5, 0.25], 2, 0.3)
    surface = generate_surface(interface, box.h, domain_lower=[0, 0, 0], domain_upper=[1, 1, 0.25],
                               periodic=[True, True, True])
    kinematics = np.zeros((3, 12))
    kinematics[:, 6:9] = [0.7, -0.2, 0.0]
    positions, velocities = surface_motion(surface, interface, kinematics)
    return box, interface, surface, kinematics, BoxOperators.build(box, positions, surface.area, kernel)


@pytest.mark.parametrize("kernel", ["roma3", "peskin4"])
def test_slip_decreases_with_the_number_of_forcing_iterations(kernel):
    box, _, surface, kinematics, ops = moving_cylinder(kernel)
    target = np.repeat(kinematics[:1, 6:9], surface.n_points, axis=0)
    rest = [np.zeros(box.face_shape(d)) for d in range(3)]
    slips = []
    for iterations in (1, 2, 4, 8, 16):
        result = multi_direct_forcing(rest, DT, ops, target, iterations)
        after = np.max(np.abs(ops.interpolate(result.velocities) - target))
        assert after == pytest.approx(result.slip[-1], rel=1e-12)
        slips.append(after)
    speed = np.linalg.norm(kinematics[0, 6:9])
    assert all(b < a for a, b in zip(slips, slips[1:])), slips
    # One iteration leaves a large slip (J S has eigenvalues well below 1 for rough modes of the point
    # field); measured at this resolution: 0.48 U (Roma), 0.60 U (Peskin) at N_f = 1 and 0.0035 U / 0.0023 U
    # at N_f = 16. The bound of 1 % at N_f = 16 leaves a factor ~3 of margin.
    assert slips[0] > 0.2 * speed
    assert slips[-1] < 0.01 * speed


def test_forcing_bookkeeping_is_consistent():
    """u_corrected = u* + dt f, sum f dV = sum F_L dV_L, and nothing happens when the fluid already moves
    with the body."""
    box, _, surface, kinematics, ops = moving_cylinder("roma3")
    target = np.repeat(kinematics[:1, 6:9], surface.n_points, axis=0)
    rng = np.random.default_rng(1)
    start = [rng.normal(scale=0.1, size=box.face_shape(d)) for d in range(3)]
    result = multi_direct_forcing(start, DT, ops, target, 3)
    for d in range(3):
        np.testing.assert_allclose(result.velocities[d], start[d] + DT * result.force_density[d], atol=1e-13)
        total = np.sum(result.force_density[d][box.owned_face_mask(d)]) * box.cell_volume
        assert total == pytest.approx(np.sum(result.lagrangian_force[:, d] * ops.lagrangian_volume), rel=1e-10)
    uniform = [np.full(box.face_shape(d), kinematics[0, 6 + d]) for d in range(3)]
    still = multi_direct_forcing(uniform, DT, ops, target, 3)
    assert np.max(np.abs(still.lagrangian_force)) < 1e-10      # round-off of 1 - sum(weights), / dt


def test_immersed_body_rebuilds_operators_only_when_points_move():
    box, interface, surface, kinematics, _ = moving_cylinder("roma3")
    body = ImmersedBody(interface, surface, box, "roma3", forcing_iterations=4)
    body.move(kinematics)
    body.move(kinematics.copy())               # same positions, new velocities only
    assert body.operator_builds == 1
    moved = kinematics.copy()
    moved[:, 0] += 0.01
    body.move(moved)
    assert body.operator_builds == 2
    result = body.force([np.zeros(box.face_shape(d)) for d in range(3)], DT)
    assert len(result.slip) == 5 and result.slip[-1] < result.slip[0]


def test_no_penetration_forces_only_the_normal_velocity():
    """Free-slip forcing: every Lagrangian force is parallel to its normal and the normal slip decreases
    with N_f like the full forcing does; the tangential slip is left alone."""
    box, interface, surface, kinematics, ops = moving_cylinder("roma3")
    from fluid_solver.immersed_boundary.kinematics import surface_normals
    normals = surface_normals(surface, interface, kinematics)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-12)
    target = np.repeat(kinematics[:1, 6:9], surface.n_points, axis=0)
    rest = [np.zeros(box.face_shape(d)) for d in range(3)]
    slips = []
    for iterations in (1, 4, 16):
        result = multi_direct_forcing(rest, DT, ops, target, iterations, normals=normals)
        tangential = result.lagrangian_force - normals * np.sum(result.lagrangian_force * normals, axis=1)[:, None]
        assert np.max(np.abs(tangential)) < 1e-12 * np.max(np.abs(result.lagrangian_force))
        deficit = target - ops.interpolate(result.velocities)
        slips.append(np.max(np.abs(np.sum(deficit * normals, axis=1))))
    assert slips[0] > slips[1] > slips[2]
    assert slips[2] < 0.01 * np.linalg.norm(kinematics[0, 6:9])


def test_points_outside_the_domain_are_not_forced():
    """A beam poking out of a non-periodic domain: the points outside get no force (they have no fluid
    to act on), the ones inside are forced as usual."""
    box = StaggeredBox.uniform([0, 0, 0], [1, 1, 1], [16, 16, 16])
    interface = straight_beam([0.5, 0.5, 0.3], [0.5, 0.5, 1.4], 4, 0.2)
    surface = generate_surface(interface, box.h)
    body = ImmersedBody(interface, surface, box, "roma3", forcing_iterations=3)
    kinematics = np.zeros((5, 12))
    kinematics[:, 6] = 0.3
    body.move(kinematics)
    result = body.force([np.zeros(box.face_shape(d)) for d in range(3)], DT)
    outside = body.positions[:, 2] > 1.0
    assert outside.any() and (~outside).any()
    assert np.all(result.lagrangian_force[outside] == 0.0)
    assert np.all(np.abs(result.lagrangian_force[~outside & (body.positions[:, 2] < 0.8), 0]) > 0.0)


def test_body_vtu_carries_the_point_forces(tmp_path):
    import meshio
    from fluid_solver.immersed_boundary.output import write_body_vtu
    box, interface, surface, kinematics, _ = moving_cylinder("roma3")
    body = ImmersedBody(interface, surface, box, "roma3", forcing_iterations=2)
    body.move(kinematics)
    result = body.force([np.zeros(box.face_shape(d)) for d in range(3)], DT)
    write_body_vtu(tmp_path / "body.vtu", body, 1025.0)
    mesh = meshio.read(tmp_path / "body.vtu")
    expected = -1025.0 * result.lagrangian_force * body.operators.lagrangian_volume[:, None]
    np.testing.assert_allclose(mesh.point_data["force"], expected, rtol=1e-12)
    np.testing.assert_allclose(mesh.points, body.positions)
