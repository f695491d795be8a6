"""Time per coupling iteration of the timoshenko structure: one `solve` call (assembly and the one-off
factorisation excluded; the factorisation is reused across iterations and steps of the same dt).

    cd /work/main && OMP_NUM_THREADS=1 PYTHONPATH=. nice -n 10 python3 benchmarks/structure_step.py

Prints, for the seed spool (cases/spool_pluck.yaml) and for a 10 000-element 3D frame (a lattice tower of the
same pipe): DOFs, assembly time, first-solve time (includes the factorisation), and the mean time of a solve
with the factorisation reused, for each integrator that applies.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from coupler.solver_api import SolverContext  # noqa: E402
from structure_solver.timoshenko.integrators import GeneralizedAlpha, Newmark  # noqa: E402
from structure_solver.timoshenko.model import Beam  # noqa: E402
from structure_solver.timoshenko.participant import build  # noqa: E402
from structure_solver.timoshenko.section import PipeSection  # noqa: E402


def time_solves(solver, dt: float, repeats: int) -> tuple[float, float]:
    """(first solve [s] incl. factorisation, mean later solve [s]) through the participant API."""
    loads = np.zeros((solver.beam.n_nodes, 6))
    solver.begin_step(0.0, dt)
    t0 = time.perf_counter()
    solver.solve(loads)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(repeats):
        loads[:, 1] = 1e-3 * i          # different loads each iteration, same saved state
        solver.solve(loads)
    return first, (time.perf_counter() - t0) / repeats


def spool() -> None:
    case = yaml.safe_load((ROOT / "cases" / "spool_pluck.yaml").read_text())
    dt = case["time"]["dt"]
    for name in ("newmark", "generalized_alpha", "modal_rkf45"):
        case["structure"]["integrator"] = name
        case["structure"]["modes"] = 0
        t0 = time.perf_counter()
        solver = build(SolverContext(case, ROOT / "cases", None))
        setup = time.perf_counter() - t0
        first, mean = time_solves(solver, dt, 200)
        print(f"spool  {name:18s} dofs {solver.beam.ndof:6d}  setup {setup * 1e3:8.1f} ms  "
              f"first solve {first * 1e3:7.2f} ms  solve {mean * 1e6:8.1f} us/iteration")


def tower(levels: int = 179) -> Beam:
    """Lattice tower of the spool's pipe: 4 corner legs, 2 m x 2 m bays 2 m high, each bay with 4 horizontals
    and 4 face diagonals, elements of ~0.5 m: 56 elements per bay, 179 bays = 10 024 elements."""
    side, bay, h = 2.0, 2.0, 0.5
    corners = np.array([[0, 0], [side, 0], [side, side], [0, side]], float)
    nodes, elements = [], []

    def add_line(a, b):
        n = int(round(np.linalg.norm(b - a) / h)) or 1
        ids = []
        for k in range(n + 1):
            p = a + (b - a) * k / n
            key = tuple(np.round(p, 9))
            if key not in index:
                index[key] = len(nodes)
                nodes.append(p)
            ids.append(index[key])
        elements.extend(zip(ids[:-1], ids[1:]))

    index = {}
    for lev in range(levels):
        y0, y1 = lev * bay, (lev + 1) * bay
        for c in range(4):
            a, b = corners[c], corners[(c + 1) % 4]
            add_line(np.array([a[0], y0, a[1]]), np.array([a[0], y1, a[1]]))          # leg
            add_line(np.array([a[0], y1, a[1]]), np.array([b[0], y1, b[1]]))          # horizontal
            add_line(np.array([a[0], y0, a[1]]), np.array([b[0], y1, b[1]]))          # diagonal
    section = PipeSection(2.07e11, 0.29, 7850.0, 0.27305, 0.23017)
    beam = Beam(np.array(nodes), np.array(elements), section, gravity=(0, -9.81, 0), rayleigh=(1e-3, 1e-7))
    for c in corners:
        beam.add_support(index[(c[0], 0.0, c[1])], 1e10, 1e10)
    return beam


def frame() -> None:
    t0 = time.perf_counter()
    beam = tower()
    mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    beam.assemble()
    assembly = time.perf_counter() - t0
    print(f"frame  {beam.elements.shape[0]} elements, {beam.ndof} dofs: mesh {mesh:.2f} s, vectorised assembly "
          f"{assembly * 1e3:.0f} ms")
    u0 = beam.static_displacement
    for cls in (Newmark, GeneralizedAlpha):
        integ = cls(beam.M, beam.C, beam.K)
        s = integ.initial_state(u0, np.zeros_like(u0), beam.W)
        t0 = time.perf_counter()
        integ.step(s, 0.005, beam.W)
        first = time.perf_counter() - t0
        repeats = 50
        t0 = time.perf_counter()
        for i in range(repeats):
            integ.step(s, 0.005, beam.W * (1 + 1e-3 * i))
        mean = (time.perf_counter() - t0) / repeats
        print(f"frame  {cls.__name__:18s} first solve {first * 1e3:8.1f} ms (factorisation)  "
              f"solve {mean * 1e3:7.2f} ms/iteration  ({mean / beam.ndof * 1e9:.0f} ns per DOF)")


if __name__ == "__main__":
    spool()
    frame()
