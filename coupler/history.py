"""`history.h5`: one row per committed step, appended and flushed every step (a crash loses at most the
step in progress). Only the coupler writes it."""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np


class History:
    def __init__(self, path: Path, restart_from: Path | None = None, rows: int = 0):
        """A new history, or (restart) the first `rows` rows of `restart_from` continued: truncated in place
        when it is the same file, copied otherwise."""
        self.path = Path(path)
        same = restart_from is not None and Path(restart_from).resolve() == self.path.resolve()
        self.file = h5py.File(self.path, "a" if same else "w")
        self.file.attrs["format"] = "fsi-cosim history v1: one row per committed step, SI units"
        self.rows = rows
        if restart_from is None:
            return
        if same:
            datasets = []
            self.file.visititems(lambda name, obj: datasets.append(obj) if isinstance(obj, h5py.Dataset) else None)
            for d in datasets:
                d.resize(min(rows, d.shape[0]), axis=0)
        else:
            with h5py.File(restart_from, "r") as source:
                def copy(name, obj):
                    if isinstance(obj, h5py.Dataset):
                        self.append_rows(name, obj[:rows])
                source.visititems(copy)
        self.file.flush()

    def append_rows(self, key: str, values: np.ndarray) -> None:
        self.file.create_dataset(key, data=values, maxshape=(None,) + values.shape[1:],
                                 chunks=(256,) + values.shape[1:])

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
