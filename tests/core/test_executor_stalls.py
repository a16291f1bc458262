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


class Producer(Node):
    """Publishes at 10 Hz; sleeps ``stall_s`` once, in its third tick."""

    def __init__(self, *args, stall_s=0.0, **kwargs):
        self.stall_s = stall_s
        super().__init__(*args, **kwargs)

    def on_configure(self):
        self.ticks = 0
        self.create_timer(0.1, self.tick)
        from carma.msgs import carma_msgs
        self.pub = self.create_publisher(carma_msgs.SystemAlert, "/t/data")

    def tick(self):
        from carma import msgs
        from carma.msgs import carma_msgs
        self.ticks += 1
        self.pub.publish(carma_msgs.SystemAlert(header=msgs.header(self.now())))
        if self.ticks == 3 and self.stall_s:
            time.sleep(self.stall_s)


class Checker(Node):
    """Judges the data stream stale after 0.25 s of silence, every 0.1 s, as driver health does."""

    def on_configure(self):
        from carma.msgs import carma_msgs
        self.last = None
        self.stale = []
        self.times = []
        self.create_subscription(carma_msgs.SystemAlert, "/t/data", self.on_data)
        self.create_timer(0.1, self.check)

    def on_data(self, msg):
        self.last = self.now()

    def check(self):
        now = self.now()
        self.times.append(now)
        if self.last is not None and now - self.last > 0.25:
            self.stale.append(now - self.last)


def test_a_stall_is_replayed_in_due_order_so_fresh_streams_do_not_look_stale():
    ctx = Context.realtime(seed=1)
    producer = ctx.add_node(Producer, "producer", namespace="/t", stall_s=0.45)
    checker = ctx.add_node(Checker, "checker", namespace="/t")
    ctx.spin_for(1.2)
    ex = ctx.executor
    assert ex.stall_count == 1 and ex.replay_skips == 0
    assert 0.3 < ex.worst_timer_lag_s < 1.0
    assert checker.stale == []  # every check ran at its own due time, after the data due before it
    assert producer.ticks >= 10  # no tick was lost to the stall
    assert checker.times == sorted(checker.times)
    gaps = [b - a for a, b in zip(checker.times, checker.times[1:])]
    assert all(g == pytest.approx(0.1, abs=1e-6) for g in gaps)  # due times, not the late instant
    ctx.shutdown()


def test_beyond_max_replay_the_missed_periods_are_skipped():
    ctx = Context.realtime(seed=1)
    ctx.executor.max_replay_s = 0.2
    producer = ctx.add_node(Producer, "producer", namespace="/t", stall_s=0.45)
    ctx.spin_for(1.0)
    assert ctx.executor.replay_skips >= 1
    assert producer.ticks < 10  # the missed periods were skipped
    ctx.shutdown()


def test_realtime_clock_never_goes_back():
    from carma.core.executor import RealtimeClock
    from carma.core.clock import SimClock

    wall = SimClock(10.0)
    clock = RealtimeClock(wall)
    assert clock.now() == 10.0
    assert clock.hold(9.5) == 10.0  # a timer due before the last reading runs at that reading
    clock.release()
    wall.set(11.0)
    assert clock.hold(10.5) == 10.5 and clock.now() == 10.5 and clock.held
    clock.release()
    assert clock.now() == 11.0


def test_timers_late_when_spinning_first_starts_count_as_start_up_not_as_lag():
    ctx = Context.realtime(seed=1)
    producer = ctx.add_node(Producer, "producer", namespace="/t")
    ctx.executor.max_replay_s = 0.2
    time.sleep(0.5)  # building the rest of the nodes took a while
    ctx.spin_for(0.35)
    ex = ctx.executor
    assert ex.startup_lag_s > 0.3
    assert ex.replay_skips == 0 and ex.worst_timer_lag_s < 0.2
    assert producer.ticks >= 3
    ctx.shutdown()
