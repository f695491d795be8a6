"""Przemieniecki's 12-DOF 3D Timoshenko beam element, vectorised over all elements.

Local DOF order: u1 v1 w1 tx1 ty1 tz1 u2 v2 w2 tx2 ty2 tz2 (x along the element). Bending in the local x-y
plane uses (v, tz) with tz = +dv/dx; in the x-z plane (w, ty) with ty = -dw/dx. Both planes therefore use the
same 4x4 "planar" matrices written for (v, theta = dv/dx), the x-z plane through the sign map
S = diag(1, -1, 1, -1) (this is the sign-pattern difference between the two planes).

Shear enters through Phi = 12 E I / (kappa G A L^2) (Phi = 0 is Euler-Bernoulli). The consistent mass uses
the Timoshenko shape functions (translation and rotary inertia parts), the geometric stiffness the same
functions with the axial force N (tension positive). Every function takes arrays of shape (e,) and returns
stacks of shape (e, 12, 12).
"""
from __future__ import annotations

import numpy as np

#: local DOF indices of the two bending planes and of the axial and torsion parts
XY_PLANE = np.array([1, 5, 7, 11])
XZ_PLANE = np.array([2, 4, 8, 10])
AXIAL = np.array([0, 6])
TORSION = np.array([3, 9])
_XZ_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


def _stack(rows) -> np.ndarray:
    """Nested lists of (e,) arrays -> (e, r, c)."""
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def planar_stiffness(L, EI, phi):
    """(e, 4, 4) bending stiffness for (v1, th1, v2, th2)."""
    c = EI / ((1 + phi) * L ** 3)
    L2 = L * L
    return c[:, None, None] * _stack([
        [12 + 0 * L, 6 * L, -12 + 0 * L, 6 * L],
        [6 * L, (4 + phi) * L2, -6 * L, (2 - phi) * L2],
        [-12 + 0 * L, -6 * L, 12 + 0 * L, -6 * L],
        [6 * L, (2 - phi) * L2, -6 * L, (4 + phi) * L2]])


def planar_mass(L, rho_a, rho_i, phi):
    """(e, 4, 4) consistent mass for (v1, th1, v2, th2): translation (rho A) + rotary inertia (rho I)."""
    p, p2, L2 = phi, phi * phi, L * L
    m11 = 13 / 35 + 7 * p / 10 + p2 / 3
    m12 = (11 / 210 + 11 * p / 120 + p2 / 24) * L
    m13 = 9 / 70 + 3 * p / 10 + p2 / 6
    m14 = -(13 / 420 + 3 * p / 40 + p2 / 24) * L
    m22 = (1 / 105 + p / 60 + p2 / 120) * L2
    m24 = -(1 / 140 + p / 60 + p2 / 120) * L2
    trans = _stack([[m11, m12, m13, m14],
                    [m12, m22, -m14, m24],
                    [m13, -m14, m11, -m12],
                    [m14, m24, -m12, m22]])
    r11 = 6 / 5 + 0 * p
    r12 = (1 / 10 - p / 2) * L
    r22 = (2 / 15 + p / 6 + p2 / 3) * L2
    r24 = (-1 / 30 - p / 6 + p2 / 6) * L2
    rot = _stack([[r11, r12, -r11, r12],
                  [r12, r22, -r12, r24],
                  [-r11, -r12, r11, -r12],
                  [r12, r24, -r12, r22]])
    d = (1 + p) ** 2
    return (rho_a * L / d)[:, None, None] * trans + (rho_i / (d * L))[:, None, None] * rot


def planar_geometric(L, N, phi):
    """(e, 4, 4) geometric stiffness for (v1, th1, v2, th2) from the axial force N [N] (tension > 0)."""
    p, p2, L2 = phi, phi * phi, L * L
    g11 = 6 / 5 + 2 * p + p2
    g12 = L / 10
    g22 = (2 / 15 + p / 6 + p2 / 12) * L2
    g24 = -(1 / 30 + p / 6 + p2 / 12) * L2
    g = _stack([[g11, g12, -g11, g12],
                [g12, g22, -g12, g24],
                [-g11, -g12, g11, -g12],
                [g12, g24, -g12, g22]])
    return (N / (L * (1 + p) ** 2))[:, None, None] * g


def _two_node(value):
    """(e,) -> (e, 2, 2) value * [[1, -1], [-1, 1]]."""
    return value[:, None, None] * np.array([[1.0, -1.0], [-1.0, 1.0]])


def _place(out, block, idx, sign=None):
    if sign is not None:
        block = block * np.outer(sign, sign)
    out[:, idx[:, None], idx[None, :]] += block


def local_stiffness(L, EA, GJ, EI, phi):
    """(e, 12, 12) elastic stiffness in local axes (I_y = I_z = I, same Phi in both planes)."""
    k = np.zeros((L.size, 12, 12))
    _place(k, _two_node(EA / L), AXIAL)
    _place(k, _two_node(GJ / L), TORSION)
    kb = planar_stiffness(L, EI, phi)
    _place(k, kb, XY_PLANE)
    _place(k, kb, XZ_PLANE, _XZ_SIGN)
    return k


def local_mass(L, rho_a, rho_i, rho_j, phi):
    """(e, 12, 12) consistent mass in local axes.

    rho_a: translational mass per length [kg/m]; rho_i: rotary inertia per length about a diameter [kg m];
    rho_j: polar (torsional) inertia per length [kg m].
    """
    m = np.zeros((L.size, 12, 12))
    lin = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6
    m[:, AXIAL[:, None], AXIAL[None, :]] += (rho_a * L)[:, None, None] * lin
    m[:, TORSION[:, None], TORSION[None, :]] += (rho_j * L)[:, None, None] * lin
    mb = planar_mass(L, rho_a, rho_i, phi)
    _place(m, mb, XY_PLANE)
    _place(m, mb, XZ_PLANE, _XZ_SIGN)
    return m


def local_geometric(L, N, phi):
    """(e, 12, 12) geometric stiffness in local axes (bending terms; the axial force N is constant per element)."""
    g = np.zeros((L.size, 12, 12))
    gb = planar_geometric(L, N, phi)
    _place(g, gb, XY_PLANE)
    _place(g, gb, XZ_PLANE, _XZ_SIGN)
    return g


def local_axes(start, end):
    """Element lengths (e,) and rotation matrices (e, 3, 3) whose rows are the local x, y, z in global axes.

    The reference vector for local y is the global axis least aligned with the element (|component| <= 1/sqrt 3
    of the element direction), so the construction never degenerates, vertical elements included; for a
    circular section the orientation of y, z about the axis does not change any result.
    """
    d = end - start
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0):
        raise ValueError("zero-length element")
    ex = d / L[:, None]
    ref = np.zeros_like(ex)
    ref[np.arange(ex.shape[0]), np.argmin(np.abs(ex), axis=1)] = 1.0
    ey = ref - np.sum(ref * ex, axis=1)[:, None] * ex
    ey /= np.linalg.norm(ey, axis=1)[:, None]
    ez = np.cross(ex, ey)
    return L, np.stack([ex, ey, ez], axis=1)


def transformation(R):
    """(e, 3, 3) rotations -> (e, 12, 12) block-diagonal T with u_local = T u_global."""
    T = np.zeros((R.shape[0], 12, 12))
    for b in range(4):
        T[:, 3 * b:3 * b + 3, 3 * b:3 * b + 3] = R
    return T


def to_global(T, k_local):
    """T^T k T for every element."""
    return np.einsum("eji,ejk,ekl->eil", T, k_local, T, optimize=True)
