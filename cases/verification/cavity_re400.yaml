# Verification: lid-driven cavity at Re = 400 (Ghia, Ghia & Shin 1982; docs/references.md §6 "Fluid"), quasi-2D.
# Unit square, lid y_max at 1 m/s, rho = 1 kg/m3, mu = 1/400 Pa s. The probes are Ghia's centre-line points;
# at steady state compare fluid/probes/u_*/velocity[0] and v_*/velocity[1] in history.h5 with docs/references.md §6.
# Library-level check of the same configuration: tests/fluid/test_cavity.py (40^2 cells).
case: cavity_re400
time: {dt: 0.02, end: 40.0}
coupling: {scheme: explicit}
fluid:
  solver: navier_stokes
  ranks: 1
  density: 1.0                  # kg/m3
  viscosity: 0.0025           # Pa s
  domain: {lower: [0.0, 0.0, 0.0], upper: [1.0, 1.0, 0.025]}
  base_cells: [40, 40, 1]
  boundaries:
    x_min: wall
    x_max: wall
    y_min: wall
    y_max: {type: wall, velocity: [1.0, 0.0, 0.0]}
    z_min: periodic
    z_max: periodic
  refinement: {levels: 0}
  advection: barton
  initial_condition: {type: rest}
  linear_solvers: {pressure: "-ksp_type cg -pc_type gamg -ksp_rtol 1e-10", velocity: "-ksp_type cg -pc_type jacobi"}
  probes:
    - {name: u_0.9766, point: [0.5, 0.9766, 0.0125]}
    - {name: u_0.5, point: [0.5, 0.5, 0.0125]}
    - {name: u_0.1719, point: [0.5, 0.1719, 0.0125]}
    - {name: v_0.2344, point: [0.2344, 0.5, 0.0125]}
    - {name: v_0.8047, point: [0.8047, 0.5, 0.0125]}
structure: {solver: none}
output: {dir: results/cavity_re400, fields_interval: 250}
