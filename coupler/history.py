"""`history.h5`: one row per committed step, appended and flushed every step (a crash loses at most the
step in progress). Only the coupler writes it.

Live reading: the coupler opens the file without an HDF5 file lock and flushes it after every step, so
h5py (`h5py.File(path, "r")`), h5dump and other HDF5 readers open it while the run writes; each open sees
the steps flushed before it. An open or a read that coincides with a flush can fail (OSError "truncated
file", or a RuntimeError from h5py): read again.
(HDF5's SWMR mode was not chosen: the h5dump of HDF5 1.10 cannot open a file in SWMR write mode.)

Self-describing: every dataset has a `units` attribute (SI, "1" for dimensionless) and a `description`;
counts are integers and flags booleans. Keys under `static/` are written once, not per step (the
structure's static state, e.g. `static/probes/<name>/displacement`). See docs/CONVENTIONS.md.

`history.csv` beside it holds the same per-step rows for tools without an HDF5 table reader (ParaView's
CSV reader, spreadsheets): a header of `path [units]` (vector components as `path_x`, `path_y`, `path_z`;
`time` first, then the paths in alphabetical order) and one line per step, appended and flushed with the
HDF5 row.
"""
from __future__ import annotations

import fnmatch
from pathlib import Path

import h5py
import numpy as np

# dataset path pattern -> (units, dtype, description); the first match wins
LAYOUT = [
    ("time", "s", "f8", "time at the end of the step"),
    ("coupling/iterations", "1", "i8", "coupling iterations of the step"),
    ("coupling/converged", "1", "bool", "true when every convergence measure held"),
    ("coupling/relative_residuals/*", "1", "f8", "|difference| / |new value| of the measure, last iteration"),
    ("coupling/residuals/displacement", "m", "f8", "L2 norm of the residual, last iteration"),
    ("coupling/residuals/rotation", "rad", "f8", "L2 norm of the residual, last iteration"),
    ("coupling/residuals/velocity", "m/s", "f8", "L2 norm of the residual, last iteration"),
    ("coupling/residuals/angular_velocity", "rad/s", "f8", "L2 norm of the residual, last iteration"),
    ("coupling/residuals/force", "N", "f8", "L2 norm of the load change, last iteration"),
    ("coupling/residuals/moment", "N m", "f8", "L2 norm of the load change, last iteration"),
    ("interface/force_total", "N", "f8", "the fluid's total force on the structure (x, y, z)"),
    ("static/probes/*/displacement", "m", "f8", "static displacement (steady loads, e.g. gravity and "
     "buoyancy) from the undeformed position"),
    ("probes/*/displacement", "m", "f8", "total displacement (x, y, z) from the undeformed position: "
     "includes the static state when the structure has one (see the static_state attribute)"),
    ("loads/*", "N", "f8", "external load (x, y, z) applied in the step"),
    ("structure/energy", "J", "f8", "kinetic + strain energy of the structure"),
    ("fluid/cfl", "1", "f8", "CFL number of the step"),
    ("fluid/pressure_iterations", "1", "i8", "Krylov iterations of the pressure solve"),
    ("fluid/probes/*/velocity", "m/s", "f8", "fluid velocity (x, y, z) at the probe"),
    ("fluid/probes/*/pressure", "Pa", "f8", "fluid pressure at the probe"),
    ("fluid/immersed_boundary/slip", "m/s", "f8", "max |U_body - J u| before the last forcing"),
    ("fluid/immersed_boundary/operator_builds", "1", "i8", "immersed-boundary operator builds so far"),
]
UNKNOWN = ("unknown", "f8", "")


def layout(key: str) -> tuple[str, str, str]:
    """(units, dtype, description) of a history dataset path."""
    for pattern, units, dtype, description in LAYOUT:
        if fnmatch.fnmatchcase(key, pattern):
            return units, dtype, description
    return UNKNOWN


def csv_columns(key: str, shape: tuple) -> list[str]:
    """Column names of one history dataset's rows in history.csv."""
    units = layout(key)[0]
    if shape == ():
        return [f"{key} [{units}]"]
    n = int(np.prod(shape))
    suffixes = "xyz" if n == 3 else [str(i) for i in range(n)]
    return [f"{key}_{c} [{units}]" for c in suffixes]


