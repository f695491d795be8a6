"""frequencies.json and the seed-paper-style table (frequencies.md, and as text for the CLI)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .analysis import Analysis


def _clean(value):
    """JSON-able copy: numpy scalars to floats, NaN to None."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def frequencies_document(analysis: Analysis) -> dict:
    """The frequencies.json content (DESIGN §5 `probes` {name: {`modes`: [...]}}, plus context)."""
    rec = analysis.record
    probes = {}
    for name, probe in analysis.probes.items():
        ident = probe.identification
        entry = {"modes": [m.as_dict() for m in ident.modes] if ident else [],
                 "excitation": analysis.excitation, "note": probe.excitation_note}
        if ident is not None:
            entry.update({"method": ident.method, "band_hz": ident.band_hz,
                          "segment_start_s": ident.segment_start_s, "segment_length_s": ident.segment_length_s,
                          "model_order": ident.model_order, "warnings": list(ident.warnings)})
        entry["frf"] = [{"load": f.load, "load_direction": f.load_direction,
                         "response_direction": f.response_direction, "force_component_n": f.force_component_n,
                         "fft_peaks_hz": f.fft_peaks_hz} for f in probe.frfs]
        probes[name] = entry
    record_s = analysis.time_s[-1] - analysis.time_s[0] + analysis.dt_s
    doc = {
        "case": rec.case_name,
        "fluid_solver": rec.fluid_solver,
        "excitation": analysis.excitation,
        "record_length_s": record_s,
        "sampling_interval_s": analysis.dt_s,
        "fft_bin_hz": 1.0 / record_s,
        "band_hz": analysis.band_hz,
        "units": {"frequency_hz": "Hz", "damping_ratio": "-", "amplitude": "m (at the free-response start)",
                  "frf": "m/N"},
        "confidence": "frequency_std_hz / damping_ratio_std are 1-sigma standard uncertainties of the "
                      "maximum-likelihood fit; confidence = high | medium | low (see docs/postprocess.md)",
        "probes": probes,
        "modes": analysis.modes,
        "vacuum_frequencies_hz": (rec.vacuum_modes or {}).get("frequencies_hz"),
        "warnings": list(analysis.warnings),
    }
    return _clean(doc)


def load_frequencies(folder) -> list:
    """Structure-level mode frequencies [Hz] of an analysed results folder (its frequencies.json)."""
    doc = json.loads((Path(folder) / "frequencies.json").read_text())
    if doc.get("modes"):
        return [m["frequency_hz"] for m in doc["modes"]]
    freqs = sorted({m["frequency_hz"] for p in doc["probes"].values() for m in p["modes"]})
    return freqs


def _fmt(value, digits=3):
    return "—" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


#: vacuum eigenfrequencies closer than this (relative) are one repeated eigenvalue (a straight pipe's
#: two bending planes): any response shows them as one pole, so the table lists them once
REPEATED_RELATIVE = 1e-5


#: relative distance within which a comparison run's mode is taken as the same mode
COMPARE_TOLERANCE = 0.15


def unique_vacuum(frequencies) -> list:
    """[(frequency [Hz], multiplicity)] with repeated eigenvalues merged."""
    out: list = []
    for f in sorted(frequencies):
        if out and abs(f - out[-1][0]) <= REPEATED_RELATIVE * f:
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((f, 1))
    return out


def pair_nearest(here, other, tolerance):
    """One-to-one pairs (index in here, index in other) of frequencies within `tolerance` (relative),
    closest first; the rest unpaired."""
    candidates = sorted((abs(o / h - 1), i, j) for i, h in enumerate(here) for j, o in enumerate(other)
                        if h > 0 and abs(o / h - 1) <= tolerance)
    pairs, used_i, used_j = {}, set(), set()
    for _, i, j in candidates:
        if i not in used_i and j not in used_j:
            pairs[i] = j
            used_i.add(i)
            used_j.add(j)
    return pairs


def _fmt_zeta(zeta):
    if zeta is None or not np.isfinite(zeta):
        return "—"
    return f"{100 * zeta:.2f}" if abs(zeta) >= 1e-4 else f"{100 * zeta:.1e}"


