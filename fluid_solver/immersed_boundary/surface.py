"""Lagrangian surface of an immersed beam: points with area weights, attached to the beam elements.

Each Lagrangian point L remembers the beam element it belongs to, its position xi in [0, 1] along the
element (0 at the element's first node), and its offset vector r0_L [m] from the centre-line point at xi,
in the undeformed configuration and global axes; plus its area weight dA_L [m^2] and outward normal.
That is all the kinematics mapping and the load mapping need (rigid cross-sections).

Generated surface (`generate_surface`): a tube of the element's outer diameter (mean of its two nodes)
around each element, sampled at the centres of an (axial x angular) grid of about `spacing` [m]; the area
weight of a point is the exact area of its patch of the cylinder, so the tube area is pi D L to round-off.
Free ends get flat caps (rings of points, exact disc area pi R^2); a free end lying on a periodic face of
the domain (the body spans that direction: quasi-2D cases) gets none. At a bend the tubes of the two
elements leave a wedge uncovered on the outside of the bend; it is covered by the part of a sphere of the
node's diameter that lies beyond the ends of all elements meeting there (points on a Fibonacci sphere,
area 4 pi R^2 / N each). On the inside of a bend the tubes of the two elements overlap; points and facets
inside a neighbouring element's tube are dropped, so the area weights add up to the body's surface. Breugem's (2012) inward retraction by `retraction` [m] (about 0.3 h) moves points
inward along the normal; area weights then refer to the retracted tube (radius R - r_d).

The surface also carries the faceted physical (not retracted) surface as vertices and triangles, written to
STL by `write_stl`, so that `fsi surface CASE -o spool.stl` reproduces the body of a case.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Surface:
    """Lagrangian points of an immersed body (m points), all arrays in SI units and global axes.

    element: (m,) index of the beam element the point belongs to (row of InterfaceDescription.elements)
    xi: (m,) position along the element, 0 at its first node and 1 at its second
    offset: (m, 3) vector from the undeformed centre-line point at xi to the undeformed point [m]
    area: (m,) area weight dA_L [m^2]
    normal: (m, 3) outward unit normal, undeformed
    reference_positions: (m, 3) undeformed point positions [m]
    vertices, triangles: (nv, 3) [m] and (nt, 3) faceted physical surface for STL output
    retraction: inward retraction applied to the points [m]
    """

    element: np.ndarray
    xi: np.ndarray
    offset: np.ndarray
    area: np.ndarray
    normal: np.ndarray
    reference_positions: np.ndarray
    vertices: np.ndarray
    triangles: np.ndarray
    retraction: float = 0.0

    @property
    def n_points(self) -> int:
        return int(self.area.shape[0])

    @property
    def total_area(self) -> float:
        """Sum of the area weights [m^2]."""
        return float(self.area.sum())

    def faceted_area(self) -> float:
        """Area of the triangulated surface [m^2]."""
        tri = self.vertices[self.triangles]
        return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())


# ----------------------------------------------------------------------------------------------------------
# beam geometry helpers

def element_geometry(coordinates: np.ndarray, elements: np.ndarray):
    """Start point (e, 3), unit tangent (e, 3), length (e,) [m] and two unit vectors (e, 3) completing a
    right-handed frame (e1, e2, t) of each element's cross-section."""
    coordinates = np.asarray(coordinates, dtype=np.float64)
    elements = np.asarray(elements, dtype=np.int64).reshape(-1, 2)
    start = coordinates[elements[:, 0]]
    chord = coordinates[elements[:, 1]] - start
    length = np.linalg.norm(chord, axis=1)
    if np.any(length <= 0.0):
        raise ValueError("beam element of zero length in the interface description")
    tangent = chord / length[:, None]
    # reference direction: the global axis least aligned with the tangent (never parallel to it)
    helper = np.eye(3)[np.argmin(np.abs(tangent), axis=1)]
    e1 = helper - np.sum(helper * tangent, axis=1)[:, None] * tangent
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(tangent, e1)
    return start, tangent, length, e1, e2


def _ragged_index(counts: np.ndarray):
    """For groups of sizes `counts`: (group of each item, index of the item inside its group)."""
    counts = np.asarray(counts, dtype=np.int64)
    group = np.repeat(np.arange(counts.size), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return group, np.arange(group.size) - first[group]


def _fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) nearly uniform unit vectors (golden-angle spiral)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + np.sqrt(5.0)) * k
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


# ----------------------------------------------------------------------------------------------------------
# generated surface

