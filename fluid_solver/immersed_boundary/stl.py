"""STL input/output of immersed surfaces (meshio).

`write_stl` writes a surface's faceted physical geometry (binary STL). `surface_from_stl` turns any
triangulated body into Lagrangian points: one point per triangle centroid with the triangle's area as its
weight, after splitting every triangle larger than `spacing` into n^2 congruent triangles, n = ceil(size /
spacing) with size = max(sqrt(area), longest edge / 2), so each point stands for about spacing^2 of
surface or less (triangles already smaller are kept, not merged). Each point is
attached to the nearest beam element (distance to the segment), which gives its element, xi and offset.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .surface import Surface, element_geometry

_ATTACH_CHUNK = 8192


def write_stl(surface: Surface, path, binary: bool = True) -> None:
    """Write the faceted surface of `surface` to an STL file [m]."""
    import meshio

    meshio.write_points_cells(str(path), surface.vertices, [("triangle", surface.triangles)],
                              file_format="stl", binary=binary)


def read_stl(path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (nv, 3) [m], triangles (nt, 3)) of an STL file."""
    import meshio

    mesh = meshio.read(str(path), file_format="stl")
    triangles = np.concatenate([block.data for block in mesh.cells if block.type == "triangle"])
    return np.asarray(mesh.points, dtype=np.float64), np.asarray(triangles, dtype=np.int64)


def _barycentric_centroids(n: int) -> np.ndarray:
    """(n^2, 2) barycentric (u, v) of the centroids of the n^2 sub-triangles of a uniformly split triangle."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    up = (i + j) <= n - 1
    down = (i + j) <= n - 2
    u = np.concatenate([(i[up] + 1.0 / 3.0), (i[down] + 2.0 / 3.0)]) / n
    v = np.concatenate([(j[up] + 1.0 / 3.0), (j[down] + 2.0 / 3.0)]) / n
    return np.stack([u, v], axis=1)


def resample_triangles(vertices: np.ndarray, triangles: np.ndarray, spacing: float | None):
    """Points (centroids), areas and unit normals of the (split) triangles."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(2.0 * area, np.finfo(float).tiny)[:, None]
    if spacing is None:
        n_split = np.ones(triangles.shape[0], dtype=np.int64)
    else:
        longest = np.max(np.stack([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                                   np.linalg.norm(a - c, axis=1)]), axis=0)
        # one point should stand for at most about spacing^2 of surface (the density of the generated tube),
        # and no sliver may leave a gap wider than about two spacings along its long edge
        size = np.maximum(np.sqrt(area), 0.5 * longest)
        n_split = np.maximum(1, np.ceil(size / spacing * (1.0 - 1e-9))).astype(np.int64)
    points, areas, normals, parent = [], [], [], []
    for n in np.unique(n_split):            # loop over a few split levels, each vectorised over its triangles
        group = np.flatnonzero(n_split == n)
        uv = _barycentric_centroids(int(n))
        p = (a[group][:, None, :] + uv[None, :, 0:1] * (b - a)[group][:, None, :]
             + uv[None, :, 1:2] * (c - a)[group][:, None, :])
        points.append(p.reshape(-1, 3))
        areas.append(np.repeat(area[group] / n**2, uv.shape[0]))
        normals.append(np.repeat(normal[group], uv.shape[0], axis=0))
        parent.append(np.repeat(group, uv.shape[0]))
    return np.concatenate(points), np.concatenate(areas), np.concatenate(normals), np.concatenate(parent)


def attach_to_beam(points: np.ndarray, coordinates: np.ndarray, elements: np.ndarray):
    """Nearest element (m,), xi (m,) in [0, 1] and offset (m, 3) [m] of each point (chunked over points).

    Distances to all segments by matrix products (no (points x elements x 3) temporaries): with
    p = (x - a).t the unclipped axial coordinate and s = clip(p, 0, L), |x - a - s t|^2 = |x - a|^2 - 2 s p + s^2.
    """
    start, tangent, length, _, _ = element_geometry(coordinates, elements)
    start_along = np.sum(start * tangent, axis=1)
    start_sq = np.sum(start * start, axis=1)
    element = np.empty(points.shape[0], dtype=np.int64)
    xi = np.empty(points.shape[0])
    for first in range(0, points.shape[0], _ATTACH_CHUNK):
        chunk = points[first:first + _ATTACH_CHUNK]
        along = chunk @ tangent.T - start_along[None, :]                      # (c, e)
        relative_sq = np.sum(chunk * chunk, axis=1)[:, None] - 2.0 * chunk @ start.T + start_sq[None, :]
        s = np.clip(along, 0.0, length[None, :])
        distance_sq = relative_sq - 2.0 * s * along + s * s
        best = np.argmin(distance_sq, axis=1)
        element[first:first + _ATTACH_CHUNK] = best
        xi[first:first + _ATTACH_CHUNK] = s[np.arange(chunk.shape[0]), best] / length[best]
    centre = start[element] + (xi * length[element])[:, None] * tangent[element]
    return element, xi, points - centre


def surface_from_stl(path, interface, spacing: float | None = None, retraction: float = 0.0) -> Surface:
    """Lagrangian surface from an STL file, attached to the beam of `interface`.

    spacing: split triangles larger than this [m] (None: one point per triangle)
    retraction: Breugem's inward retraction [m]; points move by -retraction * normal. Points on the pipe wall
        (normal within 60 degrees of radial) get their weight scaled by (rho - r_d) / rho, rho the distance
        from the element axis, like the generated tube; the others keep their area.
    Normals follow the file's triangle orientation, flipped as a whole if they point towards the beam.
    """
    vertices, triangles = read_stl(Path(path))
    points, areas, normals, _ = resample_triangles(vertices, triangles, spacing)
    coordinates = np.asarray(interface.coordinates, dtype=np.float64).reshape(-1, 3)
    elements = np.asarray(interface.elements, dtype=np.int64).reshape(-1, 2)
    element, xi, offset = attach_to_beam(points, coordinates, elements)
    if np.sum(normals * offset) < 0.0:
        normals = -normals
        triangles = triangles[:, ::-1]
    if retraction > 0.0:
        _, tangent, _, _, _ = element_geometry(coordinates, elements)
        radial = offset - np.sum(offset * tangent[element], axis=1)[:, None] * tangent[element]
        rho = np.linalg.norm(radial, axis=1)
        on_wall = np.abs(np.sum(normals * tangent[element], axis=1)) < 0.5
        scale = np.where(on_wall, np.maximum(rho - retraction, 0.0) / np.maximum(rho, 1e-300), 1.0)
        areas = areas * scale
        points = points - retraction * normals
        element, xi, offset = attach_to_beam(points, coordinates, elements)
    return Surface(element=element, xi=xi, offset=offset, area=areas, normal=normals,
                   reference_positions=points, vertices=vertices, triangles=triangles,
                   retraction=float(retraction))
