"""The report lists what went wrong, measured from the topics only: alerts by level,
disengagements with reasons, take-over requests, overrides, safety interventions,
planning failures, unavailable plug-ins, LEFT_ROUTE and capability losses."""

import pytest

from carma import msgs
from carma.core import Context, Node
from carma.msgs import carma_msgs
from carma.report.metrics import VehicleMetrics

M = carma_msgs


class Feed(Node):
    """Publishes on the topics a vehicle's platform would."""

    TOPICS = {
        "alert": (M.SystemAlert, "/veh1/system_alert"),
        "state": (M.GuidanceState, "/veh1/guidance/state"),
        "guard": (M.SafetyIntervention, "/veh1/guidance/safety_intervention"),
        "ui": (M.UiInstruction, "/veh1/ui/instructions"),
        "robot": (M.RobotStatus, "/veh1/drivers/controller/robot_status"),
        "route": (M.RouteEvent, "/veh1/environment/route_event"),
        "caps": (M.SystemCapability, "/veh1/interface_manager/capabilities"),
        "sim": (M.SimEvent, "/sim/events"),
    }

    def on_configure(self):
        self.pubs = {k: self.create_publisher(t, topic) for k, (t, topic) in self.TOPICS.items()}

    def send(self, key, **fields):
        msg_type = self.TOPICS[key][0]
        self.pubs[key].publish(msg_type(header=msgs.header(self.now()), **fields))


@pytest.fixture
def rig():
    ctx = Context.simulated(start_s=100.0)  # times in the report are relative to the run's start
    metrics = VehicleMetrics("veh1", None)
    metrics.attach(ctx)
    metrics.time_origin_s = 100.0
    feed = ctx.add_node(Feed, "feed")
    yield ctx, feed, metrics
    ctx.shutdown()


def at(ctx, t, action):
    ctx.spin_until(100.0 + t)
    action()
    ctx.spin_until(100.0 + t + 0.001)


def test_a_quiet_run_reports_no_faults(rig):
    ctx, feed, metrics = rig
    at(ctx, 1.0, lambda: feed.send("state", state_name="ENGAGED"))
    out = metrics.finish()
    assert out["alerts"] == {} and out["disengagements"] == [] and out["takeover_requests"] == []
    assert out["overrides"] == [] and out["safety_interventions"] == {} and out["emergency_interventions"] == []
    assert out["planning_failures"] == 0 and out["unavailable_plugins"] == [] and out["left_route"] == []
    assert out["capability_losses"] == [] and out["collisions"] == [] and out["first_engaged_s"] == 1.0


def test_alerts_are_counted_by_level_and_listed_once(rig):
    ctx, feed, metrics = rig
    for t in (1.0, 2.0):
        at(ctx, t, lambda: feed.send("alert", type=M.SystemAlert.WARNING, source="/veh1/interface_manager",
                                     description="radar degraded"))
    at(ctx, 3.0, lambda: feed.send("alert", type=M.SystemAlert.FATAL, source="/veh1/guidance",
                                   description="controller lost"))
    out = metrics.finish()
    assert out["alerts"] == {"FATAL": 1, "WARNING": 2}
    assert out["alert_messages"] == [
        {"t_s": 1.0, "level": "WARNING", "source": "/veh1/interface_manager", "description": "radar degraded",
         "count": 2},
        {"t_s": 3.0, "level": "FATAL", "source": "/veh1/guidance", "description": "controller lost", "count": 1}]


def test_disengagements_have_their_reasons(rig):
    ctx, feed, metrics = rig
    at(ctx, 1.0, lambda: feed.send("state", state_name="ENGAGED"))
    at(ctx, 5.0, lambda: feed.send("state", state_name="ACTIVE", message="driver override"))
    at(ctx, 6.0, lambda: feed.send("state", state_name="ENGAGED"))
    at(ctx, 9.0, lambda: feed.send("state", state_name="INACTIVE", engage_blocker="no forward sensing"))
    out = metrics.finish()
    assert out["disengagements"] == [
        {"t_s": 5.0, "to_state": "ACTIVE", "reason": "driver override"},
        {"t_s": 9.0, "to_state": "INACTIVE", "reason": "no forward sensing"}]
    assert out["guidance_engaged_s"] == pytest.approx(7.0)
    assert out["engage_blockers"] == [{"blocker": "no forward sensing", "first_t_s": 9.0}]


def test_take_over_requests_are_episodes(rig):
    ctx, feed, metrics = rig
    take = M.UiInstruction.ACTION_TAKE_CONTROL
    for t in (2.0, 2.5, 3.0):  # guidance repeats the instruction: one request
        at(ctx, t, lambda: feed.send("ui", action=take, source="/veh1/guidance", msg="take control: radar lost"))
    at(ctx, 4.0, lambda: feed.send("ui", action=M.UiInstruction.ACTION_LANE_CHANGE_LEFT, msg="change left"))
    at(ctx, 10.0, lambda: feed.send("ui", action=take, source="/veh1/guidance", msg="take control: radar lost"))
    at(ctx, 10.5, lambda: feed.send("state", state_name="ACTIVE", takeover_requested=True))
    out = metrics.finish()
    assert [(r["t_s"], r["last_t_s"]) for r in out["takeover_requests"]] == [(2.0, 3.0), (10.0, 10.0)]
    assert out["takeover_requests"][0]["message"] == "take control: radar lost"
    assert out["takeover_requested_flag_raised"] == 1


