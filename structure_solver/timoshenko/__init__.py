"""3D Timoshenko beam finite elements for pipe structures (spools, jumpers) — the `timoshenko` structure.

Modules, one job each:

* `schema`      — the case-file keys (JSON schema with units and defaults) and the semantic `check`;
* `section`     — pipe cross-section properties (steel tube, coating, contents, submerged weight);
* `element`     — vectorised 12-DOF element matrices (stiffness, consistent mass, geometric stiffness);
* `geometry`    — polyline with bends -> nodes and elements; points that must be nodes;
* `model`       — `Beam`: global sparse matrices, supports, static loads, static state;
* `loads`       — time-dependent external loads (impulse, step, harmonic) and probes;
* `eigen`       — natural frequencies and mode shapes;
* `integrators` — Newmark, generalised-alpha and modal Runge-Kutta-Fehlberg time stepping;
* `modes`       — `run_modes` for `fsi modes` (modes.json, modes.vtu, modes.png, table);
* `participant` — `build(context)`: the coupled-run `StructureSolver`.

All quantities are SI (m, kg, s, N, Pa, rad). Node DOF order: ux, uy, uz, rx, ry, rz (global axes).
"""
