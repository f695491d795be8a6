"""Wake-up hints between the processes of a coupled run on the same host.

Polling MPI_Iprobe with sleeps costs CPU at every wake-up (measured in this VM: ~35 us per bare
`time.sleep` wake-up, ~65 us with an Iprobe), so short sleeps steal a visible share of a core from the
fluid, and long sleeps add latency to every hand-off. A doorbell removes the trade-off: after posting an MPI
message the sender also sends a one-byte UDP datagram to the receiver's loopback socket, and the receiver
sleeps in `select()` on that socket. The datagram is only a hint — the message itself always travels by MPI
and is found by Iprobe — so a lost datagram costs at most one `IDLE_PAUSE_S` of latency, never correctness.
Peers on other hosts get no doorbell; waits involving them fall back to the polling schedule.
"""
from __future__ import annotations

import select
import socket

IDLE_PAUSE_S = 0.05        # longest sleep in select(): a lost hint costs at most this


class Doorbell:
    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.host = socket.gethostname()
        self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.out.setblocking(False)

    @property
    def address(self) -> tuple[str, int]:
        return self.host, self.port

    def ring(self, address) -> None:
        """Wake the owner of `address` (host, port) if it is on this host; never blocks, never fails."""
        if address is None or address[0] != self.host:
            return
        try:
            self.out.sendto(b"!", ("127.0.0.1", address[1]))
        except OSError:
            pass

    def sleep(self, timeout_s: float) -> bool:
        """Sleep until rung or `timeout_s`; True if rung (pending hints are drained)."""
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        if not ready:
            return False
        try:
            while True:
                self.sock.recv(64)
        except (BlockingIOError, InterruptedError):
            pass
        return True

    def close(self) -> None:
        self.sock.close()
        self.out.close()
