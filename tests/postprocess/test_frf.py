"""H1 FRF, load-direction handling, excitation classification and FFT peak picking."""
import numpy as np
import pytest

from postprocess import synthetic as syn
from postprocess.frf import compute_frfs, fft_peaks, h1_estimate, load_direction_groups, modal_frf
from postprocess.signals import classify_excitation


def _sdof_record(record_s, zeta=0.05, f_n=1.0, mass=10.0, dt=0.005):
    mode = syn.SyntheticMode(f_n, zeta, (1.0, 0.0, 0.0))
    rec = syn.pluck_record({"p": [mode]}, record_s=record_s, dt_s=dt, force_n=(100.0, 0.0, 0.0),
                           pulse_duration_s=dt, static_offset_m=(0, 0, 0), modal_mass_kg=mass)
    return rec, mode, mass


def test_h1_of_sdof_matches_receptance():
    # SDOF, m = 10 kg, f = 1 Hz, ζ = 5 %, record 40 s (the response decays to e^-12.6 ≈ 3e-6: no leakage).
    # Exact H = 1/(k − mω² + icω). The record holds the response at step ends to a pulse during the
    # first step; H1 divides by the sampled pulse, which places it at the step end instead of mid-step:
    # a phase error ω·dt/2 and a magnitude error O((ω dt)²) ≈ 1e-3 at 1 Hz — the 1 % tolerance on the
    # magnitude covers it with margin up to 2 Hz.
    rec, mode, mass = _sdof_record(40.0)
    disp = rec.displacement_m["p"][:, 0]
    freq, h1 = h1_estimate(disp - 0.0, rec.loads_n["pluck"][:, 0], 0.005)
    omega = 2 * np.pi * freq
    k = mass * (2 * np.pi * mode.frequency_hz) ** 2
    c = 2 * mode.damping_ratio * np.sqrt(k * mass)
    exact = 1.0 / (k - mass * omega**2 + 1j * c * omega)
    band = (freq > 0.05) & (freq < 2.0)
    assert np.allclose(np.abs(h1[band]), np.abs(exact[band]), rtol=1e-2)
    # static receptance 1/k at f → 0 (DC bin)
    assert abs(h1[0]) == pytest.approx(1.0 / k, rel=1e-2)


def test_modal_frf_of_identified_model_matches_h1():
    # the model FRF built from the fitted free response (modal_frf) must equal H1 of a fully decayed
    # record; the same 1 % as above (same pulse-placement error)
    from postprocess.identify import identify
    rec, mode, _ = _sdof_record(40.0)
    disp = rec.displacement_m["p"]
    exc = classify_excitation(rec.loads_n)
    ident = identify(disp, 0.005, exc.free_start_index, rec.time_s[0], band_hz=3.0)
    fit = ident.fit
    omega = 2 * np.pi * fit.frequency_hz
    poles = -fit.damping_ratio * omega + 1j * omega * np.sqrt(1 - fit.damping_ratio**2)
    amps = fit.amplitude_m[:, 0] * np.exp(1j * fit.phase_rad[:, 0])
    freq, h1 = h1_estimate(disp[:, 0], rec.loads_n["pluck"][:, 0], 0.005)
    band = (freq > 0.05) & (freq < 2.0)
    model = modal_frf(freq[band], poles, amps, ident.segment_start_s, rec.loads_n["pluck"][:, 0], rec.time_s, 0.005)
    assert np.allclose(np.abs(model), np.abs(h1[band]), rtol=1e-2)


def test_fft_peak_is_bin_limited():
    # the seed's method: on a 5 s record the peak lands on the 0.2 Hz grid, error up to half a bin
    rec, mode, _ = _sdof_record(5.0, zeta=0.01, f_n=1.09)
    freq, h1 = h1_estimate(rec.displacement_m["p"][:, 0], rec.loads_n["pluck"][:, 0], 0.005)
    peaks = fft_peaks(freq, np.abs(h1), 3.0)
    assert peaks == [pytest.approx(1.0)]      # 1.09 Hz reads as the 1.0 Hz bin


def test_load_direction_groups():
    t = np.zeros((10, 3))
    t[0] = [1e3, 1e3, 1e3]
    assert load_direction_groups(t) == [("x=y=z", 0)]
    t[0] = [1e3, 0.0, 0.0]
    assert load_direction_groups(t) == [("x", 0)]
    t[0] = [1e3, 2e3, 0.0]
    assert load_direction_groups(t) == [("x", 0), ("y", 1)]


def test_frfs_per_probe_and_direction():
    # the seed's pluck: one load, equal components -> one column per displacement direction, H = u_i / F_j
    rec = syn.pluck_record({"a": syn.SEED_LIKE_MODES[:3]}, record_s=5.0)
    disp = rec.displacement_m["a"] - rec.displacement_m["a"][0]
    frfs = compute_frfs("a", disp, rec.loads_n, 0.005, 4.0)
    assert [(f.response_direction, f.load_direction) for f in frfs] == [("x", "x=y=z"), ("y", "x=y=z"), ("z", "x=y=z")]
    assert all(f.force_component_n == 1e3 for f in frfs)


def test_classify_excitation():
    n = 100
    impulse = np.zeros((n, 3))
    impulse[0] = 1.0
    assert classify_excitation({"p": impulse}).kind == "impulse"
    assert classify_excitation({"p": impulse}).free_start_index == 1
    assert classify_excitation({}).kind == "free_decay"
    assert classify_excitation({"p": np.zeros((n, 3))}).kind == "free_decay"
    step = np.zeros((n, 3))
    step[10:] = 5.0
    exc = classify_excitation({"p": step})
    assert (exc.kind, exc.free_start_index) == ("impulse", 10)   # constant from sample 10 on
    harmonic = np.sin(np.arange(n))[:, None] * np.ones(3)
    assert classify_excitation({"p": harmonic}).kind == "sustained"
