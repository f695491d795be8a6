"""The immersed boundary on a refined grid (issue: mesh refinement): the oscillating cylinder with refinement
around the body against the uniform grid of the same finest spacing, and a body moving across regrids."""
from __future__ import annotations

import numpy as np

from fsi_cases import cylinder_participant as _cylinder
from fsi_cases import refined_overrides as refined
from fsi_cases import run_prescribed
from stokes_reference import fit_force


def test_refined_cylinder_gives_the_uniform_grids_added_mass_and_damping():
    # beta = 20, KC = 0.063, 8 D box, D/h = 16 on the finest level, 50 steps per period (the comparison is at
    # equal dt; the IB projection holds the forces at any nu dt/h^2, docs/fsi.md); 2 periods, fit over the
    # second. Measured: uniform 128 x 128 x 2 (32768 cells): C_a 1.48947, damping 0.54497; one level around
    # the body from a 64 x 64 x 1 base (5468 leaf cells, 16.7 %): C_a 1.48966 (+0.013 %), damping 0.54514
    # (+0.032 %). The bound: within 1 % using <= 25 % of the cells (wall time:
    # benchmarks/amr_cylinder.py).
    results = {}
    for name, extra in (("uniform", []), ("refined", refined(16))):
        case, structure, fluid = _cylinder(16, extra, steps_per_period=50)
        t, F = run_prescribed(fluid, structure, 100, case["time"]["dt"])
        L = case["structure"]["geometry"]["points"][1][2]
        results[name] = fit_force(t, F[:, 0], 2.0e-4, 0.05, 1000.0, 0.02, L)
        s = fluid.solver
        cells = s.discretisation.cell_counts()["cells"]
        results[name] += (cells,)
        if name == "refined":
            counts = s.discretisation.cell_counts()
            assert counts["levels"] == 1 and counts["cells_uniform_equivalent"] == 32768
            assert fluid.body.operators.shapes[0] == s.discretisation.face_shape(0)      # forced on the finest faces
    (ca_u, c_u, n_u), (ca_r, c_r, n_r) = results["uniform"], results["refined"]
    assert abs(ca_r / ca_u - 1.0) < 0.01 and abs(c_r / c_u - 1.0) < 0.01, results
    assert n_r <= 0.25 * n_u, results


def test_force_on_a_body_moving_across_regrids_has_no_jumps():
    # KC = pi (amplitude D / 2): the body travels 8 finest cells each way; regrid every 4 steps (or after
    # 1.5 cells of travel) with a buffer of 3 cells and the surface band only (no vorticity band, which
    # would keep the whole swept region refined), so the boxes follow it: 13 new grids, 6 in the second
    # period. Over the second period the largest second difference of the force at the steps right after a
    # regrid is 2.76e-7 N, at the other steps 4.00e-7 N (the IB's own step-to-step variation as points cross
    # cells). Asserted: within 25 % of the other steps' largest, and no regrid jump above the largest
    # step-to-step change.
    case, structure, fluid = _cylinder(8, refined(8, buffer_cells=3, regrid_interval=4, vorticity_fraction=0)
                                       + ["structure.motion.amplitude=[0.01, 0, 0]"])
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    dt = case["time"]["dt"]
    force, regrids = [], []
    for step in range(200):
        fluid.begin_step(step * dt, dt)
        structure.begin_step(step * dt, dt)
        loads = fluid.solve(structure.solve(None))
        fluid.commit()
        structure.commit()
        force.append(loads[:, 0].sum())
        regrids.append(fluid.solver.regrids)
        assert fluid.solver.max_divergence() < 1e-9 * 0.01 * 2 * np.pi * 0.05 / (0.02 / 8)
    force, regrids = np.asarray(force), np.asarray(regrids)
    new_grid = np.nonzero(np.diff(regrids) > 0)[0] + 1          # first step on a new hierarchy
    late = new_grid[(new_grid >= 100) & (new_grid < 198)]
    assert regrids[-1] >= 10 and late.size >= 5, regrids[-1]
    d2 = np.abs(np.diff(force, 2))                               # d2[j] is centred on step j + 1
    steps = np.arange(100, 198)
    at_regrid = np.isin(steps, np.concatenate([late, late - 1]))
    assert d2[steps[at_regrid] - 1].max() <= 1.25 * d2[steps[~at_regrid] - 1].max(), (
        d2[steps[at_regrid] - 1].max(), d2[steps[~at_regrid] - 1].max())
    jumps = np.abs(force[late] - force[late - 1])
    assert jumps.max() <= np.abs(np.diff(force[100:])).max()


def test_regrid_follows_the_body_when_it_moves_a_fraction_of_the_buffer():
    # regrid_interval far beyond the run: every regrid comes from the motion trigger (0.5 x 3 finest cells)
    case, structure, fluid = _cylinder(8, refined(8, buffer_cells=3, regrid_interval=1000)
                                       + ["structure.motion.amplitude=[0.01, 0, 0]"])
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    dt = case["time"]["dt"]
    h = 0.02 / 8
    for step in range(30):
        fluid.begin_step(step * dt, dt)
        structure.begin_step(step * dt, dt)
        fluid.solve(structure.solve(None))
        fluid.commit()
        structure.commit()
        moved = np.max(np.abs(fluid.body.positions - fluid.solver.discretisation.points))
        assert moved <= 1.5 * h + 0.26 * h         # at most one step past the trigger: A w dt = 0.251 h
    assert fluid.solver.regrids >= 2
