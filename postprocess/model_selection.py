"""Which modes the data support: refinement with statistical pruning, and the split test for pairs closer
than the FFT bin. Works on the raw (n, m) free-response samples at interval dt_s [s]."""
from __future__ import annotations

import numpy as np
from scipy import stats

from .refine import DAMPING_BOUNDS, basis, local_fit, refine, significance_threshold

#: false-alarm probability of the likelihood-ratio test that accepts a split
SPLIT_FALSE_ALARM = 1e-6


def fit_and_prune(values, dt_s, freq, zeta, band_hz, passes=1, noise_psd_factor=1.0, final=False):
    """Refine, drop the modes that are noise (χ² below the false-alarm level), sit at a bound, left the
    band or duplicate a neighbour (two candidates converged onto one mode); refit until none is dropped."""
    threshold = significance_threshold(values.shape[1])
    fit = None
    while freq.size:
        fit = refine(values, dt_s, freq, zeta, band_hz, passes=passes, noise_psd_factor=noise_psd_factor)
        f, z = fit.frequency_hz, fit.damping_ratio
        at_bound = z >= 0.99 * DAMPING_BOUNDS[1]
        if final:
            # in the final model a mode pinned at the lower damping bound has no determined damping: noise
            # fitted by a growing oscillation (earlier passes may still move such a mode to a real one)
            at_bound |= z <= 0.99 * DAMPING_BOUNDS[0]
        drop = (fit.significance < threshold) | at_bound | (f > band_hz)
        # duplicates are neighbours in frequency: the refinement may move modes past each other, so compare
        # in sorted order (comparing in input order took negative gaps for duplicates and dropped real modes)
        order = np.argsort(f, kind="stable")
        fs, sd, sig = f[order], fit.frequency_std_hz[order], fit.significance[order]
        sigma = np.hypot(sd[1:], sd[:-1])
        for i in np.flatnonzero(np.diff(fs) < np.maximum(1e-6 * fs[1:], 0.5 * sigma)):
            drop[order[i] if sig[i] < sig[i + 1] else order[i + 1]] = True
        if not drop.any():
            return fit, f, z
        freq, zeta = f[~drop], z[~drop]     # strictly fewer modes each round: the loop ends
    return None, freq, zeta


def _ssr(fit_values, dt_s, freq, zeta):
    """Residual sum of squares of each channel, after the linear amplitudes are fitted."""
    cols = basis(np.concatenate([freq, zeta]), dt_s * np.arange(fit_values.shape[0]))
    coef, *_ = np.linalg.lstsq(cols, fit_values, rcond=None)
    return np.sum((fit_values - cols @ coef) ** 2, axis=0)


def split_modes(raw, dt_s, fit, freq, zeta, band_hz):
    """Test every mode for being an unresolved pair: split it into two a quarter of an FFT bin apart and
    keep the split when the refitted pair survives pruning and the likelihood-ratio test (ΔSSR/σ² over
    the 2 + 2m added parameters, false-alarm 1e-6) accepts it.

    The candidate stage (ERA/LSCE) returns one pole for two modes much closer than 1/T; this step resolves
    pairs like the seed's 2.21/2.23 Hz from a 5 s record. Best first: every mode's split is screened with
    only its two halves free (cheap), the most promising is refitted fully, and the screen is redone on
    the new model — a model still missing a mode distorts its neighbours, so order matters.
    """
    if fit is None:
        return fit, freq, zeta
    n, m = raw.shape
    threshold = float(stats.chi2.isf(SPLIT_FALSE_ALARM, 2 + 2 * m))
    max_modes = 3 * freq.size + 10        # a safety bound: every accepted split passes a 1e-6 test
    delta = 0.25 / (n * dt_s)
    rejected: list = []          # modes whose full split failed since the model last changed
    while freq.size < max_modes:
        ssr_before = _ssr(raw, dt_s, freq, zeta)
        noise2 = ssr_before / max(1, n - 2 * freq.size - 1)
        screened = []
        for i in range(freq.size):          # K small fits of 4 parameters each
            if any(abs(freq[i] - v) < 0.2 * delta for v in rejected):
                continue
            trial_f = np.concatenate([np.delete(freq, i), [freq[i] - delta, freq[i] + delta]])
            trial_z = np.concatenate([np.delete(zeta, i), [zeta[i], zeta[i]]])
            f_loc, z_loc, ssr_loc = local_fit(raw, dt_s, trial_f, trial_z, [freq.size - 1, freq.size], band_hz)
            gain = float(np.sum((ssr_before - ssr_loc) / noise2))
            if gain > threshold:
                screened.append((gain, i, f_loc, z_loc))
        for gain, i, f_loc, z_loc in sorted(screened, key=lambda e: -e[0]):
            new_fit, f2, z2 = fit_and_prune(raw, dt_s, f_loc, z_loc, band_hz)
            if new_fit is not None and f2.size > freq.size and \
                    float(np.sum((ssr_before - _ssr(raw, dt_s, f2, z2)) / noise2)) > threshold:
                fit, freq, zeta = new_fit, f2, z2
                rejected = []
                break
            rejected.append(freq[i])
        else:
            return fit, freq, zeta
    return fit, freq, zeta
