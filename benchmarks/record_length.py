"""Minimum record length for 0.1 % frequency and 10 % damping accuracy, per identification method.

Synthetic pluck tests (postprocess.synthetic: exact modal responses to a 5 ms rectangular pulse, sampled
at dt = 5 ms, white noise) are identified from records of growing length; a length passes when every
true mode is found with |Δf|/f <= 0.1 % and |Δζ|/ζ <= 10 % for every noise seed tried. The minimum record
length is the shortest length from which all longer tested lengths pass. A plain FFT resolves 1/T.

    PYTHONPATH=. python3 benchmarks/record_length.py [--noise 1e-3] [--case seed11|pair5] [--seeds 2]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from postprocess import synthetic as syn
from postprocess.frf import fft_peaks, h1_estimate
from postprocess.identify import identify
from postprocess.signals import classify_excitation

CASES = {
    "seed11": syn.SEED_LIKE_MODES,
    # the seed's close pair with three well separated modes
    "pair5": [syn.SEED_LIKE_MODES[i] for i in (0, 1, 4, 6, 7)],
}
FREQUENCY_LIMIT = 1e-3
DAMPING_LIMIT = 0.10


def errors(modes, ident_modes):
    """(max |Δf|/f, max |Δζ|/ζ) over the true modes, matched one-to-one to the nearest identified mode;
    (inf, inf) when a true mode has no identified mode within 1 %."""
    found = sorted(ident_modes, key=lambda m: m.frequency_hz)
    used = set()
    worst_f = worst_z = 0.0
    for mode in modes:
        options = [(abs(m.frequency_hz / mode.frequency_hz - 1), i) for i, m in enumerate(found) if i not in used]
        if not options:
            return np.inf, np.inf
        err, i = min(options)
        if err > 0.01:
            return np.inf, np.inf
        used.add(i)
        worst_f = max(worst_f, err)
        worst_z = max(worst_z, abs(found[i].damping_ratio / mode.damping_ratio - 1))   # NaN for FFT peaks
    return worst_f, worst_z


class _Peak:
    """An FFT peak as a 'mode': frequency only (plain peak picking gives no damping)."""

    def __init__(self, frequency_hz):
        self.frequency_hz, self.damping_ratio = frequency_hz, np.nan


def fft_peak_modes(disp, loads, band_hz=3.5):
    """The seed's method: peaks of the H1 magnitude, summed over the three directions, on the 1/T grid."""
    freq = None
    total = 0.0
    for i in range(3):
        freq, h1 = h1_estimate(disp[:, i], loads[:, 0], 0.005)
        total = total + np.abs(h1)
    return [_Peak(f) for f in fft_peaks(freq, total, band_hz, prominence=0.01)]


def evaluate(case, length_s, noise, method, refine_fit, seeds):
    worst_f = worst_z = 0.0
    for seed in range(seeds):
        rec = syn.pluck_record({"probe": CASES[case]}, record_s=length_s, noise_ratio=noise, seed=seed)
        disp = rec.displacement_m["probe"]
        exc = classify_excitation(rec.loads_n)
        if method == "fft":
            found = fft_peak_modes(disp - disp[0], rec.loads_n["pluck"])
        else:
            found = identify(disp - disp[0], 0.005, exc.free_start_index, rec.time_s[0], method=method,
                             refine_fit=refine_fit).modes
        ef, ez = errors(CASES[case], found)
        worst_f, worst_z = max(worst_f, ef), max(worst_z, ez)
    return worst_f, worst_z


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--noise", type=float, default=1e-3, help="noise std / RMS response")
    parser.add_argument("--case", choices=sorted(CASES), default="seed11")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--lengths", default="2,3,4,5,6,8,10,15,20", help="record lengths [s]")
    parser.add_argument("--methods", default="era+ml,lsce+ml,era,lsce,fft",
                        help="era/lsce: raw poles of the stabilisation diagram; +ml: with the maximum-"
                             "likelihood refinement and split test (the default pipeline is era+ml); "
                             "fft: plain peak picking on the H1 FFT (the seed's method)")
    args = parser.parse_args()
    lengths = [float(v) for v in args.lengths.split(",")]
    print(f"case {args.case} ({len(CASES[args.case])} modes), noise {args.noise:g} of RMS, {args.seeds} seeds, "
          f"limits: frequency {100 * FREQUENCY_LIMIT:g} %, damping {100 * DAMPING_LIMIT:g} %")
    print(f"{'method':>9} " + " ".join(f"{f'T={L:g}s':>14}" for L in lengths) + "   minimum T   time/run")
    for method in args.methods.split(","):
        base, refine_fit = method.replace("+ml", ""), method.endswith("+ml")
        cells, passed = [], []
        start = time.perf_counter()
        for length in lengths:
            ef, ez = evaluate(args.case, length, args.noise, base, refine_fit, args.seeds)
            ok = ef <= FREQUENCY_LIMIT and ez <= DAMPING_LIMIT
            passed.append(ok)
            ztext = "no ζ" if np.isnan(ez) else f"{100 * ez:.0f}%"
            cells.append("missed" if not np.isfinite(ef) else f"{100 * ef:.3f}%/{ztext}{'*' if ok else ' '}")
        cost = (time.perf_counter() - start) / (len(lengths) * args.seeds)
        minimum = next((lengths[i] for i in range(len(lengths)) if all(passed[i:])), None)
        text = f"{minimum:g} s (FFT bin {1 / minimum:.3f} Hz)" if minimum else "not reached"
        print(f"{method:>9} " + " ".join(f"{c:>14}" for c in cells) + f"   {text}   {cost:.1f} s", flush=True)
    print("cells: max frequency error / max damping error over the modes; * = both within the limits; "
          "missed = a true mode had no estimate within 1 %")


if __name__ == "__main__":
    main()
