"""Extrapolation of the interface kinematics to the new step (the first iterate x_0 of a step)."""
from __future__ import annotations

import numpy as np

ORDERS = {"constant": 0, "linear": 1, "quadratic": 2, "added_mass": 1}   # added_mass: linear, then scheme.py


class Predictor:
    """Polynomial extrapolation from the last converged steps (constant step size): constant x_n,
    linear 2x_n - x_{n-1}, quadratic 3x_n - 3x_{n-1} + x_{n-2}; lower order until enough history exists."""

    WEIGHTS = {0: (1.0,), 1: (2.0, -1.0), 2: (3.0, -3.0, 1.0)}

    def __init__(self, kind: str = "linear"):
        self.order = ORDERS[kind]
        self.history: list[np.ndarray] = []      # newest first

    def push(self, x: np.ndarray) -> None:
        self.history.insert(0, np.array(x, dtype=float))
        del self.history[self.order + 1:]

    def predict(self) -> np.ndarray:
        order = min(self.order, len(self.history) - 1)
        return sum(w * x for w, x in zip(self.WEIGHTS[order], self.history))
