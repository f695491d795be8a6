"""Soak: memory of every process over a long coupled run (issue 16: the coupler's memory flat over 1e5 steps).

`fsi run` of the lumped oscillator on its added mass (implicit, Aitken, ~4 coupling iterations per step),
STEPS steps (default 1e5; `python benchmarks/soak.py 20000` for a shorter one, `... 20000 2000` to sample
every 2000 steps). The resident set size (VmRSS) of the coupler, the fluid and the structure process is
read from /proc every 1e4 steps (from the progress lines) and printed as it is read; at the end, per process, the least-squares slope of the memory
over the steps [B per step] from the second sample on (the first 1e4 steps include the warm-up of the
allocator and the buffers), and the growth between that sample and the last.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
EVERY = 10_000


def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def job_processes(marker: str) -> dict[str, int]:
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if marker not in cmd or "mpiexec" in cmd:
            continue
        for role, module in (("coupler", "-m coupler "), ("fluid", "-m fluid_solver "),
                             ("structure", "-m structure_solver ")):
            if module in cmd:
                found[role] = int(entry)
    return found


def main(steps: int, every: int = EVERY) -> int:
    case = REPO / "cases" / "verification" / "oscillator_added_mass.yaml"
    with tempfile.TemporaryDirectory(prefix="fsi-soak-") as tmp:
        out = Path(tmp) / "soak"
        dt = 0.005
        cmd = [sys.executable, "-m", "coupler.cli", "run", str(case), "--output", str(out),
               "--set", f"time.end={steps * dt}", "--set", "output.postprocess=false",
               "--set", "output.progress_interval_s=0.2"]
        env = dict(os.environ, PYTHONPATH=str(REPO))
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp)
        samples, pids, next_at = [], {}, every
        roles = ("coupler", "fluid", "structure")
        print(f"soak: {steps} steps of {case.name} (implicit, Aitken); VmRSS [KiB] every {every} steps", flush=True)
        print(f"{'step':>8} {'wall s':>8} " + " ".join(f"{r:>10}" for r in roles), flush=True)
        for line in proc.stdout:
            m = re.search(r"step (\d+)/", line)
            if not m:
                continue
            step = int(m.group(1))
            if not pids:
                pids = job_processes(str(out))
            if step >= next_at:
                samples.append((step, time.monotonic() - t0, {r: rss_kib(p) for r, p in pids.items()}))
                _, wall, rss = samples[-1]
                print(f"{step:>8} {wall:>8.1f} " + " ".join(f"{rss.get(r) or 0:>10}" for r in roles), flush=True)
                next_at += every
        code = proc.wait()
    if code != 0 or len(samples) < 2:
        print(f"soak: the run failed (exit {code}) or was too short ({len(samples)} samples)")
        return 1
    fit = samples[1:] if len(samples) > 2 else samples
    for role in roles:
        points = [(step, rss[role] * 1024.0) for step, _, rss in fit if rss.get(role)]
        if len(points) < 2:
            continue
        x, y = (np.array(v, dtype=float) for v in zip(*points))
        slope = np.polyfit(x, y, 1)[0]
        growth = y[-1] - y[0]
        print(f"soak: {role}: slope {slope:+.2f} B per step (least squares, steps {int(x[0])}-{int(x[-1])}); "
              f"{growth / 1024:+.0f} KiB from step {int(x[0])} to {int(x[-1])}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*(int(float(a)) for a in sys.argv[1:3])) if len(sys.argv) > 1 else main(100_000))
