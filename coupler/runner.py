"""The coupler process: `python -m coupler CASE [--results DIR] [--set k=v]...`.

Owns the time loop and the results folder's `case.yaml`, `summary.json`, `history.h5` and `log.txt`.
Talks to the solver groups through `coupler.protocol`; any failure anywhere stops every process within
`coupling.stop_timeout_s` (+ a little), the summary says what failed where, the history keeps every
completed step.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from coupler import checkpoints, protocol
from coupler.case import CaseError, load_case
from coupler.history import History
from coupler.progress import Progress
from coupler.scheme import CouplingNotConverged, CouplingScheme
from coupler.solver_api import InterfaceDescription

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


class ParticipantFailed(RuntimeError):
    def __init__(self, process: str, reason: str, input_error: bool = False):
        super().__init__(f"{process}: {reason}")
        self.process, self.reason, self.input_error = process, reason, input_error


def write_json_atomic(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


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

    def __init__(self, channels: dict[str, protocol.Channel]):
        self.channels = channels
        self.inbox: list[tuple[str, protocol.Message]] = []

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
                self.inbox.append((role, msg))

    def expect(self, role: str, kind: str) -> protocol.Message:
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
                        raise protocol.ProtocolError(f"{role} answered {msg.kind!r}, expected {kind!r}")
                    return msg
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

    def _reply(self, kind):
        msg = self.postbox.expect(self.role, kind)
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
        result = self._reply(self.out_name).arrays[self.out_name]
        if not np.all(np.isfinite(result)):
            raise ParticipantFailed(f"{self.role} rank 0", f"returned non-finite {self.out_name} at step "
                                    f"{self.step} iteration {self.iteration}")
        return result

    def commit(self) -> dict:
        self.postbox.post_all(self.role, "commit", {"step": self.step})
        return self._reply("records").arrays

    def finish(self, status) -> dict:
        self.postbox.post_all(self.role, "finish", {"status": status})
        return self._reply("finished").header.get("summary", {})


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
        self.iterations: list[int] = []
        self.nonconverged = 0
        self.summary_extra = {}
        self.log_file = open(results / "log.txt", "a" if restart else "w", buffering=1)
        if restart:
            folder, state = restart
            self.history = History(results / "history.h5", Path(state["results"]) / "history.h5", state["step"])
            self.summary_extra["restarted_from"] = str(folder)
        else:
            self.history = History(results / "history.h5")

    def log(self, line: str, echo: bool = False) -> None:
        self.log_file.write(line + "\n")
        if echo:
            print(line, flush=True)

    def summary(self, status: str, error: str | None) -> dict:
        coupling = self.case["coupling"]
        its = np.array(self.iterations) if self.iterations else np.zeros(1)
        return {
            "case": self.case["case"], "status": status, "error": error, "steps": self.steps_done,
            "time_end": self.time_end, "wall_time_s": round(time.monotonic() - self.t0, 3),
            "coupling": {"scheme": coupling["scheme"], "acceleration": coupling["acceleration"]["method"],
                         "iterations_mean": float(its.mean()), "iterations_max": int(its.max()),
                         "nonconverged_steps": self.nonconverged},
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
        postbox = Postbox(self.conn.channels)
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
        first = 1
        if self.restart:
            first = self.resume(scheme, (fluid, structure)) + 1
        interval = float(os.environ.get("FSI_PROGRESS_INTERVAL", case["output"]["progress_interval_s"]))
        progress = Progress(steps, steps * dt, interval)
        names = [m.data for m in scheme.measures]
        checkpoint_interval = case["output"]["checkpoint_interval"]
        for step in range(first, steps + 1):
            t = (step - 1) * dt
            result = scheme.advance(fluid, structure, step, t, dt)
            records = {}
            records.update(fluid.commit())
            records.update(structure.commit())
            self.history.append(history_row(step, dt, result, names, records))
            self.steps_done, self.time_end = step, step * dt
            self.iterations.append(result.iterations)
            if not result.converged:
                self.nonconverged += 1
                self.log(f"step {step}: not converged after {result.iterations} iterations, accepted")
            progress.update(step, step * dt, result.iterations, result.residual)
            if checkpoint_interval and step % checkpoint_interval == 0 and step < steps:
                self.write_checkpoint(step, scheme, (fluid, structure))
        self.summary_extra["fluid"] = fluid.finish("completed")
        self.summary_extra["structure"] = structure.finish("completed")

    def require_restart_support(self, restartable: dict) -> None:
        if not (self.case["output"]["checkpoint_interval"] or self.restart):
            return
        for role, ok in restartable.items():
            if not ok:
                key = "--restart" if self.restart else "output.checkpoint_interval"
                raise ParticipantFailed(f"{role} rank 0", f"{key}: the {role} solver "
                                        f"{self.case[role]['solver']!r} cannot write or read checkpoints yet",
                                        input_error=True)

    def write_checkpoint(self, step: int, scheme, solvers) -> None:
        folder = checkpoints.step_folder(self.results, step)
        folder.mkdir(parents=True, exist_ok=True)
        for solver in solvers:
            self.postbox.post_all(solver.role, "checkpoint", {"step": step, "folder": str(folder.resolve())})
        for solver in solvers:
            solver._reply("checkpointed")
        checkpoints.write_coupler_state(folder, {
            "step": step, "dt": self.case["time"]["dt"], "results": str(self.results.resolve()),
            "ranks": {"fluid": self.case["fluid"]["ranks"], "structure": self.case["structure"]["ranks"]},
            "predictor": scheme.predictor, "acceleration": scheme.acceleration,
            "kinematics_last": scheme.kinematics_last, "loads_last": scheme.loads_last,
            "iterations": list(self.iterations), "nonconverged": self.nonconverged})
        checkpoints.prune(self.results)
        self.log(f"step {step}: checkpoint written to {folder}")

    def resume(self, scheme, solvers) -> int:
        folder, state = self.restart
        for solver in solvers:
            self.postbox.post_all(solver.role, "restart", {"step": state["step"], "folder": str(folder.resolve())})
        for solver in solvers:
            solver._reply("restarted")
            solver.step = state["step"]
        scheme.predictor, scheme.acceleration = state["predictor"], state["acceleration"]
        scheme.kinematics_last, scheme.loads_last = state["kinematics_last"], state["loads_last"]
        self.iterations, self.nonconverged = list(state["iterations"]), state["nonconverged"]
        self.steps_done, self.time_end = state["step"], state["step"] * state["dt"]
        self.log(f"restarted from {folder} at step {state['step']}", echo=True)
        return state["step"]

    def close(self):
        self.history.close()
        self.log_file.close()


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


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        case = load_case(args.case, args.overrides)
        restart = None
        if args.restart:
            folder = checkpoints.resolve(args.restart)
            restart = (folder, checkpoints.read_coupler_state(folder, case))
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
    results = Path(args.results) if args.results else case.results_dir()
    if args.wet_modes:
        from coupler.wet_modes_run import run_wet_modes_job

        return run_wet_modes_job(case, results, conn)
    prepare_results(case, results)
    run = Run(case, results, conn, restart)
    run.write_summary("running")
    status, error, code = "completed", None, EXIT_OK
    try:
        run.execute()
    except ParticipantFailed as exc:
        status, error = "failed", str(exc)
        code = EXIT_INPUT if exc.input_error else EXIT_FAILED
    except CouplingNotConverged as exc:
        status, error, code = "failed", f"coupler: {exc}", EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - report, stop everybody, never hang
        status, error, code = "failed", f"coupler: {type(exc).__name__}: {exc}", EXIT_FAILED
    if status == "failed":
        run.log(f"run failed: {error}")
        print(f"fsi: run failed: {error}", file=sys.stderr, flush=True)
        run.write_summary(status, error, code)
        clean = run.postbox.stop_all(error, case["coupling"]["stop_timeout_s"]) if hasattr(run, "postbox") \
            else Postbox(conn.channels).stop_all(error, case["coupling"]["stop_timeout_s"])
        run.close()
        if not clean:
            print("fsi: some processes did not stop in time; aborting the MPI job", file=sys.stderr, flush=True)
            conn.world.Abort(code)
        return code
    run.write_summary(status, error)
    run.log(f"run completed: {run.steps_done} steps, wall time {time.monotonic() - run.t0:.2f} s")
    run.close()
    return code
