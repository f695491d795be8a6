# The seed case with the Navier-Stokes fluid (issue 5): the same jumper, pluck and probe as
# cases/spool_pluck.yaml (read its header), in the seed paper's fluid domain:
#   148 phi (X) x 50 phi (Y, seabed at Y = 0) x 16 phi (Z), phi = 0.27305 m: 40.4114 x 13.6525 x 4.3688 m,
#   X centred on the jumper's span (X = 12.5 m), Z centred on its plane;
#   Y_min no-slip wall (the seabed), every other face outflow (du/dn = 0, p = 0).
# Grid: base phi = 0.273 m (148 x 50 x 16), three refinement levels around the pipe: finest h = phi/8 =
# 0.0341 m (D/h = 9.9 on the coated D = 0.3386 m). Measured (fsi run, 2 fluid ranks, 2 steps, quiet machine):
# 637 184 leaf cells (118 400 / 43 776 / 142 464 / 406 656 per level) vs 60 620 800 for the uniform grid of
# that spacing (1.05 %); 34 092 surface points; 7.7 Aitken iterations per step, ~11.3 s per step on 2 cores
# (fluid 0.89 s per coupling iteration), ~45 s set-up: the full 20 s run projects to ~6.3 h. With
# levels: 2 (D/h = 4.96): 247 256 cells vs 7 577 600 (3.3 %), ~8.5 s per step (on a loaded machine).
# beta = D^2 f / nu ~ 1e4-1e5 here: the Stokes layer cannot be resolved, so the IB forces the normal velocity
# only (no_penetration, with Breugem's retraction), which reproduces the potential-flow added mass
# (docs/immersed_boundary.md) but not the viscous damping. The figures above are of the first wave's direct
# forcing and Aitken; since then the step holds the constraint (the IB projection, docs/fsi.md), which costs
# more per coupling iteration and takes IQN-ILS with the added-mass Jacobian. Measured with that (2 fluid
# ranks, quiet machine): set-up with the Jacobian ~4 min; with the linear predictor 4 coupling iterations
# per step at 16-18 s, with predictor: added_mass 3 per step (4 on the first three) at 8.4 s on an otherwise
# idle machine (11-20 s beside other jobs). The 20 s run (make seed) took 6.25 h in four segments, 2.65
# coupling iterations per step; alone 8.8 s per step early in the pluck and 6.2 s late (benchmarks/
# spool_coupled_iteration.py), i.e. 3.4-4.9 h (README, "The seed experiment"). With the IB projection's
# two-level preconditioner (projection_local_radius 2, the default): 4.06 s per step early, 3.31 s late
# (docs/fsi.md), after a set-up of ~35 s (added-mass operator) + ~2 min (the forcing's preconditioner).
case: spool_pluck_navier_stokes
time: {dt: 0.01, end: 20.0}
coupling:
  scheme: implicit
  predictor: added_mass          # the linear extrapolation corrected with the added-mass model: 3 iterations per step, not 4
  max_iterations: 50
  on_max_iterations: abort
  # the fluid's added-mass operator as IQN-ILS's initial Jacobian (docs/design.md §6.4); Aitken took 7.7
  # iterations per step with direct forcing, 13-18 with the IB projection on the still-water cantilever
  acceleration: {method: iqn-ils, initial_jacobian: added_mass}
  convergence:
    - {data: force, relative: 1.0e-4}
    - {data: displacement, relative: 1.0e-5, absolute: 1.0e-12}
    - {data: velocity, relative: 1.0e-5, absolute: 1.0e-12}
fluid:
  solver: navier_stokes
  ranks: 2
  density: 1025.0                 # kg/m3
  viscosity: 1.62e-3              # Pa s
  domain: {lower: [-7.7057, 0.0, -2.1844], upper: [32.7057, 13.6525, 2.1844]}    # m
  base_cells: [148, 50, 16]      # h0 = phi = 0.273 m; finest level phi / 8 = 0.0341 m (D/h = 9.9)
  boundaries: {x_min: outflow, x_max: outflow, y_min: wall, y_max: outflow, z_min: outflow, z_max: outflow}
  refinement: {levels: 3, buffer_cells: 2, regrid_interval: 10, efficiency: 0.5, min_box_size: 4}
  # the IB projection (0.3 h retraction); its two-level preconditioner's local operator over 3 lattice cubes,
  # not the default 2: 343 probes instead of 125 (+~60-90 s of set-up: one build, which the first step takes
  # over from the added-mass operator), and on the seed
  # spool 6.0 / 2.7 / 0.3 IB Krylov iterations on a step's tries 1 / 2 / 3 instead of 7.3 / 3.0 / 0.6:
  # 3.76 s per step against 4.71 s, both on 2026-12-18 (benchmarks/spool_coupled_iteration.py, docs/fsi.md)
  immersed_boundary: {surface: generated, kernel: roma3, constraint: no_penetration, projection_local_radius: 3}
  probes: [{name: above_probe, point: [16.0, 6.5, 0.0]}]
structure:
  solver: timoshenko
  ranks: 1
  material: {youngs_modulus: 2.07e11, poisson_ratio: 0.29, density: 7850.0}
  section:
    outer_diameter: 0.27305       # m
    inner_diameter: 0.23017       # m
    shear_coefficient: cowper
    coating: {thickness: 0.032766, density: 1100.0}   # m (12 % phi), kg/m3
    contents_density: 850.0       # kg/m3 (oil)
  geometry:
    points: [[0.0, 1.0, 0.0], [0.0, 5.946808, 0.0], [25.0, 5.946808, 0.0], [25.0, 1.0, 0.0]]   # m
    element_length: 0.25          # m
    bend_radius: 1.36525          # m (5 phi)
  supports:
    - {point: [0.0, 1.0, 0.0], stiffness: 1.0e10, rotational_stiffness: 1.0e10}
    - {point: [25.0, 1.0, 0.0], stiffness: 1.0e10, rotational_stiffness: 1.0e10}
  buoyancy:
    - {point: [6.25, 5.946808, 0.0], force: [0.0, 5000.0, 0.0]}     # N
    - {point: [18.75, 5.946808, 0.0], force: [0.0, 5000.0, 0.0]}
  gravity: [0.0, -9.81, 0.0]
  axial_force: {internal_pressure: 5.0e6, external_pressure: 1.0e6}   # Pa
  damping: {mass: 1.0e-3, stiffness: 1.0e-7}
  integrator: newmark
  modes: 12
  loads:
    - {name: pluck, type: impulse, point: [9.0, 5.946808, 0.0], force: [1.0e3, 1.0e3, 1.0e3], time: 0.0, duration: 0.01}
  probes:
    - {name: probe, point: [16.0, 5.946808, 0.0]}
# checkpoints every 25 steps (~1.5 min; 118 MB each, measured, with the IB projection's two-level preconditioner;
# the last two kept): a stop signal in the middle of a ~3-4 s coupling
# iteration leaves no time for a final checkpoint (2 s), so a resumed run repeats at most 25 steps
output: {dir: results/spool_pluck_navier_stokes, fields_interval: 100, checkpoint_interval: 25, postprocess: true}