def _free_ends(coordinates, elements, domain_lower, domain_upper, periodic):
    """(element, end) pairs (end 0 or 1) of nodes used by one element only, except those lying on a periodic
    face of the domain along which the element runs (the body continues through the periodic image)."""
    n_nodes = coordinates.shape[0]
    use = np.bincount(elements.ravel(), minlength=n_nodes)
    ends = np.argwhere(use[elements] == 1)          # rows: (element, end)
    if ends.size == 0 or domain_lower is None or periodic is None or not np.any(periodic):
        return ends
    lower = np.asarray(domain_lower, dtype=np.float64)
    upper = np.asarray(domain_upper, dtype=np.float64)
    periodic = np.asarray(periodic, dtype=bool)
    _, tangent, _, _, _ = element_geometry(coordinates, elements)
    node = coordinates[elements[ends[:, 0], ends[:, 1]]]
    tolerance = 1e-6 * np.max(upper - lower)
    on_face = (np.abs(node - lower) < tolerance) | (np.abs(node - upper) < tolerance)
    runs_along = np.abs(tangent[ends[:, 0]]) > 0.5
    open_end = np.any(on_face & runs_along & periodic[None, :], axis=1)
    return ends[~open_end]


def _tube(coordinates, elements, diameters, spacing, retraction):
    start, tangent, length, e1, e2 = element_geometry(coordinates, elements)
    radius = 0.5 * diameters
    n_axial = np.maximum(1, np.ceil(length / spacing)).astype(np.int64)
    n_angular = np.maximum(8, np.ceil(2.0 * np.pi * radius / spacing)).astype(np.int64)

    element, k = _ragged_index(n_axial * n_angular)
    ring, sector = k // n_angular[element], k % n_angular[element]
    xi = (ring + 0.5) / n_axial[element]
    theta = (sector + 0.5) * 2.0 * np.pi / n_angular[element]
    radial = np.cos(theta)[:, None] * e1[element] + np.sin(theta)[:, None] * e2[element]
    r_points = radius[element] - retraction
    if np.any(r_points <= 0.0):
        raise ValueError("retraction is larger than the pipe radius")
    offset = r_points[:, None] * radial
    area = r_points * (2.0 * np.pi / n_angular[element]) * (length[element] / n_axial[element])

    # faceted physical surface: rings of vertices at xi = k / n_axial, theta = j * 2 pi / n_angular
    v_element, v_k = _ragged_index((n_axial + 1) * n_angular)
    v_ring, v_sector = v_k // n_angular[v_element], v_k % n_angular[v_element]
    v_theta = v_sector * 2.0 * np.pi / n_angular[v_element]
    v_radial = np.cos(v_theta)[:, None] * e1[v_element] + np.sin(v_theta)[:, None] * e2[v_element]
    vertices = (start[v_element] + (v_ring / n_axial[v_element] * length[v_element])[:, None] * tangent[v_element]
                + radius[v_element][:, None] * v_radial)
    vertex_first = np.concatenate([[0], np.cumsum((n_axial + 1) * n_angular)[:-1]])
    q_element, q_k = _ragged_index(n_axial * n_angular)
    nq = n_angular[q_element]
    q_ring, q_sector = q_k // nq, q_k % nq
    base = vertex_first[q_element]
    v00 = base + q_ring * nq + q_sector
    v01 = base + q_ring * nq + (q_sector + 1) % nq
    v10 = v00 + nq
    v11 = v01 + nq
    # (e_theta x t) is the outward radial direction, which fixes the vertex order
    triangles = np.concatenate([np.stack([v00, v01, v10], axis=1), np.stack([v10, v01, v11], axis=1)])
    return dict(element=element, xi=xi, offset=offset, area=area, normal=radial,
                vertices=vertices, triangles=triangles, vertex_first=vertex_first,
                n_axial=n_axial, n_angular=n_angular)


