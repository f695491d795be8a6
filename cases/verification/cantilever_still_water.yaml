# First real FSI: a stubby cantilever pipe in a viscous liquid at rest, timoshenko + navier_stokes,
# strongly coupled (Aitken) through the MPMD run.
# Pipe D = 0.1 m, wall 5 mm, silicone-rubber-like (E = 1.4 MPa, rho 1100), filled with a dense liquid
# (1500 kg/m3): m = 1.641 + 9.543 = 11.184 kg/m, 1.42 x the displaced liquid rho_f pi D^2/4 = 7.854 kg/m.
# (Filled with 1000 kg/m3, the ratio 1.02 is below the ~1.2 limit of the IB's rigid-body internal-fluid
# correction (Uhlmann 2005): that run went unstable after 3 s at D/h = 7.5, docs/fsi.md.) L = 0.48 m along Z, clamped at Z = 0 (1e9 springs).
# Liquid rho_f = 1000, mu = 0.39 Pa s (nu = 3.9e-4 m^2/s): at f ~ 0.87 Hz the Stokes number
# beta = D^2 f / nu ~ 22, so the Stokes layer (0.126 D) is resolved on the IB's terms.
# The box spans the pipe from Z = 0 to Z = L with slip (symmetry) planes at both ends: the flow around the
# pipe is then that of an infinitely long cylinder (quasi-2D, no tip vortex), so the added mass per
# length is uniform: f_water = f_vac sqrt(m / (m + m_a)) with m_a = C_a(beta) rho pi D^2/4 from the Stokes
# solution (docs/references.md §3 "Added mass"). Box 6.4D x 6.4D with slip walls (confinement +2.5..5.0 % on the
# potential part of C_a: concentric-container bounds (R^2 + a^2)/(R^2 - a^2), R = 3.2 D and 4.5 D).
# Grid 48 x 48 x 36: h = 0.01333 m, D/h = 7.5 (cell counts chosen to coarsen to <= 512 cells in the
# pressure multigrid: 48 -> 24 -> 12 -> 6, 36 -> 18 -> 9).
# Analysis: benchmarks/verify_cantilever_still_water.py; figures in docs/fsi.md.
case: cantilever_still_water
time: {dt: 0.0325, end: 4.0}
coupling:
  scheme: implicit
  predictor: linear
  max_iterations: 40
  on_max_iterations: abort
  # IQN-ILS from the fluid's added-mass Jacobian: 5.75 iterations per step with the IB projection, where
  # Aitken takes 13-18 (docs/fsi.md)
  acceleration: {method: iqn-ils, initial_jacobian: added_mass}
  convergence:
    - {data: force, relative: 1.0e-4}
    - {data: displacement, relative: 1.0e-5, absolute: 1.0e-12}
    - {data: velocity, relative: 1.0e-5, absolute: 1.0e-12}
    - {data: moment, relative: 1.0e-4, absolute: 1.0e-12}
    - {data: rotation, relative: 1.0e-5, absolute: 1.0e-12}
    - {data: angular_velocity, relative: 1.0e-5, absolute: 1.0e-12}
fluid:
  solver: navier_stokes
  ranks: 1
  density: 1000.0
  viscosity: 0.39
  domain: {lower: [-0.32, -0.32, 0.0], upper: [0.32, 0.32, 0.48]}
  base_cells: [48, 48, 36]
  boundaries: {x_min: slip, x_max: slip, y_min: slip, y_max: slip, z_min: slip, z_max: slip}
  immersed_boundary: {surface: generated}    # the defaults: IB projection, no_slip, retraction 0.4 h, layer correction
structure:
  solver: timoshenko
  ranks: 1
  material: {youngs_modulus: 1.4e6, poisson_ratio: 0.45, density: 1100.0}
  section: {outer_diameter: 0.1, inner_diameter: 0.09, contents_density: 1500.0}
  geometry:
    points: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.48]]
    element_length: 0.04
  supports:
    - {point: [0.0, 0.0, 0.0], stiffness: 1.0e9, rotational_stiffness: 1.0e9}
  gravity: [0.0, 0.0, 0.0]
  integrator: newmark
  modes: 4
  loads:
    - {name: pluck, type: impulse, point: [0.0, 0.0, 0.48], force: [1.0, 0.0, 0.0], time: 0.0}
  probes:
    - {name: tip, point: [0.0, 0.0, 0.48]}
output: {dir: results/cantilever_still_water, fields_interval: 0, postprocess: false}
