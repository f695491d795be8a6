"""Straight-segment discretisation of a polyline into beam nodes and elements (for the stand-ins)."""
from __future__ import annotations

import numpy as np


def discretise(points, element_length: float):
    """Nodes (n, 3), elements (e, 2) and tributary lengths (n,) of a polyline, each segment split into
    equal elements no longer than `element_length` [m]."""
    pts = np.asarray(points, dtype=float)
    seg = pts[1:] - pts[:-1]
    lengths = np.linalg.norm(seg, axis=1)
    counts = np.maximum(1, np.ceil(lengths / element_length - 1e-9).astype(int))
    fractions = [np.arange(c) / c for c in counts]        # one short list per segment, not per node
    nodes = np.vstack([pts[i] + f[:, None] * seg[i] for i, f in enumerate(fractions)] + [pts[-1:]])
    n = len(nodes)
    elements = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    elem_len = np.linalg.norm(nodes[1:] - nodes[:-1], axis=1)
    tributary = np.zeros(n)
    np.add.at(tributary, elements[:, 0], 0.5 * elem_len)
    np.add.at(tributary, elements[:, 1], 0.5 * elem_len)
    return nodes, elements, tributary
