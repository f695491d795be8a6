"""Added mass of a cylinder near a plane wall: the Navier-Stokes added-mass operator against the exact
potential flow and DNV-RP-F105's fit (cases/verification/cylinder_near_wall.yaml, docs/wet_modes.md).

    python benchmarks/verify_wall_added_mass.py [--cells 16] [--gaps 0.1,0.25,0.5,1.0,2.0]

Prints per gap e/D: C_a normal and parallel to the wall, the exact value, the DNV value, and the NS error;
also the wall effect C_a(e)/C_a(far) of both (the ratio removes the box's confinement and most of the
immersed boundary's effective-diameter error, which the raw value carries).
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "verification" / "cylinder_near_wall.yaml"
DIAMETER = 0.1
FAR_GAP = 4.0          # e/D of the reference "far from the wall" position (exact C_a 1.0062)


def exact_added_mass(gap_over_diameter: float) -> float:
    """C_a = 2 sinh^2(alpha) sum csch^2(n alpha) - 1, cosh(alpha) = 1 + 2 e/D (bipolar coordinates)."""
    alpha = math.acosh(1.0 + 2.0 * gap_over_diameter)
    n = np.arange(1, int(60.0 / alpha) + 2)
    return float(2.0 * math.sinh(alpha) ** 2 * np.sum(1.0 / np.sinh(n * alpha) ** 2) - 1.0)


def dnv_added_mass(gap_over_diameter: float) -> float:
    return 0.68 + 1.6 / (1.0 + 5.0 * gap_over_diameter) if gap_over_diameter < 0.8 else 1.0


def operator_added_mass(gap_over_diameter: float, cells_per_diameter: int, box_diameters: float = 12.0):
    """(C_a normal, C_a parallel, statistics) of the navier_stokes operator for the cylinder at gap e/D."""
    from coupler.case import load_case
    from coupler.registry import solver_factory
    from coupler.solver_api import SolverContext

    n = int(round(cells_per_diameter * box_diameters))
    h = DIAMETER / cells_per_diameter
    half = 0.5 * n * h
    y = DIAMETER * (0.5 + gap_over_diameter)
    case = load_case(CASE, [f"fluid.domain.lower=[{-half}, 0.0, 0.0]", f"fluid.domain.upper=[{half}, {n * h}, {2 * h}]",
                            f"fluid.base_cells=[{n}, {n}, 2]",
                            f"structure.geometry.points=[[0.0, {y}, 0.0], [0.0, {y}, {2 * h}]]",
                            f"structure.geometry.element_length={2 * h}"])
    context = SolverContext(case.data, case.dir, None)
    structure = solver_factory("structure", "prescribed")(context)
    fluid = solver_factory("fluid", "navier_stokes")(context)
    fluid.initialize(structure.interface(), structure.initial_kinematics())
    nodes = structure.interface().n_nodes
    accelerations = np.zeros((2, nodes, 6))
    accelerations[0, :, 1] = 1.0                  # normal to the wall
    accelerations[1, :, 0] = 1.0                  # parallel
    loads = fluid.added_mass_loads(accelerations)
    displaced = case["fluid"]["density"] * math.pi * DIAMETER**2 / 4 * 2 * h
    return -loads[0, :, 1].sum() / displaced, -loads[1, :, 0].sum() / displaced, fluid.added_mass_statistics()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=16, help="cells per diameter D/h")
    parser.add_argument("--gaps", default="0.1,0.25,0.5,1.0,2.0", help="e/D values")
    args = parser.parse_args()
    gaps = [float(g) for g in args.gaps.split(",")]
    t0 = time.perf_counter()
    far_normal, far_parallel, _ = operator_added_mass(FAR_GAP, args.cells)
    far_exact = exact_added_mass(FAR_GAP)
    print(f"D/h = {args.cells}, box 12 D x 12 D; reference gap e/D = {FAR_GAP}: NS C_a {far_normal:.4f} normal, "
          f"{far_parallel:.4f} parallel, exact {far_exact:.4f}")
    print("  e/D  C_a normal  C_a parallel   exact     DNV   NS err %  DNV err %  wall effect NS  exact")
    for gap in gaps:
        normal, parallel, stats = operator_added_mass(gap, args.cells)
        exact, dnv = exact_added_mass(gap), dnv_added_mass(gap)
        print(f"{gap:5.2f}  {normal:10.4f}  {parallel:12.4f}  {exact:7.4f}  {dnv:6.4f}  {100 * (normal / exact - 1):+8.2f}  "
              f"{100 * (dnv / exact - 1):+9.2f}  {normal / far_normal:14.4f}  {exact / far_exact:6.4f}")
    print(f"wall time {time.perf_counter() - t0:.1f} s ({stats['cells']} cells, Krylov iterations mean "
          f"{stats['krylov_iterations_mean']:.1f} per right-hand side)")


if __name__ == "__main__":
    main()
