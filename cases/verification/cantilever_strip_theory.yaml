# Verification: a uniform cantilever pipe in water with strip-theory added mass (C_a = 1) must oscillate at
# f_water = f_vac sqrt(m / (m + m_a))   (docs/references.md §3 "Added mass": uniform added mass on a uniform beam).
#
# Pipe: the seed case's coated, oil-filled 10" schedule-120 pipe; m = 203.03 kg/m (steel 133.04 + coating
# 34.63 + oil 35.37, from PipeSection), m_a = C_a rho_f pi D^2/4 = 1025 pi 0.338582^2/4 = 92.29 kg/m
# (D with coating), so sqrt(m/(m + m_a)) = 0.82916.
# Cantilever L = 30 phi = 8.1915 m along X, clamped at X = 0 (1e12 N/m and N m/rad springs), no gravity (weight
# does not change the frequencies of this linear beam; without it the static state is the undeformed line),
# no damping, no axial force; 41 elements of 0.2 m.
# f_vac (timoshenko FE, `fsi modes`): 3.0900 Hz (Euler-Bernoulli 3.0949 Hz).
# Expected in water: 0.82916 x 3.0900 = 2.5621 Hz. (The FE eigenproblem with strip theory's lumped added mass
# gives 2.56211 Hz: the lumping and the missing added rotary inertia change it by 6e-6.)
# Measured with the coupler's scheme in-process (tests/structure/test_coupled_strip_theory.py, 3 s): 2.5601 Hz
# (-0.08 %). How to measure from an `fsi run`: zero crossings of /probes/tip/displacement[:, 1] (mode 2 at
# 15.9 Hz rides on it; a modal filter or the postprocess's parametric fit removes it), or frequencies.json.
# Pluck: 1 kN in Y and Z at the tip for one step; probe at the tip. 6 s at dt = 0.005 s: ~15 periods,
# 78 steps per period (Newmark period error (w dt)^2/12 = 5e-5).
case: cantilever_strip_theory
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
  solver: strip_theory
  ranks: 1
  density: 1025.0
  viscosity: 1.62e-3
  added_mass_coefficient: 1.0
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
output: {dir: results/cantilever_strip_theory, fields_interval: 0, postprocess: true}
