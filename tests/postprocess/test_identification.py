"""Modal identification against synthetic pluck tests with known modes (postprocess.synthetic: exact
modal responses, so every error below comes from the identification and the noise)."""
import numpy as np
import pytest

from postprocess import synthetic as syn
from postprocess.identify import identify
from postprocess.signals import classify_excitation

DT = 0.005   # s, the seed case's time step


def _identify_record(modes, record_s, noise, seed=0, method="era"):
    rec = syn.pluck_record({"probe": modes}, record_s=record_s, dt_s=DT, noise_ratio=noise, seed=seed)
    disp = rec.displacement_m["probe"]
    exc = classify_excitation(rec.loads_n)
    return identify(disp - disp[0], DT, exc.free_start_index, rec.time_s[0], method=method)


def _match(true_modes, found):
    """Nearest identified mode for each true mode (one-to-one)."""
    pairs, used = [], set()
    for mode in true_modes:
        i = min((j for j in range(len(found)) if j not in used),
                key=lambda j: abs(found[j].frequency_hz - mode.frequency_hz))
        used.add(i)
        pairs.append((mode, found[i]))
    return pairs


@pytest.fixture(scope="module")
def seed_like():
    # 11 modes in 0.45-2.95 Hz incl. the seed's 2.21/2.23 Hz pair and a 1.01/1.09/1.12 Hz triplet,
    # ζ = 0.5-2 %, 5 s record (FFT bin 0.2 Hz: the pair is a tenth of a bin apart), white noise of 0.05 %
    # of the RMS response. A coupled run's output noise comes from the coupling tolerance (1e-5 relative
    # displacement) and the solvers' tolerances, well below this level. The errors here are the
    # statistical ones of a maximum-likelihood fit (∝ noise): at 5e-4 the worst over six noise seeds is
    # 0.06 % / 6.5 %; at 1e-3 this 11-mode set needs 6 s (benchmarks/record_length.py, docs).
    return _identify_record(syn.SEED_LIKE_MODES, 5.0, 5e-4)


def test_seed_like_modes_from_5s_record(seed_like):
    found = seed_like.modes
    assert len(found) == len(syn.SEED_LIKE_MODES)
    for true, mode in _match(syn.SEED_LIKE_MODES, found):
        # the acceptance limits: 0.1 % in frequency, 10 % in damping
        assert abs(mode.frequency_hz / true.frequency_hz - 1) <= 1e-3, (true, mode)
        assert abs(mode.damping_ratio / true.damping_ratio - 1) <= 0.10, (true, mode)


def test_close_pair_at_higher_noise():
    # the seed's pair with three separated modes at 0.1 % noise: 5 s is enough (minimum 4 s, benchmark)
    modes = [syn.SEED_LIKE_MODES[i] for i in (0, 1, 4, 6, 7)]
    ident = _identify_record(modes, 5.0, 1e-3, seed=1)
    assert len(ident.modes) == len(modes)
    for true, mode in _match(modes, ident.modes):
        assert abs(mode.frequency_hz / true.frequency_hz - 1) <= 1e-3
        assert abs(mode.damping_ratio / true.damping_ratio - 1) <= 0.10


def test_close_pair_is_resolved_and_flagged_below_fft_bin(seed_like):
    pair = [m for m in seed_like.modes if 2.19 < m.frequency_hz < 2.25]
    assert len(pair) == 2
    assert all(m.separated and m.below_fft_bin for m in pair)
    # the two modes differ in shape (y- and z-dominant in the synthetic set): the directions say so
    assert {m.direction for m in pair} == {"y", "z"}


def test_reported_uncertainty_covers_the_error(seed_like):
    # 1σ from the maximum-likelihood covariance: with 22 estimated (f, ζ) a 4σ excursion has a ~0.1 %
    # chance, so every error must lie within 4σ if the uncertainties are honest
    for true, mode in _match(syn.SEED_LIKE_MODES, seed_like.modes):
        assert abs(mode.frequency_hz - true.frequency_hz) <= 4 * mode.frequency_std_hz, (true, mode)
        assert abs(mode.damping_ratio - true.damping_ratio) <= 4 * mode.damping_ratio_std, (true, mode)
    # and they are not vacuous: at this noise every frequency 1σ is below the 0.1 % limit (the weakest
    # member of the 1.01/1.09/1.12 Hz triplet has the largest, about 0.03 %)
    assert all(m.frequency_std_hz < 1e-3 * m.frequency_hz for m in seed_like.modes)


