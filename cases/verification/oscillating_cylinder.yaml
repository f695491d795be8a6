# Verification: a circular cylinder oscillating in water at rest, quasi-2D (docs/references.md §3 "Added mass").
# D = 0.02 m, nu = 1e-6 m^2/s, f = 0.05 Hz: Stokes number beta = D^2 f / nu = 20, Stokes layer
# delta = D / sqrt(pi beta) = 0.126 D (2 cells at D/h = 16). x = A sin(2 pi f t), A = 2e-4 m: KC = 2 pi A / D
# = 0.063 (linear regime: the exact force is F = -m_a a - c v per length).
# Exact (Stokes/Wang, G = 1 + 4 K1(ka)/(ka K0(ka)), k = sqrt(i w / nu)): C_a = Re G = 1.5062,
# -Im G = 0.5663 (c_lin = -w Im G rho pi D^2/4), i.e. C_d KC = 6.585.
# Box 8 D x 8 D with slip walls (confinement raises the potential part of C_a by 1.6-3.2 %: concentric-
# container bounds (R^2 + a^2)/(R^2 - a^2) for the inscribed and circumscribed circles), z periodic over
# 2 cells, spanned by the cylinder (its ends stay open). D/h = 16, 100 steps per period, 3 periods.
# The immersed boundary's keys are left at their defaults.
# Analysis: benchmarks/verify_oscillating_cylinder.py (least-squares fit of /interface/force_total[:, 0]
# over periods 2-3 against -m_a a - c v); measured figures in docs/fsi.md.
case: oscillating_cylinder
time: {dt: 0.2, end: 60.0}
coupling:
  scheme: explicit
  convergence:
    - {data: force, relative: 1.0e-4}
fluid:
  solver: navier_stokes
  ranks: 1
  density: 1000.0
  viscosity: 1.0e-3
  domain: {lower: [-0.08, -0.08, 0.0], upper: [0.08, 0.08, 0.0025]}
  base_cells: [128, 128, 2]
  boundaries: {x_min: slip, x_max: slip, y_min: slip, y_max: slip, z_min: periodic, z_max: periodic}
  immersed_boundary: {surface: generated}    # the defaults: IB projection, retraction 0.4 h, layer correction (docs/fsi.md)
structure:
  solver: prescribed
  ranks: 1
  geometry: {points: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0025]], element_length: 0.0025}
  section: {outer_diameter: 0.02}
  motion: {amplitude: [2.0e-4, 0.0, 0.0], frequency: 0.05}
output: {dir: results/oscillating_cylinder, fields_interval: 0, postprocess: false}
