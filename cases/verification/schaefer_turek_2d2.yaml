# Verification: Schaefer & Turek (1996) benchmark 2D-2, a fixed cylinder in a channel at Re = 100
# (docs/references.md §6 "Fluid"): channel 2.2 x 0.41 m, cylinder D = 0.1 m at (0.2, 0.2), parabolic inflow
# U_max = 1.5 m/s (mean 1.0), nu = 1e-3 m^2/s, Re = U_mean D / nu = 100. Reference: Strouhal number
# St = f D / U_mean in 0.2950-0.3050 (f: lift frequency), pressure drop 2.46-2.50 Pa.
# Quasi-2D: z periodic over 2 cells, spanned by the cylinder (structure `prescribed`, zero amplitude).
# Inflow: the `inflow` face is given the mean velocity 1.0 m/s; `inlet_profile` puts the parabola on the
# inflow faces and forces it every step in an entrance zone x in [-0.055, 0)
# (fluid_solver/navier_stokes/inlet.py); the benchmark's channel starts at x = 0.
# Grid: h = 0.41/64 = 6.406e-3 m (D/h = 15.6), 352 x 64 x 2 cells, x from -0.0550 to 2.2 m.
# dt = 1.5e-3 s (CFL ~0.5 near the cylinder); 8 s: shedding is established after ~3 s.
# Analysis: benchmarks/verify_schaefer_turek.py (lift frequency from /interface/force_total[:, 1]).
case: schaefer_turek_2d2
time: {dt: 1.5e-3, end: 8.0}
coupling:
  scheme: explicit
  convergence:
    - {data: force, relative: 1.0e-4}
fluid:
  solver: navier_stokes
  ranks: 1
  density: 1.0
  viscosity: 1.0e-3
  domain: {lower: [-0.0550, 0.0, 0.0], upper: [2.2, 0.41, 0.0128125]}
  base_cells: [352, 64, 2]
  boundaries:
    x_min: {type: inflow, velocity: [1.0, 0.0, 0.0]}
    x_max: outflow
    y_min: wall
    y_max: wall
    z_min: periodic
    z_max: periodic
  probes:                                  # pressure difference front - back of the cylinder
    - {name: front, point: [0.15, 0.2, 0.00640625]}
    - {name: back, point: [0.25, 0.2, 0.00640625]}
  inlet_profile: {x_end: 0.0, max_velocity: 1.5, walls: [0.0, 0.41]}
  immersed_boundary: {surface: generated, forcing_iterations: 5, kernel: roma3, retraction: 0.3}
structure:
  solver: prescribed
  ranks: 1
  geometry: {points: [[0.2, 0.2, 0.0], [0.2, 0.2, 0.0128125]], element_length: 0.0128125}
  section: {outer_diameter: 0.1}
  motion: {amplitude: [0.0, 0.0, 0.0], frequency: 1.0}
output: {dir: results/schaefer_turek_2d2, fields_interval: 0, postprocess: false}