def test_lsce_candidates_reach_the_same_modes():
    # the alternative candidate stage, on the well separated modes plus the pair (the refinement is shared)
    modes = [syn.SEED_LIKE_MODES[i] for i in (0, 1, 4, 6, 7)]
    ident = _identify_record(modes, 5.0, 1e-3, method="lsce")
    assert len(ident.modes) == len(modes)
    for true, mode in _match(modes, ident.modes):
        assert abs(mode.frequency_hz / true.frequency_hz - 1) <= 1e-3
        assert abs(mode.damping_ratio / true.damping_ratio - 1) <= 0.10


def test_pure_noise_gives_no_mode():
    # the significance test (false-alarm 1e-6 per mode) must reject every candidate ERA makes of noise
    rng = np.random.default_rng(3)
    noise = rng.standard_normal((1000, 3)) * 1e-3
    ident = identify(noise, DT, 0, DT, band_hz=5.0)
    assert ident.modes == []


def test_free_decay_single_mode_oscillator():
    # rigid oscillator of docs/design.md §4 (m = 7.3 kg, k = 2900 N/m) with c giving ζ = 1 %, released from
    # 10 mm: f = √(k/m)/(2π) = 3.1722 Hz; noise-free, so the estimate is exact to solver tolerance
    mass, stiffness, zeta = 7.3, 2900.0, 0.01
    f_n = np.sqrt(stiffness / mass) / (2 * np.pi)
    t = DT * np.arange(1, 1001)
    x = syn.free_decay(t, [syn.SyntheticMode(f_n, zeta, (1.0, 0.0, 0.0))], [0.01])
    ident = identify(x - x[0], DT, 0, t[0])
    assert len(ident.modes) == 1
    mode = ident.modes[0]
    assert mode.frequency_hz == pytest.approx(f_n, rel=1e-7)
    assert mode.damping_ratio == pytest.approx(zeta, rel=1e-5)
    assert mode.direction == "x"
    # the fitted constant is the equilibrium relative to the first sample: 0 − x(dt)
    assert ident.offset[0] == pytest.approx(-x[0, 0], rel=1e-6)


def test_undamped_free_decay():
    # the oscillator example of docs/design.md §4 has damping 0.0: ζ must come out at ~0, not an artefact
    f_n = 3.1722
    t = DT * np.arange(1, 801)
    x = syn.free_decay(t, [syn.SyntheticMode(f_n, 0.0, (0.0, 1.0, 0.0))], [0.01])
    ident = identify(x - x[0], DT, 0, t[0])
    assert len(ident.modes) == 1
    assert ident.modes[0].frequency_hz == pytest.approx(f_n, rel=1e-7)
    assert ident.modes[0].damping_ratio < 1e-5


def test_finely_sampled_long_record_is_decimated_consistently():
    # 10 s at dt = 0.5 ms (20 000 samples) goes through the FIR + decimation path; frequencies and
    # dampings must still meet the 0.1 % / 10 % limits and lie within 4σ (the σ correction for the
    # filtered noise's reduced variance keeps the uncertainties honest)
    modes = [syn.SEED_LIKE_MODES[i] for i in (0, 4, 6, 7)]
    rec = syn.pluck_record({"probe": modes}, record_s=10.0, dt_s=5e-4, noise_ratio=1e-3, seed=4,
                           pulse_duration_s=5e-3)
    disp = rec.displacement_m["probe"]
    exc = classify_excitation(rec.loads_n)
    ident = identify(disp - disp[0], 5e-4, exc.free_start_index, rec.time_s[0])
    assert ident.sampling_interval_s > 5e-4
    assert len(ident.modes) == len(modes)
    for true, mode in _match(modes, ident.modes):
        assert abs(mode.frequency_hz / true.frequency_hz - 1) <= 1e-3
        assert abs(mode.damping_ratio / true.damping_ratio - 1) <= 0.10
        assert abs(mode.frequency_hz - true.frequency_hz) <= 4 * mode.frequency_std_hz
