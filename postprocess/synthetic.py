"""Synthetic pluck-test records with known modes, for verification and benchmarks.

The response is exact (no time-stepping error): each mode is a unit-modal-mass oscillator
q̈ + 2ζω q̇ + ω² q = φ·F(t) driven by a rectangular pulse of force F [N] lasting `duration` [s], whose
response is the difference of two analytic step responses. The probe displacement [m] is Σ φ q plus a
static offset (the coupler's displacement is measured from the undeformed geometry) plus white noise.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class SyntheticMode:
    """One structural mode as seen at a probe.

    frequency_hz: undamped natural frequency [Hz]
    damping_ratio: viscous damping ratio [-]
    shape: (3,) modal displacement at the probe per unit modal coordinate [m] (x, y, z); it also sets
        how the load excites the mode (load and probe are taken collocated in shape for simplicity,
        which makes the FRF of every direction see every mode)
    """

    frequency_hz: float
    damping_ratio: float
    shape: tuple = (1.0, 0.0, 0.0)


def step_response(t: np.ndarray, omega: float, zeta: float) -> np.ndarray:
    """Unit-force step response [m per N] of q̈ + 2ζωq̇ + ω²q = H(t), zero for t < 0."""
    tt = np.clip(t, 0.0, None)
    omega_d = omega * np.sqrt(1.0 - zeta**2)
    decay = np.exp(-zeta * omega * tt)
    g = (1.0 - decay * (np.cos(omega_d * tt) + zeta / np.sqrt(1.0 - zeta**2) * np.sin(omega_d * tt)))
    return np.where(t > 0.0, g / omega**2, 0.0)


def pulse_response(t, modes, force_n, start_s, duration_s, modal_mass_kg=1.0):
    """(n, 3) displacement [m] of a probe for a rectangular force pulse `force_n` (3,) [N]; every mode
    has the modal mass `modal_mass_kg` for its `shape`."""
    force = np.asarray(force_n, dtype=float)
    out = np.zeros((t.size, 3))
    for mode in modes:   # a handful of modes; each term is vectorised over the samples
        shape = np.asarray(mode.shape, dtype=float) / np.sqrt(modal_mass_kg)
        omega = 2.0 * np.pi * mode.frequency_hz
        modal_force = shape @ force
        q = modal_force * (step_response(t - start_s, omega, mode.damping_ratio)
                           - step_response(t - start_s - duration_s, omega, mode.damping_ratio))
        out += np.outer(q, shape)
    return out


def free_decay(t, modes, initial_modal_displacement):
    """(n, 3) free decay [m] from modal initial displacements [m] (zero initial velocity)."""
    out = np.zeros((t.size, 3))
    for mode, q0 in zip(modes, initial_modal_displacement):
        omega = 2.0 * np.pi * mode.frequency_hz
        zeta = mode.damping_ratio
        omega_d = omega * np.sqrt(1.0 - zeta**2)
        q = q0 * np.exp(-zeta * omega * t) * (np.cos(omega_d * t) + zeta * omega / omega_d * np.sin(omega_d * t))
        out += np.outer(q, np.asarray(mode.shape, dtype=float))
    return out


#: seed-like mode set: the seed's vacuum frequencies below 3 Hz (incl. the 2.21/2.23 Hz pair) plus
#: two modes more; shapes vary so that every direction sees several modes and the pair differs in shape
SEED_LIKE_MODES = [
    SyntheticMode(0.45, 0.010, (0.2, 1.0, 0.3)),
    SyntheticMode(1.01, 0.008, (1.0, 0.3, 0.2)),
    SyntheticMode(1.09, 0.012, (0.3, 0.2, 1.0)),
    SyntheticMode(1.12, 0.006, (0.6, 1.0, 0.1)),
    SyntheticMode(1.67, 0.015, (0.2, 0.8, 0.6)),
    SyntheticMode(1.94, 0.010, (1.0, 0.4, 0.5)),
    SyntheticMode(2.21, 0.005, (0.3, 1.0, 0.3)),
    SyntheticMode(2.23, 0.007, (0.4, 0.3, 1.0)),
    SyntheticMode(2.57, 0.020, (1.0, 0.5, 0.4)),
    SyntheticMode(2.80, 0.012, (0.5, 0.3, 1.0)),
    SyntheticMode(2.95, 0.009, (0.7, 1.0, 0.2)),
]


@dataclass
class SyntheticRecord:
    time_s: np.ndarray
    displacement_m: dict          # probe name -> (n, 3)
    loads_n: dict = field(default_factory=dict)    # load name -> (n, 3)


def pluck_record(modes_by_probe, record_s=5.0, dt_s=0.005, force_n=(1.0e3, 1.0e3, 1.0e3),
                 pulse_start_s=0.0, pulse_duration_s=0.005, noise_ratio=0.0, static_offset_m=(0.0, -0.02, 0.0),
                 seed=0, modal_mass_kg=2000.0):
    """A pluck test sampled like history.h5: rows at the end of each step, t = dt, 2 dt, ...

    modes_by_probe: {probe name: [SyntheticMode]}
    noise_ratio: white-noise standard deviation as a fraction of each probe's noiseless RMS response
    modal_mass_kg: modal mass of every mode (2 t: a spool's order of magnitude, mm-scale response)
    The load row holds the force active during the step that ends at that time.
    """
    rng = np.random.default_rng(seed)
    n = int(round(record_s / dt_s))
    t = dt_s * np.arange(1, n + 1)
    displacement = {}
    for name, modes in modes_by_probe.items():
        clean = pulse_response(t, modes, force_n, pulse_start_s, pulse_duration_s, modal_mass_kg)
        rms = np.sqrt(np.mean(clean**2))
        displacement[name] = clean + np.asarray(static_offset_m) + noise_ratio * rms * rng.standard_normal(clean.shape)
    step_start = t - dt_s
    active = (step_start >= pulse_start_s - 1e-12) & (step_start < pulse_start_s + pulse_duration_s - 1e-12)
    loads = {"pluck": np.outer(active.astype(float), force_n)}
    return SyntheticRecord(t, displacement, loads)


def write_results_folder(folder, record: SyntheticRecord, case: dict | None = None, modes_json: dict | None = None,
                         with_interface_force: bool = False):
    """Write a results folder in the docs/design.md §5 layout (history.h5, case.yaml, summary.json[, modes.json])."""
    import h5py
    import yaml

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with h5py.File(folder / "history.h5", "w") as h5:
        h5["time"] = record.time_s
        h5["coupling/iterations"] = np.full(record.time_s.size, 3, dtype=np.int64)
        for name, disp in record.displacement_m.items():
            h5[f"probes/{name}/displacement"] = disp
        for name, load in record.loads_n.items():
            h5[f"loads/{name}"] = load
        if with_interface_force:
            h5["interface/force_total"] = np.zeros((record.time_s.size, 3))
    case = case or {"case": "synthetic", "fluid": {"solver": "none"}, "structure": {"solver": "timoshenko"}}
    (folder / "case.yaml").write_text(yaml.safe_dump(case))
    summary = {"status": "completed", "error": None, "steps": int(record.time_s.size),
               "time_end": float(record.time_s[-1])}
    (folder / "summary.json").write_text(json.dumps(summary))
    if modes_json is not None:
        (folder / "modes.json").write_text(json.dumps(modes_json))
    return folder
