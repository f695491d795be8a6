# Verification: a rigid oscillator on a heavy lumped added mass (docs/references.md §5 "Coupling").
# m = 7.3 kg on k = 2900 N/m, m_a = 3 m = 21.9 kg: f = sqrt(k / (m + m_a)) / (2 pi) = 1.5861 Hz
# (in vacuum it would be 3.1722 Hz). Explicit coupling is unstable at this mass ratio; implicit converges.
case: oscillator_added_mass
time: {dt: 0.005, end: 5.0}           # ~126 steps per period
coupling:
  scheme: implicit
  predictor: linear
  max_iterations: 50
  acceleration: {method: aitken, initial_relaxation: 0.5}
  convergence:
    - {data: force, relative: 1.0e-7}
    - {data: displacement, relative: 1.0e-8, absolute: 1.0e-14}
    - {data: velocity, relative: 1.0e-8, absolute: 1.0e-14}
fluid:
  solver: added_mass
  added_mass: 21.9                    # kg
structure:
  solver: oscillator
  mass: 7.3                           # kg
  stiffness: 2900.0                   # N/m
  initial_displacement: [0.01, 0.0, 0.0]
output: {dir: results/oscillator_added_mass, postprocess: false}
