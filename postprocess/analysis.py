"""Pluck-test analysis of one results folder, in memory (no files written): see `report.py` for output."""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .frf import DIRECTIONS, compute_frfs
from .identify import Identification, identify
from .records import PluckRecord, read_results
from .signals import classify_excitation, dominant_band_hz, uniform_samples

#: with modes.json, the analysis band ends at this factor times the highest vacuum frequency computed
VACUUM_BAND_FACTOR = 1.5
#: modes of different probes closer than this many combined 1σ (or 0.2 %) are one structural mode
MERGE_SIGMAS = 3.0
MERGE_RELATIVE = 2e-3


@dataclass
class ProbeAnalysis:
    name: str
    displacement_m: np.ndarray        # (n, 3) with the initial value removed
    identification: Identification | None
    frfs: list
    excitation_note: str


@dataclass
class Analysis:
    record: PluckRecord
    dt_s: float
    time_s: np.ndarray
    loads_n: dict
    excitation: str                   # impulse | free_decay | sustained
    band_hz: float
    probes: dict                      # name -> ProbeAnalysis
    modes: list = field(default_factory=list)   # merged over probes (dicts), ascending frequency
    warnings: list = field(default_factory=list)


EXCITATION_NOTES = {
    "impulse": "impulse load: FRF (H1) of displacement over the load; modes fitted to the free response "
               "after the pulse",
    "free_decay": "no load recorded (free decay): the free response is fitted directly, no FRF",
    "sustained": "the load still varies at the end of the record: no free response to fit, FRF only",
}


def analyse(results_dir, method: str = "era", band_hz: float | None = None) -> Analysis:
    """Identify the modes of every probe of a results folder.

    method: candidate stage, "era" (default, chosen by benchmarks/record_length.py) or "lsce".
    band_hz: highest frequency of interest [Hz]; default from the displacement spectrum.
    """
    record = read_results(results_dir)
    names = sorted(record.displacement_m)
    loads_names = sorted(record.loads_n)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dt, time_s, *columns = uniform_samples(record.time_s, *[record.displacement_m[n] for n in names],
                                               *[record.loads_n[n] for n in loads_names])
    notes = [str(w.message) for w in caught]
    displacement = dict(zip(names, columns[:len(names)]))
    loads = dict(zip(loads_names, columns[len(names):]))
    excitation = classify_excitation(loads)
    start = excitation.free_start_index
    if excitation.kind == "free_decay":
        loads = {}
    relative = {name: d - d[0] for name, d in displacement.items()}
    fitted = relative
    if excitation.kind == "free_decay":
        # Released from a displaced state, the equilibrium is unknown (not the first sample) and a constant
        # offset would be fitted as a spurious pole. The first difference of the samples has the same poles
        # (frequencies, damping) and no offset, so the free decay is identified from it.
        relative = {name: d - d[start:].mean(axis=0) for name, d in displacement.items()}
        fitted = {name: np.diff(d, axis=0, prepend=d[:1]) for name, d in displacement.items()}
    if band_hz is None:
        band_hz = max(dominant_band_hz(relative[n][start:], dt) for n in names)
        vacuum = (record.vacuum_modes or {}).get("frequencies_hz") or []
        if vacuum:
            # fluid lowers the structure's frequencies: the computed vacuum modes bound the band of
            # interest, which keeps solver noise at high frequency out of the fit
            band_hz = min(band_hz, VACUUM_BAND_FACTOR * max(vacuum))

    probes = {}
    for name in names:
        ident = None
        if excitation.kind != "sustained":
            try:
                ident = identify(fitted[name], dt, start + (fitted is not relative), time_s[0], method=method,
                                 band_hz=band_hz)
            except (ValueError, np.linalg.LinAlgError) as exc:
                notes.append(f"probe {name}: identification failed: {exc}")
        frfs = compute_frfs(name, relative[name], loads, dt, band_hz) if loads else []
        probes[name] = ProbeAnalysis(name, relative[name], ident, frfs, EXCITATION_NOTES[excitation.kind])
        if ident is not None:
            notes.extend(f"probe {name}: {w}" for w in ident.warnings)
            if not ident.modes:
                notes.append(f"probe {name}: no mode identified (no significant oscillation in the "
                             f"{ident.segment_length_s:.3g} s free response)")
    if len([l for l in loads.values() if np.any(l)]) > 1:
        notes.append("several loads act: each FRF divides by one load only, so it also contains the "
                     "response to the others")
    analysis = Analysis(record, dt, time_s, loads, excitation.kind, band_hz, probes, warnings=notes)
    analysis.modes = structure_modes(analysis, relative, start, method)
    return analysis


