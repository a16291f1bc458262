"""The operator's speed limit (``/<veh>/ui/speed_limit``): guidance keeps the latest valid one,
hands it to the plug-ins through PluginServices, replans when it changes, and Cruising drives
the (fake) vehicle within it; bad values are dropped with one log line."""

from __future__ import annotations

import logging
import math

import pytest

import guidance_fakes as fakes
from carma import msgs
from carma.core import Context, Node
from carma.guidance.host_view import HostView
from carma.guidance.node import GuidanceNode
from carma.guidance.plugins import SpeedLimitCommand
from carma.guidance.state_machine import GuidanceState
from carma.msgs import carma_msgs, topics
from test_node import FakeVehicle

VEH = "/veh1"
TOPIC = f"{VEH}/ui/speed_limit"
ROUTE_LIMIT_MPS = 20.0
BUILTIN = {"plugins": [], "required_plugins": ["Cruising", "RouteFollowing", "LaneChange"], "extra_plugins": {},
           "priority": ["Yield", "RouteFollowing", "Cruising"], "drivers_ready_at_start": True}


class _Warnings:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warn(self, msg: str) -> None:
        self.lines.append(msg)


def _limit_msg(active: bool = True, speed: float = 15.0, accel: float = 0.0, decel: float = 0.0):
    return carma_msgs.OperatorSpeedLimit(header=msgs.header(0.0), active=active, speed_mps=speed, accel_mps2=accel,
                                         decel_mps2=decel, source="/veh1/ui/operator")


def test_the_topic_is_in_the_table() -> None:
    assert topics.OPERATOR_SPEED_LIMIT.under(VEH) == TOPIC
    assert topics.OPERATOR_SPEED_LIMIT.msg_type is carma_msgs.OperatorSpeedLimit


def test_host_view_keeps_the_latest_limit_and_says_when_it_changed() -> None:
    host = HostView(None, _Warnings())
    assert host.speed_limit is None
    assert host.on_speed_limit(_limit_msg(speed=15.0, accel=1.0, decel=2.0), TOPIC)
    assert host.speed_limit == SpeedLimitCommand(15.0, 1.0, 2.0)
    assert not host.on_speed_limit(_limit_msg(speed=15.0, accel=1.0, decel=2.0), TOPIC)  # the same again
    assert host.on_speed_limit(_limit_msg(speed=12.0, accel=1.0, decel=2.0), TOPIC)
    assert host.on_speed_limit(_limit_msg(active=False), TOPIC)
    assert host.speed_limit is None
    assert not host.on_speed_limit(_limit_msg(active=False, speed=0.0), TOPIC)


@pytest.mark.parametrize("field,value", [("speed_mps", math.nan), ("speed_mps", -1.0), ("accel_mps2", math.inf),
                                         ("decel_mps2", -0.5), ("decel_mps2", math.nan)])
def test_a_bad_value_is_dropped_with_one_line_naming_topic_and_field(field: str, value: float) -> None:
    log = _Warnings()
    host = HostView(None, log)
    host.on_speed_limit(_limit_msg(speed=15.0, accel=1.0, decel=2.0), TOPIC)
    bad = _limit_msg(speed=10.0, accel=1.0, decel=2.0)
    setattr(bad, field, value)
    assert not host.on_speed_limit(bad, TOPIC)
    assert host.speed_limit == SpeedLimitCommand(15.0, 1.0, 2.0)  # the limit in force stays
    assert len(log.lines) == 1 and TOPIC in log.lines[0] and field in log.lines[0]
    # a bad clear is dropped too: the limit stays in force
    bad_clear = _limit_msg(active=False)
    setattr(bad_clear, field, value)
    assert not host.on_speed_limit(bad_clear, TOPIC)
    assert host.speed_limit == SpeedLimitCommand(15.0, 1.0, 2.0) and len(log.lines) == 2


@pytest.fixture
def loop():
    """Guidance with the built-in plug-ins on a 20 m/s route, a fake vehicle and an operator
    publisher; yields (ctx, vehicle, guidance, publish, plans)."""
    ctx = Context.simulated(seed=1)
    vehicle = ctx.add_node(FakeVehicle, "vehicle", namespace=f"{VEH}/sim", params={"route_length_m": 3000.0})
    plans: list = []

    class Operator(Node):
        def on_configure(self) -> None:
            self.pub = self.create_publisher(carma_msgs.OperatorSpeedLimit, TOPIC)
            self.create_subscription(carma_msgs.TrajectoryPlan, f"{VEH}/guidance/plan",
                                     lambda m: plans.append((self.now(), m)))
            self.engage = self.create_client(carma_msgs.SetGuidanceEngaged, f"{VEH}/guidance/engage")

    operator = ctx.add_node(Operator, "operator", namespace=f"{VEH}/ui")
    guidance = ctx.add_node(GuidanceNode, "guidance", namespace=f"{VEH}/guidance", params=BUILTIN,
                            routes={"test": fakes.FlatRoute(3000.0, ROUTE_LIMIT_MPS)})
    ctx.spin_for(0.5)
    assert operator.engage.call(carma_msgs.SetGuidanceEngaged.Request(engage=True)).success
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.ENGAGED

    def publish(**kwargs) -> float:
        operator.pub.publish(_limit_msg(**kwargs))
        return ctx.now()

    yield ctx, vehicle, guidance, publish, plans
    ctx.shutdown()


