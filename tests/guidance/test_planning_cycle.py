"""The planning cycle without a Context: plan, queue, replan timers, plug-in requests, planning
failures, route end, the shared host path and its refresh, the leader."""

from __future__ import annotations

import math

import guidance_fakes as fakes
import pytest

from carma.guidance.acc import AccController
from carma.guidance.arbitrator import Arbitrator, ArbitratorParams, ArbitratorState
from carma.guidance.conflict_detector import RoutePath
from carma.guidance.cycle import PlanningCycle, choose_leader, lateral_within_capability
from carma.guidance.errors import GuidanceConfigError
from carma.guidance.executor import TrajectoryExecutor
from carma.guidance.host_path import HOST_PATH_MIN_REFRESH_S, HostPathSharer
from carma.guidance.maneuvers import LateralAction, LateralCommand
from carma.guidance.plugins import (
    PlanResponse,
    PluginServices,
    StrategicPlugin,
    Trajectory,
)
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.services import (
    InstructionAction,
    RoadwayObject,
    VehicleState,
)
from carma.guidance.tracking import TrajectoryTracker

SPEED = 20.0  # the FillSpeed target and the FlatRoute limit [m/s]


class StepTimer:
    """A monotonic timer that moves 10 ms each time it is read: planning time is countable."""

    def __init__(self) -> None:
        self.t = 0.0
        self.reads = 0

    def __call__(self) -> float:
        self.reads += 1
        self.t += 0.01
        return self.t


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, msg: str) -> None:
        self.lines.append(("info", msg))

    def warn(self, msg: str) -> None:
        self.lines.append(("warn", msg))

    def error(self, msg: str) -> None:
        self.lines.append(("error", msg))


class Sink:
    """A HostPlanSink that records what it is given."""

    def __init__(self) -> None:
        self.calls: list[tuple[RoutePath, float, bool]] = []

    def set_host_plan(self, plan: RoutePath, now: float, same_plan: bool = False) -> None:
        self.calls.append((plan, now, same_plan))


class Breakable(fakes.FillSpeedPlugin):
    """FillSpeed that plans nothing while ``broken`` (the plan then fails verification)."""

    name = "FillSpeed"
    broken = False
    response: PlanResponse | None = None

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        if type(self).broken:
            return PlanResponse()
        super().plan_trajectory(trajectory, expected_entry_speed_mps)
        return type(self).response or PlanResponse()


@pytest.fixture(autouse=True)
def _reset_breakable():
    Breakable.broken = False
    Breakable.response = None
    yield
    Breakable.broken = False
    Breakable.response = None


def make(*plugins: type[StrategicPlugin], route_length_m: float | None = 5000.0, sink: Sink | None = None,
         replan_min_interval_s: float = 0.5):
    route = fakes.FlatRoute()
    manager = PluginManager(lambda name: PluginServices(name=name, route_provider=lambda: route),
                            alert=lambda level, text: None)
    for cls in plugins or (Breakable,):
        manager.add(cls)
    manager.initialize_all()
    timer, log = StepTimer(), Log()
    cycle = PlanningCycle(Arbitrator(manager, ArbitratorParams(max_planning_attempts=2), timer),
                          TrajectoryExecutor(AccController()), TrajectoryTracker(),
                          HostPathSharer(sink, tolerance_m=2.0, period_s=3.0, log=log), timer=timer, log=log,
                          replan_min_interval_s=replan_min_interval_s, command_lookahead_s=0.0)
    cycle.set_route(route, "flat", route_length_m)
    return cycle, timer, log


def host(downtrack_m: float = 0.0, speed_mps: float = SPEED, lane: int = 0, **kw) -> VehicleState:
    return VehicleState(downtrack_m=downtrack_m, speed_mps=speed_mps, lane_index=lane, valid=True, **kw)


