"""MPI plumbing of a coupled run (docs/design.md §1–§2): role split, intercommunicators, messages, polite waiting.

* Every process of the MPMD job says which role it plays; `COMM_WORLD` is split by role name (not by rank
  order or APPNUM, which srun does not set) and the coupler gets one intercommunicator to each solver group
  (star topology).
* A message is a small pickled header (`kind` plus fields) followed by numpy arrays sent as raw buffers.
* Nobody ever blocks in MPI_Recv/MPI_Wait: an MPI process blocked in a receive busy-polls its core (measured
  on this machine: two compute ranks 2.3x slower). Waiting for a message is MPI_Iprobe after a short spin,
  then sleeps in select() on a doorbell socket that every sender rings after posting (coupler/doorbell.py);
  where no doorbell can reach (another host) or while own sends are in flight, sleeps grow with the time
  waited (a few per cent of it) up to `MAX_SLEEP_S`.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

ROLES = ("coupler", "fluid", "structure")
TAG_HEADER = 11
TAG_DATA = 12
TAG_HANDSHAKE = 10
SPIN_TESTS = 20           # ~20-40 us of spinning before the first sleep
MIN_SLEEP_S = 5.0e-5
MAX_SLEEP_S = 2.0e-3


def mpi():
    """Import mpi4py late: importing it initialises MPI, which case validation must not need."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from mpi4py import MPI

    return MPI


class ProtocolError(RuntimeError):
    """The MPI job is not a well-formed coupled run (missing role, participant never started, ...)."""


#: this process's doorbell once connected (None: polling schedule only)
DOORBELL = None


class Backoff:
    """Spin briefly, then sleep. With `doorbell` (waiting for a message from peers that ring it) the sleep
    lasts until rung or IDLE_PAUSE_S; otherwise each pause is a small fraction of the time waited so far
    (bounded by MAX_SLEEP_S), so the wake-up latency stays a few per cent of the wait."""

    LATENCY_FRACTION = 0.02

    def __init__(self, doorbell=False):
        """doorbell: True, or a callable saying at each wait whether sleeping on the doorbell is safe now."""
        self.tests = 0
        self.start = time.monotonic()
        self.doorbell = DOORBELL if doorbell else None
        self.doorbell_ok = doorbell if callable(doorbell) else (lambda: True)

    def wait(self):
        self.tests += 1
        if self.tests <= SPIN_TESTS:
            return
        if self.doorbell is not None and self.doorbell_ok():
            from coupler.doorbell import IDLE_PAUSE_S

            if self.doorbell.sleep(IDLE_PAUSE_S):
                self.tests = 0          # rung: the message is about to be visible, spin again
            return
        waited = time.monotonic() - self.start
        time.sleep(min(MAX_SLEEP_S, max(MIN_SLEEP_S, self.LATENCY_FRACTION * waited)))


def wait_all(requests, deadline: float | None = None, watch=None) -> bool:
    """Complete MPI requests politely. `watch()` is called between tests (may raise to abort the wait).
    Returns False if `deadline` (time.monotonic) passed first."""
    MPI = mpi()
    pending = [r for r in requests if r is not None and r != MPI.REQUEST_NULL]
    backoff = Backoff()
    while pending:
        pending = [r for r in pending if not r.Test()]
        if not pending:
            break
        if deadline is not None and time.monotonic() > deadline:
            return False
        if watch is not None:
            watch()
        backoff.wait()
    return True


@dataclass
class Message:
    kind: str
    header: dict
    arrays: dict
    source: int


class Channel:
    """One side of an intercommunicator; ranks are the remote group's ranks."""

    def __init__(self, comm, name: str, remote_doorbells=None):
        self.comm = comm
        self.name = name
        self.pending_sends: list = []
        self.remote_doorbells = remote_doorbells     # per remote rank: (host, port) or None

    @property
    def doorbell_reaches_all(self) -> bool:
        return (DOORBELL is not None and self.remote_doorbells is not None
                and all(a is not None and a[0] == DOORBELL.host for a in self.remote_doorbells))

    def ring(self, dest: int) -> None:
        if DOORBELL is not None and self.remote_doorbells is not None:
            DOORBELL.ring(self.remote_doorbells[dest])

    @property
    def remote_size(self) -> int:
        return self.comm.Get_remote_size()

    def post(self, dest: int, kind: str, header: dict | None = None, arrays: dict | None = None) -> list:
        """Start sending a message; returns the requests (keep the arrays alive until they complete)."""
        header = dict(header or {})
        # np.asarray(order="C") keeps 0-d arrays 0-d (ascontiguousarray would make them (1,))
        arrays = {k: np.asarray(v, order="C") for k, v in (arrays or {}).items()}
        header["kind"] = kind
        header["_arrays"] = [(name, a.dtype.str, a.shape) for name, a in arrays.items()]
        requests = [self.comm.isend(header, dest=dest, tag=TAG_HEADER)]
        for a in arrays.values():
            if a.size:
                requests.append(self.comm.Isend(a, dest=dest, tag=TAG_DATA))
        self.pending_sends.append((requests, arrays))
        self.ring(dest)
        return requests

    def send(self, dest, kind, header=None, arrays=None, deadline=None, watch=None) -> bool:
        ok = wait_all(self.post(dest, kind, header, arrays), deadline, watch)
        self.reap()
        return ok

    def reap(self) -> bool:
        """Forget completed sends; True while some are still in flight."""
        if self.pending_sends:
            self.pending_sends = [(reqs, arrs) for reqs, arrs in self.pending_sends
                                  if not all(r.Test() for r in reqs)]
        return bool(self.pending_sends)

    def poll(self, source=None) -> Message | None:
        """A complete message if one has arrived (headers first, then its arrays), else None."""
        MPI = mpi()
        status = MPI.Status()
        src = MPI.ANY_SOURCE if source is None else source
        if not self.comm.Iprobe(source=src, tag=TAG_HEADER, status=status):
            return None
        sender = status.Get_source()
        header = self.comm.recv(source=sender, tag=TAG_HEADER)
        arrays, requests = {}, []
        for name, dtype, shape in header.pop("_arrays"):
            buf = np.empty(shape, dtype=np.dtype(dtype))
            arrays[name] = buf
            if buf.size:
                requests.append(self.comm.Irecv(buf, source=sender, tag=TAG_DATA))
        wait_all(requests)
        return Message(header.pop("kind"), header, arrays, sender)

    def receive(self, source=None, deadline=None, watch=None) -> Message | None:
        self.reap()
        backoff = Backoff(doorbell=self.doorbell_reaches_all and (lambda: not self.reap()))
        while True:
            msg = self.poll(source)
            if msg is not None:
                return msg
            if deadline is not None and time.monotonic() > deadline:
                return None
            if watch is not None:
                watch()
            backoff.wait()


