"""The progress line's ETA: remaining steps at the pace of the steps this process has run."""
import io

from coupler import progress as progress_module
from coupler.progress import Progress, format_duration


def test_format_duration():
    assert format_duration(3725.4) == "1:02:05"
    assert format_duration(float("inf")) == "--:--:--"


def test_eta_from_the_steps_run_here(monkeypatch):
    clock = [100.0]
    monkeypatch.setattr(progress_module.time, "monotonic", lambda: clock[0])
    fresh = Progress(2000, 20.0, 0.0, io.StringIO())
    resumed = Progress(2000, 20.0, 0.0, io.StringIO(), first_step=276)
    clock[0] += 50.0          # 10 s per step: 5 steps of a fresh run, 5 steps after a restart at 275
    # fresh: 1995 steps left at 10 s; resumed: 1720 left at 10 s (not at 50 s / 280 steps = 0.18 s per step)
    assert "ETA 5:32:30" in fresh.line(5, 0.05, 3, 1e-6)
    assert "ETA 4:46:40" in resumed.line(280, 2.8, 3, 1e-6)
    assert "ETA --:--:--" in Progress(10, 1.0, 0.0, io.StringIO(), first_step=6).line(5, 0.5, 3, 1e-6)