def drive(cycle: PlanningCycle, t0: float, t1: float, dt: float = 0.1, start_m: float = 0.0):
    """Step the engaged cycle from t0 to t1 with the host exactly on a constant-speed plan."""
    outputs = []
    n = round((t1 - t0) / dt)
    for i in range(n + 1):
        now = t0 + i * dt
        vehicle = host(start_m + SPEED * (now - t0))
        out = cycle.step(now, vehicle, ())
        outputs.append((now, out))
        if not out.disengage:
            cycle.finish(now, vehicle)
    return outputs


def plans(outputs):
    return [(now, out.plan) for now, out in outputs if out.plan is not None]


# ------------------------------------------------------------------ planning


def test_nothing_happens_until_engaged() -> None:
    cycle, timer, _ = make()
    out = cycle.step(0.0, host(), ())
    assert out.plan is None and out.commands.longitudinal is None and timer.reads == 0
    assert cycle.arbitrator_state is ArbitratorState.INIT


def test_engage_plans_from_the_host_and_commands_at_once() -> None:
    cycle, timer, _ = make()
    cycle.engage()
    assert cycle.arbitrator_state is ArbitratorState.INITIAL_PLANNING
    out = cycle.step(0.0, host(10.0), ())
    plan = out.plan
    assert plan is not None and not plan.queued and plan.reason == "INITIAL_PLANNING"
    assert plan.trajectory.start_dist_m == pytest.approx(10.0) and plan.entry_speed_mps == SPEED
    # the injected timer, read once before and once after planning (the arbitrator reads it twice)
    assert plan.planning_time_s == pytest.approx(0.03) and timer.reads == 4
    assert cycle.executor.current is plan.trajectory and cycle.plan_count == 1
    assert cycle.arbitrator_state is ArbitratorState.AWAITING_REPLAN
    assert out.commands.longitudinal is not None and out.commands.longitudinal.speed_mps == pytest.approx(SPEED)
    assert not out.alerts and not out.disengage


def test_at_75_percent_the_next_plan_is_queued_behind_the_executing_one() -> None:
    cycle, _, _ = make()
    cycle.engage()
    outputs = drive(cycle, 0.0, 9.0)
    (t_first, first), (t_second, second) = plans(outputs)
    assert t_first == 0.0
    length = first.trajectory.length_m
    # planned the period after tracking saw 75 % consumed, from where the first one ends
    assert t_second == pytest.approx(0.75 * length / SPEED + 0.1, abs=0.11)
    assert second.queued and second.reason == "NORMAL_REPLANNING"
    assert second.trajectory.start_dist_m == pytest.approx(first.trajectory.end_dist_m)
    assert second.entry_speed_mps == pytest.approx(SPEED)


def test_a_delayed_replan_request_replans_from_the_host_when_it_falls_due() -> None:
    Breakable.response = PlanResponse(delayed_replan_ms=1500)
    cycle, _, _ = make()
    cycle.engage()
    outputs = drive(cycle, 0.0, 1.6)
    (t0, _), (t1, again) = plans(outputs)
    assert t0 == 0.0 and t1 == pytest.approx(1.5)
    assert not again.queued and again.reason == "REPLAN_DUE_TO_FAILED_TRAJECTORY"
    assert again.trajectory.start_dist_m == pytest.approx(SPEED * 1.5)


def test_plugin_replan_requests_are_rate_limited_and_dropped_when_not_engaged() -> None:
    cycle, _, log = make(replan_min_interval_s=0.5)
    cycle.request_replan("Yield", "not engaged yet")
    cycle.engage()
    drive(cycle, 0.0, 0.2)
    assert cycle.plan_count == 1  # the early request was never kept
    cycle.request_replan("Yield", "conflict ahead")
    out = cycle.step(0.3, host(6.0), ())
    assert out.plan is not None and out.plan.reason == "REPLAN_DUE_TO_FAILED_TRAJECTORY"
    assert ("info", "replanning now at the request of Yield: conflict ahead") in log.lines
    cycle.finish(0.3, host(6.0))
    cycle.request_replan("Yield", "again")
    for now in (0.4, 0.5, 0.7):
        assert cycle.step(now, host(SPEED * now), ()).plan is None  # held back until 0.3 + 0.5
        cycle.finish(now, host(SPEED * now))
    assert cycle.step(0.8, host(16.0), ()).plan is not None
    assert cycle.plan_count == 3


