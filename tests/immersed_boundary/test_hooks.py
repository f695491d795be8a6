"""The NS glue with a stand-in solver exposing the attributes the hook relies on (see hooks.py)."""
from types import SimpleNamespace

import numpy as np

from ib_beams import straight_beam
from fluid_solver.immersed_boundary import ImmersedBody, generate_surface
from fluid_solver.immersed_boundary.hooks import box_of_layout, navier_stokes_forcing


class ArrayVec:
    """The two PETSc Vec methods the hook uses, on a numpy array."""

    def __init__(self, values):
        self.values = np.array(values, dtype=float)

    def getArray(self, readonly=False):
        return self.values

    def setArray(self, values):
        self.values[...] = values


def test_hook_forces_u_star_with_dt_one_over_a0_and_leaves_dirichlet_faces():
    cells = (16, 16, 4)
    periodic = (False, False, True)
    layout = SimpleNamespace(cells=cells, periodic=periodic, xlo=0, xhi=16,
                             owned_face_box=lambda d: ((0, 0, 0), tuple(
                                 c + (1 if a == d and not periodic[a] else 0) for a, c in enumerate(cells))))
    dx = np.array([1.0 / 16, 1.0 / 16, 0.1 / 4])
    box = box_of_layout(np.zeros(3), dx, layout)
    assert box.owned_face_shape(0) == (17, 16, 4) and box.owned_face_shape(2) == (16, 16, 4)
    beam = straight_beam([0.5, 0.5, 0.0], [0.5, 0.5, 0.1], 2, 0.3)
    surface = generate_surface(beam, float(dx[0]), domain_lower=[0, 0, 0], domain_upper=[1, 1, 0.1],
                               periodic=periodic)
    body = ImmersedBody(beam, surface, box, "roma3", forcing_iterations=3, layout="owned")
    kinematics = np.zeros((3, 12))
    kinematics[:, 6] = 0.2
    body.move(kinematics)
    shapes = [layout.owned_face_box(d)[1] for d in range(3)]
    masks = []
    for d in range(3):
        mask = np.zeros(shapes[d], dtype=bool)
        if d == 0:
            mask[[0, -1]] = True          # u on the x walls
        masks.append(mask.ravel())
    solver = SimpleNamespace(layout=layout, x0=np.zeros(3), dx=dx, dir_mask=masks)
    u_star = [ArrayVec(np.zeros(int(np.prod(s)))) for s in shapes]
    record = []
    a0 = 1.5 / 0.01                       # SBDF2 at dt = 0.01 s
    navier_stokes_forcing(body, record)(solver, u_star, 0.01, a0)
    result = record[0]
    for d in range(3):
        np.testing.assert_allclose(u_star[d].values, (result.force_density[d] / a0).ravel(), atol=1e-15)
        assert np.all(u_star[d].values[masks[d]] == 0.0)
    # the forcing's time step is 1 / a0: doubling a0 gives the same u* and twice the force
    again = [ArrayVec(np.zeros(int(np.prod(s)))) for s in shapes]
    navier_stokes_forcing(body, record)(solver, again, 0.01, 2.0 * a0)
    for d in range(3):
        np.testing.assert_allclose(again[d].values, u_star[d].values, atol=1e-14)
    np.testing.assert_allclose(record[1].lagrangian_force, 2.0 * result.lagrangian_force, rtol=1e-12, atol=1e-9)
    assert result.slip[-1] < result.slip[0]
    assert np.max(np.abs(u_star[0].values)) > 0.1      # the body moved the fluid near it
