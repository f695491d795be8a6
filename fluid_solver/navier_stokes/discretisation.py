"""What the projection stepper (solver.py) needs from a spatial discretisation, and the choice of one.

Two implementations: `UniformMAC` (uniform_grid.py: slabs of a staggered grid, geometric multigrid) and
`CompositeGrid` (composite_grid.py: the leaf cells and face unknowns of a structured AMR hierarchy,
composite multigrid, regridding). The stepper owns the state vectors, the time discretisation and the
Helmholtz solvers; the discretisation owns everything that depends on the grid:

    operators       G[d], D[d] (per volume), D_proj[d] (the divergence the projection uses), L[d] with its
                    boundary vector L_bc[d], dir_mask[d] / dir_val[d] (prescribed faces and their values
                    [m/s]), pressure_ksp (the Poisson -D_proj G), velocity_defaults (PETSc options of the
                    Helmholtz solves, None: the defaults)
    explicit terms  explicit_state(u), advection(state, scheme) -> N[d] [m/s^2],
                    stability_limits(u, state, nu) -> {dt_cfl, dt_diffusion} [s]
    face views      face_shape(d), face_coordinates(d) [m], face_array(vec, d); immersed_box(),
                    immersed_face_map() (the box and face numbering the immersed boundary forces on)
    initial state   initial_state(spec, nu) -> (velocity, kinematic pressure, Taylor-Green (U, k) | None),
                    taylor_green(t, U, k, nu)
    diagnostics     kinetic_energy(u, rho) [J], cell_counts(), probe_matrix(points, d)
    output          field_writer(folder), write_fields(writer, u, p, rho, t, steps) (collective)
    refinement      points (what it refines around, None), regrid_due(steps, positions),
                    regrid(points, state, half_support) -> the state on the new grid, {} (new grid, no
                    state yet) or None (unchanged)
    destroy()

All sizes are this rank's owned part; vectors follow the row layout of G.
"""
from __future__ import annotations


def make_discretisation(config: dict, bounds, PETSc, comm, inlet=None, points=None):
    """The uniform grid, or the composite one when `refinement.levels` > 0 (points: (N, 3) [m] to refine
    around from the start, e.g. the immersed surface)."""
    if int(config["refinement"].get("levels", 0)) > 0:
        if inlet is not None:
            raise ValueError("inlet_profile is implemented on uniform grids only (refinement.levels: 0)")
        from .composite_grid import CompositeGrid
        return CompositeGrid(config, bounds, PETSc, comm, points=points)
    if points is not None:
        raise ValueError("points to refine around need refinement.levels > 0")
    from .uniform_grid import UniformMAC
    return UniformMAC(config, bounds, PETSc, comm, inlet=inlet)


def mpi_max():
    from mpi4py import MPI
    return MPI.MAX
