"""Time-dependent external point forces (schema `loads`), as one value per time step.

The value for the step (t0, t1] is what every integrator uses as the force at t1 (the integrators treat the
load as piecewise linear between step ends):

* impulse: force * overlap((t0, t1], [time, time + duration)) / (t1 - t0), the step-averaged force, so that
  the impulse (N s) delivered by the trapezoidal-in-time integrators equals force * duration for any dt
  (a pulse shorter than dt is not lost); duration 0 = the whole step containing `time`;
* step: force for t1 > time;
* harmonic: force * sin(2 pi frequency (t1 - time) + phase) for t1 >= time.

The same value is the `loads/<name>` row of history.h5 (what the FRF divides by).
"""
from __future__ import annotations

import math

import numpy as np


class ExternalLoad:
    def __init__(self, spec: dict, node: int):
        self.name = spec["name"]
        self.kind = spec["type"]
        self.node = int(node)
        self.force = np.asarray(spec["force"], dtype=float).reshape(3)
        self.time = float(spec["time"])            # spec: a `loads` item with the schema's defaults filled in
        self.duration = float(spec["duration"])
        self.frequency = float(spec["frequency"])
        self.phase = float(spec["phase"])

    def value(self, t0: float, t1: float) -> np.ndarray:
        """Force [N] (3,) applied at the end of the step (t0, t1]."""
        dt = t1 - t0
        eps = 1e-9 * max(dt, 1e-300)
        if self.kind == "impulse":
            if self.duration <= 0.0:
                return self.force.copy() if t0 - eps <= self.time < t1 - eps else np.zeros(3)
            overlap = min(t1, self.time + self.duration) - max(t0, self.time)
            return self.force * (max(overlap, 0.0) / dt)
        if self.kind == "step":
            return self.force.copy() if t1 > self.time + eps else np.zeros(3)
        if self.kind == "harmonic":
            if t1 < self.time - eps:
                return np.zeros(3)
            return self.force * math.sin(2 * math.pi * self.frequency * (t1 - self.time) + self.phase)
        raise ValueError(f"unknown load type {self.kind!r}")


class LoadSet:
    """All external loads of a beam: global load vectors and the history rows."""

    def __init__(self, loads: list[ExternalLoad], ndof: int):
        self.loads = loads
        self.ndof = ndof

    def evaluate(self, t0: float, t1: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(ndof,) load vector [N] at t1 for the step (t0, t1], and {name: (3,) force}."""
        vector = np.zeros(self.ndof)
        rows = {}
        for load in self.loads:
            f = load.value(t0, t1)
            vector[6 * load.node:6 * load.node + 3] += f
            rows[load.name] = f
        return vector, rows
