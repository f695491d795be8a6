"""history.h5 is read by other processes (h5py with its default file locking, h5dump) while a real
`fsi run` writes it, every open succeeding and seeing a complete, growing table; and it describes itself:
units on every dataset, integer counts, boolean flags, the static state and the displacement's reference.
history.csv, the same rows for ParaView's CSV reader, grows with it."""
from __future__ import annotations

import json
import shutil
import subprocess
import time

import h5py
import numpy as np
import pytest

from coupler.history import History, layout
from tests.conftest import PYTHON, REPO, clean_env
from tests.outputs.test_paraview_readers import paraview_read

pytestmark = pytest.mark.mpi
CASE = REPO / "cases" / "verification" / "cantilever_strip_theory.yaml"


def row_counts(h: h5py.File) -> set[int]:
    """The number of rows of every per-step dataset (one value when the table is consistent)."""
    counts = set()
    h.visititems(lambda name, obj: counts.add(obj.shape[0]) if isinstance(obj, h5py.Dataset)
                 and not name.startswith("static/") else None)
    return counts


@pytest.mark.skipif(not shutil.which("h5dump"), reason="h5dump (Debian: hdf5-tools) is not installed")
def test_history_is_read_while_the_run_writes_it(tmp_path):
    out = tmp_path / "results"
    # gravity on: the probe's total displacement then includes a static sag, stored under /static;
    # progress every 0.2 s: history.h5 is published as often (coupler/history.py)
    cmd = [PYTHON, "-m", "coupler.cli", "run", str(CASE), "--output", str(out), "--set", "time.end=1.5",
           "--set", "output.postprocess=false", "--set", "structure.gravity=[0.0, -9.81, 0.0]",
           "--set", "output.progress_interval_s=0.2"]
    run = subprocess.Popen(cmd, cwd=tmp_path, env=clean_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    rows_seen, opens, dumps, csv_rows, last_dump = [], 0, [], [], 0.0
    history = out / "history.h5"
    while run.poll() is None:
        time.sleep(0.03)
        if not history.exists():
            continue
        if (out / "history.csv").exists():
            csv_rows.append(len((out / "history.csv").read_text().splitlines()) - 1)     # minus the header
        # h5py's defaults (file locking on, no SWMR): every open must succeed, no retry
        with h5py.File(history, "r") as h:
            opens += 1
            if "time" not in h:                       # published before the first step
                continue
            counts = row_counts(h)
            t = h["time"][:]
        assert len(counts) == 1 and t.size in counts, counts          # every dataset has every row
        assert np.all(np.diff(t) > 0)
        rows_seen.append(t.size)
        if time.monotonic() - last_dump > 0.3:
            last_dump = time.monotonic()
            dumps.append(subprocess.run(["h5dump", "-d", "/time", str(history)], capture_output=True, text=True))
    stdout, stderr = run.communicate()
    assert run.returncode == 0, stderr
    live = [n for n in rows_seen if 0 < n < 300]
    assert len(set(live)) >= 5 and rows_seen == sorted(rows_seen), rows_seen     # it grew while we watched
    assert opens >= 50, opens
    assert len(dumps) >= 5 and all(d.returncode == 0 and 'DATASET "/time"' in d.stdout for d in dumps), \
        [d.stderr for d in dumps if d.returncode]
    assert len(set(n for n in csv_rows if 0 < n < 300)) >= 3 and csv_rows == sorted(csv_rows), csv_rows
    dumped = subprocess.run(["h5dump", "-H", str(history)], capture_output=True, text=True)     # and after it
    assert dumped.returncode == 0 and 'DATASET "time"' in dumped.stdout, dumped.stderr
    assert not (out / "history.h5.part").exists()

    with h5py.File(history, "r") as h:
        names = []
        h.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        for name in names:
            assert h[name].attrs["units"] != "unknown" and h[name].attrs["units"] == layout(name)[0], name
            assert h[name].attrs["description"], name
        assert h["time"].attrs["units"] == "s" and h["probes/tip/displacement"].attrs["units"] == "m"
        assert h["loads/pluck"].attrs["units"] == "N" and h["coupling/residuals/force"].attrs["units"] == "N"
        assert h["coupling/iterations"].dtype.kind == "i" and h["coupling/converged"].dtype == np.bool_
        assert h["coupling/iterations"].shape == (300,) and h["coupling/converged"][:].all()
        static = h["static/probes/tip/displacement"][:]
        assert h["probes/tip/displacement"].attrs["static_state"] == "/static/probes/tip/displacement"
        u = h["probes/tip/displacement"][:]
        t_all, iterations = h["time"][:], h["coupling/iterations"][:]
    (csv,) = paraview_read("csv", out / "history.csv")
    (table,) = csv["steps"][0]
    columns = table["rows"]
    assert np.allclose(columns["time [s]"], t_all) and np.allclose(columns["probes/tip/displacement_y [m]"], u[:, 1])
    assert np.array_equal(columns["coupling/iterations [1]"], iterations)
    assert not any(name.startswith("static/") for name in columns)
    # the static sag dominates the total displacement: the motion oscillates about it
    assert static[1] < -1e-3 and abs(u[:, 1].mean() - static[1]) < 0.05 * abs(static[1])
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert (out / "convergence.png").stat().st_size > 0           # written with the results


def test_fluid_fields_are_written_while_a_reader_holds_them_open(tmp_path):
    from fluid_solver.navier_stokes.fields import FieldWriter

    writer = FieldWriter(tmp_path, [0, 0, 0], [1.0, 1.0, 1.0], (2, 2, 1))
    faces = (np.ones((3, 2, 1)), np.zeros((2, 3, 1)), np.zeros((2, 2, 2)))
    writer.write(0.0, 0, faces, np.zeros((2, 2, 1)))
    # another process holds the file open (h5py's defaults, file locking on), as ParaView showing it does
    holder = subprocess.Popen([PYTHON, "-c", "import sys, h5py; f = h5py.File(sys.argv[1], 'r'); "
                               "print(list(f), flush=True); sys.stdin.read()", str(tmp_path / "fields.h5")],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=clean_env())
    try:
        assert holder.stdout.readline().strip() == "['step_00000000']"
        writer.write(0.5, 1, faces, np.ones((2, 2, 1)))
    finally:
        holder.communicate("", timeout=30)
    with h5py.File(tmp_path / "fields.h5", "r") as f:
        assert sorted(f) == ["step_00000000", "step_00000001"] and f["step_00000001/pressure"][...].min() == 1.0


def test_csv_follows_a_restart(tmp_path):
    def row(k):
        return {"time": np.array(0.1 * k), "coupling/iterations": np.array(k), "coupling/converged": np.array(True),
                "probes/p/displacement": np.array([k, -k, 2.0 * k]), "static/probes/p/displacement": np.ones(3)}

    first = History(tmp_path / "history.h5")
    for k in range(1, 6):
        first.append(row(k))
    first.close()
    lines = (tmp_path / "history.csv").read_text().splitlines()
    assert lines[0] == ("time [s],coupling/converged [1],coupling/iterations [1],probes/p/displacement_x [m],"
                        "probes/p/displacement_y [m],probes/p/displacement_z [m]") and len(lines) == 6
    assert lines[1] == "0.10000000000000001,1,1,1,-1,2"
    other = tmp_path / "other"
    other.mkdir()
    for target in (tmp_path / "history.h5", other / "history.h5"):       # restart in place, and into a copy
        h = History(target, tmp_path / "history.h5", rows=3)
        h.append(row(4))
        h.close()
        table = np.loadtxt(target.with_suffix(".csv"), delimiter=",", skiprows=1)
        assert table.shape == (4, 6) and np.allclose(table[:, 0], [0.1, 0.2, 0.3, 0.4])
        assert np.allclose(table[:, 3:], [[k, -k, 2.0 * k] for k in range(1, 5)])
        with h5py.File(target) as f:
            assert f["time"].shape == (4,) and f["static/probes/p/displacement"].shape == (3,)