def test_stop_drops_the_trajectories_and_pending_requests() -> None:
    sink = Sink()
    cycle, _, _ = make(sink=sink)
    cycle.engage()
    drive(cycle, 0.0, 0.2)
    cycle.request_replan("Yield", "late news")
    cycle.stop(0.25, reset_horizon=True)
    assert cycle.executor.current is None and cycle.arbitrator_state is ArbitratorState.INIT
    assert len(sink.calls[-1][0]) == 0  # the router stops announcing a plan
    assert cycle.arbitrator.horizon.length_m(0.0) == cycle.arbitrator.horizon.params.initial_m
    cycle.engage()
    out = cycle.step(0.3, host(6.0), ())
    assert out.plan is not None and out.plan.reason == "INITIAL_PLANNING"


# ------------------------------------------------------------------ failures and the route end


def test_a_failed_plan_with_nothing_to_execute_asks_for_takeover_and_disengage() -> None:
    Breakable.broken = True
    cycle, _, log = make()
    cycle.engage()
    out = cycle.step(0.0, host(), ())
    assert out.disengage and out.plan is None and out.commands.longitudinal is None
    assert cycle.planning_failures == 1
    assert [a.text for a in out.alerts] == [f"guidance {out.message}"]
    assert out.message.startswith("planning failed after 2 attempts: ")
    (instruction,) = out.instructions
    assert instruction.action is InstructionAction.TAKE_CONTROL
    assert ("warn", out.message) in log.lines


def test_a_failed_replan_keeps_executing_the_current_trajectory() -> None:
    cycle, _, _ = make()
    cycle.engage()
    drive(cycle, 0.0, 0.2)
    current = cycle.executor.current
    Breakable.broken = True
    cycle.request_replan("Yield", "try")
    out = cycle.step(0.3, host(6.0), ())
    assert not out.disengage and out.plan is None and out.alerts and not out.instructions
    assert cycle.executor.current is current and out.commands.longitudinal is not None
    assert cycle.arbitrator_state is ArbitratorState.AWAITING_REPLAN


def test_nothing_is_planned_at_the_end_of_the_route() -> None:
    cycle, _, _ = make(route_length_m=100.0)
    cycle.engage()
    first = cycle.step(0.0, host(0.0), ()).plan
    assert first is not None and first.trajectory.end_dist_m == pytest.approx(100.0)
    cycle.stop(1.0)
    cycle.engage()
    out = cycle.step(1.0, host(99.6), ())
    assert out.plan is None and not out.alerts and not out.disengage
    assert cycle.arbitrator_state is ArbitratorState.AWAITING_REPLAN and cycle.plan_count == 1


def test_a_route_length_of_zero_means_unknown() -> None:
    cycle, _, _ = make(route_length_m=0.0)
    assert cycle.route_length_m is None


# ------------------------------------------------------------------ host path


def test_a_new_plan_is_shared_and_the_shared_path_is_refreshed_on_drift_or_age() -> None:
    sink = Sink()
    cycle, _, _ = make(sink=sink)
    cycle.engage()
    cycle.step(0.0, host(0.0), ())
    cycle.finish(0.0, host(0.0))
    (path, at, same), = sink.calls
    assert at == 0.0 and not same and path.downtrack_m[0] == pytest.approx(0.0)
    assert path.crosstrack_m[0] == pytest.approx(fakes.FlatRoute().lane_center_crosstrack_m(0.0, 0))
    # drifting 5 m behind the prediction: not before HOST_PATH_MIN_REFRESH_S ...
    early = HOST_PATH_MIN_REFRESH_S - 0.1
    cycle.step(early, host(SPEED * early - 5.0), ())
    cycle.finish(early, host(SPEED * early - 5.0))
    assert len(sink.calls) == 1
    # ... then predicted again from where the host is, keeping the plan id
    late = HOST_PATH_MIN_REFRESH_S + 0.1
    cycle.step(late, host(SPEED * late - 5.0), ())
    cycle.finish(late, host(SPEED * late - 5.0))
    path, at, same = sink.calls[-1]
    assert len(sink.calls) == 2 and same and at == pytest.approx(late)
    assert path.downtrack_m[0] == pytest.approx(SPEED * late - 5.0)
    # on the prediction: only its age (period 3 s) refreshes it
    for now in (1.5, 2.5, late + 2.9):
        cycle.finish(now, host(SPEED * now - 5.0))
    assert len(sink.calls) == 2
    cycle.finish(late + 3.0, host(SPEED * (late + 3.0) - 5.0))
    assert len(sink.calls) == 3 and sink.calls[-1][2]


