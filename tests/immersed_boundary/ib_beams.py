"""Small beams for the immersed-boundary tests, described like the structure solver describes them."""
import numpy as np

from coupler.solver_api import InterfaceDescription


def straight_beam(start, end, n_elements, diameter):
    """InterfaceDescription of a straight beam of n_elements between two points [m]."""
    t = np.linspace(0.0, 1.0, n_elements + 1)[:, None]
    coordinates = np.asarray(start, float) + t * (np.asarray(end, float) - np.asarray(start, float))
    n = n_elements + 1
    length = np.linalg.norm(np.asarray(end, float) - np.asarray(start, float))
    tributary = np.full(n, length / n_elements)
    tributary[[0, -1]] *= 0.5
    elements = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    return InterfaceDescription(coordinates, np.arange(n), tributary, np.full(n, float(diameter)), elements=elements)


def polyline_beam(points, element_length, diameter):
    """Beam along a polyline with elements no longer than element_length [m] (like the structure solver)."""
    points = np.asarray(points, float)
    coords = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        n = int(np.ceil(np.linalg.norm(b - a) / element_length))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        coords.extend(a + t * (b - a))
    coords = np.array(coords)
    n = coords.shape[0]
    elements = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    return InterfaceDescription(coords, np.arange(n), np.full(n, element_length), np.full(n, float(diameter)),
                                elements=elements)