def table_rows(analysis: Analysis, compare_frequencies=None, compare_label="strip theory"):
    """(header, rows): mode number, vacuum f, this run's f, ratio, damping, 1σ, confidence, compare f,
    compare ratio.

    Pairing with the vacuum modes: a fluid run is paired by rank (ascending frequency), as the seed
    paper's Table 3 does — added mass lowers every frequency by a different factor, so nearness means
    nothing; a vacuum run (fluid none) is paired with the nearest eigenfrequency within 5 % (it should
    reproduce them). The comparison run (another fluid model of the same structure) is paired by rank when
    both runs identified the same number of modes, else with the nearest mode within COMPARE_TOLERANCE.
    """
    vac = unique_vacuum((analysis.record.vacuum_modes or {}).get("frequencies_hz") or [])
    here = [m["frequency_hz"] for m in analysis.modes]
    fluid = analysis.record.fluid_solver
    label = "vacuum (fluid: none)" if fluid == "none" else f"fluid ({fluid})"
    header = ["mode", "vacuum f [Hz]", f"{label} f [Hz]", "ratio", "damping ζ [%]", "1σ f [Hz]", "confidence"]
    if compare_frequencies is not None:
        header += [f"{compare_label} f [Hz]", f"{compare_label} / this run"]
    if fluid == "none":
        to_vac = pair_nearest(here, [v for v, _ in vac], 0.05)
    else:
        to_vac = {i: i for i in range(min(len(here), len(vac)))}
    # rows: every identified mode, plus the vacuum modes nobody paired, in frequency order
    entries = [(f, i, to_vac.get(i)) for i, f in enumerate(here)]
    paired = set(to_vac.values())
    entries += [(v, None, j) for j, (v, _) in enumerate(vac) if j not in paired]
    entries.sort(key=lambda e: e[0])
    cmp = list(compare_frequencies or [])
    to_cmp = ({i: i for i in range(len(here))} if len(cmp) == len(here)
              else pair_nearest(here, cmp, COMPARE_TOLERANCE))
    rows = []
    for k, (_, i, j) in enumerate(entries):
        mode = analysis.modes[i] if i is not None else None
        f_here = mode["frequency_hz"] if mode else None
        f_vac = vac[j][0] if j is not None else None
        vac_text = "—" if j is None else _fmt(f_vac, 3) + (f" ×{vac[j][1]}" if vac[j][1] > 1 else "")
        row = [str(k + 1), vac_text, _fmt(f_here, 4),
               _fmt(f_here / f_vac if f_here and f_vac else None, 3),
               _fmt_zeta(mode["damping_ratio"]) if mode else "—",
               f"{mode['frequency_std_hz']:.1e}" if mode and mode["frequency_std_hz"] is not None else "—",
               mode["confidence"] if mode else "—"]
        if compare_frequencies is not None:
            f_cmp = compare_frequencies[to_cmp[i]] if i is not None and i in to_cmp else None
            row += [_fmt(f_cmp, 4), _fmt(f_cmp / f_here if f_cmp and f_here else None, 3)]
        rows.append(row)
    return header, rows


def frequency_table(analysis: Analysis, compare_frequencies=None, markdown=False) -> str:
    """The seed-paper Table 3 layout as text (markdown=True: a GitHub markdown table)."""
    header, rows = table_rows(analysis, compare_frequencies)
    notes = [f"case {analysis.record.case_name}: record {analysis.time_s[-1] - analysis.time_s[0] + analysis.dt_s:.2f} s, "
             f"FFT bin {1.0 / (analysis.time_s[-1] - analysis.time_s[0] + analysis.dt_s):.3f} Hz; "
             f"{analysis.probes[next(iter(analysis.probes))].excitation_note}.",
             ("Vacuum modes paired with the nearest identified mode (within 5 %; time integration shifts high modes)"
              if analysis.record.fluid_solver == "none" else
              "Modes are paired by rank (ascending frequency), as in the seed paper's Table 3")
             + "; ratio = this run / vacuum; ×2 = repeated eigenvalue (one pole in any response)."]
    if not analysis.record.vacuum_modes:
        notes.append("No modes.json in the results folder: vacuum column empty.")
    notes += [f"WARNING: {w}" for w in analysis.warnings]
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "# Natural frequencies\n\n" + "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(lines) + "\n" + "\n".join(notes) + "\n"
