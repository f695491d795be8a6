"""`history.h5`: one row per committed step, published for readers while the run writes. Only the coupler
writes it.

Live reading: readers never see a file that is being written. The coupler keeps the new rows in a fixed
block buffer, appends them to its working file `history.h5.part` (which only it opens), and publishes a
copy of that file as `history.h5` by an atomic rename: at most every `publish_interval_s` (1 s, or the
progress interval when shorter; at least 20x the time a copy takes, so a long history never costs more
than 5 % of the run), at every checkpoint, and at the end of the run, whatever the end (the working file
itself then becomes `history.h5`). Any reader (`h5py.File(path, "r")` with its default file locking,
h5dump, a notebook) opens a complete HDF5 file, each open a newer one; a reader that keeps a file open
keeps reading the version it opened. (HDF5's SWMR mode was not chosen: with the HDF5 1.10 of Debian 12,
h5dump and readers that do not ask for SWMR cannot open a file while it is in SWMR write mode.)

Crashes: a run that fails or is interrupted publishes every committed row. Only a crash of the coupler
process itself (kill -9) leaves `history.h5` up to one publication interval behind; `history.csv` (below)
is written and flushed every step and holds those rows.

Memory: the buffer is fixed (`BLOCK_ROWS` rows per dataset), and HDF5 sees one resize per dataset per block
or publication instead of one per step (appending row by row grew the coupler by ~20 B per step in
HDF5's own memory; benchmarks/soak.py).

Self-describing: every dataset has a `units` attribute (SI, "1" for dimensionless) and a `description`;
counts are integers and flags booleans. Keys under `static/` are written once, not per step (the
structure's static state, e.g. `static/probes/<name>/displacement`). See docs/CONVENTIONS.md.

`history.csv` beside it holds the same per-step rows for tools without an HDF5 table reader (ParaView's
CSV reader, spreadsheets): a header of `path [units]` (vector components as `path_x`, `path_y`, `path_z`;
`time` first, then the paths in alphabetical order) and one line per step, appended and flushed every step.
"""
from __future__ import annotations

import fnmatch
import os
import shutil
import time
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
BLOCK_ROWS = 1024                 # rows buffered per dataset before they go to the working file
CHUNK_ROWS = 1024
PUBLISH_INTERVAL_S = 1.0
COPY_COST_FACTOR = 20.0          # a publication waits at least this many times the duration of the last one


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
    def __init__(self, path: Path, restart_from: Path | None = None, rows: int = 0,
                 publish_interval_s: float = PUBLISH_INTERVAL_S):
        """A new history, or (restart) the first `rows` rows of `restart_from` continued (the same file or
        another run's). Publishes `path` at once: a new run replaces a previous run's history."""
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.publish_interval_s = float(publish_interval_s)
        self.file = None
        self.csv, self.csv_keys = None, None
        self.rows = rows
        self.buffers: dict[str, np.ndarray] = {}       # key -> (BLOCK_ROWS, ...) rows not yet in the file
        self.buffered: dict[str, int] = {}
        self.next_publish, self.publish_cost_s = 0.0, 0.0
        same = restart_from is not None and Path(restart_from).resolve() == self.path.resolve()
        if same:
            shutil.copyfile(self.path, self.part)     # readers keep the published file until the next publish
        # the working file is this process's alone: no lock needed, none left behind by a crash
        self.file = h5py.File(self.part, "a" if same else "w", locking=False)
        self.file.attrs["format"] = "fsi-cosim history v2: one row per committed step, SI units (attribute units)"
        if restart_from is not None:
            if same:
                datasets = []
                self.file.visititems(lambda name, obj: datasets.append(obj) if isinstance(obj, h5py.Dataset)
                                     else None)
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
            self._rewrite_csv()
        self.publish()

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
                                         dtype=dtype, chunks=(CHUNK_ROWS,) + value.shape)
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
        """Rows of one dataset straight into the working file (after the buffered ones)."""
        values = np.asarray(values)
        if key in self.file:
            d = self.file[key]
            if d.shape[1:] != values.shape[1:]:
                raise ValueError(f"history: {key!r} changed shape from {d.shape[1:]} to {values.shape[1:]}")
        else:
            d = self._create(key, values[0] if len(values) else np.zeros(values.shape[1:]), rows=True)
            if "static/" + key in self.file:               # the static state came first
                d.attrs["static_state"] = "/static/" + key
        n = d.shape[0]
        d.resize(n + len(values), axis=0)
        d[n:] = values.astype(d.dtype)

    def append(self, row: dict[str, np.ndarray]) -> None:
        """One committed step: into the buffer (and history.csv); published on the schedule above."""
        static = {k: v for k, v in row.items() if k.startswith("static/")}
        for key, value in row.items():
            if key in static:
                continue
            value = np.asarray(value)
            buffer = self.buffers.get(key)
            if buffer is None:
                shape = self.file[key].shape[1:] if key in self.file else value.shape
                buffer = self.buffers[key] = np.empty((BLOCK_ROWS,) + shape, dtype=layout(key)[1])
                self.buffered[key] = 0
            if buffer.shape[1:] != value.shape:
                raise ValueError(f"history: {key!r} changed shape from {buffer.shape[1:]} to {value.shape}")
            buffer[self.buffered[key]] = value
            self.buffered[key] += 1
        for key, value in static.items():
            self._write_static(key, value)
        self.rows += 1
        if self.csv is None:
            self._open_csv([k for k in row if k not in static], {k: np.shape(row[k]) for k in row})
        values = [np.ravel(np.asarray(row[k], dtype=float)) if k in row else
                  np.full(int(np.prod(self._shape(k))), np.nan) for k in self.csv_keys]
        self.csv.write(",".join(f"{v:.17g}" for v in np.concatenate(values)) + "\n")
        self.csv.flush()
        if time.monotonic() >= self.next_publish:
            self.publish()
        elif max(self.buffered.values()) == BLOCK_ROWS:
            self._drain()

    def _shape(self, key: str) -> tuple:
        return self.buffers[key].shape[1:] if key in self.buffers else self.file[key].shape[1:]

    def _drain(self) -> None:
        """The buffered rows into the working file (not yet published)."""
        for key, buffer in self.buffers.items():
            if self.buffered[key]:
                self.append_rows(key, buffer[:self.buffered[key]])
                self.buffered[key] = 0

    def publish(self) -> None:
        """Every row so far into `history.h5`: the working file, flushed, copied and renamed into place (an
        OSError names the file)."""
        start = time.monotonic()
        self._drain()
        self.file.flush()
        staging = self.path.with_name(f".{self.path.name}.publishing")
        try:
            shutil.copyfile(self.part, staging)
            os.replace(staging, self.path)
        except OSError as exc:
            staging.unlink(missing_ok=True)          # a full disk: nothing half-written left behind
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from None
        now = time.monotonic()
        self.publish_cost_s = now - start
        self.next_publish = now + max(self.publish_interval_s, COPY_COST_FACTOR * self.publish_cost_s)

    def close(self) -> None:
        """Publish every row: the working file becomes `history.h5` (no copy, so a full disk that took the
        last block keeps the last publication instead)."""
        error = None
        if self.file:
            try:
                self._drain()
                self.file.flush()
            except OSError as exc:
                error = exc
            try:
                self.file.close()
            except OSError as exc:
                error = error or exc
            self.file = None
            if error is None:
                os.replace(self.part, self.path)
            else:
                self.part.unlink(missing_ok=True)
        if self.csv:
            self.csv.close()
            self.csv = None
        if error is not None:
            raise OSError(error.errno, error.strerror or str(error), str(self.path)) from None
