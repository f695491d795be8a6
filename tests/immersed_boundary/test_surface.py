"""Surface generation from the beam and STL input/output."""
import numpy as np
import pytest

from ib_beams import polyline_beam, straight_beam
from fluid_solver.immersed_boundary import generate_surface, read_stl, surface_from_stl, write_stl


def test_tube_area_is_exact_and_periodic_ends_stay_open():
    """Each point's weight is the exact area of its cylinder patch: sum = pi D L to round-off (1e-12), with
    no caps when the body spans the periodic z direction."""
    D, L = 0.2, 0.5
    beam = straight_beam([0.5, 0.5, 0.0], [0.5, 0.5, L], 10, D)
    surface = generate_surface(beam, 0.03, domain_lower=[0, 0, 0], domain_upper=[1, 1, L],
                               periodic=[False, False, True])
    assert surface.total_area == pytest.approx(np.pi * D * L, rel=1e-12)
    radial = np.linalg.norm(surface.offset[:, :2], axis=1)
    np.testing.assert_allclose(radial, 0.5 * D, rtol=1e-12)
    assert np.all(np.abs(surface.offset[:, 2]) < 1e-15)                # offsets lie in the cross-section
    np.testing.assert_allclose(np.sum(surface.normal * surface.offset, axis=1), 0.5 * D, rtol=1e-12)
    # the faceted STL surface is an inscribed prism: area pi D L sin(pi/n)/(pi/n), n sectors
    n = int(np.ceil(np.pi * D / 0.03))
    assert surface.faceted_area() == pytest.approx(np.pi * D * L * np.sin(np.pi / n) / (np.pi / n), rel=1e-12)
    # spacing about the requested one: sectors and rings of at most 0.03 m
    assert np.pi * D / n <= 0.03 and L / 10 / np.ceil(L / 10 / 0.03) <= 0.03


def test_free_ends_get_exact_caps_and_retraction_shrinks_the_tube():
    D, L, r_d = 0.3, 1.2, 0.009
    beam = straight_beam([0, 0, 0], [L, 0, 0], 6, D)
    surface = generate_surface(beam, 0.04)
    assert surface.total_area == pytest.approx(np.pi * D * L + 2 * np.pi * (D / 2) ** 2, rel=1e-12)
    caps = np.abs(surface.normal[:, 0]) > 0.99
    assert np.all(surface.reference_positions[caps & (surface.normal[:, 0] > 0), 0] == pytest.approx(L))
    retracted = generate_surface(beam, 0.04, retraction=r_d)
    R = D / 2 - r_d
    assert retracted.total_area == pytest.approx(np.pi * 2 * R * L + 2 * np.pi * R**2, rel=1e-12)
    # every point moved inward by r_d: wall points at radius R, cap points r_d inside the ends
    wall = np.abs(retracted.normal[:, 0]) < 0.5
    np.testing.assert_allclose(np.linalg.norm(retracted.reference_positions[wall, 1:], axis=1), R, rtol=1e-12)
    cap_x = retracted.reference_positions[~wall, 0]
    assert np.allclose(np.minimum(cap_x, L - cap_x), r_d)
    # the STL keeps the physical body
    assert np.allclose(np.linalg.norm(retracted.vertices[:, 1:], axis=1)[np.abs(retracted.vertices[:, 1:]).sum(1) > 1e-9], D / 2)


def test_bends_are_covered_by_joint_patches():
    """An L-shaped beam: the outside wedge of the 90 degree bend is covered by the sphere points that lie
    beyond the end planes of both elements (a quarter of the sphere, area pi R^2)."""
    D = 0.2
    beam = polyline_beam([[0, 0, 0], [1, 0, 0], [1, 1, 0]], 0.25, D)
    with_joints = generate_surface(beam, 0.02)
    without = generate_surface(beam, 0.02, joints=False)
    extra = with_joints.total_area - without.total_area
    # the region beyond two perpendicular planes through the centre is a quarter sphere, area pi R^2;
    # Fibonacci sampling with ~300 points has a sampling error of a few per cent
    assert extra == pytest.approx(np.pi * (D / 2) ** 2, rel=0.05)
    joint = with_joints.n_points - without.n_points
    bend = np.array([1.0, 0.0, 0.0])
    extra_points = with_joints.reference_positions[-joint:]
    np.testing.assert_allclose(np.linalg.norm(extra_points - bend, axis=1), D / 2, rtol=1e-12)
    assert np.all(extra_points[:, 0] > 1.0) and np.all(extra_points[:, 1] < 0.0)


