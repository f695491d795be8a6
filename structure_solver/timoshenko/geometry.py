"""Centre line of the pipe: a polyline whose corners may be rounded into circular bends, meshed into beam
elements no longer than a given length, with given points ("stations": supports, loads, probes, masses,
floaters) placed exactly on nodes.

The path is a chain of pieces (straight lines and arcs) parameterised by arc length s [m]; a station is
located by its closest point on the path and becomes a mesh break point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from structure_solver.timoshenko.errors import StructureInputError


@dataclass
class _Piece:
    s0: float                 # arc length at the start [m]
    length: float             # [m]
    start: np.ndarray         # (3,)
    direction: np.ndarray     # line: unit direction; arc: unit tangent at the start
    center: np.ndarray | None = None   # arc only
    radial: np.ndarray | None = None   # arc only: unit vector centre -> start point
    radius: float = 0.0
    angle: float = 0.0        # arc only: subtended angle [rad]
    corner: np.ndarray | None = None   # arc only: the polyline vertex it replaces

    @property
    def is_arc(self) -> bool:
        return self.center is not None

    def at(self, s_local: np.ndarray) -> np.ndarray:
        """(k,) local arc lengths -> (k, 3) points."""
        s_local = np.asarray(s_local, dtype=float)
        if not self.is_arc:
            return self.start + s_local[:, None] * self.direction
        phi = s_local / self.radius
        return (self.center + self.radius * (np.cos(phi)[:, None] * self.radial
                                             + np.sin(phi)[:, None] * self.direction))

    def closest(self, point: np.ndarray) -> tuple[float, float]:
        """(distance [m], local arc length [m]) of the closest point of this piece."""
        if not self.is_arc:
            t = float(np.clip(np.dot(point - self.start, self.direction), 0.0, self.length))
        else:
            rel = point - self.center
            phi = math.atan2(float(np.dot(rel, self.direction)), float(np.dot(rel, self.radial)))
            t = float(np.clip(phi, 0.0, self.angle)) * self.radius
        return float(np.linalg.norm(self.at(np.array([t]))[0] - point)), t


class CentreLine:
    """The path of a polyline `points` (k, 3) [m] with corners rounded to `bend_radius` [m]."""

    def __init__(self, points, bend_radius: float = 0.0):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise StructureInputError("geometry.points needs at least two 3D points", ("geometry", "points"))
        seg = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        if np.any(seg_len <= 0):
            i = int(np.argmin(seg_len))
            raise StructureInputError(f"geometry.points[{i}] and [{i + 1}] coincide", ("geometry", "points", i + 1))
        dirs = seg / seg_len[:, None]
        # tangent length cut from each side of every interior corner
        cut = np.zeros(pts.shape[0])
        arcs = {}
        for i in range(1, pts.shape[0] - 1):
            cos_turn = float(np.clip(np.dot(dirs[i - 1], dirs[i]), -1.0, 1.0))
            turn = math.acos(cos_turn)
            if bend_radius <= 0 or turn < 1e-9:
                continue
            if turn > math.pi - 1e-6:
                raise StructureInputError(f"geometry.points[{i}]: the polyline folds back on itself",
                                          ("geometry", "points", i))
            cut[i] = bend_radius * math.tan(turn / 2)
            arcs[i] = turn
        for i in range(seg_len.size):
            if cut[i] + cut[i + 1] > seg_len[i] * (1 + 1e-12):
                raise StructureInputError(
                    f"geometry.bend_radius {bend_radius} m is too large: the bends at points[{i}] and "
                    f"[{i + 1}] need {cut[i] + cut[i + 1]:.4g} m of a {seg_len[i]:.4g} m segment",
                    ("geometry", "bend_radius"))
        self.pieces: list[_Piece] = []
        s = 0.0
        for i in range(seg_len.size):
            a = pts[i] + cut[i] * dirs[i]
            length = seg_len[i] - cut[i] - cut[i + 1]
            if length > 1e-12:
                self.pieces.append(_Piece(s, length, a, dirs[i]))
                s += length
            if i + 1 in arcs:
                turn, d1, d2 = arcs[i + 1], dirs[i], dirs[i + 1]
                start = pts[i + 1] - cut[i + 1] * d1
                inward = d2 - d1
                inward /= np.linalg.norm(inward)
                center = pts[i + 1] + bend_radius / math.cos(turn / 2) * inward
                radial = (start - center) / bend_radius
                self.pieces.append(_Piece(s, bend_radius * turn, start, d1, center, radial, bend_radius,
                                          turn, pts[i + 1].copy()))
                s += bend_radius * turn
        self.length = s

    def locate(self, point, tolerance: float, key_path: tuple = (), what: str = "point") -> float:
        """Arc length [m] of a point on the path. A rounded corner's polyline vertex maps to the middle of its
        bend. Raises StructureInputError naming the point when it is farther than `tolerance` [m]."""
        p = np.asarray(point, dtype=float)
        best = min((piece.closest(p) + (piece,) for piece in self.pieces), key=lambda item: item[0])
        dist, t, piece = best
        if dist <= tolerance:
            return piece.s0 + t
        for piece in self.pieces:
            if piece.is_arc and np.linalg.norm(piece.corner - p) <= tolerance:
                return piece.s0 + piece.length / 2
        raise StructureInputError(
            f"{what} {list(map(float, p))} is not on the structure: the nearest point of the centre line is "
            f"{dist:.4g} m away (tolerance geometry.point_tolerance = {tolerance:g} m)", key_path)

    def mesh(self, element_length: float, stations=(), bend_max_angle_deg: float = 15.0):
        """Nodes (n, 3) [m], elements (e, 2) and the node index of every station arc length.

        Every piece is split at the stations it contains and each part into equal elements no longer than
        `element_length` (in bends also no more than `bend_max_angle_deg` per element).
        """
        stations = np.asarray(list(stations), dtype=float)
        snap = 1e-9 * max(self.length, 1.0)
        s_nodes = [0.0]
        for piece in self.pieces:
            s1 = piece.s0 + piece.length
            inner = stations[(stations > piece.s0 + snap) & (stations < s1 - snap)]
            breaks = np.unique(np.concatenate([[piece.s0], inner, [s1]]))
            for a, b in zip(breaks[:-1], breaks[1:]):
                n = math.ceil((b - a) / element_length - 1e-9)
                if piece.is_arc:
                    n = max(n, math.ceil(math.degrees((b - a) / piece.radius) / bend_max_angle_deg - 1e-9))
                s_nodes.extend(a + (b - a) * np.arange(1, n + 1) / n)
        s_nodes = np.asarray(s_nodes)
        nodes = np.empty((s_nodes.size, 3))
        nodes[0] = self.pieces[0].start
        owner = np.searchsorted([p.s0 for p in self.pieces], s_nodes, side="right") - 1
        owner = np.clip(owner, 0, len(self.pieces) - 1)
        for k, piece in enumerate(self.pieces):
            sel = owner == k
            nodes[sel] = piece.at(np.minimum(s_nodes[sel] - piece.s0, piece.length))
        elements = np.stack([np.arange(s_nodes.size - 1), np.arange(1, s_nodes.size)], axis=1)
        station_nodes = np.argmin(np.abs(s_nodes[None, :] - stations[:, None]), axis=1) if stations.size else \
            np.zeros(0, dtype=np.int64)
        return nodes, elements, station_nodes
