"""Advection term N(u) = -div(u u) of the staggered momentum equation, finite-volume, conservative.

Each velocity component is advected over its own (face-centred) control volume. The advecting velocity
on a control-volume face is the average of the two neighbouring normal velocities, so for a discretely
divergence-free field a uniform component is transported exactly (free-stream preservation). The
transported value on a control-volume face comes from a monotone reconstruction, upwinded by the sign of
the advecting velocity:

* `barton`   Barton's monotone scheme (Centrella & Wilson 1984), the default;
* `van_leer` / `minmod` / `superbee`: TVD limiters in the form phi_U + psi(r)/2 (phi_U - phi_UU);
* `central`  second-order central interpolation (not monotone).

All functions act on padded patch arrays (ghost layers filled) and are vectorised over the patch.
"""
from __future__ import annotations

import numpy as np

SCHEMES = ("barton", "van_leer", "minmod", "superbee", "central")


def _limited(far, up, down, scheme: str):
    """Value on a face reconstructed from the far-upwind, upwind and downwind values."""
    if scheme == "barton":
        # Q1 linear extrapolation from (far, up), Q2 linear interpolation (up, down), Q3 = up. Barton's
        # rule (down <= up: min(Q3, max(Q1, Q2)), else max(Q3, min(Q1, Q2))) is the median of the three
        # in both branches, which needs no comparison mask: 6x faster than the two-branch np.where.
        q1 = up - far
        q1 *= 0.5
        q1 += up
        q2 = up + down
        q2 *= 0.5
        lo = np.minimum(q1, q2)
        hi = np.maximum(q1, q2, out=q2)
        np.minimum(hi, up, out=hi)
        return np.maximum(lo, hi, out=lo)
    if scheme == "central":
        return 0.5 * (up + down)
    a = up - far
    b = down - up
    ab = a * b
    if scheme == "van_leer":            # psi(r) = (r + |r|) / (1 + |r|)  ->  increment ab / (a + b)
        with np.errstate(divide="ignore", invalid="ignore"):
            inc = np.where(ab > 0.0, ab / (a + b), 0.0)
        return up + inc
    if scheme == "minmod":              # psi = max(0, min(1, r))
        inc = np.where(ab > 0.0, np.sign(a) * np.minimum(np.abs(a), np.abs(b)), 0.0)
        return up + 0.5 * inc
    if scheme == "superbee":            # psi = max(0, min(2r, 1), min(r, 2))
        s = np.sign(a)
        aa, bb = np.abs(a), np.abs(b)
        inc = np.where(ab > 0.0, s * np.maximum(np.minimum(2 * bb, aa), np.minimum(bb, 2 * aa)), 0.0)
        return up + 0.5 * inc
    raise ValueError(f"unknown advection scheme {scheme!r} (one of {SCHEMES})")


def face_value(phi_m1, phi_0, phi_p1, phi_p2, vel, scheme: str):
    """Transported value on the face between phi_0 and phi_p1, upwinded by the sign of vel."""
    if scheme == "central":
        return 0.5 * (phi_0 + phi_p1)
    # pick the upwind stencil first, then reconstruct once (half the work of reconstructing both sides);
    # copyto with a mask selects exactly, like np.where, but without allocating the broadcast result twice
    pos = vel >= 0.0
    far, up, down = phi_p2.copy(), phi_p1.copy(), phi_0.copy()
    np.copyto(far, phi_m1, where=pos)
    np.copyto(up, phi_0, where=pos)
    np.copyto(down, phi_p1, where=pos)
    return _limited(far, up, down, scheme)


def _slices(d: int, spans: dict, nc, g: int):
    """Tuple of slices: axis a gets spans[a] = (start, stop) if given, else the interior of component d."""
    out = []
    for a in range(3):
        if a in spans:
            out.append(slice(*spans[a]))
        else:
            out.append(slice(g, g + nc[a] + (1 if a == d else 0)))
    return tuple(out)


def advection_term(padded, d: int, nc, dx, g: int, scheme: str = "barton") -> np.ndarray:
    """N_d = -div(u_d u) [m/s^2] on the interior faces of component d of a patch of nc cells.

    padded: the three velocity components [m/s] on the patch with g >= 2 ghost layers filled.
    """
    pd = padded[d]
    nd = nc[d]
    out = np.zeros(tuple(nc[a] + (1 if a == d else 0) for a in range(3)))
    for e in range(3):
        if e == d:
            # control-volume faces at cell centres along d: fluxes c = g-1 ... g+nd between faces c, c+1
            phis = [pd[_slices(d, {d: (g - 2 + s, g + nd + s)}, nc, g)] for s in range(4)]
            vel = 0.5 * (phis[1] + phis[2])
        else:
            ne = nc[e]
            # control-volume faces on cell edges along e: fluxes c = g-1 ... g+ne-1
            phis = [pd[_slices(d, {e: (g - 2 + s, g + ne - 1 + s)}, nc, g)] for s in range(4)]
            pe = padded[e]
            lo = pe[_slices(e, {e: (g, g + ne + 1), d: (g - 1, g + nd)}, nc, g)]
            hi = pe[_slices(e, {e: (g, g + ne + 1), d: (g, g + nd + 1)}, nc, g)]
            vel = 0.5 * (lo + hi)
        flux = vel * face_value(*phis, vel, scheme)
        s_hi = [slice(None)] * 3
        s_lo = [slice(None)] * 3
        s_hi[e] = slice(1, None)
        s_lo[e] = slice(0, -1)
        out -= (flux[tuple(s_hi)] - flux[tuple(s_lo)]) / dx[e]
    return out
