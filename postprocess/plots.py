"""frf.png (FRF magnitude per displacement direction, identified modes labelled, like the seed's Figure 6)
and displacement.png (probe displacement over time, dimensionless by the outer diameter)."""
from __future__ import annotations

import numpy as np

from .analysis import Analysis, directions_with_motion
from .frf import DIRECTIONS, modal_frf


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _mode_poles(ident, channel):
    """(λ [1/s], complex amplitude C) of every identified mode in one channel."""
    fit = ident.fit
    names = list(ident.modes[0].amplitude) if ident.modes else []
    if fit is None or channel not in names:
        return np.zeros(0, complex), np.zeros(0, complex)
    c = names.index(channel)
    omega = 2 * np.pi * fit.frequency_hz
    poles = -fit.damping_ratio * omega + 1j * omega * np.sqrt(1 - fit.damping_ratio**2)
    return poles, fit.amplitude_m[:, c] * np.exp(1j * fit.phase_rad[:, c])


#: a mode is labelled in a direction when its amplitude there is at least this share of its largest
LABEL_AMPLITUDE_SHARE = 0.1


def _moves_in(mode: dict, direction: str) -> bool:
    """Whether a structure-level mode's amplitude in `direction` (any probe; keys "x" or "probe.x") is at
    least LABEL_AMPLITUDE_SHARE of its largest amplitude."""
    amplitude = mode.get("amplitude") or {}
    if not amplitude:
        return mode.get("direction") == direction
    top = max(amplitude.values())
    here = max((a for k, a in amplitude.items() if k.split(".")[-1] == direction), default=0.0)
    return top > 0 and here >= LABEL_AMPLITUDE_SHARE * top


def _label_modes(ax, modes, ymax):
    """Vertical labels above each identified mode; close modes alternate heights so both stay legible."""
    last_f, level = -np.inf, 0
    span = ax.get_xlim()[1] - ax.get_xlim()[0]
    for f in modes:
        level = (level + 1) % 2 if f - last_f < 0.04 * span else 0
        ax.axvline(f, color="0.6", lw=0.6, ls=":", zorder=0)
        ax.annotate(f"{f:.3f} Hz", (f, ymax), xytext=(0, 4 + 46 * level), textcoords="offset points",
                    rotation=90, ha="center", va="bottom", fontsize=7, annotation_clip=False)
        last_f = f


