"""`history.h5`: one row per committed step, appended and flushed every step (a crash loses at most the
step in progress). Only the coupler writes it."""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np


class History:
    def __init__(self, path: Path):
        self.path = Path(path)
        self.file = h5py.File(self.path, "w")
        self.file.attrs["format"] = "fsi-cosim history v1: one row per committed step, SI units"
        self.rows = 0

    def append(self, row: dict[str, np.ndarray]) -> None:
        for key, value in row.items():
            value = np.asarray(value, dtype=float)
            if key not in self.file:
                self.file.create_dataset(key, shape=(0,) + value.shape, maxshape=(None,) + value.shape,
                                         dtype="f8", chunks=(256,) + value.shape)
            dataset = self.file[key]
            if dataset.shape[1:] != value.shape:
                raise ValueError(f"history: {key!r} changed shape from {dataset.shape[1:]} to {value.shape}")
            n = dataset.shape[0]
            dataset.resize(n + 1, axis=0)
            dataset[n] = value
        self.rows += 1
        self.file.flush()

    def close(self) -> None:
        if self.file:
            self.file.close()
            self.file = None
