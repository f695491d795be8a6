"""frf.png (FRF magnitude per displacement direction, identified modes labelled, like the seed's Figure 6)
and displacement.png (probe displacement over time, dimensionless by the outer diameter); convergence.png
(coupling iterations and residuals per step, written by `fsi run` with the results)."""
from __future__ import annotations

from pathlib import Path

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


def _mark_identified(ax, frequency, magnitude, ident, color):
    """A marker on the curve (frequency, magnitude) at every mode the probe's identification found:
    every identified peak is marked, also those below the FFT peak picker's threshold."""
    if ident is None or not ident.modes:
        return
    f = np.array([m.frequency_hz for m in ident.modes])
    f = f[(f >= frequency[0]) & (f <= frequency[-1])]
    ax.plot(f, np.interp(f, frequency, magnitude), "o", mfc="none", mec=color, ms=7, mew=1.2)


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
                                              f"FFT bins {bin_hz:.3g} Hz, ▼ FFT peaks, ○ identified modes")
                    peaks = np.isin(frf.frequency_hz, frf.fft_peaks_hz)
                    ax.plot(frf.frequency_hz[peaks], np.abs(frf.h1_m_per_n[peaks]) * 1.5, "v",
                            color=line.get_color(), ms=5)
                    ymax = max(ymax, np.nanmax(mag))
                    _mark_identified(ax, frf.frequency_hz[sel], mag, ident, line.get_color())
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
                line, = ax.semilogy(freq[sel], spec[sel], "-", lw=1.0,
                                    label=f"{name}: |U_{direction}(f)|, ○ identified modes")
                _mark_identified(ax, freq[sel], spec[sel], probe.identification, line.get_color())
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


def plot_convergence(folder, path=None):
    """convergence.png of a results folder: the coupling iterations of every step (steps that did not
    converge marked) and, per convergence measure, its residual after the step's last iteration: relative
    (|difference| / |new value|, with the case's limit) and absolute (SI units). Returns the path written."""
    import h5py
    import yaml

    folder = Path(folder)
    path = Path(path) if path is not None else folder / "convergence.png"
    with h5py.File(folder / "history.h5", "r") as h:
        t = h["time"][:]
        n = t.size
        iterations = h["coupling/iterations"][:n]
        converged = h["coupling/converged"][:n].astype(bool) if "coupling/converged" in h else np.ones(n, bool)
        relative = {k: v[:n] for k, v in h["coupling/relative_residuals"].items()} if "coupling/relative_residuals" in h else {}
        absolute = {k: (v[:n], v.attrs.get("units", "")) for k, v in h["coupling/residuals"].items()} \
            if "coupling/residuals" in h else {}
    case = yaml.safe_load((folder / "case.yaml").read_text()) if (folder / "case.yaml").is_file() else {}
    coupling = (case or {}).get("coupling", {})
    limits = {m["data"]: m for m in coupling.get("convergence", []) or []}
    plt = _pyplot()
    panels = 1 + bool(relative) + bool(absolute)
    fig, axes = plt.subplots(panels, 1, figsize=(9, 2.6 * panels + 0.6), sharex=True, squeeze=False)
    axes = axes[:, 0]
    steps = np.arange(1, n + 1)
    ax = axes[0]
    ax.step(steps, iterations, where="mid", lw=1.0, color="C0", label="iterations")
    if (~converged).any():
        ax.plot(steps[~converged], iterations[~converged], "x", color="C3", ms=6,
                label=f"not converged ({int((~converged).sum())} steps, accepted)")
    ax.set_ylabel("coupling iterations")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    tiny = np.finfo(float).tiny
    for k, (name, values) in enumerate(relative.items()):
        line, = axes[1].semilogy(steps, np.maximum(values, tiny), lw=0.9, label=name)
        limit = limits.get(name, {}).get("relative")
        if limit is not None:
            axes[1].axhline(limit, color=line.get_color(), ls="--", lw=0.8, label=f"{name}: relative limit {limit:g}")
    if relative:
        axes[1].set_ylabel("relative residual [-]")
        axes[1].grid(True, which="both", alpha=0.3)
        axes[1].legend(fontsize=7, loc="upper right", ncol=2)
    if absolute:
        ax = axes[-1]
        for name, (values, units) in absolute.items():
            line, = ax.semilogy(steps, np.maximum(values, tiny), lw=0.9, label=f"{name} [{units}]")
            limit = limits.get(name, {}).get("absolute")
            if limit is not None:
                ax.axhline(limit, color=line.get_color(), ls=":", lw=0.8, label=f"{name}: absolute limit {limit:g}")
        ax.set_ylabel("absolute residual [SI]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    dt = float(t[1] - t[0]) if n > 1 else float(t[0]) if n else 0.0
    axes[-1].set_xlabel(f"time step (dt = {dt:g} s; t = {t[-1]:g} s at step {n})" if n else "time step")
    scheme = f"{coupling.get('scheme', '?')}/{(coupling.get('acceleration') or {}).get('method', '-')}"
    fig.suptitle(f"{case.get('case', folder.name) if case else folder.name}: coupling per step ({scheme}); "
                 f"mean {iterations.mean() if n else 0:.2f}, max {iterations.max() if n else 0} iterations\n"
                 "residuals after the step's last iteration", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
