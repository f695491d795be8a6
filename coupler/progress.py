"""The one-line progress display: step, time, iterations, residual, ETA.

The coupler prints a full line at most every `interval_s` (and the last one), so a log file stays readable;
`fsi run` redraws the line in place when its own output is a terminal."""
from __future__ import annotations

import sys
import time

PREFIX = "fsi progress:"


def format_duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--:--"
    seconds = int(round(seconds))
    return f"{seconds // 3600:d}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class Progress:
    def __init__(self, steps: int, t_end: float, interval_s: float, stream=None, first_step: int = 1):
        """`first_step`: the first step this process runs (a restart's checkpoint step + 1), so the ETA is
        the remaining steps at this process's own pace, not at a pace counted from step 0."""
        self.steps, self.t_end, self.interval = steps, t_end, interval_s
        self.done_before = first_step - 1
        self.stream = stream or sys.stdout
        self.start = time.monotonic()
        self.last_print = -float("inf")

    def line(self, step, t, iterations, residual) -> str:
        elapsed = time.monotonic() - self.start
        done = step - self.done_before
        eta = elapsed * (self.steps - step) / done if done > 0 else float("inf")
        return (f"{PREFIX} step {step}/{self.steps}  t = {t:.4g}/{self.t_end:.4g} s  it {iterations:3d}  "
                f"res {residual:.2e}  elapsed {format_duration(elapsed)}  ETA {format_duration(eta)}")

    def update(self, step, t, iterations, residual, force=False) -> None:
        now = time.monotonic()
        if force or now - self.last_print >= self.interval or step == self.steps:
            print(self.line(step, t, iterations, residual), file=self.stream, flush=True)
            self.last_print = now
