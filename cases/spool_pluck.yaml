# Pluck test of a submerged rigid jumper (the seed case, docs/references.md §1; MFSim paper).
#
# From the paper: 10" schedule-120 pipe, phi = D_o = 0.27305 m, D_i = 0.843 phi (wall 21.44 mm), coating
# 12 % phi thick, oil-filled, steel E = 2.07e11 Pa, nu = 0.29, rho = 7850 kg/m3; total length 123.5 phi;
# two floaters; 1e10 N/m support springs on all DOFs; Rayleigh gamma = 1e-3 1/s, beta = 1e-7 s; static initial
# state q = K^-1 W; an instantaneous force in all three directions at one point, a displacement probe at
# another; 20 s of physical time; sea water rho_f = 1025 kg/m3, mu = 1.62e-3 Pa s.
#
# OUR choices (the paper's Figure 2 with the real shape is not available):
#  * shape: an inverted-U jumper in the X-Y plane (Y up, seabed at Y = 0): vertical legs from hubs at
#    Y = 1.0 m, horizontal span 25.0 m, 90-degree bends of centre-line radius 5 phi = 1.36525 m; the top of the
#    span at Y = 5.946808 m makes the centre-line length exactly 123.5 phi = 33.721675 m
#    (2 (5.946808 - 1.0) + 25.0 - 2 (2 - pi/2) 1.36525);
#  * coating density 1100 kg/m3 (polypropylene-like), oil 850 kg/m3;
#  * floaters: 5 kN net upward each, at X = 6.25 m and 18.75 m on the span;
#  * axial traction: end-cap force of the closed pipe from 5 MPa internal and 1 MPa external pressure
#    (about 100 m water depth): N = 5e6 pi D_i^2/4 - 1e6 pi D_o^2/4 = 149.5 kN (tension);
#  * rotational support springs 1e10 N m/rad (the paper says "all DOFs");
#  * pluck: 1 kN in X, Y and Z for one 0.01 s step at t = 0 at X = 9.0 m on the span; probe at X = 16.0 m
#    (both off the symmetry plane X = 12.5 m so symmetric and antisymmetric modes show);
#  * fluid: strip theory with C_a = 1 (the "added-mass method") until the Navier-Stokes case replaces it;
#  * dt = 0.01 s, 20 s (2000 steps; FFT bin 0.05 Hz as in the paper), 0.25 m elements (136 elements).
case: spool_pluck
time: {dt: 0.01, end: 20.0}
coupling:
  scheme: implicit
  predictor: linear
  max_iterations: 50
  on_max_iterations: abort
  acceleration: {method: aitken, initial_relaxation: 0.5}
  convergence:
    - {data: force, relative: 1.0e-4}
    - {data: displacement, relative: 1.0e-5, absolute: 1.0e-12}
    - {data: velocity, relative: 1.0e-5, absolute: 1.0e-12}
fluid:
  solver: strip_theory
  ranks: 1
  density: 1025.0                 # kg/m3
  viscosity: 1.62e-3              # Pa s
  added_mass_coefficient: 1.0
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
output: {dir: results/spool_pluck, fields_interval: 100, checkpoint_interval: 500, postprocess: true}