def plot_frf(analysis: Analysis, path):
    plt = _pyplot()
    directions = directions_with_motion(analysis) or list(DIRECTIONS)
    fig, axes = plt.subplots(len(directions), 1, figsize=(9, 3.3 * len(directions)), squeeze=False)
    band = analysis.band_hz
    has_frf = any(p.frfs for p in analysis.probes.values())
    for ax, direction in zip(axes[:, 0], directions):
        ymax = 0.0
        for name, probe in analysis.probes.items():
            ident = probe.identification
            if has_frf:
                for frf in (f for f in probe.frfs if f.response_direction == direction):
                    sel = (frf.frequency_hz > 0) & (frf.frequency_hz <= band)
                    mag = np.abs(frf.h1_m_per_n[sel])
                    bin_hz = frf.frequency_hz[1]
                    line, = ax.semilogy(frf.frequency_hz[sel], mag, ".-", ms=3, lw=0.8,
                                        label=f"{name}: H1 u_{direction}/F_{frf.load_direction} ({frf.load}), "
                                              f"FFT bins {bin_hz:.3g} Hz, ▼ FFT peaks")
                    peaks = np.isin(frf.frequency_hz, frf.fft_peaks_hz)
                    ax.plot(frf.frequency_hz[peaks], np.abs(frf.h1_m_per_n[peaks]) * 1.5, "v",
                            color=line.get_color(), ms=5)
                    ymax = max(ymax, np.nanmax(mag))
                    if ident is not None and ident.modes:
                        fine = np.linspace(band / 2000, band, 2000)
                        poles, amps = _mode_poles(ident, direction)
                        load = analysis.loads_n[frf.load][:, DIRECTIONS.index(frf.load_direction[0])]
                        model = modal_frf(fine, poles, amps, ident.segment_start_s, load, analysis.time_s,
                                          analysis.dt_s)
                        ax.semilogy(fine, np.abs(model), "-", color=line.get_color(), lw=1.2, alpha=0.6,
                                    label=f"{name}: identified modal model")
                        ymax = max(ymax, np.abs(model).max())
                ax.set_ylabel(f"|u_{direction} / F| [m/N]")
            else:
                n = probe.displacement_m.shape[0]
                nfft = int(2 ** np.ceil(np.log2(8 * n)))
                spec = np.abs(np.fft.rfft(probe.displacement_m[:, DIRECTIONS.index(direction)]
                                          - probe.displacement_m[:, DIRECTIONS.index(direction)].mean(), nfft)) * analysis.dt_s
                freq = np.fft.rfftfreq(nfft, analysis.dt_s)
                sel = (freq > 0) & (freq <= band)
                ax.semilogy(freq[sel], spec[sel], "-", lw=1.0, label=f"{name}: |U_{direction}(f)|")
                ymax = max(ymax, spec[sel].max())
                ax.set_ylabel(f"|U_{direction}(f)| [m s]")
        ax.set_xlim(0, band)
        if ymax > 0:
            ax.set_ylim(top=ymax * 3)
        # the structure-level modes, labelled in every direction where they move a probe noticeably
        _label_modes(ax, [m["frequency_hz"] for m in analysis.modes if _moves_in(m, direction)],
                     ymax * 3 if ymax > 0 else 1.0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    axes[-1, 0].set_xlabel("frequency [Hz]")
    title = ("FRF of probe displacement over the applied load (H1 of the record as is: an undecayed "
             "record leaks between peaks)\nlabels: identified modes (parametric fit) moving in that direction"
             if has_frf else "no load recorded: displacement spectrum (zero-padded), not an FRF\n"
             "labels: identified modes (parametric fit of the free response)")
    fig.suptitle(f"{analysis.record.case_name}\n{title}", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.subplots_adjust(hspace=0.55)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_displacement(analysis: Analysis, path):
    plt = _pyplot()
    diameter = analysis.record.outer_diameter_m
    names = list(analysis.probes)
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.8 * len(names)), squeeze=False, sharex=True)
    for ax, name in zip(axes[:, 0], names):
        probe = analysis.probes[name]
        disp = probe.displacement_m.copy()
        if analysis.excitation == "free_decay" and probe.identification is not None:
            # free decay from an initial displacement: measure from the identified equilibrium
            # (the fitted constant term) rather than from the initial value
            live = [d for d in DIRECTIONS if np.ptp(disp[:, DIRECTIONS.index(d)]) > 0]
            for d, offset in zip(live, probe.identification.offset):
                disp[:, DIRECTIONS.index(d)] -= offset
            reference = "identified equilibrium"
        else:
            reference = "initial (static) position"
        scale, unit = (diameter, "u / D [-]") if diameter else (1.0, "u [m]")
        for i, d in enumerate(DIRECTIONS):
            if np.ptp(disp[:, i]) > 0:   # distinct line styles: equal components (a y=z pluck) stay visible
                ax.plot(analysis.time_s, disp[:, i] / scale, ("-", "--", ":")[i], lw=1.0, label=d)
        ax.set_ylabel(unit)
        ax.set_title(f"probe {name}: displacement from the {reference}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    note = (f"D = outer diameter {diameter:g} m (case.yaml structure.section.outer_diameter)" if diameter
            else "no structure.section.outer_diameter in case.yaml: displacement in metres")
    fig.suptitle(f"{analysis.record.case_name}\nprobe displacement; {note}", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=130)
    plt.close(fig)