@dataclass
class Connection:
    """What `connect` gives a process: its role's communicator and its channels."""

    role: str
    world: object
    local: object                      # intracommunicator of this role
    channels: dict                     # coupler: {"fluid": Channel, "structure": Channel}; solver: {"coupler": ...}
    sizes: dict                        # ranks per role

    @property
    def rank(self) -> int:
        return self.local.Get_rank()


_WATCHDOG = r"""
import os, select, signal, sys, time
parent, timeout, message = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
ready, _, _ = select.select([sys.stdin], [], [], timeout)
if ready and sys.stdin.readline().strip() == "connected":
    sys.exit(0)
if ready:                      # pipe closed: the parent is gone already
    sys.exit(0)
sys.stderr.write(message + "\n"); sys.stderr.flush()
for sig in (signal.SIGTERM, signal.SIGKILL):
    try:
        os.kill(parent, sig)
    except ProcessLookupError:
        sys.exit(0)
    time.sleep(2.0)
"""


class StartupWatchdog:
    """A tiny helper process that ends this one if it has not connected to the others in time.

    Open MPI's MPI_Init waits for every process of the job (its start-up exchange), inside C code that holds
    the GIL, so a participant that never starts would hang everybody before any Python timeout could act.
    The watchdog is a separate process: it prints the reason and terminates this process, after which
    mpiexec takes the whole job down."""

    def __init__(self, role: str, timeout_s: float):
        import subprocess
        import sys

        message = (f"fsi {role}: not every process of the MPI job started within {timeout_s:g} s (a participant "
                   f"failed to start, crashed before MPI start-up, or was not launched)")
        self.proc = subprocess.Popen([sys.executable, "-c", _WATCHDOG, str(os.getpid()), str(timeout_s), message],
                                     stdin=subprocess.PIPE, text=True)

    def connected(self) -> None:
        try:
            self.proc.stdin.write("connected\n")
            self.proc.stdin.close()
        except (BrokenPipeError, OSError):
            pass
        self.proc.wait()


def connect(role: str, timeout_s: float = 120.0) -> Connection:
    watchdog = StartupWatchdog(role, timeout_s)
    try:
        return _connect(role, timeout_s)
    finally:
        watchdog.connected()


def _connect(role: str, timeout_s: float) -> Connection:
    """Split COMM_WORLD by role and build the star of intercommunicators.

    The role exchange is a non-blocking allgather over COMM_WORLD completed with a deadline, so a participant
    that never starts (crashed at import, wrong command line) is reported instead of waited on forever.
    """
    MPI = mpi()
    world = MPI.COMM_WORLD
    mine = np.array([ROLES.index(role)], dtype=np.int32)
    roles = np.empty(world.Get_size(), dtype=np.int32)
    request = world.Iallgather(mine, roles)
    if not wait_all([request], deadline=time.monotonic() + timeout_s):
        raise ProtocolError(f"{role}: not every process of the MPI job started within {timeout_s:g} s "
                            f"(a participant failed to start or was not launched)")
    sizes = {name: int(np.sum(roles == i)) for i, name in enumerate(ROLES)}
    missing = [name for name, n in sizes.items() if n == 0]
    if missing:
        raise ProtocolError(f"the MPI job has no {' and no '.join(missing)} process: launch all three roles "
                            f"(see `fsi launch CASE`)")
    if sizes["coupler"] != 1:
        raise ProtocolError(f"the MPI job has {sizes['coupler']} coupler processes; exactly one is needed")
    global DOORBELL
    from coupler.doorbell import Doorbell

    try:
        DOORBELL = Doorbell()
        address = DOORBELL.address
    except OSError:                      # no loopback UDP: polling schedule only
        DOORBELL, address = None, None
    addresses = world.allgather(address)
    local = world.Split(color=ROLES.index(role), key=world.Get_rank())
    # world ranks of each role in the order of its local ranks (Split's key is the world rank)
    members = {name: np.flatnonzero(roles == i) for i, name in enumerate(ROLES)}

    def channel(inter, other):
        return Channel(inter, other, [addresses[w] for w in members[other]])

    channels = {}
    if role == "coupler":
        for other in ("fluid", "structure"):
            inter = local.Create_intercomm(0, world, int(members[other][0]), tag=TAG_HANDSHAKE + ROLES.index(other))
            channels[other] = channel(inter, other)
    else:
        inter = local.Create_intercomm(0, world, int(members["coupler"][0]), tag=TAG_HANDSHAKE + ROLES.index(role))
        channels["coupler"] = channel(inter, "coupler")
    return Connection(role, world, local, channels, sizes)