def test_stl_round_trip(tmp_path):
    """write -> read gives the same triangles (float32 STL: relative 1e-7 of the coordinates), and the
    surface built from the STL has the faceted area, with every point attached to the right element."""
    D = 0.2
    beam = polyline_beam([[0, 0, 0], [1, 0, 0], [1, 0.6, 0.3]], 0.2, D)
    surface = generate_surface(beam, 0.05)
    path = tmp_path / "spool.stl"
    write_stl(surface, path)
    vertices, triangles = read_stl(path)
    original = np.sort(np.round(surface.vertices[surface.triangles].reshape(-1, 9), 5), axis=0)
    again = np.sort(np.round(vertices[triangles].reshape(-1, 9), 5), axis=0)
    np.testing.assert_allclose(again, original, atol=2e-6)
    from_stl = surface_from_stl(path, beam)
    assert from_stl.total_area == pytest.approx(surface.faceted_area(), rel=1e-6)
    assert from_stl.n_points == surface.triangles.shape[0]
    # centroids of wall triangles sit at least R cos(pi/n) - (chord sag) from the axis and at most R
    distance = np.linalg.norm(from_stl.offset, axis=1)
    assert np.all(distance <= D / 2 * (1 + 1e-6))
    # resampling to a finer spacing splits triangles but keeps the area exactly
    fine = surface_from_stl(path, beam, spacing=0.02)
    assert fine.n_points > 4 * from_stl.n_points
    assert fine.area.max() <= 0.02**2 * (1 + 1e-9)          # each point stands for at most spacing^2
    assert surface_from_stl(path, beam, spacing=0.2).n_points == from_stl.n_points   # small ones kept
    assert fine.total_area == pytest.approx(from_stl.total_area, rel=1e-12)
    assert np.all(np.sum(fine.normal * fine.offset, axis=1) > -1e-9)      # normals point outward
    # xi in [0, 1] and offsets consistent with the attached element
    assert np.all((fine.xi >= 0) & (fine.xi <= 1))
    start = beam.coordinates[beam.elements[fine.element, 0]]
    end = beam.coordinates[beam.elements[fine.element, 1]]
    centre = start + fine.xi[:, None] * (end - start)
    np.testing.assert_allclose(centre + fine.offset, fine.reference_positions, atol=1e-12)


def test_stl_retraction_moves_points_inward(tmp_path):
    D, r_d = 0.2, 0.006
    beam = straight_beam([0, 0, 0], [0, 0, 1.0], 4, D)
    path = tmp_path / "tube.stl"
    write_stl(generate_surface(beam, 0.05), path)
    plain = surface_from_stl(path, beam, spacing=0.05)
    retracted = surface_from_stl(path, beam, spacing=0.05, retraction=r_d)
    np.testing.assert_allclose(retracted.reference_positions, plain.reference_positions - r_d * plain.normal,
                               atol=1e-12)
    wall = np.abs(plain.normal[:, 2]) < 0.5
    ratio = retracted.area[wall] / plain.area[wall]
    rho = np.linalg.norm(plain.offset[wall, :2], axis=1)
    np.testing.assert_allclose(ratio, (rho - r_d) / rho, rtol=1e-9)


def test_bend_surface_area_is_that_of_the_union_of_the_tubes():
    """L-shaped beam (two 1 m legs, 90 degree bend, D = 0.2 m). The body is the union of the two tubes and
    the quarter ball beyond both end planes. On the inside of the bend each tube loses the part inside the
    other (area 2 R^2 each), and the joint adds a quarter sphere (pi R^2), so the exact area is
    pi D (L1 + L2) - 4 R^2 + pi R^2 + 2 pi R^2 (caps). The bend terms are sampled point by point:
    measured error 9 %, 0.6 %, 0.4 % and 0.1 % of 5 R^2 at spacings 0.04, 0.02, 0.01 and 0.005 m;
    asserted 2 % at 0.02 m."""
    D = 0.2
    R = D / 2
    beam = polyline_beam([[0, 0, 0], [1, 0, 0], [1, 1, 0]], 0.25, D)
    surface = generate_surface(beam, 0.02)
    exact = np.pi * D * 2.0 - 4 * R**2 + np.pi * R**2 + 2 * np.pi * R**2
    assert abs(surface.total_area - exact) < 0.02 * 5 * R**2
    # no point is left strictly inside either leg (end caps lie on the end planes, excluded)
    x, y, z = surface.reference_positions.T
    inside_first = (x > 1e-9) & (x < 1.0 - 1e-9) & (np.hypot(y, z) < R * (1 - 1e-6))
    inside_second = (y > 1e-9) & (y < 1.0 - 1e-9) & (np.hypot(x - 1.0, z) < R * (1 - 1e-6))
    assert not np.any(inside_first | inside_second)
    assert surface.faceted_area() == pytest.approx(exact, rel=0.01)    # the STL is trimmed the same way


def test_points_vtu_round_trip(tmp_path):
    import meshio
    from fluid_solver.immersed_boundary.output import write_points_vtu
    beam = straight_beam([0, 0, 0], [1, 0, 0], 2, 0.2)
    surface = generate_surface(beam, 0.05)
    write_points_vtu(tmp_path / "points.vtu", surface.reference_positions,
                     {"area": surface.area, "normal": surface.normal})
    mesh = meshio.read(tmp_path / "points.vtu")
    np.testing.assert_allclose(mesh.points, surface.reference_positions)
    np.testing.assert_allclose(mesh.point_data["area"], surface.area)
    np.testing.assert_allclose(mesh.point_data["normal"], surface.normal)
