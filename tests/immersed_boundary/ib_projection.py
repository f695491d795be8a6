"""Exact discrete MAC projection for test boxes: walls (zero normal velocity) on x and y, periodic z.

Only for verifying the immersed-boundary library without the Navier-Stokes package: the MAC Laplacian
-D G with Neumann walls and a periodic axis is diagonalised by a DCT-II along x, y and an FFT along z, so
one projection is exact to round-off. Face arrays in the box layout (n + 1 faces along each axis; the
periodic copy w[..., nz] is kept equal to w[..., 0]).
"""
import numpy as np
from scipy import fft


class WallBoxProjection:
    def __init__(self, box):
        assert not box.periodic[0] and not box.periodic[1] and box.periodic[2]
        self.n = box.cells
        self.h = box.dx
        eig = [(2.0 * np.cos(np.pi * np.arange(self.n[0]) / self.n[0]) - 2.0) / self.h[0] ** 2,
               (2.0 * np.cos(np.pi * np.arange(self.n[1]) / self.n[1]) - 2.0) / self.h[1] ** 2,
               (2.0 * np.cos(2.0 * np.pi * np.arange(self.n[2]) / self.n[2]) - 2.0) / self.h[2] ** 2]
        self.eigenvalues = eig[0][:, None, None] + eig[1][None, :, None] + eig[2][None, None, :]
        self.eigenvalues[0, 0, 0] = 1.0          # the constant mode: pressure defined up to a constant

    def divergence(self, velocities):
        u, v, w = velocities
        return (np.diff(u, axis=0) / self.h[0] + np.diff(v, axis=1) / self.h[1]
                + (w[:, :, 1:] - w[:, :, :-1]) / self.h[2])

    def __call__(self, velocities):
        """Divergence-free part of the face velocities (walls keep zero normal velocity)."""
        u, v, w = (np.array(a, copy=True) for a in velocities)
        spectrum = fft.fft(fft.dctn(self.divergence((u, v, w)), type=2, axes=(0, 1), norm="ortho"), axis=2)
        spectrum /= self.eigenvalues
        spectrum[0, 0, 0] = 0.0
        phi = fft.idctn(fft.ifft(spectrum, axis=2), type=2, axes=(0, 1), norm="ortho").real
        u[1:-1] -= np.diff(phi, axis=0) / self.h[0]
        v[:, 1:-1] -= np.diff(phi, axis=1) / self.h[1]
        w[:, :, 1:] -= (np.roll(phi, -1, axis=2) - phi) / self.h[2]
        w[:, :, 0] = w[:, :, -1]
        return [u, v, w]