class History:
    def __init__(self, path: Path, restart_from: Path | None = None, rows: int = 0):
        """A new history, or (restart) the first `rows` rows of `restart_from` continued: truncated in place
        when it is the same file, copied otherwise."""
        self.path = Path(path)
        same = restart_from is not None and Path(restart_from).resolve() == self.path.resolve()
        # no file lock: readers open the file while the run writes it (module docstring)
        self.file = h5py.File(self.path, "a" if same else "w", locking=False)
        self.file.attrs["format"] = "fsi-cosim history v2: one row per committed step, SI units (attribute units)"
        self.rows = rows
        self.csv, self.csv_keys = None, None
        if restart_from is None:
            return
        if same:
            datasets = []
            self.file.visititems(lambda name, obj: datasets.append(obj) if isinstance(obj, h5py.Dataset) else None)
            for d in datasets:
                if not d.name.startswith("/static/"):
                    d.resize(min(rows, d.shape[0]), axis=0)
        else:
            with h5py.File(restart_from, "r") as source:
                def copy(name, obj):
                    if isinstance(obj, h5py.Dataset):
                        if name.startswith("static/"):
                            self._write_static(name, obj[...])
                        else:
                            self.append_rows(name, obj[:rows])
                source.visititems(copy)
        self.file.flush()
        self._rewrite_csv()

    def _rewrite_csv(self) -> None:
        """history.csv from the HDF5 rows (after a restart truncated or copied them)."""
        keys = []
        self.file.visititems(lambda name, obj: keys.append(name) if isinstance(obj, h5py.Dataset)
                             and not name.startswith("static/") else None)
        if not keys:
            return
        self._open_csv(keys, {k: self.file[k].shape[1:] for k in keys})
        n = min(self.file[k].shape[0] for k in keys)
        if n:
            table = np.hstack([self.file[k][:n].reshape(n, -1).astype(float) for k in self.csv_keys])
            np.savetxt(self.csv, table, delimiter=",", fmt="%.17g")
        self.csv.flush()

    def _open_csv(self, keys, shapes) -> None:
        self.csv_keys = sorted(keys, key=lambda k: (k != "time", k))      # the same order after a restart
        self.csv = open(self.path.with_suffix(".csv"), "w", buffering=1 << 16)
        self.csv.write(",".join(c for k in self.csv_keys for c in csv_columns(k, shapes[k])) + "\n")

    def _create(self, key: str, value: np.ndarray, rows: bool) -> h5py.Dataset:
        units, dtype, description = layout(key)
        if rows:
            d = self.file.create_dataset(key, shape=(0,) + value.shape, maxshape=(None,) + value.shape,
                                         dtype=dtype, chunks=(256,) + value.shape)
        else:
            d = self.file.create_dataset(key, data=value.astype(dtype))
        d.attrs["units"] = units
        d.attrs["description"] = description
        return d

    def _write_static(self, key: str, value: np.ndarray) -> None:
        if key in self.file:
            return
        self._create(key, np.asarray(value), rows=False)
        row_key = key[len("static/"):]
        if row_key in self.file:
            self.file[row_key].attrs["static_state"] = "/" + key

    def append_rows(self, key: str, values: np.ndarray) -> None:
        d = self._create(key, np.asarray(values)[0] if len(values) else np.zeros(np.shape(values)[1:]), rows=True)
        d.resize(len(values), axis=0)
        d[...] = np.asarray(values).astype(d.dtype)

    def append(self, row: dict[str, np.ndarray]) -> None:
        static = {k: v for k, v in row.items() if k.startswith("static/")}
        for key, value in row.items():
            if key in static:
                continue
            value = np.asarray(value)
            if key not in self.file:
                self._create(key, value, rows=True)
            dataset = self.file[key]
            if dataset.shape[1:] != value.shape:
                raise ValueError(f"history: {key!r} changed shape from {dataset.shape[1:]} to {value.shape}")
            n = dataset.shape[0]
            dataset.resize(n + 1, axis=0)
            dataset[n] = value.astype(dataset.dtype)
        for key, value in static.items():
            self._write_static(key, value)
        self.rows += 1
        self.file.flush()
        if self.csv is None:
            self._open_csv([k for k in row if k not in static], {k: np.shape(row[k]) for k in row})
        values = [np.ravel(np.asarray(row[k], dtype=float)) if k in row else
                  np.full(int(np.prod(self.file[k].shape[1:])), np.nan) for k in self.csv_keys]
        self.csv.write(",".join(f"{v:.17g}" for v in np.concatenate(values)) + "\n")
        self.csv.flush()

    def close(self) -> None:
        if self.file:
            self.file.close()
            self.file = None
        if self.csv:
            self.csv.close()
            self.csv = None
