"""Signal conditioning: uniform sampling, where the free response starts, band limiting.

All times in s, frequencies in Hz.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import signal


def uniform_samples(time_s: np.ndarray, *columns: np.ndarray):
    """Return (dt_s, time_s, columns...) on a uniform grid.

    The coupler steps with a fixed dt, so the grid is normally uniform already; a variable-step record is
    linearly interpolated onto its median step (with a warning) because every estimator below assumes a
    constant sampling interval.
    """
    time_s = np.asarray(time_s, dtype=float)
    steps = np.diff(time_s)
    dt = float(np.median(steps))
    if dt <= 0.0:
        raise ValueError("history.h5 /time is not increasing")
    if np.max(np.abs(steps - dt)) <= 1e-6 * dt:
        return (dt, time_s) + tuple(np.asarray(c, dtype=float) for c in columns)
    warnings.warn(f"non-uniform time steps (median {dt:g} s): resampled by linear interpolation")
    grid = time_s[0] + dt * np.arange(int(np.floor((time_s[-1] - time_s[0]) / dt)) + 1)
    resampled = tuple(np.column_stack([np.interp(grid, time_s, c[:, j]) for j in range(c.shape[1])])
                      if c.ndim == 2 else np.interp(grid, time_s, c) for c in columns)
    return (dt, grid) + resampled


@dataclass
class Excitation:
    """How a record was excited.

    kind: "impulse" (load returns to a constant, normally zero), "free_decay" (no load at all) or
        "sustained" (the load still varies at the end of the record: no free response to fit)
    free_start_index: first sample of the free response (the load is constant from there on)
    """

    kind: str
    free_start_index: int


def classify_excitation(loads: dict[str, np.ndarray]) -> Excitation:
    """Find the sample after which every load is constant (its final value)."""
    active = [np.asarray(v, dtype=float) for v in loads.values()]
    active = [v for v in active if v.size and np.max(np.abs(v)) > 0.0]
    if not active:
        return Excitation("free_decay", 0)
    last_change = 0
    for load in active:
        scale = np.max(np.abs(load))
        moving = np.any(np.abs(load - load[-1]) > 1e-9 * scale, axis=1)
        if moving.any():
            last_change = max(last_change, int(np.flatnonzero(moving)[-1]) + 1)
    if last_change >= active[0].shape[0] - 4 and last_change > 1:   # (not a pulse in the first step)
        return Excitation("sustained", last_change)
    return Excitation("impulse", last_change)


#: samples per period of the highest frequency of interest between Hankel rows / recurrence lags:
#: poles stay well away from z = 1 (ill-conditioned) and from the Nyquist frequency of the lag
SAMPLING_OVER_BAND = 10.0


def lag_stride(dt_s: float, band_hz: float) -> int:
    """Samples between Hankel block rows (ERA) or recurrence lags (LSCE) for a band up to band_hz."""
    return max(1, int(np.floor(1.0 / (dt_s * SAMPLING_OVER_BAND * band_hz))))


def dominant_band_hz(values: np.ndarray, dt_s: float, relative_level: float = 2e-3) -> float:
    """Highest frequency [Hz] with a spectral peak above `relative_level` of the largest peak,
    times 1.25, from a Hann-windowed, zero-padded amplitude spectrum of all channels."""
    n = values.shape[0]
    window = signal.windows.hann(n)[:, None]
    nfft = int(2 ** np.ceil(np.log2(4 * n)))
    spectrum = np.abs(np.fft.rfft((values - values.mean(axis=0)) * window, n=nfft, axis=0)).max(axis=1)
    freqs = np.fft.rfftfreq(nfft, dt_s)
    peaks, _ = signal.find_peaks(spectrum, height=relative_level * spectrum.max())
    peaks = peaks[freqs[peaks] > 0]
    top = freqs[peaks].max() if peaks.size else freqs[np.argmax(spectrum)]
    return float(min(1.25 * top + 4.0 / (n * dt_s), 0.4 / dt_s))


#: the maximum-likelihood refinement's cost grows with the samples; above this many a record is
#: low-pass filtered and decimated first (a 20 s record at dt = 5 ms has 4000)
MAX_FIT_SAMPLES = 6000


@dataclass
class Reduced:
    """A record low-passed with a linear-phase FIR ('valid' part only: no edge transients) and decimated.

    values: (n', m); dt_s: new interval; delay_s: time of the first kept sample after the input's first;
    passband_fraction: share of the new Nyquist band the filter passes (white input noise keeps its
    in-band level but loses this fraction of its variance: the residual variance must be divided by it).
    """

    values: np.ndarray
    dt_s: float
    delay_s: float
    passband_fraction: float


def reduce_rate(values: np.ndarray, dt_s: float, band_hz: float, max_samples: int = MAX_FIT_SAMPLES) -> Reduced:
    n = values.shape[0]
    q = int(np.ceil(n / max_samples))
    q = min(q, lag_stride(dt_s, band_hz))           # keep >= SAMPLING_OVER_BAND samples per band period
    if q <= 1:
        return Reduced(values, dt_s, 0.0, 1.0)
    cutoff_fraction = 0.8                           # of the decimated Nyquist frequency
    taps = signal.firwin(16 * q + 1, cutoff_fraction / q)
    filtered = signal.oaconvolve(values, taps[:, None], mode="valid", axes=0)
    half = (taps.size - 1) // 2
    return Reduced(filtered[::q], dt_s * q, half * dt_s, cutoff_fraction)
