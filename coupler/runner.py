"""The coupler process: `python -m coupler CASE [--results DIR] [--set k=v]...`.

Owns the time loop and the results folder's `case.yaml`, `summary.json`, `history.h5` and `log.txt`.
Talks to the solver groups through `coupler.protocol`; any failure anywhere stops every process within
`coupling.stop_timeout_s` (+ a little), the summary says what failed where, the history keeps every
completed step.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from coupler import checkpoints, protocol
from coupler.case import CaseError, load_case
from coupler.history import PUBLISH_INTERVAL_S, History
from coupler.progress import Progress
from coupler.scheme import CouplingNotConverged, CouplingScheme
from coupler.solver_api import InterfaceDescription

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: the stop signal received (`fsi run` forwards SIGINT, SIGTERM and SIGHUP here), None while running
STOP_SIGNAL: list = [None]
# Budget of an interrupted run, from the signal: the final checkpoint, then the stop of every process;
# `fsi run` kills the job outright at 4.5 s (coupler/launcher.py).
FINAL_CHECKPOINT_BUDGET_S, STOP_BUDGET_S = 2.0, 3.5
# Watchdog of the solve and commit replies (coupling.solve_timeout_s unset): 10x the slowest reply seen, at
# least 60 s; 600 s for the first reply of the run and for a reply a solver announced set-up work for (a
# `setup` notice: a regrid rebuilds the grid, operators and solvers like a first solve). Those replies do not
# count as the slowest: the limit of the ordinary ones stays what they take.
AUTO_TIMEOUT_FACTOR, AUTO_TIMEOUT_MIN_S, FIRST_REPLY_TIMEOUT_S = 10.0, 60.0, 600.0


def _on_stop_signal(signum, frame):
    if STOP_SIGNAL[0] is None:
        STOP_SIGNAL[0] = signum          # acted on at the next safe point: no write is cut in half


def install_stop_handlers() -> None:
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_stop_signal)


class Interrupted(Exception):
    """A stop signal arrived; raised at a safe point (between steps, or while waiting for a solve)."""

    def __init__(self, signum):
        self.signame = signal.Signals(signum).name
        super().__init__(f"interrupted by {self.signame}")


class ParticipantFailed(RuntimeError):
    def __init__(self, process: str, reason: str, input_error: bool = False):
        super().__init__(f"{process}: {reason}")
        self.process, self.reason, self.input_error = process, reason, input_error


def write_json_atomic(path: Path, data: dict) -> None:
    """Write a JSON file by replacing it. On a full disk, where no new file fits, the existing file is
    overwritten in place instead (a summary is small: it fits in the blocks the file already has)."""
    import errno

    tmp = path.with_name(path.name + ".tmp")
    text = json.dumps(data, indent=2) + "\n"
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)        # no half-written file left behind
        except OSError:
            pass
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not path.exists():
            raise
        with open(path, "r+") as f:
            f.write(text)
            f.truncate()


def history_row(step: int, dt: float, result, names, records: dict) -> dict:
    """The history.h5 row of a committed step: the coupler's own columns plus the solvers' `records`."""
    row = {"time": np.array(step * dt), "coupling/iterations": np.array(result.iterations),
           "coupling/converged": np.array(result.converged),
           "interface/force_total": result.loads[:, 0:3].sum(axis=0) if len(result.loads) else np.zeros(3)}
    for name, m in zip(names, result.measures):
        row[f"coupling/residuals/{name}"] = np.array(m.norm)
        row[f"coupling/relative_residuals/{name}"] = np.array(min(m.relative, 1e300))
    row.update(records)
    return row


class Postbox:
    """The coupler's view of both solver groups: posts to all ranks, waits politely for replies, and turns an
    `error` message from any rank of any group into `ParticipantFailed` while waiting for anything."""

    def __init__(self, channels: dict[str, protocol.Channel], solve_timeout_s: float | None = None, log=None):
        self.channels = channels
        self.inbox: list[tuple[str, protocol.Message]] = []
        self.solve_timeout_s = solve_timeout_s      # None: automatic (see AUTO_TIMEOUT_FACTOR)
        self.slowest_s = None                       # slowest ordinary watched reply so far
        self.setup = {}                             # role -> what: set-up work announced for its next reply
        self.log = log

    def timeout_s(self, role: str | None = None) -> float:
        if self.solve_timeout_s is not None:
            return self.solve_timeout_s
        if self.slowest_s is None or role in self.setup:
            return FIRST_REPLY_TIMEOUT_S
        return max(AUTO_TIMEOUT_MIN_S, AUTO_TIMEOUT_FACTOR * self.slowest_s)

    def _describe_limit(self, role: str) -> str:
        if self.solve_timeout_s is not None:
            return "coupling.solve_timeout_s"
        automatic = (f"coupling.solve_timeout_s unset: {AUTO_TIMEOUT_FACTOR:g}x the slowest reply so far, at least "
                     f"{AUTO_TIMEOUT_MIN_S:g} s")
        if role in self.setup:
            return f"{automatic}; {FIRST_REPLY_TIMEOUT_S:g} s after the set-up work announced: {self.setup[role]}"
        return automatic

    def host(self, role: str) -> str:
        addresses = self.channels[role].remote_doorbells
        return f" ({addresses[0][0]})" if addresses and addresses[0] else ""

    def post_all(self, role: str, kind: str, header=None, arrays=None) -> None:
        channel = self.channels[role]
        arrays = {k: np.array(v, dtype=float, copy=True) if v.dtype.kind == "f" else np.array(v, copy=True)
                  for k, v in (arrays or {}).items()}
        for rank in range(channel.remote_size):
            channel.post(rank, kind, header, arrays)

    def _collect(self) -> None:
        for role, channel in self.channels.items():
            channel.reap()
            while (msg := channel.poll()) is not None:
                if msg.kind == "error":
                    raise ParticipantFailed(msg.header["process"], msg.header["reason"],
                                            msg.header.get("input_error", False))
                if msg.kind == "setup":
                    self._note_setup(role, msg.header.get("what", "set-up work"))
                    continue
                self.inbox.append((role, msg))

    def _note_setup(self, role: str, what: str) -> None:
        self.setup[role] = what
        if self.log is not None and self.solve_timeout_s is None:
            self.log(f"{role}: {what}: set-up work, the watchdog allows its next reply {FIRST_REPLY_TIMEOUT_S:g} s")

    def expect(self, role: str, kind: str, watch: str | None = None, interruptible: bool = False,
               deadline: float | None = None, skip_others: bool = False) -> protocol.Message | None:
        """The next `kind` message of `role`'s rank 0. `watch` (what was asked, for the message): the
        watchdog applies; `interruptible`: a stop signal raises Interrupted while waiting; `deadline`:
        None is returned when it passes; `skip_others`: other replies still on their way are dropped."""
        start = time.monotonic()
        self._collect()
        # sleep on the doorbell when every peer can ring it and none of our own sends is still in flight
        # (a large send may need this process to drive it); otherwise the polling schedule
        ringable = all(ch.doorbell_reaches_all for ch in self.channels.values())
        backoff = protocol.Backoff(doorbell=ringable and (
            lambda: not any(ch.pending_sends for ch in self.channels.values())))
        while True:
            self._collect()
            for i, (r, msg) in enumerate(self.inbox):
                if r == role and msg.source == 0:
                    del self.inbox[i]
                    if msg.kind != kind:
                        if skip_others:
                            break
                        raise protocol.ProtocolError(f"{role} answered {msg.kind!r}, expected {kind!r}")
                    if watch and self.setup.pop(role, None) is None:
                        waited = time.monotonic() - start
                        self.slowest_s = max(self.slowest_s or 0.0, waited)
                    return msg
            else:
                now = time.monotonic()
                # per wait: a set-up notice may arrive while waiting (it precedes the work in the reply)
                limit = start + self.timeout_s(role) if watch else None
                if interruptible and STOP_SIGNAL[0] is not None:
                    raise Interrupted(STOP_SIGNAL[0])
                if limit is not None and now > limit:
                    size = self.channels[role].remote_size
                    raise ParticipantFailed(
                        f"{role} rank 0{self.host(role)}", f"no answer to {watch} within {limit - start:.3g} s: the "
                        f"process hangs" + (f" (or another of the {size} {role} ranks it waits for)" if size > 1
                                            else "") + f" (watchdog: {self._describe_limit(role)})")
                if deadline is not None and now > deadline:
                    return None
                backoff.wait()

    def stop_all(self, reason: str, timeout_s: float) -> bool:
        """Tell every process to stop; True if all acknowledged within the timeout."""
        expected = {(role, rank) for role, ch in self.channels.items() for rank in range(ch.remote_size)}
        for role, channel in self.channels.items():
            for rank in range(channel.remote_size):
                channel.post(rank, "stop", {"reason": reason})
        deadline = time.monotonic() + timeout_s
        backoff = protocol.Backoff()
        while expected and time.monotonic() < deadline:
            for role, channel in self.channels.items():
                try:
                    msg = channel.poll()
                except Exception:  # noqa: BLE001 - a half-dead peer; the deadline decides
                    msg = None
                if msg is not None and msg.kind in ("stopped", "error"):
                    expected.discard((role, msg.source))
            backoff.wait()
        return not expected


class RemoteSolver:
    """MPI proxy with the solver interface the coupling scheme expects."""

    def __init__(self, postbox: Postbox, role: str, log):
        self.postbox, self.role, self.log = postbox, role, log
        self.in_name, self.out_name = (("kinematics", "loads") if role == "fluid" else ("loads", "kinematics"))
        self.step = 0
        self.iteration = 0

    def _reply(self, kind, **wait):
        msg = self.postbox.expect(self.role, kind, **wait)
        for line in msg.header.get("log", []):
            self.log(line)
        return msg

    def begin_step(self, t, dt):
        self.step += 1
        self.iteration = 0
        self.postbox.post_all(self.role, "begin", {"t": t, "dt": dt, "step": self.step})

    def solve(self, data):
        self.iteration += 1
        self.postbox.post_all(self.role, "solve", {"step": self.step, "iteration": self.iteration},
                              {self.in_name: data})
        result = self._reply(self.out_name, watch=f"solve (step {self.step}, iteration {self.iteration})",
                             interruptible=True).arrays[self.out_name]
        if not np.all(np.isfinite(result)):
            raise ParticipantFailed(f"{self.role} rank 0", f"returned non-finite {self.out_name} at step "
                                    f"{self.step} iteration {self.iteration}")
        return result

    def commit(self) -> dict:
        self.postbox.post_all(self.role, "commit", {"step": self.step})
        return self._reply("records", watch=f"commit (step {self.step})").arrays

    def finish(self, status) -> dict:
        self.postbox.post_all(self.role, "finish", {"status": status})
        return self._reply("finished").header.get("summary", {})

    # -- the optional solver-API methods of `fsi modes --wet` and of the added-mass Jacobian ------------
    statistics: dict = {}

    def added_mass_loads(self, accelerations):
        accelerations = np.ascontiguousarray(accelerations, dtype=float)
        self.postbox.post_all(self.role, "added_mass", {}, {"accelerations": accelerations})
        msg = self._reply("added_mass_loads")     # no watchdog: m right-hand sides can take many minutes
        self.statistics = msg.header.get("statistics", {})
        return msg.arrays["loads"].reshape(accelerations.shape)

    def added_mass_statistics(self) -> dict:
        return dict(self.statistics)

    def acceleration_per_velocity(self) -> float:
        self.postbox.post_all(self.role, "acceleration_rate", {"step": self.step})
        return float(self._reply("acceleration_rate").header["value"])

    def wet_modes_start(self, subspace: int):
        self.postbox.post_all(self.role, "wet_start", {"subspace": int(subspace)})
        return self._reply("wet_basis").arrays

    def wet_modes_step(self, loads, count: int):
        self.postbox.post_all(self.role, "wet_step", {"count": int(count)}, {"loads": np.ascontiguousarray(loads)})
        return self._reply("wet_ritz").arrays

    def linear_response(self, loads):
        loads = np.ascontiguousarray(loads, dtype=float)
        self.postbox.post_all(self.role, "linear_response", {"step": self.step}, {"loads": loads})
        return self._reply("kinematics_response").arrays["kinematics"].reshape(loads.shape[0], -1, 12)


def exchange_interface(postbox: Postbox, fluid: RemoteSolver, structure: RemoteSolver):
    """The start of every job: the structure's interface (and initial kinematics) forwarded to the fluid.
    Returns (interface, kinematics0 (n, 12), the structure's message, the fluid's `ready` message)."""
    msg = structure._reply("interface")
    kinematics0 = msg.arrays.pop("kinematics").reshape(-1, 12)
    interface = InterfaceDescription.from_arrays(msg.header, msg.arrays)
    header, arrays = interface.to_arrays()
    arrays["kinematics"] = kinematics0
    postbox.post_all("fluid", "interface", header, arrays)
    return interface, kinematics0, msg, fluid._reply("ready")


class Run:
    def __init__(self, case, results: Path, conn: protocol.Connection, restart: tuple | None = None):
        """restart: (checkpoint folder, coupler state) to continue from, or None."""
        self.case, self.results, self.conn = case, results, conn
        self.restart = restart
        self.t0 = time.monotonic()
        self.cpu0 = time.process_time()
        self.steps_done = 0
        self.time_end = 0.0
        # coupling iterations per step as running counters (count, sum, max): flat memory over any run
        self.its_count, self.its_sum, self.its_max = 0, 0, 0
        self.nonconverged = 0
        self.summary_extra = {}
        self.history = None              # opened by execute(); on a restart once every state has loaded
        self.in_step = None              # (scheme state at the start of the step in progress) or None
        self.last_checkpoint = 0
        self.results_id = _folder_id(results)
        self.log_file = open(results / "log.txt", "a" if restart else "w", buffering=1)
        if restart:
            self.summary_extra["restarted_from"] = str(restart[0])

    def log(self, line: str, echo: bool = False) -> None:
        if echo:
            print(line, flush=True)
        if self.log_file is not None:
            try:
                self.log_file.write(line + "\n")
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror, str(self.results / "log.txt")) from None

    def summary(self, status: str, error: str | None) -> dict:
        coupling = self.case["coupling"]
        return {
            "case": self.case["case"], "status": status, "error": error, "steps": self.steps_done,
            "time_end": self.time_end, "wall_time_s": round(time.monotonic() - self.t0, 3),
            "coupling": {"scheme": coupling["scheme"], "acceleration": coupling["acceleration"]["method"],
                         "iterations_mean": self.its_sum / self.its_count if self.its_count else 0.0,
                         "iterations_max": self.its_max, "nonconverged_steps": self.nonconverged},
            "ranks": dict(self.conn.sizes),
            "coupler": {"cpu_time_s": round(time.process_time() - self.cpu0, 3)},
            **self.summary_extra,
        }

    def write_summary(self, status: str, error: str | None = None, exit_code: int | None = None) -> None:
        summary = self.summary(status, error)
        if exit_code is not None:
            summary["exit_code"] = exit_code      # what `fsi run` returns (2: input error found at run time)
        write_json_atomic(self.results / "summary.json", summary)

    def execute(self) -> None:
        case = self.case
        postbox = Postbox(self.conn.channels, case["coupling"].get("solve_timeout_s"), self.log)
        self.postbox = postbox
        fluid = RemoteSolver(postbox, "fluid", self.log)
        structure = RemoteSolver(postbox, "structure", self.log)
        interface, kinematics0, msg, ready = exchange_interface(postbox, fluid, structure)
        self.log(f"interface: {interface.n_nodes} nodes; fluid {case['fluid']['solver']} on "
                 f"{self.conn.sizes['fluid']} rank(s), structure {case['structure']['solver']} on "
                 f"{self.conn.sizes['structure']} rank(s)", echo=True)
        self.require_restart_support({"fluid": ready.header.get("restartable", False),
                                      "structure": msg.header.get("restartable", False)})

        dt, t_end = case["time"]["dt"], case["time"]["end"]
        steps = int(round(t_end / dt))
        scheme = CouplingScheme(case["coupling"], self.log)
        scheme.initialize(kinematics0)
        self.scheme, self.solvers = scheme, (fluid, structure)
        first = 1
        if self.restart:
            first = self.resume(scheme, (fluid, structure)) + 1
            folder, state = self.restart
        interval = float(os.environ.get("FSI_PROGRESS_INTERVAL", case["output"]["progress_interval_s"]))
        publish_s = min(interval, PUBLISH_INTERVAL_S)        # history.h5 for live readers (coupler/history.py)
        if self.restart:
            # only now, with every state loaded, is the history cut (or copied) to the checkpoint's step
            self.history = History(self.results / "history.h5", Path(state["results"]) / "history.h5",
                                   state["step"], publish_s)
        else:
            self.history = History(self.results / "history.h5", publish_interval_s=publish_s)
        progress = Progress(steps, steps * dt, interval, first_step=first)
        names = [m.data for m in scheme.measures]
        checkpoint_interval = case["output"]["checkpoint_interval"]
        for step in range(first, steps + 1):
            if STOP_SIGNAL[0] is not None:
                raise Interrupted(STOP_SIGNAL[0])
            self.check_results_folder()
            t = (step - 1) * dt
            # the scheme's committed state, for a final checkpoint if a signal ends this step
            self.in_step = self.scheme_state() if checkpoint_interval else ()
            result = scheme.advance(fluid, structure, step, t, dt)
            records = {}
            records.update(fluid.commit())
            records.update(structure.commit())
            try:
                self.history.append(history_row(step, dt, result, names, records))
            except OSError as exc:           # h5py's errors do not name the file
                raise OSError(exc.errno, exc.strerror or str(exc), str(self.results / "history.h5")) from None
            self.in_step = None
            self.steps_done, self.time_end = step, step * dt
            self.its_count += 1
            self.its_sum += result.iterations
            self.its_max = max(self.its_max, result.iterations)
            if not result.converged:
                self.nonconverged += 1
                self.log(f"step {step}: not converged after {result.iterations} iterations, accepted")
            progress.update(step, step * dt, result.iterations, result.residual)
            if checkpoint_interval and step % checkpoint_interval == 0 and step < steps:
                self.write_checkpoint(step, self.scheme_state())
        self.summary_extra["fluid"] = fluid.finish("completed")
        self.summary_extra["structure"] = structure.finish("completed")

    def check_results_folder(self) -> None:
        if _folder_id(self.results) != self.results_id:
            raise OSError(f"the results folder {self.results} was removed or replaced during the run")

    def require_restart_support(self, restartable: dict) -> None:
        if not (self.case["output"]["checkpoint_interval"] or self.restart):
            return
        for role, ok in restartable.items():
            if not ok:
                key = "--restart" if self.restart else "output.checkpoint_interval"
                raise ParticipantFailed(f"{role} rank 0", f"{key}: the {role} solver "
                                        f"{self.case[role]['solver']!r} cannot write or read checkpoints yet",
                                        input_error=True)

    def scheme_state(self) -> dict:
        scheme = self.scheme
        return copy.deepcopy({"predictor": scheme.predictor, "acceleration": scheme.acceleration,
                              "kinematics_last": scheme.kinematics_last, "loads_last": scheme.loads_last,
                              "converged_history": scheme.converged_history})

    def write_checkpoint(self, step: int, scheme_state: dict, deadline: float | None = None) -> bool:
        """Every rank's state and the coupler's at `step`; False if a solver did not answer by `deadline`
        (then the folder has no `complete` marker and is never used)."""
        from coupler.results import physics

        folder = checkpoints.step_folder(self.results, step)
        folder.mkdir(parents=True, exist_ok=True)
        for solver in self.solvers:
            self.postbox.post_all(solver.role, "checkpoint", {"step": step, "folder": str(folder.resolve())})
        for solver in self.solvers:
            if solver._reply("checkpointed", deadline=deadline, skip_others=deadline is not None) is None:
                return False
        self.history.publish()            # the published history.h5 holds every row a restart from here keeps
        checkpoints.write_coupler_state(folder, {
            "step": step, "dt": self.case["time"]["dt"], "results": str(self.results.resolve()),
            "ranks": {"fluid": self.case["fluid"]["ranks"], "structure": self.case["structure"]["ranks"]},
            **scheme_state, "iterations_stats": (self.its_count, self.its_sum, self.its_max),
            "nonconverged": self.nonconverged}, physics(self.case.data))
        checkpoints.prune(self.results)
        self.last_checkpoint = step
        self.log(f"step {step}: checkpoint written to {folder}")
        return True

    def final_checkpoint(self, deadline: float) -> None:
        """After a stop signal: the checkpoint of the last committed step, if checkpoints are on."""
        step = self.steps_done
        if not self.case["output"]["checkpoint_interval"] or not hasattr(self, "scheme") or step == 0 \
                or self.history is None:
            return
        if step == self.last_checkpoint:
            self.summary_extra["final_checkpoint"] = str(checkpoints.step_folder(self.results, step))
            return
        state = self.in_step if self.in_step else self.scheme_state()
        if self.write_checkpoint(step, state, deadline):
            self.summary_extra["final_checkpoint"] = str(checkpoints.step_folder(self.results, step))
        else:
            self.summary_extra["final_checkpoint"] = None
            self.log(f"step {step}: no final checkpoint: a solver did not answer within "
                     f"{FINAL_CHECKPOINT_BUDGET_S:g} s")

    def resume(self, scheme, solvers) -> int:
        folder, state = self.restart
        for solver in solvers:
            self.postbox.post_all(solver.role, "restart", {"step": state["step"], "folder": str(folder.resolve())})
        for solver in solvers:
            solver._reply("restarted")
            solver.step = state["step"]
        scheme.predictor, scheme.acceleration = state["predictor"], state["acceleration"]
        scheme.kinematics_last, scheme.loads_last = state["kinematics_last"], state["loads_last"]
        scheme.converged_history = state.get("converged_history", [])     # older checkpoints: none
        if "iterations_stats" in state:
            self.its_count, self.its_sum, self.its_max = state["iterations_stats"]
        else:                                   # checkpoints of earlier versions: the list itself
            its = list(state["iterations"])
            self.its_count, self.its_sum, self.its_max = len(its), sum(its), max(its, default=0)
        self.nonconverged = state["nonconverged"]
        self.steps_done, self.time_end = state["step"], state["step"] * state["dt"]
        self.last_checkpoint = state["step"]
        self.log(f"restarted from {folder} at step {state['step']}", echo=True)
        return state["step"]

    def close(self):
        """Close the history and the log; never raises (a full disk may refuse the last flush)."""
        for closer in (lambda: self.history and self.history.close(), lambda: self.log_file and self.log_file.close()):
            try:
                closer()
            except Exception:  # noqa: BLE001 - the failure is reported already; the data flushed so far stays
                pass
        self.log_file = None


def _folder_id(path: Path):
    try:
        st = os.stat(path)
        return st.st_dev, st.st_ino
    except OSError:
        return None


def _say(text: str) -> None:
    """Print to stderr; our reader may be gone (`fsi` killed): that must not stop the failure path."""
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def _quietly(action, *args, **kwargs):
    """Run a step of the failure path; a second failure (full disk, vanished folder) is printed, not raised."""
    try:
        action(*args, **kwargs)
        return True
    except Exception as exc:  # noqa: BLE001 - the failure path must never raise
        _say(f"fsi coupler: {getattr(action, '__name__', 'cleanup')}: {type(exc).__name__}: {exc}")
        return False


def prepare_results(case, results: Path) -> None:
    results.mkdir(parents=True, exist_ok=True)
    (results / "case.yaml").write_text(case.dump())


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="python -m coupler", description="fsi-cosim coupler process")
    parser.add_argument("case")
    parser.add_argument("--results")
    parser.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE")
    parser.add_argument("--restart", help="checkpoint folder, or a results folder (its latest checkpoint)")
    parser.add_argument("--wet-modes", action="store_true",
                        help="wet modal analysis instead of the time loop (`fsi modes --wet`)")
    return parser.parse_args(argv)


def _describe_failure(exc: BaseException) -> tuple[str, int]:
    if isinstance(exc, ParticipantFailed):
        return str(exc), EXIT_INPUT if exc.input_error else EXIT_FAILED
    if isinstance(exc, CouplingNotConverged):
        return f"coupler: {exc}", EXIT_FAILED
    if isinstance(exc, OSError) and exc.filename is None and exc.strerror is None:
        return f"coupler: {exc}", EXIT_FAILED
    if isinstance(exc, OSError):
        return f"coupler: cannot write the results: {exc.strerror or exc}" + (
            f" ({exc.filename})" if exc.filename else ""), EXIT_FAILED
    return f"coupler: {type(exc).__name__}: {exc}", EXIT_FAILED


def main(argv=None) -> int:
    install_stop_handlers()
    args = parse_args(sys.argv[1:] if argv is None else argv)
    lock = None
    try:
        case = load_case(args.case, args.overrides)
        restart = None
        if args.restart:
            folder, state, _ = checkpoints.select(args.restart, case)
            restart = (folder, state)
        results = Path(args.results) if args.results else case.results_dir()
        lock = _own_folder(results, case)
    except CaseError as exc:
        print(f"fsi: invalid input: {exc}", file=sys.stderr, flush=True)
        return EXIT_INPUT
    conn = None
    try:
        conn = protocol.connect("coupler", case["coupling"]["startup_timeout_s"])
    except protocol.ProtocolError as exc:
        print(f"fsi coupler: {exc}", file=sys.stderr, flush=True)
        protocol.mpi().COMM_WORLD.Abort(EXIT_FAILED)
        return EXIT_FAILED
    if args.wet_modes:
        from coupler.wet_modes_run import run_wet_modes_job

        return run_wet_modes_job(case, results, conn)
    run = None
    status, error, code, signame = "completed", None, EXIT_OK, None
    interrupted_at = None
    try:
        prepare_results(case, results)
        run = Run(case, results, conn, restart)
        run.write_summary("running")
        run.execute()
    except Interrupted as exc:
        interrupted_at = time.monotonic()
        status, error, code, signame = "interrupted", str(exc), EXIT_FAILED, exc.signame
    except Exception as exc:  # noqa: BLE001 - report, stop everybody, never hang
        status = "failed"
        error, code = _describe_failure(exc)
    if status == "completed" and STOP_SIGNAL[0] is not None:
        signame = signal.Signals(STOP_SIGNAL[0]).name          # arrived after the last step: it completed
    if status != "completed":
        _say(f"fsi: run {status}: {error}")
        if run is not None:
            _quietly(run.log, f"run {status}: {error}")
        stop_timeout = case["coupling"]["stop_timeout_s"]
        if run is not None:
            if signame:
                run.summary_extra["signal"] = signame
            _quietly(run.write_summary, status, error, code if status == "failed" else None)
            if interrupted_at is not None:          # the summary first: a signal to mpiexec kills us soon
                if run.case["output"]["checkpoint_interval"]:
                    _quietly(run.final_checkpoint, interrupted_at + FINAL_CHECKPOINT_BUDGET_S)
                    _quietly(run.write_summary, status, error)
                stop_timeout = max(0.2, min(stop_timeout, interrupted_at + STOP_BUDGET_S - time.monotonic()))
        else:
            _quietly(write_json_atomic, results / "summary.json", {"case": case["case"], "status": status,
                                                                   "error": error, "steps": 0, "time_end": 0.0})
        postbox = getattr(run, "postbox", None) or Postbox(conn.channels)
        clean = False
        try:
            clean = postbox.stop_all(error, stop_timeout)
        except Exception:  # noqa: BLE001 - a broken channel: the abort below ends everybody
            clean = False
        if run is not None:
            run.close()
        if not clean:
            _say("fsi: some processes did not stop in time; aborting the MPI job")
            conn.world.Abort(code)
        return code
    try:
        run.write_summary(status, error)
        run.log(f"run completed: {run.steps_done} steps, wall time {time.monotonic() - run.t0:.2f} s")
    except OSError as exc:
        _say(f"fsi: run failed: coupler: cannot write the results: {exc.strerror or exc}")
        run.close()
        return EXIT_FAILED
    run.close()
    return code


def _own_folder(results: Path, case):
    """The run's lock on its results folder: `fsi run` holds it already (FSI_RUN_LOCK_PID names it);
    started by hand, the coupler takes it (CaseError when another run holds it)."""
    from coupler import results as folder

    holder = os.environ.get(folder.LOCK_ENV)
    lock = folder.RunLock(results)
    if holder and holder.isdigit() and (lock.held_by(int(holder)) or lock.unnamed()):
        return None           # `fsi run` holds it (unnamed: its note did not fit on a full disk)
    folder.make_folder(results)
    return lock.acquire(case["case"])
