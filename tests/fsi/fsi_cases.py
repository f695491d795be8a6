"""Small immersed-boundary set-ups shared by the tests and the verification scripts (plain dicts of case
sections, and an in-process driver for a prescribed motion)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def oscillating_cylinder_fluid(cells_per_diameter: int, box_diameters: float = 8.0, diameter: float = 1.0,
                               beta: float = 20.0, frequency: float = 1.0, density: float = 1000.0,
                               faces: str = "slip", **ib) -> dict:
    """Fluid section: quasi-2D cylinder of diameter D along z at the centre of a square box of side
    box_diameters D, one period in z of 2 cells (z periodic), Stokes number beta = D^2 f / nu."""
    n = int(round(cells_per_diameter * box_diameters))
    h = diameter / cells_per_diameter
    half = 0.5 * box_diameters * diameter
    nu = diameter**2 * frequency / beta
    face = {"type": faces} if faces != "outflow" else "outflow"
    return {
        "solver": "navier_stokes", "ranks": 1, "density": density, "viscosity": nu * density,
        "domain": {"lower": [-half, -half, 0.0], "upper": [half, half, 2 * h]},
        "base_cells": [n, n, 2],
        "boundaries": {"x_min": face, "x_max": face, "y_min": face, "y_max": face,
                       "z_min": "periodic", "z_max": "periodic"},
        "immersed_boundary": dict({"forcing_iterations": 3, "kernel": "roma3", "retraction": 0.3}, **ib),
    }


#: --set overrides for the first wave's immersed boundary: multi-direct forcing after the viscous step
DIRECT_FORCING = ["fluid.immersed_boundary.forcing=direct", "fluid.immersed_boundary.forcing_iterations=10",
                  "fluid.immersed_boundary.retraction=0.3", "fluid.immersed_boundary.viscous_forcing=explicit"]


def run_prescribed(participant, structure, steps: int, dt: float, initialize: bool = True):
    """Drive a fluid participant with a prescribed structure, one solve per step; returns times (n,) and
    total forces (n, 3) [N]. initialize False: the caller has initialised the participant."""
    if initialize:
        participant.initialize(structure.interface(), structure.initial_kinematics())
    times, forces = [], []
    for step in range(steps):
        t = step * dt
        participant.begin_step(t, dt)
        structure.begin_step(t, dt)
        kin = structure.solve(None)
        loads = participant.solve(kin)
        participant.commit()
        structure.commit()
        times.append(t + dt)
        forces.append(loads[:, 0:3].sum(axis=0))
    return np.asarray(times), np.asarray(forces)


def cylinder_overrides(cells_per_diameter: int, steps_per_period: int, box_diameters: float = 8.0,
                       periods: float = 3.0, diameter: float = 0.02, frequency: float = 0.05) -> list[str]:
    """--set overrides of cases/verification/oscillating_cylinder.yaml for another resolution: D/h, steps
    per period, box size in diameters (z: 2 cells of h, spanned by the cylinder)."""
    h = diameter / cells_per_diameter
    n = int(round(cells_per_diameter * box_diameters))
    half = 0.5 * n * h
    period = 1.0 / frequency
    return [f"fluid.domain.lower=[{-half}, {-half}, 0.0]", f"fluid.domain.upper=[{half}, {half}, {2 * h}]",
            f"fluid.base_cells=[{n}, {n}, 2]", f"structure.geometry.points=[[0, 0, 0], [0, 0, {2 * h}]]",
            f"structure.geometry.element_length={2 * h}", f"time.dt={period / steps_per_period}",
            f"time.end={periods * period}"]


def refined_overrides(cells_per_diameter: int, levels: int = 1, buffer_cells: int = 4,
                      regrid_interval: int = 10, vorticity_fraction: float | None = None) -> list[str]:
    """--set overrides (after `cylinder_overrides`) for refinement around the cylinder: the same finest
    spacing D/h from a base 2^levels times coarser, one base cell thick in z (vorticity_fraction None: the
    default)."""
    n = cells_per_diameter * 8 // 2 ** levels
    fraction = "" if vorticity_fraction is None else f", vorticity_fraction: {vorticity_fraction}"
    return [f"fluid.base_cells=[{n}, {n}, 1]",
            f"fluid.refinement={{levels: {levels}, buffer_cells: {buffer_cells}, regrid_interval: {regrid_interval}"
            f"{fraction}}}"]


def layer_overrides(cells_per_diameter: int, levels: int, thickness_cells: int, buffer_cells: int = 4,
                    diameter: float = 0.02, box_diameters: float = 8.0) -> list[str]:
    """--set overrides (after `cylinder_overrides`) for a quasi-2D grid `thickness_cells` finest cells thick
    in z (a power of 2, at least 2^levels): uniform (levels 0) or refined from a base 2^levels times
    coarser, so that uniform and refined runs span the same z and the finest cells are cubes."""
    h = diameter / cells_per_diameter
    n = int(round(cells_per_diameter * box_diameters)) // 2 ** levels
    nz = thickness_cells // 2 ** levels
    if nz < 1 or nz * 2 ** levels != thickness_cells:
        raise ValueError(f"{thickness_cells} finest cells in z is not a multiple of 2^{levels}")
    z, half = thickness_cells * h, 0.5 * box_diameters * diameter
    out = [f"fluid.domain.upper=[{half}, {half}, {z}]", f"fluid.base_cells=[{n}, {n}, {nz}]",
           f"structure.geometry.points=[[0, 0, 0], [0, 0, {z}]]", f"structure.geometry.element_length={z}"]
    if levels:
        out.append(f"fluid.refinement={{levels: {levels}, buffer_cells: {buffer_cells}}}")
    return out


ROOT = Path(__file__).resolve().parents[2]


def cylinder_case(cells_per_diameter: int, steps_per_period: int, box_diameters: float = 8.0, extra=()):
    """(case, prescribed structure) of cases/verification/oscillating_cylinder.yaml at another resolution."""
    from coupler.case import load_case
    from structure_solver.standins.prescribed import PrescribedMotion

    case = load_case(ROOT / "cases" / "verification" / "oscillating_cylinder.yaml",
                     cylinder_overrides(cells_per_diameter, steps_per_period, box_diameters) + list(extra))
    s = case["structure"]
    structure = PrescribedMotion(s["geometry"]["points"], s["geometry"]["element_length"],
                                 s["section"]["outer_diameter"], s["motion"]["amplitude"], s["motion"]["frequency"])
    return case, structure


def cylinder_participant(cells_per_diameter: int, extra=(), steps_per_period: int = 100,
                         box_diameters: float = 8.0):
    """(case, prescribed structure, immersed Navier-Stokes participant) of the oscillating-cylinder case."""
    from fluid_solver.navier_stokes.participant import NavierStokesParticipant

    case, structure = cylinder_case(cells_per_diameter, steps_per_period, box_diameters, extra=extra)
    return case, structure, NavierStokesParticipant(case["fluid"], case_dir=ROOT)


def coupled_iteration_benchmark():
    """benchmarks/spool_coupled_iteration.py as a module (its parser of the coupled run's iteration log)."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "spool_coupled_iteration.py"
    spec = importlib.util.spec_from_file_location("spool_coupled_iteration", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