def structure_modes(analysis: Analysis, relative: dict, start: int, method: str) -> list:
    """The structure's modes from all probes at once: the poles are global, so one fit of every probe's
    channels together uses all the data (each probe only sharpens the common f, ζ). One probe: its own
    identification. Falls back to merging the per-probe lists if the joint fit fails."""
    names = [n for n, p in analysis.probes.items() if p.identification is not None]
    if len(names) == 1:
        return merge_probe_modes(analysis)
    if not names:
        return []
    channels = [f"{n}.{d}" for n in names for d in DIRECTIONS]
    values = np.hstack([relative[n] for n in names])
    try:
        joint = identify(values, analysis.dt_s, start, analysis.time_s[0], method=method,
                         band_hz=analysis.band_hz, channel_names=channels)
    except (ValueError, np.linalg.LinAlgError) as exc:
        analysis.warnings.append(f"joint fit of all probes failed ({exc}): per-probe modes merged instead")
        return merge_probe_modes(analysis)
    analysis.warnings.extend(f"all probes: {w}" for w in joint.warnings)
    modes = []
    for mode in joint.modes:
        entry = mode.as_dict()
        probe, direction = mode.direction.split(".")
        entry["probe"], entry["direction"] = probe, direction
        entry["seen_by_probes"] = sorted({c.split(".")[0] for c, a in mode.amplitude.items()
                                          if a > 0.05 * max(mode.amplitude.values())})
        entry["fit"] = "joint fit of all probes"
        modes.append(entry)
    return modes


def merge_probe_modes(analysis: Analysis) -> list:
    """One list of structural modes from per-probe lists: modes of different probes within MERGE_SIGMAS
    combined 1σ (or MERGE_RELATIVE) are the same mode; the estimate with the smallest 1σ represents it."""
    entries = []
    for name, probe in analysis.probes.items():
        if probe.identification is None:
            continue
        for mode in probe.identification.modes:
            entries.append((mode.frequency_hz, name, mode))
    entries.sort(key=lambda e: e[0])
    groups: list = []
    for f, name, mode in entries:
        if groups:
            g_mode = groups[-1][0][2]
            tol = max(MERGE_SIGMAS * np.hypot(mode.frequency_std_hz, g_mode.frequency_std_hz), MERGE_RELATIVE * f)
            if abs(f - g_mode.frequency_hz) <= tol and name not in {e[1] for e in groups[-1]}:
                groups[-1].append((f, name, mode))
                continue
        groups.append([(f, name, mode)])
    merged = []
    for group in groups:
        best = min(group, key=lambda e: e[2].frequency_std_hz)
        entry = best[2].as_dict()
        entry["probe"] = best[1]
        entry["seen_by_probes"] = sorted(e[1] for e in group)
        entry["fit"] = "per probe, merged"
        merged.append(entry)
    return merged


def directions_with_motion(analysis: Analysis) -> list:
    """Displacement directions in which any probe moves (others are left out of the plots)."""
    moving = []
    for i, d in enumerate(DIRECTIONS):
        if any(np.ptp(p.displacement_m[:, i]) > 0.0 for p in analysis.probes.values()):
            moving.append(d)
    return moving
