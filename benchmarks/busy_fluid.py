"""A compute-bound fluid stand-in for benchmarks: every `solve` does a fixed amount of dense linear algebra
(like a fluid step would keep its core busy) and returns zero loads. Run as a fluid participant:

    mpiexec ... : -n 2 python benchmarks/busy_fluid.py CASE : ...

or call `work(repetitions)` in a plain process to time it solo."""
from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from coupler.solver_api import FluidSolver  # noqa: E402

SIZE = 160
REPETITIONS = int(os.environ.get("FSI_BUSY_REPETITIONS", "640"))   # ~150 ms per solve here
_A = np.random.default_rng(0).normal(size=(SIZE, SIZE)) / SIZE


def work(repetitions: int = REPETITIONS) -> float:
    x = np.eye(SIZE)
    for _ in range(repetitions):
        x = np.tanh(_A @ x)
    return float(x[0, 0])


class BusyFluid(FluidSolver):
    """Like a real parallel fluid, the ranks meet once per solve (the loads reduction), so they work in step."""

    def __init__(self, comm=None):
        self.comm = comm
        self.solve_wall_s = 0.0     # time inside solve: the fluid's own work, without the coupling hand-offs

    def initialize(self, interface, kinematics):
        self.n = interface.n_nodes

    def solve(self, kinematics):
        t0 = time.perf_counter()
        checksum = work()
        if self.comm is not None:
            self.comm.allreduce(checksum)
        self.solve_wall_s += time.perf_counter() - t0
        return np.zeros((self.n, 6))

    def finalize(self, status):
        return {"solve_wall_s": round(self.solve_wall_s, 4)}

    def commit(self):
        return {}


if __name__ == "__main__":
    if sys.argv[1:2] == ["--solo"]:          # the same work alone, for the solo reference time
        for _ in range(int(sys.argv[2])):
            work()
        sys.exit(0)
    from coupler.participant import main

    sys.exit(main("fluid", factory=lambda context: BusyFluid(context.comm)))
