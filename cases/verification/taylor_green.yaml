# Verification: quasi-2D Taylor-Green vortex (docs/references.md §6 "Fluid"), periodic box [0, 2 pi]^2 x one cell.
# u = -U cos x sin y e^(-2 nu t), v = U sin x cos y e^(-2 nu t), U = 1 m/s, k = 1 1/m, nu = 0.05 m^2/s;
# kinetic energy decays as e^(-0.2 t). Library-level checks: tests/fluid/test_taylor_green.py.
case: taylor_green
time: {dt: 0.0125, end: 1.0}
coupling: {scheme: explicit}
fluid:
  solver: navier_stokes
  ranks: 1
  density: 1.0                  # kg/m3
  viscosity: 0.05               # Pa s  (nu = 0.05 m2/s)
  domain: {lower: [0.0, 0.0, 0.0], upper: [6.283185307179586, 6.283185307179586, 0.19634954084936207]}
  base_cells: [32, 32, 1]
  boundaries: {x_min: periodic, x_max: periodic, y_min: periodic, y_max: periodic, z_min: periodic, z_max: periodic}
  refinement: {levels: 0}
  advection: barton
  initial_condition: {type: taylor_green, amplitude: 1.0, wavenumber: 1.0}
  linear_solvers: {pressure: "-ksp_type cg -pc_type gamg -ksp_rtol 1e-10"}
  probes:
    - {name: quarter, point: [1.5707963267948966, 0.7853981633974483, 0.09817477042468103]}
structure: {solver: none}
output: {dir: results/taylor_green, fields_interval: 20}
