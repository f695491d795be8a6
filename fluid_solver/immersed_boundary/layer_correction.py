"""The wall shear of a thin unsteady viscous layer, corrected for the grid's second-order error
(docs/fsi.md "The damping of a thin Stokes layer").

Why. A no-slip body oscillating at angular frequency w carries a Stokes layer delta = sqrt(2 nu / w). With
the IB's kernel on a second-order grid, the layer's wall shear comes out as (1 + e) times the exact one, with

    e = s (1 + i) (h/delta) + a i w h^2/nu + O(h/delta)^3,      i w h^2/nu = 2 i (h/delta)^2.

The first term is a wall offset: the layer's effective wall lies s outside the true one. It changes the
layer's mass and shear alike and leaves the damping (the in-phase part, Re e - Im e) alone; the retraction
sets it. The second is the truncation error of the layer's diffusion, smeared by the kernel: the damping
comes out 2 a (h/delta)^2 low, -9 % at delta = 1.3 h. `layer_error_terms` measures s and a on the
one-dimensional problem: a slab of fluid that translates between two immersed walls (their points r
inside), a Stokes layer outside, solved exactly in time on the grid (`discrete_layer_error`) and averaged
over where the walls sit in the cell. a is the kernel's own (Roma's: 0.074-0.077 at any retraction).

The correction. Dividing the second term back out is, to the same order, F = F_IB - a (h^2/nu) dF_IB/dt on
the tangential part of the point forces (the normal part is the pressure's, not a layer's). A pure derivative
would amplify step-to-step noise by a h^2/(nu dt), so the derivative goes through a first-order low-pass at
w_cap = 2 nu / (CAP_DELTA_H h)^2, the frequency whose layer is CAP_DELTA_H cells thick:

    F = F_IB - y,    y + dy/dt / w_cap = a (h^2 / nu) dF_IB/dt,

i.e. F = F_IB (1 - i w tau / (1 + i w / w_cap)), tau = a h^2 / nu: the derivative form well below w_cap, a
gain of at most |1 - tau w_cap| = |1 - 8 a| above it. Both are advanced with the fluid's own BDF
coefficients. On the Stokes cylinder in an unbounded fluid (beta = 50, D/h = 16, delta = 1.28 h) the damping
goes from -13 % to -4.5 % (docs/fsi.md).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

#: layer thicknesses [h] over which `layer_coefficient` averages a (the range the correction is for: below
#: 1 h the expansion in (h/delta)^2 fails, above 2 h the error is a few per cent)
BAND_DELTA_H = (1.0, 1.28, 1.6, 2.0)
#: the low-pass's layer thickness [h]: the correction's derivative acts below the frequency of a 0.5 h layer
CAP_DELTA_H = 0.5
#: the one-dimensional model: interior slab width [h], exterior depth [layers], wall positions per cell
SLAB_CELLS, EXTERIOR_LAYERS, OFFSETS = 12.0, 30.0, 16


def discrete_layer_error(kernel, retraction: float, delta_h: float, offset: float) -> complex:
    """e = F_IB / F_exact - 1 of the one-dimensional IB Stokes layer, exact in time (grid spacing 1, w = 1):
    kernel phi(r) (r in cells); retraction [h]; delta_h = delta / h; offset in [0, 1): the slab's centre
    off the grid. Nodes j at y = j carry the tangential velocity; the slab |y - c| < W/2 moves at U = 1
    (the pressure gradient i w U on the nodes inside, by the covered part of their cell, as a closed body's
    interior translates), its walls' points at c -+ (W/2 - r) hold phi^T u = U, the fluid 30 layers away is
    at rest."""
    nu = 0.5 * delta_h**2
    length = SLAB_CELLS + 2.0 * EXTERIOR_LAYERS * max(delta_h, 1.0)
    n = int(length) - 1
    y = np.arange(1, n + 1, dtype=np.float64)
    centre = 0.5 * length + offset
    lower, upper = centre - 0.5 * SLAB_CELLS, centre + 0.5 * SLAB_CELLS
    helmholtz = sp.diags([np.full(n - 1, -nu), np.full(n, 1j + 2.0 * nu), np.full(n - 1, -nu)], [-1, 0, 1])
    points = np.array([lower + retraction, upper - retraction])
    phi = sp.csc_matrix(kernel(y[:, None] - points[None, :]))            # (n, 2): spreading and interpolation
    system = sp.bmat([[helmholtz, -phi], [phi.T, None]], format="csc")
    inside = np.clip(np.minimum(y + 0.5, upper) - np.maximum(y - 0.5, lower), 0.0, 1.0)
    rhs = np.concatenate([1j * inside, np.ones(2)])
    forces = spl.spsolve(system, rhs)[n:]
    exact = 2.0 * nu * (1.0 + 1.0j) / delta_h                           # both walls' exterior shear
    return complex(forces.sum() / exact - 1.0)


def layer_error_terms(kernel, retraction: float) -> tuple[float, float, float]:
    """(s, a, residual) of the least-squares fit e = s (1 + i) (h/delta) + a i w h^2/nu of the offset mean
    of `discrete_layer_error` over BAND_DELTA_H (i w h^2/nu = 2 i (h/delta)^2).

    s [h] is where the layer's effective wall lies outside the true one: a wall shifted by s changes the
    exterior layer's response by (s/delta)(1 + i), its mass and shear alike, which leaves the damping
    (Re e - Im e) alone. a [-] is the layer's own second-order error, what the correction removes. Measured:
    Roma's kernel s = 0.53 h - r, a = 0.074 at every retraction r from 0.3 to 0.5 h; Peskin's 4-point
    s = 0.77 h - r, a = 0.100; the linear hat s = 0.33 h - r, a = 0.085; residual (largest component)
    0.003-0.007, against |e| up to 0.2."""
    rows, rhs = [], []
    for delta_h in BAND_DELTA_H:
        e = np.mean([discrete_layer_error(kernel, retraction, delta_h, o) for o in np.arange(OFFSETS) / OFFSETS])
        x = 1.0 / delta_h
        rows += [[x, 0.0], [x, 2.0 * x * x]]                    # real and imaginary parts
        rhs += [e.real, e.imag]
    rows, rhs = np.asarray(rows), np.asarray(rhs)
    (offset, coefficient), *_ = np.linalg.lstsq(rows, rhs, rcond=None)
    return float(offset), float(coefficient), float(np.abs(rows @ [offset, coefficient] - rhs).max())


def layer_coefficient(kernel, retraction: float) -> float:
    """a [-] of `layer_error_terms`: the coefficient of the correction."""
    return layer_error_terms(kernel, retraction)[1]


class LayerCorrection:
    """The corrected tangential point forces of one body through a run (module docstring).

    coefficient: a [-]; spacing: h [m] of the level the body is on; viscosity: nu [m^2/s]. The forces are
    per point, any consistent unit (the IB's F_L [m/s^2] here); the state is the committed forces and
    low-pass outputs at t_n and t_{n-1}."""

    def __init__(self, coefficient: float, spacing: float, viscosity: float):
        self.tau = float(coefficient) * spacing**2 / viscosity            # [s]
        self.cap = 2.0 * viscosity / (CAP_DELTA_H * spacing) ** 2         # w_cap [rad/s]
        self.history = None             # (F_n, F_{n-1}, y_n, y_{n-1}), each (m, 3), None before the first
        self._trial = None

    def correct(self, forces: np.ndarray, normals: np.ndarray, bdf) -> np.ndarray:
        """(m, 3) forces with the tangential part corrected, for this step's trial `forces` (m, 3) at points
        with unit `normals` (m, 3); bdf: the step's coefficients (a0, a1, a2 [1/s], `first`). Call `commit`
        once the step is accepted."""
        forces = np.asarray(forces, dtype=np.float64)
        tangential = forces - np.sum(forces * normals, axis=1)[:, None] * normals
        zero = np.zeros_like(tangential)
        f_now, f_prev, y_now, y_prev = self.history if self.history is not None else (zero,) * 4
        # y + y'/w_cap = tau F', both derivatives by the step's BDF formula (BDF1 on the first step)
        derivative = bdf.derivative(tangential, f_now, f_prev)
        y = (self.tau * derivative - (bdf.derivative(zero, y_now, y_prev)) / self.cap) / (1.0 + bdf.a0 / self.cap)
        self._trial = (tangential, y)
        return forces - y

    def commit(self) -> None:
        if self._trial is None:
            return
        tangential, y = self._trial
        if self.history is None:
            zero = np.zeros_like(tangential)
            self.history = (tangential, zero, y, zero)
        else:
            self.history = (tangential, self.history[0], y, self.history[2])
        self._trial = None

    def state(self) -> dict[str, np.ndarray]:
        """Checkpoint arrays (empty before the first committed step)."""
        if self.history is None:
            return {}
        return {"ib_layer_history": np.stack(self.history)}

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        if "ib_layer_history" in arrays:
            self.history = tuple(np.array(a) for a in arrays["ib_layer_history"])
        self._trial = None
