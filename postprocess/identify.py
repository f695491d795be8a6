"""Parametric modal identification of a free response: candidates from ERA (or LSCE), stabilisation,
then maximum-likelihood refinement with statistical pruning.

Why this chain (measured with benchmarks/record_length.py, see docs/postprocess.md): raw ERA poles need
8 s where the refined ones need 6 s for the 11 seed-like modes at 0.1 % noise, and raw LSCE poles stay
biased (~0.5 % in f) at any length; refined from either candidate set the result is the same maximum-
likelihood optimum, with standard uncertainties. ERA is the default: its SVD truncation gives fewer
spurious candidates, so the pruning and split rounds cost 2.8x less time than from LSCE.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .era import era_poles
from .lsce import lsce_poles
from .model_selection import fit_and_prune, split_modes
from .refine import ModalFit
from .signals import dominant_band_hz, lag_stride, reduce_rate
from .stabilisation import select_candidates

METHODS = {"era": era_poles, "lsce": lsce_poles}
#: fewest free-response samples worth a fit (ERA needs a few block rows and columns)
MIN_SAMPLES = 16
DIRECTIONS = ("x", "y", "z")
#: two modes closer than this many combined standard uncertainties are not separated by the data
SEPARATION_SIGMAS = 3.0
#: above this |correlation| between two modes' parameters the data barely tells them apart
CORRELATION_LIMIT = 0.95


@dataclass
class IdentifiedMode:
    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_ratio_std: float
    stability: float
    significance: float
    amplitude: dict            # direction/channel name -> amplitude at the segment start [channel units]
    direction: str             # channel with the largest amplitude
    confidence: str = "high"   # high | medium | low (rules in `_confidence`)
    confidence_reason: str = ""
    separated: bool = True
    below_fft_bin: bool = False    # a neighbour is closer than 1/T: an FFT of this record merges them
    warnings: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "frequency_std_hz": self.frequency_std_hz, "damping_ratio_std": self.damping_ratio_std,
                "confidence": self.confidence, "confidence_reason": self.confidence_reason,
                "stability": self.stability,
                "significance_chi2": self.significance, "direction": self.direction,
                "amplitude": self.amplitude, "separated": self.separated,
                "closer_than_fft_bin": self.below_fft_bin, "warnings": list(self.warnings)}


@dataclass
class Identification:
    modes: list
    method: str
    band_hz: float
    segment_start_s: float
    segment_length_s: float
    sampling_interval_s: float
    model_order: int
    offset: np.ndarray
    fit: ModalFit | None
    warnings: list = field(default_factory=list)


def _confidence(mode: IdentifiedMode) -> tuple[str, str]:
    """(label, reason) from the standard uncertainties of the maximum-likelihood fit:
    high: 1σ better than 0.1 % in f and 10 % in ζ, and separated from its neighbours;
    low: not separated, or ζ uncertain by more than 30 %, or f by more than 1 %;
    medium otherwise. (`stability`, the share of ERA/LSCE model orders that found the pole, is reported
    beside it but not used: modes resolved by the split test are never seen by ERA.)"""
    rel_f = mode.frequency_std_hz / mode.frequency_hz
    # relative to max(|ζ|, 1e-4): an undamped mode's ζ ≈ 0 ± 1e-8 is well determined
    rel_z = mode.damping_ratio_std / max(abs(mode.damping_ratio), 1e-4)
    if not mode.separated:
        return "low", "not separated from a neighbouring mode"
    if rel_z > 0.3 or rel_f > 0.01:
        return "low", f"1σ is {100 * rel_f:.2g} % of f and {100 * rel_z:.2g} % of ζ"
    if rel_f < 1e-3 and rel_z < 0.1:
        return "high", f"1σ is {100 * rel_f:.2g} % of f and {100 * rel_z:.2g} % of ζ"
    return "medium", f"1σ is {100 * rel_f:.2g} % of f and {100 * rel_z:.2g} % of ζ"


def _candidates(values, dt_s, band_hz, method, stride, max_order):
    scale = values.std(axis=0)
    data = values / np.where(scale > 0.0, scale, 1.0)
    usable = (values.shape[0] - stride) // (2 * stride) * values.shape[1]   # Hankel rows available
    top = int(min(max_order, 2 * (usable // 2)))
    poles = METHODS[method](data, dt_s, range(4, top + 1, 2), stride)
    return select_candidates(poles, band_hz, min_hz=0.5 / (values.shape[0] * dt_s))


def identify(values: np.ndarray, dt_s: float, start_index: int = 0, start_time_s: float = 0.0,
             method: str = "era", band_hz: float | None = None, channel_names=DIRECTIONS,
             refine_fit: bool = True, max_order: int = 80) -> Identification:
    """Identify the modes in the free response values[start_index:] ((n, m), uniform interval dt_s [s],
    sample i at start_time_s + i·dt_s).

    band_hz: highest frequency of interest [Hz] (default: from the spectrum, `dominant_band_hz`).
    refine_fit: False returns the raw ERA/LSCE poles of the stabilisation diagram (method comparison).
    """
    values = np.asarray(values, dtype=float)
    raw_all = values[start_index:]
    if raw_all.shape[0] < MIN_SAMPLES:
        raise ValueError(f"free response too short: {raw_all.shape[0]} samples (at least {MIN_SAMPLES})")
    live = np.ptp(raw_all, axis=0) > 0.0
    if not live.any():
        raise ValueError("the probe does not move: nothing to identify")
    raw = raw_all[:, live]
    names = [c for c, ok in zip(channel_names, live) if ok]
    if band_hz is None:
        band_hz = dominant_band_hz(raw, dt_s)
    band_hz = min(band_hz, 0.4 / dt_s)
    length_s = raw.shape[0] * dt_s
    segment_start_s = start_time_s + start_index * dt_s
    # long, finely sampled records are decimated first (cost); the usual pluck record is used as is
    reduced = reduce_rate(raw, dt_s, band_hz)
    raw, dt_s, psd = reduced.values, reduced.dt_s, reduced.passband_fraction
    segment_start_s += reduced.delay_s
    stride = lag_stride(dt_s, band_hz)
    cands = _candidates(raw, dt_s, band_hz, method, stride, max_order)

    if refine_fit:
        # the refinement uses every (raw) sample: white noise stays white, so the fit is maximum likelihood
        fit, freq, zeta = fit_and_prune(raw, dt_s, cands.frequency_hz, cands.damping_ratio, band_hz)
        fit, freq, zeta = split_modes(raw, dt_s, fit, freq, zeta, band_hz)
        if fit is not None:   # final pass weights each channel by its own noise level
            fit, freq, zeta = fit_and_prune(raw, dt_s, freq, zeta, band_hz, passes=2, noise_psd_factor=psd,
                                            final=True)
    else:
        fit, freq, zeta = None, cands.frequency_hz, cands.damping_ratio
    modes = []
    for i in range(freq.size):
        near = np.abs(cands.frequency_hz - freq[i]) if cands.frequency_hz.size else np.array([np.inf])
        stab = float(cands.stability[np.argmin(near)]) if near.min() < 0.01 * freq[i] else 0.0
        if fit is not None:
            amp = {name: float(a) for name, a in zip(names, fit.amplitude_m[i])}
            mode = IdentifiedMode(float(freq[i]), float(zeta[i]), float(fit.frequency_std_hz[i]),
                                  float(fit.damping_std[i]), stab, float(fit.significance[i]), amp,
                                  max(amp, key=amp.get))
        else:
            mode = IdentifiedMode(float(freq[i]), float(zeta[i]), float("nan"), float("nan"), stab,
                                  float("nan"), {}, "")
        modes.append(mode)
    warnings_out: list = []
    if fit is not None:
        _check_separation(modes, fit, length_s)
        for mode in modes:
            if mode.damping_ratio < -3 * mode.damping_ratio_std:
                mode.warnings.append(f"mode at {mode.frequency_hz:.4f} Hz grows (ζ = {mode.damping_ratio:.2e} ± "
                                     f"{mode.damping_ratio_std:.1e}): self-excited or numerically unstable")
    for mode in modes:
        mode.confidence, mode.confidence_reason = _confidence(mode) if fit is not None else ("unrefined", "")
        warnings_out.extend(w for w in mode.warnings if w not in warnings_out)
    offset = fit.offset if fit is not None else np.zeros(int(live.sum()))
    return Identification(modes, method + ("+ml" if refine_fit else ""), band_hz, segment_start_s,
                          length_s, dt_s, cands.order, offset, fit, warnings_out)


def _check_separation(modes, fit: ModalFit, length_s: float):
    """Flag neighbouring modes the data cannot tell apart."""
    for i in range(len(modes) - 1):
        a, b = modes[i], modes[i + 1]
        gap = b.frequency_hz - a.frequency_hz
        sigma = np.hypot(a.frequency_std_hz, b.frequency_std_hz)
        corr = fit.correlation[i, i + 1]
        if gap < SEPARATION_SIGMAS * sigma or corr > CORRELATION_LIMIT:
            text = (f"modes at {a.frequency_hz:.4f} Hz and {b.frequency_hz:.4f} Hz cannot be separated "
                    f"(gap {gap:.2e} Hz, combined 1σ {sigma:.2e} Hz, parameter correlation {corr:.2f}); "
                    "a longer record or another probe is needed")
            for m in (a, b):
                m.separated = False
                m.warnings.append(text)
        elif gap < 1.0 / length_s:
            # not a warning: the data separate them, a plain FFT of this record would not
            a.below_fft_bin = b.below_fft_bin = True