def _caps(coordinates, elements, diameters, ends, spacing, retraction, tube):
    """Flat discs at free ends: rings at r_j = (j + 1/2) dr with about 2 pi r_j / spacing points each; a
    ring's weights add up to 2 pi r_j dr, so the disc area (R - r_d)^2 pi is exact."""
    start, tangent, length, e1, e2 = element_geometry(coordinates, elements)
    parts = {key: [] for key in ("element", "xi", "offset", "area", "normal")}
    vertices, triangles = [], []
    n_vertices = tube["vertices"].shape[0]
    for element, end in ends:       # loop over free ends (a handful), not over points
        radius = 0.5 * diameters[element] - retraction
        n_rings = max(1, int(round(radius / spacing)))
        dr = radius / n_rings
        r_ring = (np.arange(n_rings) + 0.5) * dr
        per_ring = np.maximum(3, np.round(2.0 * np.pi * r_ring / spacing)).astype(np.int64)
        ring, j = _ragged_index(per_ring)
        phi = (j + 0.5 * (ring % 2)) * 2.0 * np.pi / per_ring[ring]
        radial = np.cos(phi)[:, None] * e1[element] + np.sin(phi)[:, None] * e2[element]
        outward = tangent[element] if end == 1 else -tangent[element]
        parts["element"].append(np.full(ring.size, element))
        shift = retraction / length[element]
        parts["xi"].append(np.full(ring.size, 1.0 - shift if end == 1 else shift))
        # the cap plane sits `retraction` inside the end: that axial part is in xi, not in the offset
        parts["offset"].append(r_ring[ring][:, None] * radial)
        parts["area"].append(2.0 * np.pi * r_ring[ring] * dr / per_ring[ring])
        parts["normal"].append(np.repeat(outward[None, :], ring.size, axis=0))
        # fan of triangles from the end's centre to the tube's end ring of vertices
        na = tube["n_angular"][element]
        ring_index = tube["n_axial"][element] if end == 1 else 0
        ring_vertices = tube["vertex_first"][element] + ring_index * na + np.arange(na)
        centre_index = n_vertices + len(vertices)
        vertices.append(start[element] + end * length[element] * tangent[element])
        nxt = np.roll(ring_vertices, -1)
        centre = np.full(na, centre_index)
        fan = np.stack([centre, ring_vertices, nxt] if end == 1 else [centre, nxt, ring_vertices], axis=1)
        triangles.append(fan)
    joined = {k: (np.concatenate(v) if v else None) for k, v in parts.items()}
    return joined, (np.array(vertices).reshape(-1, 3), np.concatenate(triangles) if triangles else np.zeros((0, 3), int))


def _joints(coordinates, elements, diameters, spacing, retraction, first_vertex):
    """Sphere patches at nodes shared by elements meeting at an angle (the outside wedge of a bend)."""
    start, tangent, length, _, _ = element_geometry(coordinates, elements)
    n_nodes = coordinates.shape[0]
    node_diameter = np.zeros(n_nodes)
    np.maximum.at(node_diameter, elements[:, 0], diameters)
    np.maximum.at(node_diameter, elements[:, 1], diameters)
    # outward axis direction of each element at each of its two ends
    incidence_node = elements.T.ravel()                       # end 0 of all elements, then end 1
    incidence_element = np.tile(np.arange(elements.shape[0]), 2)
    incidence_end = np.repeat([0, 1], elements.shape[0])
    outward = np.where(incidence_end[:, None] == 1, tangent[incidence_element], -tangent[incidence_element])
    use = np.bincount(incidence_node, minlength=n_nodes)
    from scipy.spatial import ConvexHull
    parts = {key: [] for key in ("element", "xi", "offset", "area", "normal")}
    vertices, triangles = [], []
    for node in np.flatnonzero(use >= 2):        # loop over beam nodes, not points
        mine = incidence_node == node
        directions = outward[mine]
        if np.max(np.linalg.norm(directions[:, None, :] + directions[None, :, :], axis=2)) < 1e-6:
            continue                          # straight continuation: tubes already meet
        radius = 0.5 * node_diameter[node]
        n_sphere = max(32, int(np.ceil(4.0 * np.pi * radius**2 / spacing**2)))
        unit = _fibonacci_sphere(n_sphere)
        beyond = np.all(unit @ directions.T > 0.0, axis=1)
        if not np.any(beyond):
            continue
        element = incidence_element[mine][0]
        end = incidence_end[mine][0]
        count = int(beyond.sum())
        parts["element"].append(np.full(count, element))
        parts["xi"].append(np.full(count, float(end)))
        parts["offset"].append((radius - retraction) * unit[beyond])
        r_ret = radius - retraction
        parts["area"].append(np.full(count, 4.0 * np.pi * r_ret**2 / n_sphere))
        parts["normal"].append(unit[beyond])
        hull = ConvexHull(unit)
        simplices = hull.simplices
        centroid = unit[simplices].mean(axis=1)
        keep = np.all(centroid @ directions.T > 0.0, axis=1)
        simplices = simplices[keep]
        tri = unit[simplices]
        inward = np.sum(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) * tri.mean(axis=1), axis=1) < 0
        simplices[inward] = simplices[inward][:, ::-1]
        triangles.append(simplices + first_vertex + sum(len(v) for v in vertices))
        vertices.append(coordinates[node] + radius * unit)
    joined = {k: (np.concatenate(v) if v else None) for k, v in parts.items()}
    return joined, (np.concatenate(vertices) if vertices else np.zeros((0, 3)),
                    np.concatenate(triangles) if triangles else np.zeros((0, 3), int))


def _neighbour_table(elements: np.ndarray, n_nodes: int) -> np.ndarray:
    """(e, k) indices of the elements sharing a node with each element, padded with -1."""
    e = elements.shape[0]
    incidence_node = elements.ravel()
    incidence_element = np.repeat(np.arange(e), 2)
    order = np.argsort(incidence_node, kind="stable")
    use = np.bincount(incidence_node, minlength=n_nodes)
    node_of, slot = _ragged_index(use)
    node_elements = np.full((n_nodes, max(1, int(use.max()))), -1, dtype=np.int64)
    node_elements[node_of, slot] = incidence_element[order]
    table = np.concatenate([node_elements[elements[:, 0]], node_elements[elements[:, 1]]], axis=1)
    table[table == np.arange(e)[:, None]] = -1
    return table


