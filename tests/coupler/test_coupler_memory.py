"""The coupler's memory does not grow with the number of steps (issue 16: it grew by 36 B per step). The
real `Run` loop, in one process: the two solver groups are loopback channels that call the stand-in solver
objects directly, and history.h5 is a stub that counts rows (h5py's memory is C memory, which tracemalloc does
not see; benchmarks/soak.py measures every process's resident memory over 1e5 steps of a real MPMD run)."""
from __future__ import annotations

import tracemalloc
from collections import deque

from coupler import protocol, registry
from coupler.case import load_case
from coupler.runner import Run
from coupler.solver_api import InterfaceDescription, SolverContext
from tests.conftest import OSCILLATOR_CASE


class LoopbackChannel:
    """The coupler's side of a channel whose one remote rank is a solver object in this process."""

    remote_size, doorbell_reaches_all, pending_sends, remote_doorbells = 1, False, (), None

    def __init__(self, role, solver):
        self.role, self.solver, self.replies = role, solver, deque()
        if role == "structure":
            header, arrays = solver.interface().to_arrays()
            arrays["kinematics"] = solver.initial_kinematics()
            self.reply("interface", header, arrays)

    def reply(self, kind, header=None, arrays=None):
        self.replies.append(protocol.Message(kind, dict(header or {}), dict(arrays or {}), 0))

    def reap(self):
        return False

    def poll(self, source=None):
        return self.replies.popleft() if self.replies else None

    def post(self, rank, kind, header=None, arrays=None):
        s, header, arrays = self.solver, header or {}, arrays or {}
        if kind == "interface":
            kinematics = arrays.pop("kinematics")
            s.initialize(InterfaceDescription.from_arrays(header, arrays), kinematics)
            self.reply("ready")
        elif kind == "begin":
            s.begin_step(header["t"], header["dt"])
        elif kind == "solve":
            out = "loads" if self.role == "fluid" else "kinematics"
            self.reply(out, {}, {out: s.solve(arrays["loads" if out == "kinematics" else "kinematics"])})
        elif kind == "commit":
            self.reply("records", {}, s.commit() or {})
        elif kind == "finish":
            self.reply("finished", {"summary": {}})


class Loopback:
    def __init__(self, case, results):
        context = SolverContext(case.data, case.dir, results)
        self.channels = {role: LoopbackChannel(role, registry.solver_factory(role, case[role]["solver"])(context))
                         for role in ("structure", "fluid")}
        self.sizes = {"coupler": 1, "fluid": 1, "structure": 1}


class CountingHistory:
    def __init__(self, path, restart_from=None, rows=0, publish_interval_s=1.0):
        self.rows = rows

    def append(self, row):
        self.rows += 1

    def publish(self):
        pass

    def close(self):
        pass


def held_after(write_case, tmp_path, steps) -> int:
    case = load_case(write_case(OSCILLATOR_CASE), [f"time.end={steps * 0.005}", "output.progress_interval_s=1000"])
    results = tmp_path / f"run{steps}"
    results.mkdir()
    tracemalloc.start()
    run = Run(case, results, Loopback(case, results))
    run.execute()
    held = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    run.close()
    assert run.steps_done == steps and run.its_count == steps
    return held


def test_coupler_memory_is_flat_in_the_number_of_steps(write_case, tmp_path, monkeypatch):
    monkeypatch.setattr("coupler.runner.History", CountingHistory)
    held_after(write_case, tmp_path, 50)          # warm-up: imports and first-use caches of the process
    short, long = held_after(write_case, tmp_path, 100), held_after(write_case, tmp_path, 700)
    per_step = (long - short) / 600
    # everything per run (solvers, scheme, log) is in both runs; measured 0.5 B per step (a few hundred bytes
    # of allocator noise); a per-step list of one small int, as before, measures 9.2 B per step
    assert per_step < 2.0, per_step
