"""The coupler's per-iteration watchdog and its stop-signal check, on a channel that never answers."""
from __future__ import annotations

import signal
import time

import pytest

from coupler import runner
from coupler.runner import Interrupted, ParticipantFailed, Postbox


class Silent:
    remote_size, doorbell_reaches_all, pending_sends = 2, False, ()
    remote_doorbells = [("node7", 1234), ("node7", 1235)]

    def reap(self):
        return False

    def poll(self, source=None):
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