def test_overrides_are_rising_edges(rig):
    ctx, feed, metrics = rig
    at(ctx, 1.0, lambda: feed.send("state", state_name="ENGAGED"))
    for t, override in ((2.0, False), (3.0, True), (3.1, True), (4.0, False), (8.0, True)):
        at(ctx, t, lambda o=override: feed.send("robot", robot_enabled=True, driver_override=o))
    out = metrics.finish()
    assert out["overrides"] == [{"t_s": 3.0, "guidance_state": "ENGAGED"}, {"t_s": 8.0, "guidance_state": "ENGAGED"}]


def test_interventions_count_starts_and_escalations_and_list_emergencies(rig):
    ctx, feed, metrics = rig
    S = M.SafetyIntervention
    sequence = [(1.0, S.LIMIT, "slow car ahead"), (1.5, S.LIMIT, "slow car ahead"), (2.0, S.NONE, ""),
                (5.0, S.LIMIT, "stopped car"), (5.2, S.BRAKE, "stopped car"),
                (5.4, S.EMERGENCY_STOP, "stopped car 12 m ahead"), (9.0, S.NONE, "")]
    for t, level, reason in sequence:
        at(ctx, t, lambda lv=level, r=reason: feed.send("guard", level=lv, reason=r, object_id=7, gap_m=12.0,
                                                        host_speed_mps=20.0, decel_mps2=8.0))
    at(ctx, 9.5, lambda: feed.send("state", state_name="ACTIVE", planning_failures=3, safety_interventions=2))
    out = metrics.finish()
    assert out["safety_interventions"] == {"BRAKE": 1, "EMERGENCY_STOP": 1, "LIMIT": 2}
    assert out["emergency_interventions"] == [
        {"t_s": 5.4, "level": "EMERGENCY_STOP", "reason": "stopped car 12 m ahead", "object_id": 7,
         "gap_m": 12.0, "host_speed_mps": 20.0, "decel_mps2": 8.0}]
    assert out["planning_failures"] == 3 and out["safety_interventions_reported"] == 2


def test_unavailable_plugins_left_route_and_capability_losses(rig):
    ctx, feed, metrics = rig
    at(ctx, 1.0, lambda: feed.send("state", state_name="ENGAGED", unavailable_plugins=["LaneChange: no lateral"]))
    at(ctx, 2.0, lambda: feed.send("state", state_name="ENGAGED", unavailable_plugins=["LaneChange: no lateral"]))
    at(ctx, 3.0, lambda: feed.send("route", event=M.RouteEvent.LEFT_ROUTE, route_name="r", downtrack_m=812.34,
                                   description="3 readings outside"))
    at(ctx, 0.5, lambda: feed.send("caps", position=False, forward_sensing=False,
                                   reasons=["position: no position driver"]))  # start-up: not a loss
    at(ctx, 3.5, lambda: feed.send("caps", position=True, forward_sensing=True))
    at(ctx, 4.0, lambda: feed.send("caps", position=True, forward_sensing=False,
                                   reasons=["forward_sensing: /veh1/drivers/radar FAULT"]))
    at(ctx, 5.0, lambda: feed.send("caps", position=True, forward_sensing=False,
                                   reasons=["forward_sensing: /veh1/drivers/radar FAULT"]))
    out = metrics.finish()
    assert out["unavailable_plugins"] == [{"plugin": "LaneChange: no lateral", "first_t_s": 1.0}]
    assert out["left_route"] == [{"t_s": 3.0, "route": "r", "downtrack_m": 812.3, "description": "3 readings outside"}]
    assert out["route_events"] == ["LEFT_ROUTE"]
    assert out["capability_losses"] == [{"reason": "forward_sensing: /veh1/drivers/radar FAULT", "first_t_s": 4.0}]
    # lon_control was never reported present: unavailable, not lost
    assert out["capabilities_unavailable"][:1] == ["lon_control: missing"]


def test_a_capability_never_present_is_unavailable_not_lost(rig):
    ctx, feed, metrics = rig
    for t in (0.5, 1.5, 2.5):
        at(ctx, t, lambda: feed.send("caps", position=True, lon_control=True, lat_control=True, v2x=True,
                                     cellular=True, reasons=["forward_sensing: no forward sensor driver"]))
    out = metrics.finish()
    assert out["capability_losses"] == []
    assert out["capabilities_unavailable"] == ["forward_sensing: no forward sensor driver"]


def test_collisions_of_this_vehicle_are_listed(rig):
    ctx, feed, metrics = rig
    at(ctx, 7.0, lambda: feed.send("sim", kind=M.SimEvent.COLLISION, kind_name="collision",
                                   vehicle_ids=["lead", "veh1"], detail="rear-end", value=4.26))
    at(ctx, 8.0, lambda: feed.send("sim", kind=M.SimEvent.COLLISION, kind_name="collision",
                                   vehicle_ids=["a", "b"], detail="not ours", value=1.0))
    out = metrics.finish()
    assert out["collisions"] == [{"t_s": 7.0, "with": "lead", "relative_speed_mps": 4.26, "detail": "rear-end"}]


def test_plugins_unavailable_before_the_route_starts_are_not_faults(rig):
    ctx, feed, metrics = rig
    at(ctx, 0.5, lambda: feed.send("state", state_name="DRIVERS_READY",
                                   unavailable_plugins=["Cruising: no active route"]))
    at(ctx, 1.0, lambda: feed.send("state", state_name="ENGAGED"))
    at(ctx, 2.0, lambda: feed.send("state", state_name="ENGAGED", unavailable_plugins=["Yield: planning call exceeded"]))
    out = metrics.finish()
    assert out["unavailable_plugins"] == [{"plugin": "Yield: planning call exceeded", "first_t_s": 2.0}]
