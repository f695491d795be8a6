"""Maximum-likelihood refinement of modal frequencies and damping ratios (variable projection).

Model of a free response, per channel c, time t [s] from the start of the segment:
    y_c(t) = b_c + Σ_k e^{-ζ_k ω_k t} (a_kc cos ω_dk t + s_kc sin ω_dk t),   ω_dk = ω_k √(1 − ζ_k²).
It is linear in the amplitudes (b, a, s) and nonlinear in (f_k, ζ_k) only; variable projection
(Golub & Pereyra) eliminates the amplitudes by linear least squares inside the residual, so the nonlinear
solver sees 2 parameters per mode. Under Gaussian noise this is the maximum-likelihood estimate, and the
Jacobian of the projected residual gives the (marginal) covariance of (f, ζ): the standard
uncertainties reported as the confidence measure.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

#: damping ratios allowed in the fit: underdamped modes, and very slightly negative values so that an undamped
#: mode (Newmark's average acceleration adds no numerical damping) is not pinned at a bound, which would
#: bias it and invalidate its covariance (a wider negative range lets split trials run off to growing
#: exponentials); a clearly negative ζ is reported with a warning
DAMPING_BOUNDS = (-1e-4, 0.5)


@dataclass
class ModalFit:
    """Result of a refinement. Arrays have one entry per mode (ascending frequency).

    frequency_hz, damping_ratio: estimates; frequency_std_hz, damping_std: 1σ standard uncertainties;
    amplitude_m: (modes, channels) amplitude at the segment start [channel units, e.g. m];
    significance: Wald χ² of each mode's amplitudes (how far above noise it stands);
    correlation: (modes, modes) largest |correlation| between the frequencies/dampings of two modes;
    offset: (channels,) constant term b [channel units]; noise_std: (channels,) residual std;
    converged: solver status.
    """

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    frequency_std_hz: np.ndarray
    damping_std: np.ndarray
    amplitude_m: np.ndarray
    phase_rad: np.ndarray
    significance: np.ndarray
    correlation: np.ndarray
    offset: np.ndarray
    noise_std: np.ndarray
    converged: bool


def basis(params: np.ndarray, t: np.ndarray, constant: bool = True) -> np.ndarray:
    """(n, 2K + 1) model columns for params = [f_1..f_K, ζ_1..ζ_K]: cos/sin pairs, then a constant
    (left out with constant=False)."""
    k = params.size // 2
    omega = 2.0 * np.pi * params[:k]
    zeta = params[k:]
    decay = np.exp(-np.outer(t, zeta * omega))
    phase = np.outer(t, omega * np.sqrt(1.0 - zeta**2))
    cols = np.empty((t.size, 2 * k + int(constant)))
    cols[:, 0:2 * k:2] = decay * np.cos(phase)
    cols[:, 1:2 * k:2] = decay * np.sin(phase)
    if constant:
        cols[:, -1] = 1.0
    return cols


class _Projection:
    """Residual and Jacobian of the projected problem, sharing one QR per parameter vector.

    Jacobian: Kaufman's approximation J_k = −P⊥ (∂Φ/∂θ_k) c of the variable-projection Jacobian (the
    neglected term is proportional to the residual; the approximation keeps the asymptotic covariance).

    fixed: optional (n, p) columns that do not depend on `params` (other modes held fixed, and the
    constant): projected out once, so each evaluation orthogonalises only the free modes' columns
    (Frisch–Waugh–Lovell: the free columns' coefficients and the residual are those of the full model).
    """

    def __init__(self, t: np.ndarray, data: np.ndarray, fixed: np.ndarray | None = None):
        self.t = t
        self._qf = None if fixed is None else np.linalg.qr(fixed)[0]
        self.data = data if self._qf is None else data - self._qf @ (self._qf.T @ data)
        self._key, self._q, self._coef, self._cols = None, None, None, None

    def _project_fixed(self, a):
        return a if self._qf is None else a - self._qf @ (self._qf.T @ a)

    def _update(self, params):
        key = params.tobytes()
        if key != self._key:
            self._cols = basis(params, self.t, constant=self._qf is None)
            self._q, r = np.linalg.qr(self._project_fixed(self._cols))
            self._coef = np.linalg.lstsq(r, self._q.T @ self.data, rcond=None)[0]
            self._key = key

    def residual(self, params):
        self._update(params)
        return (self.data - self._q @ (self._q.T @ self.data)).ravel()

    def jacobian(self, params, columns=None):
        """(n·m, len(columns)) Jacobian; columns: parameter indices (default all)."""
        self._update(params)
        k = params.size // 2
        columns = np.arange(2 * k) if columns is None else np.asarray(columns)
        mode = columns % k                      # parameter j is f (j < k) or ζ (j >= k) of mode j mod k
        is_f = columns < k
        omega = 2.0 * np.pi * params[mode]
        zeta = params[k + mode]
        root = np.sqrt(1.0 - zeta**2)
        # σ = ζω, ω_d = ω√(1−ζ²): their derivatives with respect to f or ζ
        d_sigma = np.where(is_f, 2.0 * np.pi * zeta, omega)
        d_omega_d = np.where(is_f, 2.0 * np.pi * root, -omega * zeta / root)
        cos_col, sin_col = self._cols[:, 2 * mode], self._cols[:, 2 * mode + 1]
        # d(decay·cos)/dθ = −t (dσ decay·cos + dω_d decay·sin); d(decay·sin)/dθ = −t (dσ decay·sin − dω_d decay·cos)
        t = self.t[:, None]
        d_cos = -t * (d_sigma * cos_col + d_omega_d * sin_col)
        d_sin = -t * (d_sigma * sin_col - d_omega_d * cos_col)
        a, b = self._coef[2 * mode], self._coef[2 * mode + 1]          # (J, m) amplitudes of the columns
        deriv = d_cos.T[:, :, None] * a[:, None, :] + d_sin.T[:, :, None] * b[:, None, :]   # (J, n, m)
        deriv = self._project_fixed(deriv)
        deriv -= self._q @ (self._q.T @ deriv)       # P⊥ applied to every parameter's (n, m) block
        return -deriv.reshape(columns.size, -1).T


def refine(values: np.ndarray, dt_s: float, frequency_hz, damping_ratio, band_hz: float,
           passes: int = 1, noise_psd_factor: float = 1.0) -> ModalFit:
    """Refine initial (f, ζ) on the (n, m) free-response samples (uniform interval dt_s [s]).

    The first pass weights channels by their RMS; a second pass (passes=2) weights them by the residual
    noise level of the first (maximum likelihood when the noise level differs between channels).
    The covariance assumes white residuals; for a low-passed record `noise_psd_factor` is the share of
    the band the filter passes (the residual variance is divided by it to recover the in-band level).
    """
    t = dt_s * np.arange(values.shape[0])
    order = np.argsort(frequency_hz)
    params = np.concatenate([np.asarray(frequency_hz, float)[order],
                             np.clip(np.asarray(damping_ratio, float)[order], *DAMPING_BOUNDS)])
    k = params.size // 2
    lower = np.concatenate([np.full(k, 1e-3 / (t[-1] + dt_s)), np.full(k, DAMPING_BOUNDS[0])])
    upper = np.concatenate([np.full(k, 1.2 * band_hz), np.full(k, DAMPING_BOUNDS[1])])
    params = np.clip(params, lower * (1 + 1e-9), upper * (1 - 1e-9))

    scale = np.sqrt(np.mean((values - values.mean(axis=0)) ** 2, axis=0))
    scale[scale == 0.0] = 1.0
    result = None
    for _ in range(passes):
        data = values / scale
        problem = _Projection(t, data)
        result = optimize.least_squares(problem.residual, params, jac=problem.jacobian, bounds=(lower, upper),
                                        x_scale="jac", method="trf", xtol=1e-10, ftol=1e-10, gtol=1e-10,
                                        max_nfev=200 * (k + 1))
        params = result.x
        residual = result.fun.reshape(values.shape) * scale
        dof = max(1, values.shape[0] - (2 * k + 1))
        noise = np.sqrt(np.sum(residual**2, axis=0) / dof)
        scale = np.where(noise > 0.0, noise, scale)

    # covariance of the nonlinear parameters from the projected (reduced) problem
    data = values / scale
    n_res = data.size
    dof = max(1, n_res - (2 * k + 1) * data.shape[1] - 2 * k)
    sigma2 = float(np.sum(result.fun**2)) / dof / noise_psd_factor
    jac = result.jac
    cov = sigma2 * np.linalg.pinv(jac.T @ jac)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    safe = np.where(std > 0.0, std, 1.0)        # noise-free data: zero variance, zero correlation
    corr = cov / np.outer(safe, safe)

    # amplitudes and their significance from the linear sub-problem at the optimum
    cols = basis(params, t)
    coef, *_ = np.linalg.lstsq(cols, data, rcond=None)
    gram_inv = np.linalg.pinv(cols.T @ cols)
    significance = np.empty(k)
    for i in range(k):   # K small Wald tests, each over the 2 x channels amplitudes of one mode
        block = gram_inv[2 * i:2 * i + 2, 2 * i:2 * i + 2] * sigma2
        a = coef[2 * i:2 * i + 2]
        significance[i] = float(np.sum(a * np.linalg.solve(block, a)))
    amp_cos = coef[0:2 * k:2] * scale
    amp_sin = coef[1:2 * k:2] * scale
    pair_corr = np.maximum(np.abs(corr[:k, :k]), np.abs(corr[k:, k:]))
    np.fill_diagonal(pair_corr, 0.0)
    return ModalFit(params[:k], params[k:], std[:k], std[k:], np.hypot(amp_cos, amp_sin),
                    np.arctan2(-amp_sin, amp_cos), significance, pair_corr, coef[-1] * scale,
                    noise, bool(result.success))


def significance_threshold(n_channels: int, false_alarm: float = 1e-6) -> float:
    """χ² level a pure-noise mode (2 amplitudes per channel) exceeds with probability `false_alarm`."""
    return float(stats.chi2.isf(false_alarm, 2 * n_channels))


def local_fit(values: np.ndarray, dt_s: float, frequency_hz, damping_ratio, free, band_hz: float):
    """Fit only the modes `free` (indices), the others held at their values; amplitudes of all modes are
    still fitted. Returns (frequency_hz, damping_ratio, residual sum of squares per channel). A cheap
    screen: a few parameters instead of all, used before a full `refine`."""
    t = dt_s * np.arange(values.shape[0])
    freq = np.asarray(frequency_hz, float)
    zeta = np.asarray(damping_ratio, float)
    free = np.asarray(free, dtype=int)
    held = np.setdiff1d(np.arange(freq.size), free)
    lower = np.concatenate([np.full(free.size, 1e-3 / (t[-1] + dt_s)), np.full(free.size, DAMPING_BOUNDS[0])])
    upper = np.concatenate([np.full(free.size, 1.2 * band_hz), np.full(free.size, DAMPING_BOUNDS[1])])
    scale = np.sqrt(np.mean((values - values.mean(axis=0)) ** 2, axis=0))
    scale[scale == 0.0] = 1.0
    problem = _Projection(t, values / scale, fixed=basis(np.concatenate([freq[held], zeta[held]]), t))
    start = np.clip(np.concatenate([freq[free], zeta[free]]), lower * (1 + 1e-9), upper * (1 - 1e-9))
    result = optimize.least_squares(problem.residual, start, jac=problem.jacobian, bounds=(lower, upper),
                                    x_scale="jac", method="trf", xtol=1e-8, ftol=1e-8, gtol=1e-8)
    freq, zeta = freq.copy(), zeta.copy()
    freq[free], zeta[free] = result.x[:free.size], result.x[free.size:]
    ssr = np.sum((result.fun.reshape(values.shape) * scale) ** 2, axis=0)
    return freq, zeta, ssr
