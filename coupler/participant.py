"""Solver side of the protocol: turns a `StructureSolver` / `FluidSolver` into an MPI participant.

`python -m fluid_solver CASE` and `python -m structure_solver CASE` both end up in `main(role, argv)`.
Every rank of the role runs the same loop; rank 0 of the role answers the coupler. The messages
(docs/design.md §2): interface (structure -> coupler -> fluid), begin, solve, commit, finish, stop; replies
ready, loads / kinematics, records, finished; error and stopped from any rank; setup from rank 0 before
set-up work (a regrid), which the coupler's watchdog allows the first reply's time. Optional capabilities:
added_mass, wet_start, wet_step (`fsi modes --wet`), acceleration_rate and linear_response (the added-mass
Jacobian of IQN-ILS).
"""
from __future__ import annotations

import argparse
import io
import logging
import os
import socket
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from coupler import protocol, registry
from coupler.case import CaseError, CaseInputError, load_case
from coupler.solver_api import AddedMassUnsupported, InterfaceDescription, RestartUnsupported, SolverContext


class StopRequested(Exception):
    """The coupler told this process to stop (another process failed)."""


class _ForwardLogs(logging.Handler):
    """Collects log records of rank 0; they travel to the coupler with the next reply (no extra messages)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(self.format(record))

    def take(self) -> list[str]:
        lines, self.lines = self.lines, []
        return lines


def parse_args(role: str, argv):
    parser = argparse.ArgumentParser(prog=f"python -m {role}_solver",
                                     description=f"fsi-cosim {role} participant (launched by `fsi run`)")
    parser.add_argument("case")
    parser.add_argument("--results", help="results folder (default: the case's output.dir)")
    parser.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE")
    return parser.parse_args(argv)


def check_finite(array: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise FloatingPointError(f"{what} is not finite (first bad entry at index {tuple(int(i) for i in bad)})")


def injected_fault(role: str, rank: int):
    """Test hook: FSI_INJECT_FAULT="<role>:<rank>:<step>:<raise|nan|hang>" makes that process fail in its
    first `solve` of that step: raise (or hang) before solving, or return NaN (the failure-handling tests use
    it; nothing else does)."""
    spec = os.environ.get("FSI_INJECT_FAULT", "")
    parts = spec.split(":")
    if len(parts) == 4 and parts[0] == role and int(parts[1]) == rank:
        return int(parts[2]), parts[3]
    return None


class Participant:
    def __init__(self, role: str, connection: protocol.Connection, solver, context: SolverContext, logs):
        self.role = role
        self.conn = connection
        self.solver = solver
        self.context = context
        self.channel = connection.channels["coupler"]
        self.is_root = connection.rank == 0
        self.logs = logs
        self.name = f"{role} rank {connection.rank} ({socket.gethostname()})"
        self.fault = injected_fault(role, connection.rank)
        self.checkpointing = bool(context.case.get("output", {}).get("checkpoint_interval")) if solver else False
        self.snapshot = None          # committed state while a step is in progress (checkpointing runs)
        self.cpu_start = time.process_time()

    def reply(self, kind, header=None, arrays=None):
        if self.is_root:
            header = dict(header or {})
            header["log"] = self.logs.take()
            self.channel.send(0, kind, header, arrays)

    def announce_setup(self, what: str) -> None:
        """`SolverContext.announce_setup`: rank 0 tells the coupler before the set-up work starts (a notice,
        not a reply: the coupler is waiting for the reply that includes the work)."""
        if self.is_root:
            self.channel.send(0, "setup", {"what": what})

    def next_message(self) -> protocol.Message:
        msg = self.channel.receive(source=0)
        if msg.kind == "stop":
            raise StopRequested(msg.header.get("reason", ""))
        return msg

    def start(self):
        if self.role == "structure":
            interface = self.solver.interface()
            kinematics = np.asarray(self.solver.initial_kinematics(), dtype=float).reshape(-1, 12)
            check_finite(kinematics, "the initial kinematics")
            header, arrays = interface.to_arrays()
            arrays["kinematics"] = kinematics
            header["restartable"] = self.solver.supports_restart()
            self.reply("interface", header, arrays)
        else:
            msg = self.next_message()
            assert msg.kind == "interface", msg.kind
            kinematics = msg.arrays.pop("kinematics").reshape(-1, 12)
            self.solver.initialize(InterfaceDescription.from_arrays(msg.header, msg.arrays), kinematics)
            self.reply("ready", {"restartable": self.solver.supports_restart()})

    def state_file(self, folder) -> Path:
        return Path(folder) / f"{self.role}_rank{self.conn.rank:05d}.npz"

    def all_ranks_done(self) -> None:
        """A barrier of this role's ranks that waits politely (rank 0 answers for all afterwards)."""
        protocol.wait_all([self.conn.local.Ibarrier()])

    def write_checkpoint(self, folder) -> None:
        state = self.snapshot if self.snapshot is not None else self.solver.checkpoint()
        arrays = {k: np.asarray(v) for k, v in state.items()}
        path = self.state_file(folder)
        tmp = path.with_name(path.stem + ".tmp.npz")
        # built in memory, written in one go: a full disk is a plain OSError, not a half-closed zip file
        # whose finaliser prints a traceback later
        archive = io.BytesIO()
        np.savez(archive, **arrays)
        try:
            tmp.write_bytes(archive.getbuffer())
        except OSError:
            tmp.unlink(missing_ok=True)
            raise
        os.replace(tmp, path)
        self.all_ranks_done()

    def read_checkpoint(self, folder) -> None:
        path = self.state_file(folder)
        if not path.exists():
            raise CaseInputError(f"--restart {folder}: no {path.name} (the checkpoint was written by a run "
                                 f"with another number of {self.role} ranks?)")
        with np.load(path) as data:
            self.solver.restart({k: data[k] for k in data.files})
        self.all_ranks_done()

    def loop(self) -> int:
        out_kind, in_name, width = (("loads", "kinematics", 6) if self.role == "fluid"
                                    else ("kinematics", "loads", 12))
        while True:
            msg = self.next_message()
            if msg.kind == "begin":
                if self.checkpointing:
                    # the committed state, for a checkpoint asked for before this step commits (a stop signal)
                    self.snapshot = self.solver.checkpoint()
                self.solver.begin_step(msg.header["t"], msg.header["dt"])
            elif msg.kind == "solve":
                faulty = self.fault is not None and self.fault[0] == msg.header["step"]
                if faulty and self.fault[1] != "nan":
                    self.inject()          # raise or hang before solving: the other ranks may wait in a collective
                result = np.asarray(self.solver.solve(msg.arrays[in_name]), dtype=float).reshape(-1, width)
                if faulty:
                    result = np.full_like(result, np.nan)
                if self.is_root:
                    check_finite(result, f"the {out_kind} computed at step {msg.header['step']} "
                                         f"iteration {msg.header['iteration']}")
                self.reply(out_kind, {"iteration": msg.header["iteration"]}, {out_kind: result})
            elif msg.kind == "commit":
                records = {k: np.asarray(v, dtype=float) for k, v in (self.solver.commit() or {}).items()}
                self.snapshot = None
                if self.is_root:
                    for key, value in records.items():
                        check_finite(value, f"the recorded {key!r} at step {msg.header['step']}")
                self.reply("records", {"step": msg.header["step"]}, records)
            elif msg.kind == "checkpoint":
                self.write_checkpoint(msg.header["folder"])
                self.reply("checkpointed", {"step": msg.header["step"]})
            elif msg.kind == "restart":
                self.read_checkpoint(msg.header["folder"])
                self.reply("restarted", {"step": msg.header["step"]})
            elif msg.kind == "added_mass":            # fsi modes --wet (coupler/wet_modes_run.py)
                loads = np.asarray(self.solver.added_mass_loads(msg.arrays["accelerations"]), dtype=float)
                if self.is_root:
                    check_finite(loads, "the added-mass loads")
                self.reply("added_mass_loads", {"statistics": self.solver.added_mass_statistics()},
                           {"loads": loads})
            elif msg.kind == "acceleration_rate":     # IQN-ILS with initial_jacobian: added_mass
                self.reply("acceleration_rate", {"value": float(self.solver.acceleration_per_velocity())})
            elif msg.kind == "linear_response":
                response = np.asarray(self.solver.linear_response(msg.arrays["loads"]), dtype=float)
                self.reply("kinematics_response", {}, {"kinematics": response})
            elif msg.kind == "wet_start":
                self.reply("wet_basis", {}, self.solver.wet_modes_start(msg.header["subspace"]))
            elif msg.kind == "wet_step":
                self.reply("wet_ritz", {}, self.solver.wet_modes_step(msg.arrays["loads"], msg.header["count"]))
            elif msg.kind == "finish":
                summary = dict(self.solver.finalize(msg.header.get("status", "completed")) or {})
                # rank 0's CPU time since it connected (start-up imports excluded)
                summary.setdefault("cpu_time_s", round(time.process_time() - self.cpu_start, 3))
                self.reply("finished", {"summary": summary})
                return 0
            else:
                raise protocol.ProtocolError(f"{self.name}: unexpected message {msg.kind!r}")

    def inject(self):
        if self.fault[1] == "hang":
            time.sleep(3600)
        raise RuntimeError(f"injected fault (FSI_INJECT_FAULT={os.environ['FSI_INJECT_FAULT']})")

    def report_failure(self, reason: str, input_error: bool, timeout_s: float):
        """Tell the coupler, then wait (politely, bounded) for its stop so that everybody ends together."""
        deadline = time.monotonic() + timeout_s
        self.channel.send(0, "error", {"process": self.name, "reason": reason, "input_error": input_error},
                          deadline=deadline)
        self.await_stop(deadline)

    def await_stop(self, deadline):
        while time.monotonic() < deadline:
            msg = self.channel.receive(source=0, deadline=deadline)
            if msg is None or msg.kind == "stop":
                break
        self.channel.send(0, "stopped", {"process": self.name}, deadline=deadline + 1.0)


