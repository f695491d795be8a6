"""Convergence measures of the coupling iteration (preCICE's absolute / relative L2 measures).

A measure watches one kind of interface data. For kinematics data (displacement, rotation, velocity,
angular velocity) the watched difference is the residual x~_k - x_k of the iteration; for load data (force,
moment) it is the change F_k - F_{k-1} between iterations (F_0 of a step is the previous step's converged
load). A measure holds when |diff| <= absolute or |diff| <= relative * |new value| (L2 over all interface
nodes); every measure of the case must hold.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coupler.solver_api import KINEMATICS_FIELDS, LOADS_FIELDS


@dataclass
class MeasureResult:
    data: str
    norm: float          # |diff|
    relative: float      # |diff| / |new| (inf when |new| = 0 and |diff| > 0)
    holds: bool


class Measure:
    def __init__(self, data: str, relative: float | None = None, absolute: float | None = None):
        self.data = data
        self.relative_limit = relative
        self.absolute_limit = absolute
        self.is_load = data in LOADS_FIELDS
        self.columns = LOADS_FIELDS[data] if self.is_load else KINEMATICS_FIELDS[data]

    @classmethod
    def from_case(cls, spec: dict) -> "Measure":
        return cls(spec["data"], spec.get("relative"), spec.get("absolute"))

    def evaluate(self, new: np.ndarray, diff: np.ndarray) -> MeasureResult:
        norm = float(np.linalg.norm(diff[:, self.columns]))
        scale = float(np.linalg.norm(new[:, self.columns]))
        relative = norm / scale if scale > 0 else (0.0 if norm == 0 else np.inf)
        holds = False
        if self.absolute_limit is not None and norm <= self.absolute_limit:
            holds = True
        if self.relative_limit is not None and norm <= self.relative_limit * scale:
            holds = True
        return MeasureResult(self.data, norm, relative, holds)


def evaluate_all(measures, loads, loads_prev, kinematics_new, kinematics_in):
    """All measures of one iteration; `kinematics_new` = x~_k (structure output), `kinematics_in` = x_k."""
    results = []
    for m in measures:
        if m.is_load:
            results.append(m.evaluate(loads, loads - loads_prev))
        else:
            results.append(m.evaluate(kinematics_new, kinematics_new - kinematics_in))
    return results
