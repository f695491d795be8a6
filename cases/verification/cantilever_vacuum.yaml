# Verification: the same uniform cantilever pipe as cantilever_strip_theory.yaml, in vacuum (fluid `none`).
# The pluck response (postprocess FRF) and `fsi modes` must both give the exact Timoshenko cantilever
# frequencies of this section (4x4 boundary determinant, tests/structure/timoshenko_reference.py, with
# rho A = 203.03 kg/m incl. coating and oil, rho I of steel + coating):
#   exact 3.09006, 19.18552, 52.94090 Hz;  FE with 41 elements (`fsi modes`): 3.09004, 19.18548, 52.94298 Hz.
# Weight is irrelevant to the frequencies of this linear beam and left out; no damping: the postprocess
# should find zeta ~ 0 (Newmark adds no numerical damping).
case: cantilever_vacuum
time: {dt: 0.005, end: 6.0}
coupling:
  scheme: implicit
  predictor: linear
  max_iterations: 50
  on_max_iterations: abort
  acceleration: {method: aitken, initial_relaxation: 0.5}
  convergence:
    - {data: force, relative: 1.0e-6}
    - {data: displacement, relative: 1.0e-7, absolute: 1.0e-14}
    - {data: velocity, relative: 1.0e-7, absolute: 1.0e-14}
fluid:
  solver: none
structure:
  solver: timoshenko
  ranks: 1
  material: {youngs_modulus: 2.07e11, poisson_ratio: 0.29, density: 7850.0}
  section:
    outer_diameter: 0.27305
    inner_diameter: 0.23017
    coating: {thickness: 0.032766, density: 1100.0}
    contents_density: 850.0
  geometry:
    points: [[0.0, 0.0, 0.0], [8.19150, 0.0, 0.0]]
    element_length: 0.2
  supports:
    - {point: [0.0, 0.0, 0.0], stiffness: 1.0e12, rotational_stiffness: 1.0e12}
  gravity: [0.0, 0.0, 0.0]
  integrator: newmark
  modes: 6
  loads:
    - {name: pluck, type: impulse, point: [8.19150, 0.0, 0.0], force: [0.0, 1.0e3, 1.0e3], time: 0.0}
  probes:
    - {name: tip, point: [8.19150, 0.0, 0.0]}
output: {dir: results/cantilever_vacuum, fields_interval: 0, postprocess: true}