def inside_neighbour_tubes(points, element_of_point, coordinates, elements, radii) -> np.ndarray:
    """(m,) True for points strictly inside the tube (radius `radii` per element, between its end planes)
    of an element that shares a node with the point's own element: on the inside of a bend the two
    tubes overlap, and those parts of their surfaces are inside the body."""
    start, tangent, length, _, _ = element_geometry(coordinates, elements)
    candidates = _neighbour_table(elements, coordinates.shape[0])[element_of_point]       # (m, k)
    valid = candidates >= 0
    c = np.where(valid, candidates, 0)
    relative = points[:, None, :] - start[c]
    s = np.einsum("mkj,mkj->mk", relative, tangent[c])
    radial = np.linalg.norm(relative - s[:, :, None] * tangent[c], axis=2)
    inside = valid & (s > 0.0) & (s < length[c]) & (radial < radii[c] * (1.0 - 1e-9))
    return np.any(inside, axis=1)


def generate_surface(interface, spacing: float, *, retraction: float = 0.0, domain_lower=None,
                     domain_upper=None, periodic=None, joints: bool = True) -> Surface:
    """Lagrangian surface of the beam described by `interface` (coupler.solver_api.InterfaceDescription).

    spacing: target distance between Lagrangian points [m] (about one grid spacing h)
    retraction: Breugem's inward retraction of the points [m] (about 0.3 h; 0 = points on the surface)
    domain_lower, domain_upper: (3,) domain corners [m]; with `periodic` (3 bools) they tell which free ends
        lie on a periodic face and stay open
    joints: cover the outside of bends with sphere patches
    """
    coordinates = np.asarray(interface.coordinates, dtype=np.float64).reshape(-1, 3)
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    if elements.shape[0] == 0:
        raise ValueError("the interface has no elements: cannot build a tube surface")
    if spacing <= 0.0:
        raise ValueError("surface spacing must be positive")
    node_d = np.asarray(interface.outer_diameters, dtype=np.float64)
    diameters = 0.5 * (node_d[elements[:, 0]] + node_d[elements[:, 1]])

    tube = _tube(coordinates, elements, diameters, spacing, retraction)
    ends = _free_ends(coordinates, elements, domain_lower, domain_upper, periodic)
    caps, (cap_vertices, cap_triangles) = _caps(coordinates, elements, diameters, ends, spacing, retraction, tube)
    n_vertices = tube["vertices"].shape[0] + cap_vertices.shape[0]
    joint, (joint_vertices, joint_triangles) = (
        _joints(coordinates, elements, diameters, spacing, retraction, n_vertices) if joints
        else ({k: None for k in caps}, (np.zeros((0, 3)), np.zeros((0, 3), int))))

    fields = {}
    for key in ("element", "xi", "offset", "area", "normal"):
        fields[key] = np.concatenate([p for p in (tube[key], caps[key], joint[key]) if p is not None])
    fields["element"] = fields["element"].astype(np.int64)
    start, tangent, length, _, _ = element_geometry(coordinates, elements)
    centre = start[fields["element"]] + (fields["xi"] * length[fields["element"]])[:, None] * tangent[fields["element"]]
    positions = centre + fields["offset"]
    # drop what lies inside a neighbouring element's tube (inside of bends), points and facets alike
    hidden = inside_neighbour_tubes(positions, fields["element"], coordinates, elements, 0.5 * diameters - retraction)
    vertices = np.concatenate([tube["vertices"], cap_vertices, joint_vertices])
    triangles = np.concatenate([tube["triangles"], cap_triangles, joint_triangles]).astype(np.int64)
    triangle_element = np.concatenate([
        np.concatenate([np.repeat(np.arange(elements.shape[0]), tube["n_axial"] * tube["n_angular"])] * 2),
        np.full(cap_triangles.shape[0] + joint_triangles.shape[0], -1)])
    facet_hidden = np.zeros(triangles.shape[0], dtype=bool)
    on_tube = triangle_element >= 0
    facet_hidden[on_tube] = inside_neighbour_tubes(vertices[triangles[on_tube]].mean(axis=1),
                                                   triangle_element[on_tube], coordinates, elements,
                                                   0.5 * diameters)
    keep = ~hidden
    return Surface(
        element=fields["element"][keep], xi=fields["xi"][keep], offset=fields["offset"][keep],
        area=fields["area"][keep], normal=fields["normal"][keep], reference_positions=positions[keep],
        vertices=vertices, triangles=triangles[~facet_hidden], retraction=float(retraction))
