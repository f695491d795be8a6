"""The coupler's per-iteration watchdog and its stop-signal check, on a channel that never answers or answers
on a schedule: the automatic limit, the first-reply allowance of a reply announced as set-up work (a regrid),
an ordinary slow reply still failing the run."""
from __future__ import annotations

import signal
import time

import pytest

from coupler import runner
from coupler.protocol import Message
from coupler.runner import Interrupted, ParticipantFailed, Postbox


class Silent:
    remote_size, doorbell_reaches_all, pending_sends = 2, False, ()
    remote_doorbells = [("node7", 1234), ("node7", 1235)]

    def reap(self):
        return False

    def poll(self, source=None):
        return None


class Scripted(Silent):
    """Rank 0 sends each (delay [s] after the channel was made, kind, header)."""

    def __init__(self, *script):
        self.t0 = time.monotonic()
        self.script = list(script)

    def poll(self, source=None):
        if self.script and time.monotonic() - self.t0 >= self.script[0][0]:
            _, kind, header = self.script.pop(0)
            return Message(kind, header, {}, 0)
        return None


def test_automatic_limit_scales_with_the_slowest_answer():
    box = Postbox({}, None)
    assert box.timeout_s() == runner.FIRST_REPLY_TIMEOUT_S == 600.0
    box.slowest_s = 0.01
    assert box.timeout_s() == runner.AUTO_TIMEOUT_MIN_S == 60.0
    box.slowest_s = 20.0
    assert box.timeout_s() == 200.0
    assert Postbox({}, 1.5).timeout_s() == 1.5


def test_unanswered_solve_fails_naming_role_rank_and_host():
    box = Postbox({"fluid": Silent()}, 0.3)
    t0 = time.monotonic()
    with pytest.raises(ParticipantFailed) as err:
        box.expect("fluid", "loads", watch="solve (step 3, iteration 2)")
    assert 0.3 <= time.monotonic() - t0 < 2.0
    assert err.value.process == "fluid rank 0 (node7)"
    assert "no answer to solve (step 3, iteration 2) within 0.3 s" in err.value.reason
    assert "or another of the 2 fluid ranks" in err.value.reason
    # unwatched waits (set-up, checkpoints) have no limit but may have a deadline
    assert box.expect("fluid", "checkpointed", deadline=time.monotonic() + 0.1) is None


def test_stop_signal_interrupts_a_wait_for_a_solve(monkeypatch):
    monkeypatch.setattr(runner, "STOP_SIGNAL", [signal.SIGHUP])
    with pytest.raises(Interrupted, match="interrupted by SIGHUP"):
        Postbox({"fluid": Silent()}, 10.0).expect("fluid", "loads", watch="solve", interruptible=True)


@pytest.fixture
def short_limits(monkeypatch):
    """The automatic watchdog scaled down (at least 0.2 s, 1.5 s for a first or set-up reply)."""
    monkeypatch.setattr(runner, "AUTO_TIMEOUT_MIN_S", 0.2)
    monkeypatch.setattr(runner, "FIRST_REPLY_TIMEOUT_S", 1.5)


def test_a_reply_announced_as_set_up_gets_the_first_reply_allowance(short_limits):
    lines = []
    box = Postbox({}, None, log=lines.append)
    box.slowest_s = 0.001                               # ordinary replies: the 0.2 s minimum
    box.channels["fluid"] = Scripted((0.0, "setup", {"what": "regrid before step 61"}),
                                     (0.5, "loads", {"iteration": 1}))
    t0 = time.monotonic()
    assert box.expect("fluid", "loads", watch="solve (step 61, iteration 1)").header == {"iteration": 1}
    assert time.monotonic() - t0 >= 0.5
    assert lines == ["fluid: regrid before step 61: set-up work, the watchdog allows its next reply 1.5 s"]
    # the set-up reply is not an ordinary one: the limit of the next replies stays what they take
    assert box.slowest_s == 0.001 and box.timeout_s("fluid") == 0.2 and box.setup == {}
    # the next reply, equally slow but ordinary, fails the run naming the process and the key
    box.channels["fluid"] = Scripted((0.5, "loads", {"iteration": 2}))
    t0 = time.monotonic()
    with pytest.raises(ParticipantFailed) as err:
        box.expect("fluid", "loads", watch="solve (step 61, iteration 2)")
    assert 0.2 <= time.monotonic() - t0 < 0.5
    assert err.value.process == "fluid rank 0 (node7)"
    assert ("no answer to solve (step 61, iteration 2) within 0.2 s" in err.value.reason
            and "coupling.solve_timeout_s unset: 10x the slowest reply so far, at least 0.2 s" in err.value.reason)


def test_a_hang_after_a_set_up_notice_still_fails_the_run(short_limits):
    """The notice may arrive while the coupler already waits (the solve was posted right after begin)."""
    box = Postbox({"fluid": Scripted((0.1, "setup", {"what": "regrid before step 7"}))}, None)
    box.slowest_s = 0.001
    t0 = time.monotonic()
    with pytest.raises(ParticipantFailed) as err:
        box.expect("fluid", "loads", watch="solve (step 7, iteration 1)")
    assert 1.5 <= time.monotonic() - t0 < 3.0
    assert "no answer to solve (step 7, iteration 1) within 1.5 s: the process hangs" in err.value.reason
    assert "1.5 s after the set-up work announced: regrid before step 7" in err.value.reason
    # a limit set in the case is the limit of every reply, set-up or not
    box = Postbox({"fluid": Scripted((0.0, "setup", {"what": "regrid before step 7"}))}, 0.3)
    with pytest.raises(ParticipantFailed, match=r"within 0.3 s: .* \(watchdog: coupling.solve_timeout_s\)$"):
        box.expect("fluid", "loads", watch="solve (step 7, iteration 1)")
