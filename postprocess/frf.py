"""Frequency response functions of probe displacement over the applied load, and FFT peak picking.

H1 estimate: H1 = S_xf / S_ff = X F* / |F|² with X, F the Fourier transforms [m s, N s] of one record
(a single impact: no averaging, so H1 = X / F where the load's spectrum is non-zero). Units m/N.

Load directions. A pluck load may push in several directions at once with one time history; the 3×3
FRF matrix is then not identifiable from one test (rank one input). We report H_ij = X_i / F_j, the
displacement in direction i over the load's component in direction j, for every j with a non-zero
component. When the non-zero components are equal (the seed's [F, F, F] pluck) the columns j are
identical, so they are reported once with the direction label "x=y=z" (i.e. u_i over the load's
magnitude in any one direction, not over |F|).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal

DIRECTIONS = ("x", "y", "z")
#: bins where the load spectrum is below this fraction of its peak carry no information (H1 undefined)
MIN_FORCE_SPECTRUM = 1e-6


@dataclass
class FRF:
    probe: str
    load: str
    response_direction: str
    load_direction: str           # "x", "y", "z" or a group of equal components such as "x=y=z"
    frequency_hz: np.ndarray
    h1_m_per_n: np.ndarray        # complex
    force_component_n: float      # peak value of the load component used [N]
    fft_peaks_hz: list = field(default_factory=list)


def h1_estimate(displacement_m: np.ndarray, force_n: np.ndarray, dt_s: float):
    """(frequency [Hz], H1 [m/N]) of one displacement and one force channel; NaN where F ≈ 0."""
    x = np.fft.rfft(displacement_m) * dt_s
    f = np.fft.rfft(force_n) * dt_s
    power = np.abs(f) ** 2
    h1 = np.full(x.shape, np.nan + 1j * np.nan)
    ok = power > (MIN_FORCE_SPECTRUM * np.abs(f).max()) ** 2
    h1[ok] = x[ok] * np.conj(f[ok]) / power[ok]
    return np.fft.rfftfreq(displacement_m.size, dt_s), h1


def fft_peaks(frequency_hz: np.ndarray, magnitude: np.ndarray, band_hz: float, prominence: float = 0.05):
    """Plain peak picking: FFT bins that are local maxima of |H| standing out by `prominence` of the
    largest value in (0, band_hz]. Resolution is the bin, 1/T."""
    inband = (frequency_hz > 0) & (frequency_hz <= band_hz) & np.isfinite(magnitude)
    mag = np.where(inband, magnitude, 0.0)
    if not inband.any() or mag.max() == 0:
        return []
    peaks, _ = signal.find_peaks(mag, prominence=prominence * mag.max())
    return [float(frequency_hz[p]) for p in peaks]


def load_direction_groups(load_n: np.ndarray):
    """[(label, component index)] for a (n, 3) load: equal non-zero components share one entry."""
    peak = np.max(np.abs(load_n), axis=0)
    nonzero = [j for j in range(3) if peak[j] > 1e-12 * max(peak.max(), 1e-300)]
    groups: list = []
    for j in nonzero:
        for group in groups:
            ref = load_n[:, group[0]]
            if np.allclose(load_n[:, j], ref, rtol=1e-9, atol=1e-12 * peak.max()):
                group.append(j)
                break
        else:
            groups.append([j])
    return [("=".join(DIRECTIONS[j] for j in g), g[0]) for g in groups]


def compute_frfs(probe: str, displacement_m: np.ndarray, loads_n: dict, dt_s: float, band_hz: float):
    """FRFs of one probe's (n, 3) displacement (static offset removed) over every load direction."""
    out = []
    for load_name, load in loads_n.items():
        for label, j in load_direction_groups(load):
            for i, direction in enumerate(DIRECTIONS):
                freq, h1 = h1_estimate(displacement_m[:, i], load[:, j], dt_s)
                out.append(FRF(probe, load_name, direction, label, freq, h1, float(np.max(np.abs(load[:, j]))),
                               fft_peaks(freq, np.abs(h1), band_hz)))
    return out


def modal_frf(frequency_hz, poles, amplitudes, start_time_s, load_n, time_s, dt_s):
    """FRF [m/N] of an identified modal model, for plotting beside the measured H1.

    poles: (K,) λ [1/s]; amplitudes: (K,) complex C, the fitted free response being Re(C e^{λ(t−t_s)}).
    The load, taken as acting at mid-step, enters through its Laplace transform F̂(λ) = Σ f_n e^{−λ t_n} Δt:
    y(t) = Σ R e^{λt} F̂(λ) + c.c. gives the residues R = C e^{−λ t_s} / (2 F̂(λ)).
    """
    omega = 2j * np.pi * np.asarray(frequency_hz)[:, None]
    t_mid = time_s - 0.5 * dt_s
    f_hat = (np.exp(-np.outer(poles, t_mid)) @ load_n) * dt_s
    residue = amplitudes * np.exp(-poles * start_time_s) / (2.0 * f_hat)
    return np.sum(residue / (omega - poles) + np.conj(residue) / (omega - np.conj(poles)), axis=1)
