"""A sphere in a closed box for the added-mass operator (docs/wet_modes.md): an icosphere STL attached to a
short prescribed beam whose tube volume equals the sphere's (so the internal-fluid correction is exact
for translation), refined around the body."""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

ICOSAHEDRON_FACES = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                              [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                              [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])


def icosphere(radius: float, subdivisions: int):
    """(vertices, triangles) of a subdivided icosahedron on the sphere of `radius` [m]: 20 * 4^s triangles."""
    t = (1 + 5 ** 0.5) / 2
    vertices = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    vertices /= np.linalg.norm(vertices, axis=1)[:, None]
    faces = ICOSAHEDRON_FACES
    for _ in range(subdivisions):
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        edges = np.sort(np.concatenate([np.stack([a, b], 1), np.stack([b, c], 1), np.stack([c, a], 1)]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        middle = vertices[unique[:, 0]] + vertices[unique[:, 1]]
        middle /= np.linalg.norm(middle, axis=1)[:, None]
        m = len(faces)
        ab, bc, ca = (len(vertices) + inverse.reshape(3, m)[k] for k in range(3))
        vertices = np.vstack([vertices, middle])
        faces = np.concatenate([np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1), np.stack([c, ca, bc], 1),
                                np.stack([ab, bc, ca], 1)])
    return radius * vertices, faces


def sphere_case(folder: Path, diameter: float, levels: int, base_cells: int = 16, box_diameters: float = 8.0) -> Path:
    """Write sphere.stl and case.yaml into `folder`: base grid of D/h = base_cells / box_diameters, `levels`
    refinement levels (D/h doubles with each), Lagrangian points about one finest spacing apart."""
    import meshio

    vertices, triangles = icosphere(diameter / 2, levels)
    meshio.write_points_cells(str(folder / "sphere.stl"), vertices, [("triangle", triangles)], file_format="stl")
    half = box_diameters * diameter / 2
    length = 2 * diameter / 3                   # pi D^2/4 * 2D/3 = pi D^3/6, the sphere's volume
    (folder / "case.yaml").write_text(textwrap.dedent(f"""\
        case: sphere
        time: {{dt: 0.01, end: 0.01}}
        coupling: {{scheme: explicit, convergence: [{{data: force, relative: 1.0e-4}}]}}
        fluid:
          solver: navier_stokes
          density: 1000.0
          domain: {{lower: [{-half}, {-half}, {-half}], upper: [{half}, {half}, {half}]}}
          base_cells: [{base_cells}, {base_cells}, {base_cells}]
          boundaries: {{x_min: slip, x_max: slip, y_min: slip, y_max: slip, z_min: slip, z_max: slip}}
          refinement: {{levels: {levels}, buffer_cells: 2}}
          immersed_boundary: {{surface: sphere.stl, constraint: no_penetration}}
        structure:
          solver: prescribed
          geometry: {{points: [[0, 0, {-length / 2}], [0, 0, {length / 2}]], element_length: {length}}}
          section: {{outer_diameter: {diameter}}}
          motion: {{amplitude: [0.0, 0.0, 0.0], frequency: 1.0}}
        """))
    return folder / "case.yaml"
