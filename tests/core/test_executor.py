"""Deterministic executor: timer periods in simulated time, delivery order, identical traces."""

import gc

import pytest

from carma.core import Context, Node
from carma.core.executor import SIM_GC_THRESHOLD0, SimExecutor
from carma.msgs import carma_msgs


class Ticker(Node):
    def on_configure(self):
        self.fired = []
        period = self.params.get("period_s", 0.1)
        self.pub = self.create_publisher(carma_msgs.SpeedAccel, "/bus")
        self.create_timer(period, self.tick)

    def tick(self):
        self.fired.append(self.now())
        noise = float(self.rng.normal())
        self.pub.publish(carma_msgs.SpeedAccel(speed_mps=noise, max_accel_mps2=self.now()))


class Recorder(Node):
    def on_configure(self):
        self.trace = []
        self.create_subscription(carma_msgs.SpeedAccel, "/bus",
                                 lambda m: self.trace.append((self.now(), m.speed_mps, m.max_accel_mps2)))


def run_trace(seed):
    ctx = Context.simulated(seed=seed)
    recorder = ctx.add_node(Recorder, "recorder")
    ctx.add_node(Ticker, "a", params={"period_s": 0.1})
    ctx.add_node(Ticker, "b", params={"period_s": 0.25})
    ctx.spin_for(5.0)
    ctx.shutdown()
    return recorder.trace


def test_same_seed_gives_identical_traces():
    assert run_trace(3) == run_trace(3)


def test_other_seed_changes_the_noise():
    assert run_trace(3) != run_trace(4)


@pytest.mark.parametrize("period_s, duration_s, expected", [(0.1, 1.0, 10), (0.05, 2.0, 40), (1.0, 3.5, 3)])
def test_timer_fires_at_exact_multiples_of_its_period(sim_ctx, period_s, duration_s, expected):
    node = sim_ctx.add_node(Ticker, "t", params={"period_s": period_s})
    sim_ctx.spin_for(duration_s)
    assert len(node.fired) == expected
    assert node.fired == [pytest.approx(period_s * (k + 1), abs=1e-12) for k in range(expected)]
    assert node.fired[-1] == round(period_s * expected, 9)


def test_clock_ends_at_requested_time(sim_ctx):
    sim_ctx.spin_for(2.5)
    assert sim_ctx.now() == 2.5


def test_messages_delivered_in_publish_then_subscription_order(sim_ctx):
    order = []

    class Two(Node):
        def on_configure(self):
            self.create_subscription(carma_msgs.SpeedAccel, "/bus", lambda m: order.append(("first", m.speed_mps)))
            self.create_subscription(carma_msgs.SpeedAccel, "/bus", lambda m: order.append(("second", m.speed_mps)))
            self.pub = self.create_publisher(carma_msgs.SpeedAccel, "/bus")

    node = sim_ctx.add_node(Two, "two")
    node.pub.publish(carma_msgs.SpeedAccel(speed_mps=1.0))
    node.pub.publish(carma_msgs.SpeedAccel(speed_mps=2.0))
    sim_ctx.spin_for(0.0)
    assert order == [("first", 1.0), ("second", 1.0), ("first", 2.0), ("second", 2.0)]


def test_inproc_delivery_does_not_copy(sim_ctx):
    got = []

    class Sub(Node):
        def on_configure(self):
            self.create_subscription(carma_msgs.SpeedAccel, "/bus", got.append)
            self.pub = self.create_publisher(carma_msgs.SpeedAccel, "/bus")

    node = sim_ctx.add_node(Sub, "sub")
    msg = carma_msgs.SpeedAccel(speed_mps=1.0)
    node.pub.publish(msg)
    sim_ctx.spin_for(0.0)
    assert got[0] is msg


def test_a_raising_callback_does_not_stop_the_executor(sim_ctx):
    class Bad(Node):
        def on_configure(self):
            self.count = 0
            self.create_timer(0.1, self.tick)

        def tick(self):
            self.count += 1
            raise RuntimeError("boom")

    node = sim_ctx.add_node(Bad, "bad")
    sim_ctx.spin_for(1.0)
    assert node.count == 10
    assert len(sim_ctx.callback_errors) == 10
    assert "boom" in sim_ctx.callback_errors[0]


def test_spin_until_done_stops_when_predicate_holds(sim_ctx):
    node = sim_ctx.add_node(Ticker, "t", params={"period_s": 0.1})
    assert sim_ctx.spin_until_done(lambda: len(node.fired) >= 3, timeout_s=10.0)
    assert sim_ctx.now() == pytest.approx(0.3)


def test_realtime_executor_fires_timers_in_wall_time():
    ctx = Context.realtime()
    node = ctx.add_node(Ticker, "t", params={"period_s": 0.02})
    ctx.spin_for(0.25)
    ctx.shutdown()
    assert 8 <= len(node.fired) <= 13


def test_rearmed_timers_keep_creation_order_and_stay_cancellable(sim_ctx):
    order = []

    class Three(Node):
        def on_configure(self):
            self.timers = [self.create_timer(0.1, lambda k=k: order.append((round(self.now(), 6), k)))
                           for k in range(3)]

    node = sim_ctx.add_node(Three, "three")
    sim_ctx.spin_for(0.35)
    assert order == [(t, k) for t in (0.1, 0.2, 0.3) for k in range(3)]
    node.timers[1].cancel()  # between fires: its re-armed entry is dropped
    node.timers[2].reset()   # restart from now (0.35): next at 0.45
    order.clear()
    sim_ctx.spin_for(0.18)
    assert order == [(0.4, 0), (0.45, 2), (0.5, 0)]


# ------------------------------------------------------------- the collector while spinning

def _thresholds_seen_in_a_timer(executor: SimExecutor) -> list[tuple[int, int, int]]:
    seen: list[tuple[int, int, int]] = []
    executor.call_later(0.1, lambda: seen.append(gc.get_threshold()))
    executor.spin_until(1.0)
    return seen


def test_spinning_raises_the_collector_threshold_and_restores_it():
    saved = gc.get_threshold()
    try:
        gc.set_threshold(700, 11, 12)
        executor = SimExecutor()
        assert _thresholds_seen_in_a_timer(executor) == [(SIM_GC_THRESHOLD0, 11, 12)]
        assert gc.get_threshold() == (700, 11, 12)
        # nested spinning (a callback that spins) keeps the raised threshold until the outer ends
        inner: list[tuple[int, int, int]] = []

        def nested() -> None:
            executor.spin_until_done(lambda: False, 0.1)
            inner.append(gc.get_threshold())
        executor.call_later(0.1, nested)
        executor.spin_until(3.0)
        assert inner == [(SIM_GC_THRESHOLD0, 11, 12)]
        assert gc.get_threshold() == (700, 11, 12)
    finally:
        gc.set_threshold(*saved)


def test_a_higher_or_disabled_threshold_is_left_alone():
    saved = gc.get_threshold()
    try:
        gc.set_threshold(10 * SIM_GC_THRESHOLD0, 10, 10)
        assert _thresholds_seen_in_a_timer(SimExecutor()) == [(10 * SIM_GC_THRESHOLD0, 10, 10)]
        gc.set_threshold(0, 10, 10)          # threshold 0: automatic collection off
        assert _thresholds_seen_in_a_timer(SimExecutor()) == [(0, 10, 10)]
        assert gc.get_threshold() == (0, 10, 10)
    finally:
        gc.set_threshold(*saved)