def _cruising_services(guidance: GuidanceNode):
    return guidance.plugin_manager.handle("Cruising").plugin.services


def _speed_over(ctx, vehicle, seconds: float, step_s: float = 0.1) -> list[tuple[float, float]]:
    out = []
    end = ctx.now() + seconds
    while ctx.now() < end - 1e-9:
        ctx.spin_for(step_s)
        out.append((ctx.now(), vehicle.v))
    return out


def test_the_limit_reaches_cruising_replans_at_once_and_the_vehicle_slows_at_its_decel(loop) -> None:
    ctx, vehicle, guidance, publish, plans = loop
    ctx.spin_for(15.0)
    assert vehicle.v == pytest.approx(ROUTE_LIMIT_MPS, abs=0.3)
    sent = publish(speed=14.0, accel=0.5, decel=1.0)
    ctx.spin_for(0.25)
    assert _cruising_services(guidance).operator_speed_limit == SpeedLimitCommand(14.0, 0.5, 1.0)
    replans = [m for t, m in plans if t >= sent]
    assert replans and not replans[0].queued  # a new plan from here, within the next executor periods
    first = [p for p in replans[0].maneuvers if p.dimension == carma_msgs.ManeuverPlan.LONGITUDINAL][0]
    assert first.kind == "SlowDown" and first.start_dist_m == pytest.approx(replans[0].start_dist_m)
    decel = (first.start_speed_mps**2 - first.end_speed_mps**2) / (2.0 * (first.end_dist_m - first.start_dist_m))
    assert decel == pytest.approx(1.0, rel=1e-6)
    assert first.end_speed_mps == pytest.approx(14.0)
    trace = _speed_over(ctx, vehicle, 15.0)
    # the vehicle follows the 1 m/s^2 ramp (within its lag) from the moment of the change, then holds
    ramp = [(t, v) for t, v in trace if t - sent <= 5.5]
    assert all(abs(v - max(ROUTE_LIMIT_MPS - 1.0 * (t - sent), 14.0)) < 0.6 for t, v in ramp), ramp
    assert all(v >= 14.0 - 0.2 for _, v in trace)
    assert all(abs(v - 14.0) <= 0.2 for t, v in trace if t - sent >= 8.0)  # held at the limit


def test_clearing_returns_to_the_route_limit_at_the_limit_s_accel(loop) -> None:
    ctx, vehicle, guidance, publish, plans = loop
    ctx.spin_for(10.0)
    publish(speed=14.0, accel=0.5, decel=2.0)
    ctx.spin_for(12.0)
    assert vehicle.v == pytest.approx(14.0, abs=0.2)
    cleared = publish(active=False)
    ctx.spin_for(0.25)
    assert _cruising_services(guidance).operator_speed_limit is None
    replans = [m for t, m in plans if t >= cleared]
    assert replans
    ups = [p for p in replans[0].maneuvers if p.kind == "SpeedUp"]
    assert ups and ups[0].end_speed_mps == pytest.approx(ROUTE_LIMIT_MPS)
    accel = (ups[0].end_speed_mps**2 - ups[0].start_speed_mps**2) / (2.0 * (ups[0].end_dist_m - ups[0].start_dist_m))
    assert accel == pytest.approx(0.5, rel=1e-6)
    trace = _speed_over(ctx, vehicle, 20.0)
    # back up at 0.5 m/s^2 (not the vehicle's 2 m/s^2): 12 s from 14 to 20 m/s
    ramp = [(t, v) for t, v in trace if t - cleared <= 11.5]
    assert all(abs(v - min(14.0 + 0.5 * (t - cleared), ROUTE_LIMIT_MPS)) < 0.6 for t, v in ramp), ramp
    assert all(v <= ROUTE_LIMIT_MPS + 0.2 for _, v in trace)
    assert trace[-1][1] == pytest.approx(ROUTE_LIMIT_MPS, abs=0.2)


def test_a_limit_above_the_route_s_changes_nothing_and_a_bad_one_is_logged(loop, caplog) -> None:
    ctx, vehicle, guidance, publish, plans = loop
    ctx.spin_for(10.0)
    publish(speed=30.0)
    with caplog.at_level(logging.WARNING):
        publish(speed=math.nan)
        ctx.spin_for(0.2)
    lines = [r.getMessage() for r in caplog.records if TOPIC in r.getMessage()]
    assert len(lines) == 1 and "speed_mps" in lines[0]
    assert _cruising_services(guidance).operator_speed_limit == SpeedLimitCommand(30.0, 0.0, 0.0)
    ctx.spin_for(10.0)
    assert vehicle.v == pytest.approx(ROUTE_LIMIT_MPS, abs=0.3)  # min with the route's limit