def test_a_sink_that_raises_is_logged_and_planning_goes_on() -> None:
    class Refusing(Sink):
        def set_host_plan(self, plan, now, same_plan=False):
            raise RuntimeError("no route geometry")

    cycle, _, log = make(sink=Refusing())
    cycle.engage()
    out = cycle.step(0.0, host(), ())
    assert out.plan is not None and cycle.host_path.shared is None
    assert ("warn", "mobility router refused the host plan: no route geometry") in log.lines


# ------------------------------------------------------------------ leader, lateral, config


def _obj(id_: int, downtrack_m: float, lane: int = 0, speed_mps: float = 10.0, gap_m: float | None = None):
    return RoadwayObject(id=id_, downtrack_m=downtrack_m, crosstrack_m=0.0, speed_mps=speed_mps, lane_index=lane,
                         length_m=4.5, width_m=1.8, gap_m=gap_m)


def test_the_leader_is_the_nearest_object_ahead_in_the_host_lane() -> None:
    vehicle = host(100.0)
    objects = (_obj(1, 160.0), _obj(2, 130.0, speed_mps=8.0), _obj(3, 110.0, lane=1), _obj(4, 90.0),
               _obj(5, 150.0, gap_m=12.0, speed_mps=5.0))
    assert choose_leader(vehicle, objects) == (12.0, 5.0)  # the reported gap wins over the downtrack difference
    assert choose_leader(vehicle, objects[:4]) == (30.0, 8.0)
    assert choose_leader(vehicle, objects[2:4]) is None


def test_the_acc_follows_the_leader_chosen_by_the_cycle() -> None:
    cycle, _, _ = make()
    cycle.engage()
    out = cycle.step(0.0, host(0.0), (_obj(1, 25.0, speed_mps=5.0),))
    assert out.commands.longitudinal.acc_active and out.commands.longitudinal.speed_mps < SPEED


def test_without_lateral_control_a_lane_change_becomes_lane_keeping() -> None:
    change = LateralCommand(LateralAction.CHANGE_LANE_LEFT, 1, 300.0)
    assert lateral_within_capability(change, host(lane=0)) is change
    kept = lateral_within_capability(change, host(lane=0, lateral_control_ok=False))
    assert kept == LateralCommand(LateralAction.KEEP_LANE, 0, 300.0)
    assert lateral_within_capability(None, host(lateral_control_ok=False)) is None


@pytest.mark.parametrize("key, value", [("replan_min_interval_s", -1.0), ("command_lookahead_s", math.nan)])
def test_bad_cycle_settings_are_refused_by_name(key: str, value: float) -> None:
    cycle, timer, log = make()
    kwargs = {"replan_min_interval_s": 0.5, "command_lookahead_s": 0.0, key: value}
    with pytest.raises(GuidanceConfigError, match=key):
        PlanningCycle(cycle.arbitrator, cycle.executor, cycle.tracker, cycle.host_path, timer=timer, log=log, **kwargs)


@pytest.mark.parametrize("key, value", [("tolerance_m", 0.0), ("period_s", math.inf)])
def test_bad_host_path_settings_are_refused_by_name(key: str, value: float) -> None:
    kwargs = {"tolerance_m": 2.0, "period_s": 3.0, key: value}
    with pytest.raises(GuidanceConfigError, match=key):
        HostPathSharer(None, log=Log(), **kwargs)