def main(role: str, argv=None, factory=None) -> int:
    """Run one participant process. `factory(context) -> solver` replaces the case's registered solver:
    that is how a researcher plugs in a solver of their own (see benchmarks/busy_fluid.py)."""
    args = parse_args(role, sys.argv[1:] if argv is None else argv)
    try:
        case = load_case(args.case, args.overrides)
    except CaseError:
        # The coupler process reports input errors (same file, same check); solvers just leave.
        return 2
    timeout_s = case["coupling"]["startup_timeout_s"]
    stop_timeout_s = case["coupling"]["stop_timeout_s"]
    try:
        conn = protocol.connect(role, timeout_s)
    except protocol.ProtocolError as exc:
        print(f"fsi {role}: {exc}", file=sys.stderr, flush=True)
        protocol.mpi().COMM_WORLD.Abort(1)
        return 1
    logs = _ForwardLogs()
    logs.setFormatter(logging.Formatter(f"[{role}] %(message)s"))
    root_logger = logging.getLogger()
    root_logger.setLevel(logging.INFO)
    if conn.rank == 0:
        root_logger.addHandler(logs)
    else:
        warn = logging.StreamHandler(sys.stderr)
        warn.setLevel(logging.WARNING)
        warn.setFormatter(logging.Formatter(f"[{role} rank {conn.rank}] %(message)s"))
        root_logger.addHandler(warn)
    results = Path(args.results) if args.results else case.results_dir()
    context = SolverContext(case.data, case.dir, results, conn.local)
    participant = None
    try:
        factory = factory or registry.solver_factory(role, case[role]["solver"])
        solver = factory(context)
        participant = Participant(role, conn, solver, context, logs)
        context.on_setup = participant.announce_setup
        participant.start()
        return participant.loop()
    except StopRequested:
        if participant is not None:
            try:
                participant.solver.finalize("failed")
            except Exception:  # noqa: BLE001 - the run is already failing; the coupler has the reason
                pass
            participant.channel.send(0, "stopped", {"process": participant.name},
                                     deadline=time.monotonic() + stop_timeout_s)
        return 1
    except Exception as exc:  # noqa: BLE001 - any failure must reach the coupler, not hang the run
        input_error = isinstance(exc, (CaseInputError, RestartUnsupported, AddedMassUnsupported))
        reason = f"{type(exc).__name__}: {exc}" if not input_error else str(exc)
        if not input_error:
            detail = traceback.format_exc(limit=6)
            logging.getLogger(__name__).debug(detail)
            reason += f"\n{detail}" if isinstance(exc, (AssertionError, KeyError, IndexError, TypeError)) else ""
        name = f"{role} rank {conn.rank} ({socket.gethostname()})"
        helper = participant or Participant(role, conn, None, context, logs)
        helper.name = name
        helper.report_failure(reason, input_error, stop_timeout_s)
        return 2 if input_error else 1
