"""`history.h5`: one row per committed step, published for readers while the run writes. Only the coupler
writes it.

Live reading: readers never see a file that is being written. The coupler keeps the new rows in a fixed
block buffer and publishes them: a copy of `history.h5` with the new rows appended is written beside it
(`.history.h5.publishing`) and renamed over it, atomically. It publishes at most every
`publish_interval_s` (1 s, or the progress interval when shorter; and at least 20x the time the last
publication took, so that copying a long history costs the run a few per cent at most), when the buffer
is full, at every checkpoint and at the end of the run, whatever the end. Any reader (`h5py.File(path, "r")` with its
default file locking, h5dump, a notebook) opens a complete HDF5 file, each open a newer one; a reader that
keeps a file open keeps reading the version it opened. (HDF5's SWMR mode was not chosen: with the HDF5 1.10
of Debian 12, h5dump and readers that do not ask for SWMR cannot open a file in SWMR write mode.)
A publication needs room for a second copy of the file for a moment; when a full disk refuses the copy,
the rows are appended in place instead (nothing is lost that fits; a reader opening the file just then
may meet it half-written).

Crashes: a run that fails or is interrupted publishes every committed row. Only a crash of the coupler
process itself (kill -9) leaves `history.h5` up to one publication behind; `history.csv` (below) is
written and flushed every step and holds those rows.

Memory: the buffer is fixed (`BLOCK_ROWS` rows per dataset) and the file is open only while a publication
writes it, so HDF5 holds no state that grows with the run (appending row by row to a file kept open grew
the coupler by ~20 B per step in HDF5's own memory; benchmarks/soak.py).

Self-describing: every dataset has a `units` attribute (SI, "1" for dimensionless) and a `description`;
counts are integers and flags booleans. Keys under `static/` are written once, not per step (the
structure's static state, e.g. `static/probes/<name>/displacement`). See docs/CONVENTIONS.md.

`history.csv` beside it holds the same per-step rows for tools without an HDF5 table reader (ParaView's
CSV reader, spreadsheets): a header of `path [units]` (vector components as `path_x`, `path_y`, `path_z`;
`time` first, then the paths in alphabetical order) and one line per step, appended and flushed every step.
"""
from __future__ import annotations

