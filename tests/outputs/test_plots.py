"""The plots engineers read: every identified mode marked on the FRF, every mode shape on the same equal
axes with the amplitude scale stated, and convergence.png (iterations and every measure's residual)."""
from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from coupler.case import load_case
from coupler.history import History
from postprocess import synthetic as syn
from postprocess.analysis import analyse
from postprocess.plots import plot_convergence, plot_frf
from tests.conftest import REPO

matplotlib.use("Agg")


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions close, kept open for inspection."""
    kept, close = [], plt.close
    monkeypatch.setattr(plt, "close", kept.append)
    yield kept
    for fig in kept:
        close(fig)


def marked(ax):
    return np.concatenate([line.get_xdata() for line in ax.get_lines() if line.get_marker() == "o"] or [[]])


def test_every_identified_mode_is_marked_on_the_frf(tmp_path, figures):
    # the pipeline tests' spool-like record: five modes, two of them 0.02 Hz apart
    modes = [syn.SEED_LIKE_MODES[i] for i in (0, 1, 4, 6, 7)]
    rec = syn.pluck_record({"probe": modes}, record_s=5.0, noise_ratio=1e-3)
    folder = syn.write_results_folder(tmp_path, rec, {"case": "synthetic"})
    analysis = analyse(folder)
    identified = [m.frequency_hz for m in analysis.probes["probe"].identification.modes]
    assert len(identified) == 5
    # the FFT peak picker sees the close pair as one peak: markers on FFT peaks alone would miss a mode
    assert all(len(f.fft_peaks_hz) < 5 for f in analysis.probes["probe"].frfs)
    plot_frf(analysis, tmp_path / "frf.png")
    (fig,) = figures
    panels = [ax for ax in fig.axes if ax.get_ylabel().startswith("|u_")]
    assert panels
    for ax in panels:
        assert np.allclose(np.sort(marked(ax)), np.sort(identified))
    assert (tmp_path / "frf.png").stat().st_size > 0


def test_all_mode_shapes_on_equal_axes_with_a_scale(tmp_path, figures):
    from coupler.solver_api import SolverContext
    from structure_solver.timoshenko.modes import AMPLITUDE, run_modes

    case = load_case(REPO / "cases" / "spool_pluck.yaml")
    summary = run_modes(SolverContext(case.data, case.dir, tmp_path), tmp_path)
    (fig,) = figures
    axes = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(axes) == len(summary["frequencies_hz"]) == 12
    limits = {(ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()) for ax in axes}
    assert len(limits) == 1                                      # the same axes for every mode
    (x, y, z), = limits
    spans = np.array([x[1] - x[0], y[1] - y[0], z[1] - z[0]])
    for k, ax in enumerate(axes):
        assert np.allclose(ax.get_box_aspect() / ax.get_box_aspect().max(), spans / spans.max())  # equal axes
        assert f"{summary['frequencies_hz'][k]:.3f} Hz" in ax.get_title()
    assert "Amplitude scale" in fig._suptitle.get_text() and f"{AMPLITUDE:g}" in fig._suptitle.get_text()


def test_convergence_plot(tmp_path, figures):
    h = History(tmp_path / "history.h5")
    iterations = np.array([3, 5, 4, 12, 4])
    for k, n in enumerate(iterations):
        h.append({"time": np.array(0.01 * (k + 1)), "coupling/iterations": np.array(n),
                  "coupling/converged": np.array(n < 12),
                  "coupling/residuals/force": np.array(10.0 ** -k),
                  "coupling/relative_residuals/force": np.array(10.0 ** (-k - 6)),
                  "coupling/residuals/displacement": np.array(10.0 ** (-k - 9)),
                  "coupling/relative_residuals/displacement": np.array(10.0 ** (-k - 8))})
    h.close()
    (tmp_path / "case.yaml").write_text("case: c\ncoupling:\n  scheme: implicit\n  convergence:\n"
                                        "    - {data: force, relative: 1.0e-6}\n"
                                        "    - {data: displacement, relative: 1.0e-8, absolute: 1.0e-14}\n")
    assert plot_convergence(tmp_path) == tmp_path / "convergence.png"
    (fig,) = figures
    top, relative, absolute = fig.axes
    steps = np.arange(1, 6)
    lines = {line.get_label(): line for line in top.get_lines()}
    assert np.array_equal(lines["iterations"].get_ydata(), iterations)
    (flag,) = [line for label, line in lines.items() if label.startswith("not converged")]
    assert np.array_equal(flag.get_xdata(), [4])
    rel = {line.get_label(): line.get_ydata() for line in relative.get_lines()}
    assert np.allclose(rel["force"], 10.0 ** (-steps - 5)) and np.allclose(rel["displacement"], 10.0 ** (-steps - 7))
    assert "force: relative limit 1e-06" in rel and "displacement: relative limit 1e-08" in rel
    ab = {line.get_label(): line.get_ydata() for line in absolute.get_lines()}
    assert np.allclose(ab["force [N]"], 10.0 ** (-steps + 1)) and "displacement [m]" in ab
    assert "displacement: absolute limit 1e-14" in ab
