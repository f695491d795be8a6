"""frequencies.json and the seed-paper-style table (frequencies.md, and as text for the CLI)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .analysis import Analysis
from .pairing import MAX_FLUID_RATIO, pair_modes, shares_from_amplitude, shares_from_vacuum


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
    """The frequencies.json content (docs/design.md §5 `probes` {name: {`modes`: [...]}}, plus context)."""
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
        "warnings": list(analysis.warnings) + pairing_warnings(analysis),
    }
    return _clean(doc)


def load_modes(folder) -> list:
    """Structure-level modes (dicts with `frequency_hz`, `amplitude`, ...) of an analysed results folder
    (its frequencies.json)."""
    doc = json.loads((Path(folder) / "frequencies.json").read_text())
    if doc.get("modes"):
        return list(doc["modes"])
    return sorted((m for p in doc["probes"].values() for m in p["modes"]), key=lambda m: m["frequency_hz"])


def _fmt(value, digits=3):
    return "—" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


#: vacuum eigenfrequencies closer than this (relative) are one repeated eigenvalue (a straight pipe's
#: two bending planes): any response shows them as one pole, so the table lists them once
REPEATED_RELATIVE = 1e-5


def unique_vacuum(vacuum: dict | None) -> list:
    """[(frequency [Hz], multiplicity, direction shares (3,) or None)] from modes.json, repeated
    eigenvalues merged (their shares added)."""
    vacuum = vacuum or {}
    entries = vacuum.get("modes") or [{"frequency_hz": f} for f in vacuum.get("frequencies_hz") or []]
    out: list = []
    for mode in sorted(entries, key=lambda m: m["frequency_hz"]):
        f, share = float(mode["frequency_hz"]), shares_from_vacuum(mode)
        if out and abs(f - out[-1][0]) <= REPEATED_RELATIVE * f:
            prev = out[-1][2]
            merged = None if prev is None or share is None else (prev + share) / np.sum(prev + share)
            out[-1] = (out[-1][0], out[-1][1] + 1, merged)
        else:
            out.append((f, 1, share))
    return out


def _fmt_zeta(zeta):
    if zeta is None or not np.isfinite(zeta):
        return "—"
    return f"{100 * zeta:.2f}" if abs(zeta) >= 1e-4 else f"{100 * zeta:.1e}"


def vacuum_pairing(analysis: Analysis):
    """(unique vacuum modes, {structure mode index: vacuum index}) — see `pairing.py`."""
    vac = unique_vacuum(analysis.record.vacuum_modes)
    here = [m["frequency_hz"] for m in analysis.modes]
    shares = [shares_from_amplitude(m.get("amplitude")) for m in analysis.modes]
    vacuum_run = analysis.record.fluid_solver == "none"
    pairs = pair_modes(here, [v[0] for v in vac], shares, [v[2] for v in vac],
                       common_ratio=1.0 if vacuum_run else None, max_ratio=None if vacuum_run else MAX_FLUID_RATIO)
    return vac, pairs


#: vacuum modes closer than this (relative) may show as one mode in a short record
CLOSE_VACUUM_RELATIVE = 0.02


def pairing_warnings(analysis: Analysis) -> list:
    """Close vacuum modes of which only one was identified: the record may not separate them (the
    fit found no evidence of a second mode, so the identification itself cannot warn)."""
    vac, pairs = vacuum_pairing(analysis)
    paired = set(pairs.values())
    out = []
    for j in range(len(vac) - 1):
        a, b = vac[j][0], vac[j + 1][0]
        if (b - a) <= CLOSE_VACUUM_RELATIVE * b and (j in paired) != (j + 1 in paired):
            out.append(f"vacuum modes {a:.3f} and {b:.3f} Hz are {100 * (b - a) / b:.1f} % apart and only one "
                       "has an identified counterpart: the record may not separate them (a longer record or "
                       "another probe may)")
    return out


def load_wet_modes(path) -> dict | None:
    """wet_modes.json of `fsi modes --wet` (a file, or a folder holding one), or None."""
    path = Path(path)
    path = path / "wet_modes.json" if path.is_dir() else path
    if path.name != "wet_modes.json" or not path.is_file():
        return None
    return json.loads(path.read_text())


def wet_by_vacuum(wet: dict | None, vac: list) -> dict:
    """{vacuum row index: [wet frequencies]}: each wet mode goes to the row of the vacuum mode it grew
    from (its `vacuum_mode`, matched by frequency: rows merge repeated eigenvalues)."""
    if not wet:
        return {}
    vacuum = wet["vacuum_frequencies_hz"]
    out: dict = {}
    for mode in wet["modes"]:
        f_vac = vacuum[mode["vacuum_mode"] - 1]
        j = int(np.argmin([abs(v[0] - f_vac) for v in vac])) if vac else None
        if j is not None and abs(vac[j][0] - f_vac) <= REPEATED_RELATIVE * f_vac + 1e-12:
            out.setdefault(j, []).append(float(mode["frequency_hz"]))
    return out


def wet_label(wet: dict) -> str:
    """The column name of a wet eigen-analysis: strip theory (DNV), or the fluid that gave the operator."""
    solver = wet.get("fluid", {}).get("solver", "case")
    return "strip theory (DNV)" if solver == "strip_theory" else f"wet eigen ({solver})"


def as_wet_list(wet) -> list[dict]:
    """None, one wet_modes.json content or a list of them -> a list."""
    if not wet:
        return []
    return [wet] if isinstance(wet, dict) else [w for w in wet if w]


def table_rows(analysis: Analysis, compare_modes=None, compare_label="strip theory", wet=None):
    """(header, rows): mode number, vacuum f, this run's f, ratio, damping, 1σ, confidence, compare f,
    compare ratio. Pairing (`pairing.py`): by frequency ratio and direction of motion; a vacuum run
    against its own eigenvalues with the common factor 1. Rows in vacuum order; unpaired modes of this
    run are placed where their frequency over the median ratio falls."""
    vac, to_vac = vacuum_pairing(analysis)
    here = [m["frequency_hz"] for m in analysis.modes]
    here_shares = [shares_from_amplitude(m.get("amplitude")) for m in analysis.modes]
    fluid = analysis.record.fluid_solver
    label = "vacuum (fluid: none)" if fluid == "none" else f"fluid ({fluid})"
    header = ["mode", "vacuum f [Hz]", f"{label} f [Hz]", "ratio", "damping ζ [%]", "1σ f [Hz]", "confidence"]
    if compare_modes is not None:
        header += [f"{compare_label} f [Hz]", f"{compare_label} / this run"]
    wets = as_wet_list(wet)
    wet_rows = [wet_by_vacuum(w, vac) for w in wets]
    if len(wets) == 1:                        # one wet eigen-analysis: the short headers
        header += ["wet eigen f [Hz]", "wet / vacuum", "this run / wet"]
    else:                                     # several (Table 3: strip theory and Navier-Stokes): labelled
        for w in wets:
            label = wet_label(w)
            header += [f"{label} f [Hz]", f"{label} / vacuum", f"this run / {label}"]
    ratios = [here[i] / vac[j][0] for i, j in to_vac.items()]
    typical = float(np.median(ratios)) if ratios else 1.0
    entries = [((vac[to_vac[i]][0] if i in to_vac else f / typical), i, to_vac.get(i)) for i, f in enumerate(here)]
    paired = set(to_vac.values())
    entries += [(v[0], None, j) for j, v in enumerate(vac) if j not in paired]
    entries.sort(key=lambda e: e[0])
    cmp = list(compare_modes or [])
    to_cmp = pair_modes(here, [m["frequency_hz"] for m in cmp], here_shares,
                        [shares_from_amplitude(m.get("amplitude")) for m in cmp])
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
        if compare_modes is not None:
            f_cmp = cmp[to_cmp[i]]["frequency_hz"] if i is not None and i in to_cmp else None
            row += [_fmt(f_cmp, 4), _fmt(f_cmp / f_here if f_cmp and f_here else None, 3)]
        for rows_of_wet in wet_rows:
            f_wet = rows_of_wet.get(j) if j is not None else None
            text = "—" if not f_wet else " / ".join(_fmt(f, 4) for f in sorted(set(round(f, 4) for f in f_wet)))
            lowest = min(f_wet) if f_wet else None
            row += [text, _fmt(lowest / f_vac if lowest and f_vac else None, 3),
                    _fmt(f_here / lowest if f_here and lowest else None, 3)]
        rows.append(row)
    return header, rows


def frequency_table(analysis: Analysis, compare_modes=None, markdown=False, wet=None) -> str:
    """The seed-paper Table 3 layout as text (markdown=True: a GitHub markdown table); `wet`: the
    wet_modes.json content of `fsi modes --wet` for the wet eigen-analysis column, or a list of them
    (one column group each, e.g. DNV strip theory and the Navier-Stokes operator)."""
    header, rows = table_rows(analysis, compare_modes, wet=wet)
    notes = [f"case {analysis.record.case_name}: record {analysis.time_s[-1] - analysis.time_s[0] + analysis.dt_s:.2f} s, "
             f"FFT bin {1.0 / (analysis.time_s[-1] - analysis.time_s[0] + analysis.dt_s):.3f} Hz; "
             f"{analysis.probes[next(iter(analysis.probes))].excitation_note}.",
             "Modes paired by frequency ratio and direction of motion (not by rank as in the seed paper's "
             "Table 3: added mass reorders modes of different families); ratio = this run / vacuum; "
             "×2 = repeated eigenvalue (one pole in any response)."]
    if not analysis.record.vacuum_modes:
        notes.append("No modes.json in the results folder: vacuum column empty.")
    for w in as_wet_list(wet):
        notes.append(f"{wet_label(w)}: the wet eigen-analysis of `fsi modes --wet` with the "
                     f"{w.get('fluid', {}).get('solver', 'case')} fluid's added-mass operator, paired through the "
                     "vacuum mode each wet mode grew from.")
    notes += [f"WARNING: {w}" for w in analysis.warnings + pairing_warnings(analysis)]
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "# Natural frequencies\n\n" + "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(lines) + "\n" + "\n".join(notes) + "\n"
