# Verification of the added-mass operator near the seabed (docs/wet_modes.md): a circular cylinder
# (D = 0.1 m) at gap e above a plane wall, quasi-2D (z periodic over 2 cells, spanned by the cylinder),
# fluid at rest, no_penetration. The exact potential-flow added mass (bipolar coordinates / successive images,
# docs/references.md) is C_a = 2 sinh^2(alpha) sum_n csch^2(n alpha) - 1 with cosh(alpha) = (D/2 + e)/(D/2), the
# same for motion normal and parallel to the wall: 1.4699 at e/D = 0.1, 1.1346 at 0.5, 1.0572 at 1.
# DNV-RP-F105's engineering fit C_a = 0.68 + 1.6/(1 + 5 e/D) (e/D < 0.8) gives 1.7467, 1.1371, 1.0.
# Box 12 D x 12 D (wall at y = 0, slip elsewhere); this file has e/D = 0.5 and D/h = 16; the benchmark
# benchmarks/verify_wall_added_mass.py sweeps e/D and D/h with --set overrides.
case: cylinder_near_wall
time: {dt: 0.01, end: 0.01}
coupling:
  scheme: explicit
  convergence:
    - {data: force, relative: 1.0e-4}
fluid:
  solver: navier_stokes
  ranks: 1
  density: 1025.0
  viscosity: 1.62e-3
  domain: {lower: [-0.6, 0.0, 0.0], upper: [0.6, 1.2, 0.0125]}
  base_cells: [192, 192, 2]
  boundaries: {x_min: slip, x_max: slip, y_min: wall, y_max: slip, z_min: periodic, z_max: periodic}
  immersed_boundary: {constraint: no_penetration}
structure:
  solver: prescribed
  ranks: 1
  geometry: {points: [[0.0, 0.1, 0.0], [0.0, 0.1, 0.0125]], element_length: 0.0125}
  section: {outer_diameter: 0.1}
  motion: {amplitude: [0.0, 0.0, 0.0], frequency: 1.0}
output: {dir: results/cylinder_near_wall, fields_interval: 0, postprocess: false}
