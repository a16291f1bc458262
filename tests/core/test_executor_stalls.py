"""The real-time executor names the callback that held it up."""

from __future__ import annotations

import time

import pytest

from carma.core import Context, Node
from carma.core.executor import RealtimeExecutor, describe_callback


class Slow(Node):
    def on_configure(self):
        self.create_timer(0.05, self.tick)
        self.ticks = 0

    def tick(self):
        self.ticks += 1
        if self.ticks == 2:
            time.sleep(0.2)


def test_a_callback_longer_than_the_threshold_is_recorded_by_name(caplog):
    ctx = Context.realtime(seed=1)
    ctx.executor.stall_threshold_s = 0.1
    node = ctx.add_node(Slow, "slow", namespace="/t")
    with caplog.at_level("ERROR", logger="carma.executor"):
        ctx.spin_for(0.4)
    ex = ctx.executor
    assert node.ticks >= 3
    assert ex.stall_count == 1
    stall = ex.worst_stall
    assert stall.callback == "/t/slow: Slow.tick"
    assert 0.2 <= stall.duration_s < 0.4
    assert "executor stalled" in caplog.text and "/t/slow: Slow.tick" in caplog.text
    assert ex.recent_stall(5.0) is stall
    report = ex.stall_report()
    assert report["stalls"] == 1 and report["worst_stall_callback"] == "/t/slow: Slow.tick"
    ctx.shutdown()


def test_recent_stall_forgets_old_stalls():
    ex = RealtimeExecutor(stall_threshold_s=0.01)
    ex.call_soon(time.sleep, 0.03)
    ex.spin_once()
    assert ex.recent_stall(5.0) is not None
    time.sleep(0.05)
    assert ex.recent_stall(0.04) is None


def test_fast_callbacks_are_not_stalls():
    ex = RealtimeExecutor()
    for _ in range(100):
        ex.call_soon(lambda: None)
    ex.spin_once()
    assert ex.stall_count == 0 and ex.worst_stall is None and ex.stall_report()["worst_stall_s"] == 0.0


def test_stall_threshold_is_validated():
    with pytest.raises(ValueError, match="stall_threshold_s must be > 0"):
        RealtimeExecutor(stall_threshold_s=0.0)


def test_describe_callback_names_plain_functions():
    def helper():
        pass
    assert describe_callback(helper).endswith("helper")
