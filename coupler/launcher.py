"""Building and running the MPMD command of a case (docs/design.md §1).

    mpiexec -n 1 python -m coupler CASE : -n NF python -m fluid_solver CASE : -n NS python -m structure_solver CASE

with the flags the local MPI needs: Open MPI as root needs --allow-run-as-root, and more ranks than cores
need --oversubscribe; MPICH (Hydra) needs neither. Every rank runs one thread (OMP/OpenBLAS/MKL = 1).
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from coupler.progress import PREFIX as PROGRESS_PREFIX

THREAD_VARIABLES = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
# Open MPI's own banners after a failure repeat what the coupler already said; they are dropped from the
# stream (the coupler's message names the process and the reason).
OPENMPI_NOISE = ("Primary job", "mpiexec detected that one or more processes exited",
                 "MPI_ABORT was invoked", "NOTE: invoking MPI_ABORT", "You may or may not see output",
                 "mpiexec has exited due to process", "prterun detected", "prterun has exited")


@dataclass
class MPIInfo:
    flavour: str          # "openmpi" | "mpich" | "unknown"
    executable: str
    version: str


def detect_mpi(executable: str | None = None) -> MPIInfo:
    exe = executable or os.environ.get("FSI_MPIEXEC") or shutil.which("mpiexec") or shutil.which("mpirun")
    if not exe:
        raise FileNotFoundError("no mpiexec on PATH (install openmpi-bin, or run `make bootstrap`)")
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=20)
        text = out.stdout + out.stderr
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise FileNotFoundError(f"{exe} --version failed: {exc}") from None
    if re.search(r"Open ?MPI|OpenRTE|prterun", text, re.I):
        flavour = "openmpi"
    elif re.search(r"HYDRA|MPICH|Intel", text, re.I):
        flavour = "mpich"
    else:
        flavour = "unknown"
    return MPIInfo(flavour, exe, text.strip().splitlines()[0] if text.strip() else "")


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def rank_counts(case) -> dict:
    return {"coupler": 1, "fluid": int(case["fluid"]["ranks"]), "structure": int(case["structure"]["ranks"])}


def participant_args(case_path, results, overrides) -> list[str]:
    args = [str(case_path), "--results", str(results)]
    for o in overrides:
        args += ["--set", o]
    return args


def mpiexec_command(case, case_path, results, overrides=(), mpi: MPIInfo | None = None,
                    python: str | None = None, for_cluster: bool = False, coupler_args=()) -> list[str]:
    """The MPMD command line; `coupler_args` go to the coupler only (e.g. --restart DIR)."""
    mpi = mpi or detect_mpi()
    python = python or sys.executable
    counts = rank_counts(case)
    flags = []
    if mpi.flavour == "openmpi":
        if not for_cluster and hasattr(os, "geteuid") and os.geteuid() == 0:
            flags.append("--allow-run-as-root")
        if not for_cluster and sum(counts.values()) > available_cores():
            # More ranks than cores: ranks go round-robin over the cores, bound, so that the fluid ranks
            # (world ranks 1..NF) sit on different cores, each sharing with a mostly sleeping coupler or
            # structure. Unbound, a fluid rank woken from its short wait between solves can be placed on
            # its partner's core until the balancer moves it (measured: the fluid's own work 3-24 % slower).
            flags += ["--oversubscribe", "--bind-to", "core:overload-allowed"]
        for name, value in THREAD_VARIABLES.items():
            flags += ["-x", f"{name}={value}"]
    elif mpi.flavour == "mpich":
        for name, value in THREAD_VARIABLES.items():
            flags += ["-genv", name, value]
    args = participant_args(case_path, results, overrides)
    cmd = [mpi.executable if not for_cluster else "mpiexec", *flags]
    for i, (role, module) in enumerate((("coupler", "coupler"), ("fluid", "fluid_solver"),
                                        ("structure", "structure_solver"))):
        if i:
            cmd.append(":")
        cmd += ["-n", str(counts[role]), python, "-m", module, *args, *(coupler_args if role == "coupler" else ())]
    return cmd


def srun_multiprog(case, case_path, results, overrides=(), python: str | None = None) -> tuple[str, str]:
    """(the srun command, the --multi-prog configuration file's text)."""
    python = python or sys.executable
    counts = rank_counts(case)
    args = " ".join(shlex.quote(a) for a in participant_args(case_path, results, overrides))
    nf, ns = counts["fluid"], counts["structure"]
    rng = lambda a, b: str(a) if a == b else f"{a}-{b}"  # noqa: E731
    conf = (f"0 {python} -m coupler {args}\n"
            f"{rng(1, nf)} {python} -m fluid_solver {args}\n"
            f"{rng(nf + 1, nf + ns)} {python} -m structure_solver {args}\n")
    total = 1 + nf + ns
    command = (f"OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 srun --ntasks={total} --cpus-per-task=1 "
               f"--multi-prog fsi-multiprog.conf")
    return command, conf


class _Stream:
    """Prints the MPI job's output: progress lines redrawn in place on a terminal, Open MPI's repeated
    failure banners dropped."""

    def __init__(self, out=None):
        self.out = out or sys.stdout
        self.tty = self.out.isatty()
        self.progress_shown = False
        self.block: list[str] | None = None
        self.failed_at = None
        self.failure = None            # the coupler's own failure message (when it could not write the summary)

    def _emit(self, line: str) -> None:
        if self.tty and line.startswith(PROGRESS_PREFIX):
            self.out.write("\r\033[K" + line[len(PROGRESS_PREFIX):].strip())
            self.out.flush()
            self.progress_shown = True
            return
        if self.progress_shown:
            self.out.write("\n")
            self.progress_shown = False
        self.out.write(line + "\n")
        self.out.flush()

    def feed(self, line: str) -> None:
        line = line.rstrip("\n")
        if line.startswith("[warn] Epoll"):       # libevent inside Open MPI, tearing down an interrupted job
            return
        if line.startswith("fsi: run failed"):
            self.failed_at = time.monotonic()
            self.failure = self.failure or line[len("fsi: run failed: "):]
        if set(line) == {"-"} and len(line) > 20:           # Open MPI banner delimiter
            if self.block is None:
                self.block = []
                return
            block, self.block = self.block, None
            if not any(n in b for b in block for n in OPENMPI_NOISE):
                for b in ["-" * 74, *block, "-" * 74]:
                    self._emit(b)
            return
        if self.block is not None:
            self.block.append(line)
            return
        self._emit(line)

    def close(self) -> None:
        if self.block:
            for b in self.block:
                self._emit(b)
        if self.progress_shown:
            self.out.write("\n")
            self.out.flush()


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
INTERRUPT_BUDGET_S = 4.5     # after SIGINT/SIGTERM/SIGHUP the job is killed outright by then (issue: 5 s)


def _session_processes(sid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the live processes of session `sid` (Linux /proc; [] elsewhere)."""
    out = []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return out
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read().decode(errors="replace")
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] == "Z" or int(fields[3]) != sid:            # state, ..., session id
                continue
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                out.append((int(entry), f.read().replace(b"\0", b" ").decode(errors="replace")))
        except (OSError, ValueError, IndexError):
            continue
    return out


def _signal_coupler(sid: int, signum: int) -> bool:
    """Ask the coupler of the job (session `sid`) to stop: it stops the solvers, writes the final checkpoint
    and the summary. False if it is not running (yet)."""
    found = False
    for pid, cmdline in _session_processes(sid):
        if " -m coupler " in f" {cmdline} " or cmdline.rstrip().endswith("-m coupler"):
            try:
                os.kill(pid, signum)
                found = True
            except ProcessLookupError:
                pass
    return found


def _kill_session(sid: int) -> None:
    """SIGKILL whatever is left of the job (mpiexec's process group and anything it left in its session)."""
    members = _session_processes(sid)
    if not members:
        return
    try:
        os.killpg(sid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    for pid, _ in members:
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when `fsi` itself dies (even by SIGKILL), so no job is orphaned."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)          # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001 - not Linux: the signal handlers of `fsi` still own the job
        pass


class Interruption:
    """The stop signal `fsi run` received (first one wins; a second one kills the job at once)."""

    def __init__(self):
        self.signum = None
        self.deadline = None
        self.again = False

    @property
    def name(self) -> str | None:
        return signal.Signals(self.signum).name if self.signum else None


def run_mpmd(cmd: list[str], stop_timeout_s: float, env_extra: dict | None = None,
             interruption: Interruption | None = None) -> tuple[int, list[str]]:
    """Run the MPI job, stream its output, make sure it ends. Returns (exit code, last output lines).

    SIGINT, SIGTERM and SIGHUP to `fsi` are forwarded to the coupler (which stops everybody in order); the
    job is killed outright `INTERRUPT_BUDGET_S` after the signal, or at a second signal. When the job has
    ended, nothing of it is left running."""
    env = dict(os.environ)
    env.update(THREAD_VARIABLES)
    env.update(env_extra or {})
    interruption = interruption or Interruption()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                            env=env, start_new_session=True, preexec_fn=_die_with_parent)
    stream = _Stream()
    tail: list[str] = []

    def on_signal(signum, frame):
        if interruption.signum is not None:
            interruption.again = True
            return
        interruption.signum = signum
        interruption.deadline = time.monotonic() + INTERRUPT_BUDGET_S
        if not _signal_coupler(proc.pid, signum):
            interruption.again = True          # still starting (MPI_Init): nothing to save, end it now

    previous = {}
    in_main_thread = threading.current_thread() is threading.main_thread()
    for signum in STOP_SIGNALS if in_main_thread else ():
        previous[signum] = signal.signal(signum, on_signal)

    def reader():
        for line in proc.stdout:
            tail.append(line.rstrip("\n"))
            del tail[:-40]
            try:
                stream.feed(line)
            except OSError:        # our own output is gone (closed terminal after SIGHUP): keep reading
                pass

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    try:
        while proc.poll() is None:
            now = time.monotonic()
            if interruption.again or (interruption.deadline is not None and now > interruption.deadline):
                _kill_session(proc.pid)
                tail.append(f"fsi: the MPI job did not end within {INTERRUPT_BUDGET_S:g} s of {interruption.name}; "
                            f"killed it" if not interruption.again else f"fsi: killed the MPI job ({interruption.name})")
                break
            # After the coupler declared failure, the job must end within its stop timeout: enforce it.
            if stream.failed_at is not None and now - stream.failed_at > stop_timeout_s + 10:
                _kill(proc)
                tail.append("fsi: the MPI job did not end after the failure; killed it")
                break
            time.sleep(0.05)
        proc.wait()
    finally:
        _kill_session(proc.pid)                # no process of the job outlives `fsi`
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    thread.join(timeout=2)
    try:
        stream.close()
    except OSError:
        pass
    if stream.failure:
        tail.append(f"fsi: coupler: {stream.failure}")
    return proc.returncode, tail


def _kill(proc, first=signal.SIGTERM):
    try:
        os.killpg(proc.pid, first)
        for _ in range(50):
            if proc.poll() is not None:
                return
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def describe_abnormal_end(tail: list[str]) -> str:
    """What Open MPI/MPICH said about a process that died without the coupler knowing (signal, exit)."""
    for line in tail:
        if re.search(r"exited on signal|killed|Segmentation|BAD TERMINATION|noticed that process", line):
            return line.strip()
    said = [line.strip() for line in tail if line.strip() and not line.startswith(PROGRESS_PREFIX)
            and set(line.strip()) != {"-"}]
    return said[-1] if said else ("no message from any process (was mpiexec or one of the processes "
                                  "terminated from outside?)")


def conclude_summary(results: Path, code: int, tail: list[str], interruption: Interruption | None = None) -> dict:
    """The final `summary.json` after the job ended: the coupler's, completed where the job died before the
    coupler could finish it (status, error, the signal), with `steps`/`time_end` those of the history unless
    the run completed. Never raises: on a full or vanished folder the summary is returned, not written."""
    import json

    from coupler.results import history_extent
    from coupler.runner import write_json_atomic

    summary_path = results / "summary.json"
    try:
        summary = json.loads(summary_path.read_text())
    except (OSError, ValueError):
        summary = {}
    before = dict(summary)
    signame = interruption.name if interruption is not None else None
    if signame is None:          # a signal to mpiexec or the coupler itself: the coupler said so
        said = [line.rsplit(" ", 1)[-1] for line in tail if line.startswith("fsi: run interrupted: interrupted by ")]
        signame = said[-1] if said and summary.get("status") in (None, "running") else None
    if signame and summary.get("status") != "interrupted":
        summary.update(status="interrupted", error=f"interrupted by {signame}", signal=signame)
    elif summary.get("status") in (None, "running"):
        summary["status"] = "failed"
        said = [line[len("fsi: coupler: "):] for line in tail if line.startswith("fsi: coupler: ")]
        summary["error"] = said[-1] if said else (f"MPI job ended with exit code {code} before the coupler "
                                                  f"finished: {describe_abnormal_end(tail)}")
    if summary["status"] != "completed":
        summary["steps"], summary["time_end"] = history_extent(results)
    if summary != before:
        try:
            write_json_atomic(summary_path, summary)
        except OSError as exc:
            print(f"fsi: could not write {summary_path}: {exc.strerror or exc}", file=sys.stderr, flush=True)
    return summary