import contextlib
import errno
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
    ("fluid/immersed_boundary/slip", "m/s", "f8", "max |U_body - J u| over the points after the step "
     "(forcing projection; direct: after the last forcing iteration, before the projection)"),
    ("fluid/immersed_boundary/projection_iterations", "1", "i8", "Krylov iterations of the IB projection"),
    ("fluid/immersed_boundary/constraint_residual", "1", "f8", "IB projection: the constraint's residual "
     "after the step, relative to the points' velocity scale (patch means, weighted RMS)"),
    ("fluid/immersed_boundary/operator_builds", "1", "i8", "immersed-boundary operator builds so far"),
]
UNKNOWN = ("unknown", "f8", "")
BLOCK_ROWS = 1024                 # rows buffered per dataset: a full buffer is published
CHUNK_ROWS = 256                  # small files for short runs (a full disk takes most of them)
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
        self.staging = self.path.with_name(f".{self.path.name}.publishing")
        self.publish_interval_s = float(publish_interval_s)
        self.csv, self.csv_keys = None, None
        self.rows = rows
        self.shapes: dict[str, tuple] = {}             # per-step datasets: key -> shape of one row
        self.buffers: dict[str, np.ndarray] = {}       # key -> (BLOCK_ROWS, ...) rows not yet published
        self.buffered: dict[str, int] = {}
        self.statics: dict[str, np.ndarray] = {}       # static/ values not yet published
        self.published = False
        self.next_publish = 0.0
        if restart_from is None:
            self.publish()
            return
        same = Path(restart_from).resolve() == self.path.resolve()
        with self._staged(copy=same) as f:
            if same:
                for d in _datasets(f):
                    if not d.name.startswith("/static/"):
                        d.resize(min(rows, d.shape[0]), axis=0)
            else:
                with h5py.File(restart_from, "r") as source:
                    for d in _datasets(source):
                        name = d.name[1:]
                        if name.startswith("static/"):
                            self._write_static(f, name, d[...])
                        else:
                            self._append_rows(f, name, d[:rows])
            self._rewrite_csv(f)
        self.published = True

    def _rewrite_csv(self, f: h5py.File) -> None:
        """history.csv from the HDF5 rows (after a restart truncated or copied them)."""
        keys = [d.name[1:] for d in _datasets(f) if not d.name.startswith("/static/")]
        self.shapes.update({k: f[k].shape[1:] for k in keys})
        if not keys:
            return
        self._open_csv(keys)
        n = min(f[k].shape[0] for k in keys)
        if n:
            table = np.hstack([f[k][:n].reshape(n, -1).astype(float) for k in self.csv_keys])
            np.savetxt(self.csv, table, delimiter=",", fmt="%.17g")
        self.csv.flush()

    def _open_csv(self, keys) -> None:
        self.csv_keys = sorted(keys, key=lambda k: (k != "time", k))      # the same order after a restart
        self.csv = open(self.path.with_suffix(".csv"), "w", buffering=1 << 16)
        self.csv.write(",".join(c for k in self.csv_keys for c in csv_columns(k, self.shapes[k])) + "\n")

    @staticmethod
    def _create(f: h5py.File, key: str, value: np.ndarray, rows: bool) -> h5py.Dataset:
        units, dtype, description = layout(key)
        if rows:
            d = f.create_dataset(key, shape=(0,) + value.shape, maxshape=(None,) + value.shape, dtype=dtype,
                                 chunks=(CHUNK_ROWS,) + value.shape)
            if "static/" + key in f:                       # the static state came first
                d.attrs["static_state"] = "/static/" + key
        else:
            d = f.create_dataset(key, data=value.astype(dtype))
        d.attrs["units"] = units
        d.attrs["description"] = description
        return d

    def _write_static(self, f: h5py.File, key: str, value: np.ndarray) -> None:
        if key in f:
            return
        self._create(f, key, np.asarray(value), rows=False)
        row_key = key[len("static/"):]
        if row_key in f:
            f[row_key].attrs["static_state"] = "/" + key

    def _append_rows(self, f: h5py.File, key: str, values: np.ndarray) -> None:
        values = np.asarray(values)
        d = f[key] if key in f else self._create(f, key, np.zeros(values.shape[1:]), rows=True)
        n = d.shape[0]
        d.resize(n + len(values), axis=0)
        d[n:] = values.astype(d.dtype)

    def append(self, row: dict[str, np.ndarray]) -> None:
        """One committed step: into the buffer and history.csv; published on the schedule above."""
        static = {k: v for k, v in row.items() if k.startswith("static/")}
        for key, value in row.items():
            if key in static:
                continue
            value = np.asarray(value)
            shape = self.shapes.setdefault(key, value.shape)
            if shape != value.shape:
                raise ValueError(f"history: {key!r} changed shape from {shape} to {value.shape}")
            if key not in self.buffers:
                self.buffers[key] = np.empty((BLOCK_ROWS,) + shape, dtype=layout(key)[1])
                self.buffered[key] = 0
            self.buffers[key][self.buffered[key]] = value
            self.buffered[key] += 1
        self.statics.update(static)
        self.rows += 1
        if self.csv is None:
            self._open_csv([k for k in row if k not in static])
        values = [np.ravel(np.asarray(row[k], dtype=float)) if k in row else
                  np.full(int(np.prod(self.shapes[k])), np.nan) for k in self.csv_keys]
        self.csv.write(",".join(f"{v:.17g}" for v in np.concatenate(values)) + "\n")
        self.csv.flush()
        if time.monotonic() >= self.next_publish or max(self.buffered.values()) == BLOCK_ROWS:
            self.publish()

    @contextlib.contextmanager
    def _staged(self, copy: bool):
        """The next version of the file, open for writing: a copy of the published one (or a new one),
        renamed over it when the block ends. An OSError names the file; nothing half-written is left."""
        try:
            if copy:
                shutil.copyfile(self.path, self.staging)
            # this process's own file until the rename: no lock needed, none left behind by a crash
            with h5py.File(self.staging, "a" if copy else "w", locking=False) as f:
                if not copy:
                    f.attrs["format"] = ("fsi-cosim history v2: one row per committed step, SI units "
                                         "(attribute units)")
                yield f
            os.replace(self.staging, self.path)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from None
        finally:
            try:
                self.staging.unlink(missing_ok=True)      # after a failure: nothing half-written left
            except OSError:
                pass

    def _write_buffered(self, f: h5py.File) -> None:
        for key, value in self.statics.items():
            self._write_static(f, key, value)
        for key, buffer in self.buffers.items():
            if self.buffered[key] or key not in f:
                self._append_rows(f, key, buffer[:self.buffered[key]])

    def _clear_buffers(self) -> None:
        self.statics.clear()
        for key in self.buffered:
            self.buffered[key] = 0

    def publish(self) -> None:
        """Every row so far into `history.h5` (module text). A disk too full for the copy gets the rows
        appended in place instead (as much as fits; a live reader may then meet a half-written file)."""
        start = time.monotonic()
        try:
            with self._staged(copy=self.published) as f:
                self._write_buffered(f)
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not self.published:
                raise
            try:
                with h5py.File(self.path, "a", locking=False) as f:
                    self._write_buffered(f)
            except OSError as again:
                raise OSError(again.errno, again.strerror or str(again), str(self.path)) from None
        self.published = True
        self._clear_buffers()
        now = time.monotonic()
        self.next_publish = now + max(self.publish_interval_s, COPY_COST_FACTOR * (now - start))

    def close(self) -> None:
        """The last publication."""
        try:
            if self.csv is not None or self.statics:
                self.publish()
        finally:
            if self.csv:
                self.csv.close()
                self.csv = None


def _datasets(f: h5py.File) -> list[h5py.Dataset]:
    out = []
    f.visititems(lambda name, obj: out.append(obj) if isinstance(obj, h5py.Dataset) else None)
    return out
