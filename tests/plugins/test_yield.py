"""Yield: slows within the maximum deceleration; alerts when that is not enough."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from carma.guidance.plugins import AlertLevel, InstructionAction, PluginError, Trajectory, VehicleLimits, VehicleState
from carma.plugins.yield_ import YieldPlugin, plan_yield

from .fakes import Alerts, Clock, FakeRoute, services


@dataclass(frozen=True)
class Conflict:  # the fields of carma.guidance.conflict_detector.ConflictSpace that Yield reads
    start_downtrack_m: float
    end_downtrack_m: float
    start_time_s: float
    end_time_s: float
    other_speed_mps: float
    crosstrack_m: float = 0.0
    vehicle_ids: tuple[str, ...] = ("OTHER",)


class Detector:
    def __init__(self) -> None:
        self.handler = None

    def register_handler(self, handler) -> None:
        self.handler = handler


class Ui:
    def __init__(self) -> None:
        self.shown = []

    def instruct(self, text, kind=None, action=None) -> None:
        self.shown.append((text, kind, action))


def host_position(plan, t: float) -> float:
    from carma.plugins.yield_ import _host_position
    return _host_position(t, 0.0, plan.start_dist_m, plan.entry_speed_mps, plan.decel_mps2, plan.target_speed_mps)


def test_slower_vehicle_ahead_is_yielded_to_within_decel() -> None:
    # Host 0 m at 25 m/s; other at 100 m at t=4 s, moving 10 m/s.  Keep 10 m.
    plan = plan_yield(0.0, 0.0, 25.0, 100.0, 4.0, 8.0, 10.0, max_decel_mps2=3.0, gap_m=10.0)
    assert plan.sufficient
    assert 0.0 < plan.decel_mps2 <= 3.0
    assert plan.target_speed_mps == pytest.approx(10.0)
    for k in range(0, 81):
        t = 4.0 + 0.1 * k
        assert host_position(plan, t) <= 100.0 + 10.0 * (t - 4.0) - 10.0 + 1e-6


def test_yield_uses_gentlest_sufficient_deceleration() -> None:
    plan = plan_yield(0.0, 0.0, 25.0, 100.0, 4.0, 8.0, 10.0, max_decel_mps2=3.0, gap_m=10.0)
    weaker = plan_yield(0.0, 0.0, 25.0, 100.0, 4.0, 8.0, 10.0, max_decel_mps2=plan.decel_mps2 * 0.95, gap_m=10.0)
    assert weaker.target_speed_mps < plan.target_speed_mps or not weaker.sufficient


def test_faster_vehicle_needs_no_slowdown() -> None:
    plan = plan_yield(0.0, 0.0, 20.0, 100.0, 4.0, 6.0, 25.0, max_decel_mps2=3.0, gap_m=10.0)
    assert plan.sufficient and plan.decel_mps2 == 0.0 and plan.target_speed_mps == pytest.approx(20.0)


def test_stopped_vehicle_too_close_is_best_effort() -> None:
    # 30 m/s, stopped vehicle 30 m ahead right now: 225 m needed at 2 m/s^2.
    plan = plan_yield(0.0, 0.0, 30.0, 30.0, 0.0, 10.0, 0.0, max_decel_mps2=2.0, gap_m=10.0)
    assert not plan.sufficient
    assert plan.decel_mps2 == pytest.approx(2.0) and plan.target_speed_mps == 0.0


def make_plugin(conflict: Conflict | None, limits: VehicleLimits, alerts: Alerts, ui: Ui, detector: Detector,
                clock: Clock | None = None, speed: float = 25.0) -> YieldPlugin:
    svc = services("Yield", route=FakeRoute(), state=VehicleState(downtrack_m=0.0, speed_mps=speed, valid=True),
                   alerts=alerts, limits=limits, ui=ui, conflict_detector=detector, clock=clock)
    plugin = YieldPlugin(svc)
    plugin.initialize()
    if conflict is not None:
        detector.handler([conflict])
    return plugin


def test_plugin_registers_with_the_detector_and_plans_slowdown() -> None:
    detector, alerts, ui = Detector(), Alerts(), Ui()
    plugin = make_plugin(Conflict(100.0, 150.0, 4.0, 8.0, 10.0), VehicleLimits(max_decel_mps2=3.0), alerts, ui,
                         detector)
    assert detector.handler == plugin.on_conflicts and plugin.available
    trajectory = Trajectory(0.0, 200.0)
    plugin.plan_trajectory(trajectory, 25.0)
    kinds = [m.kind for m in trajectory.longitudinal]
    assert kinds[0] == "SlowDown"
    assert all(abs(m.accel_mps2) <= 3.0 + 1e-9 for m in trajectory.longitudinal)
    assert alerts.raised == [] and ui.shown == []


def test_plugin_alerts_when_max_decel_is_not_enough() -> None:
    detector, alerts, ui = Detector(), Alerts(), Ui()
    plugin = make_plugin(Conflict(30.0, 40.0, 0.0, 10.0, 0.0), VehicleLimits(max_decel_mps2=2.0, speed_cap_mps=34.0),
                         alerts, ui, detector, speed=30.0)
    trajectory = Trajectory(0.0, 300.0)
    plugin.plan_trajectory(trajectory, 30.0)
    assert [level for level, _ in alerts.raised] == [AlertLevel.WARNING]
    assert ui.shown[0][2] is InstructionAction.TAKE_CONTROL
    slow = trajectory.longitudinal[0]
    assert slow.kind == "SlowDown" and slow.accel_mps2 == pytest.approx(-2.0)


def test_alert_is_raised_once_per_conflict() -> None:
    detector, alerts, ui = Detector(), Alerts(), Ui()
    plugin = make_plugin(Conflict(30.0, 40.0, 0.0, 10.0, 0.0), VehicleLimits(max_decel_mps2=2.0), alerts, ui,
                         detector, speed=30.0)
    plugin.plan_trajectory(Trajectory(0.0, 300.0), 30.0)
    plugin.plan_trajectory(Trajectory(0.0, 300.0), 30.0)
    assert len(alerts.raised) == 1


def test_expired_conflicts_are_dropped() -> None:
    clock = Clock(0.0)
    detector, alerts, ui = Detector(), Alerts(), Ui()
    plugin = make_plugin(Conflict(100.0, 150.0, 4.0, 8.0, 10.0), VehicleLimits(), alerts, ui, detector, clock)
    clock.t = 9.0
    plugin.loop()
    assert not plugin.available
    trajectory = Trajectory(0.0, 200.0)
    assert plugin.plan_trajectory(trajectory, 25.0) is None and trajectory.is_empty()


def test_requests_longer_trajectory_when_yield_does_not_fit() -> None:
    detector, alerts, ui = Detector(), Alerts(), Ui()
    plugin = make_plugin(Conflict(100.0, 150.0, 4.0, 8.0, 10.0), VehicleLimits(max_decel_mps2=3.0), alerts, ui,
                         detector)
    trajectory = Trajectory(0.0, 40.0)
    response = plugin.plan_trajectory(trajectory, 25.0)
    assert response is not None and response.longer_trajectory_to_m > 40.0
    assert trajectory.longitudinal[-1].end_dist_m <= 40.0 + 1e-9


def test_terminate_releases_the_handler_slot() -> None:
    detector = Detector()
    plugin = make_plugin(None, VehicleLimits(), Alerts(), Ui(), detector)
    plugin.terminate()
    assert detector.handler is None


def test_bad_gap_is_rejected() -> None:
    with pytest.raises(PluginError):
        YieldPlugin(services("Yield", params={"gap_m": -1.0}))


def test_yield_with_the_real_conflict_detector() -> None:
    import numpy as np

    from carma.guidance.conflict_detector import ConflictDetector, RoutePath

    detector, alerts, ui = ConflictDetector(), Alerts(), Ui()
    # no actuator lag here: the lag's effect is tested on its own below
    plugin = make_plugin(None, VehicleLimits(max_decel_mps2=3.0, actuator_lag_s=0.0), alerts, ui, detector)
    t = 0.1 * np.arange(60)
    detector.set_host_path(RoutePath(t, 25.0 * t, np.zeros(60)), now=0.0)
    detector.add_mobility_path("SLOW-1", RoutePath(t, 60.0 + 10.0 * t, np.zeros(60)), now=0.0)
    assert plugin.available and plugin.conflicts[0].vehicle_ids == ("SLOW-1",)
    trajectory = Trajectory(0.0, 200.0)
    plugin.plan_trajectory(trajectory, 25.0)
    assert trajectory.longitudinal[0].kind == "SlowDown"
    assert plugin.last_plan.sufficient and alerts.raised == []


def _yield_with_replans() -> tuple[YieldPlugin, Detector, list[str]]:
    detector, asked = Detector(), []
    svc = services("Yield", route=FakeRoute(), state=VehicleState(valid=True, speed_mps=25.0),
                   conflict_detector=detector, replan_requester=asked.append,
                   limits=VehicleLimits(max_decel_mps2=3.0))
    plugin = YieldPlugin(svc)
    plugin.initialize()
    return plugin, detector, asked


def test_a_new_conflict_asks_for_an_immediate_replan() -> None:
    plugin, detector, asked = _yield_with_replans()
    detector.handler([Conflict(100.0, 140.0, 4.0, 8.0, 10.0)])
    assert len(asked) == 1 and "OTHER" in asked[0]


def test_a_conflict_already_planned_around_does_not_replan_again() -> None:
    plugin, detector, asked = _yield_with_replans()
    conflict = Conflict(100.0, 140.0, 4.0, 8.0, 10.0)
    detector.handler([conflict])
    plugin.plan_trajectory(Trajectory(0.0, 300.0), 25.0)
    detector.handler([Conflict(100.0, 140.0, 4.2, 8.0, 10.0)])  # the same conflict, slightly later
    assert len(asked) == 1


@pytest.mark.parametrize(
    "update",
    [Conflict(100.0, 140.0, 3.0, 8.0, 10.0), Conflict(100.0, 140.0, 4.0, 8.0, 10.0, vehicle_ids=("NEW",))],
    ids=["earlier-than-planned-for", "another-vehicle"],
)
def test_a_changed_conflict_replans(update) -> None:
    plugin, detector, asked = _yield_with_replans()
    detector.handler([Conflict(100.0, 140.0, 4.0, 8.0, 10.0)])
    plugin.plan_trajectory(Trajectory(0.0, 300.0), 25.0)
    detector.handler([update])
    assert len(asked) == 2


@pytest.mark.parametrize(
    ("v0", "a", "vt", "t_c", "d_c", "v_o", "t_until"),
    [(25.0, 3.0, 10.0, 4.0, 100.0, 10.0, 12.0), (25.0, 1.0, 10.0, 4.0, 100.0, 10.0, 30.0),
     (20.0, 0.0, 20.0, 2.0, 80.0, 25.0, 10.0), (30.0, 2.0, 5.0, 1.0, 40.0, 12.0, 20.0),
     (15.0, 0.5, 14.0, 0.0, 30.0, 14.5, 50.0)],
    ids=["brake-to-other-speed", "gentle-long", "no-braking-faster-other", "hard-close", "slow-closing"],
)
def test_gap_check_matches_dense_sampling(v0, a, vt, t_c, d_c, v_o, t_until) -> None:
    from carma.plugins.yield_ import _host_position, _keeps_gap
    sampled = all(_host_position(t, 0.0, 0.0, v0, a, vt) <= d_c + v_o * (t - t_c) - 10.0 + 1e-9
                  for t in np.linspace(t_c, t_until, 20001))
    assert _keeps_gap(0.0, 0.0, v0, a, vt, t_c, d_c, v_o, t_until, 10.0) is sampled


def test_yield_ignores_a_follower_closing_in_from_behind() -> None:
    import numpy as np

    from carma.guidance.conflict_detector import ConflictDetector, RoutePath

    detector, alerts, ui, asked = ConflictDetector(), Alerts(), Ui(), []
    svc = services("Yield", route=FakeRoute(), state=VehicleState(valid=True, speed_mps=20.0),
                   conflict_detector=detector, replan_requester=asked.append, alerts=alerts,
                   limits=VehicleLimits(max_decel_mps2=3.0), ui=ui)
    plugin = YieldPlugin(svc)
    plugin.initialize()
    t = 0.1 * np.arange(60)
    detector.set_host_path(RoutePath(t, 20.0 * t, np.zeros(60)), now=0.0)
    found = detector.add_mobility_path("FOLLOWER", RoutePath(t, -20.0 + 25.0 * t, np.zeros(60)), now=0.0)
    assert found and found[0].from_behind  # the detector sees it ...
    assert not plugin.available and plugin.conflicts == ()  # ... Yield does not react to it
    trajectory = Trajectory(0.0, 200.0)
    assert plugin.plan_trajectory(trajectory, 20.0) is None and trajectory.is_empty()
    assert asked == [] and alerts.raised == [] and ui.shown == []


def test_response_lag_makes_the_yield_brake_harder() -> None:
    quick = plan_yield(0.0, 0.0, 25.0, 100.0, 4.0, 8.0, 10.0, max_decel_mps2=3.0, gap_m=10.0)
    lagged = plan_yield(0.0, 0.0, 25.0, 100.0, 4.0, 8.0, 10.0, max_decel_mps2=4.0, gap_m=10.0,
                        response_lag_s=1.0)
    assert not plan_yield(0.0, 0.0, 25.0, 100.0, 4.0, 8.0, 10.0, max_decel_mps2=3.0, gap_m=10.0,
                          response_lag_s=1.0).sufficient  # what was enough without the lag is not
    assert quick.sufficient and lagged.sufficient
    assert lagged.decel_mps2 > quick.decel_mps2
    # the lagged host holds 25 m/s for 1 s, then brakes as planned: the gap is still kept
    from carma.plugins.yield_ import _host_position
    for k in range(0, 81):
        t = 4.0 + 0.1 * k
        host = _host_position(t, 1.0, 25.0, 25.0, lagged.decel_mps2, lagged.target_speed_mps)
        assert host <= 100.0 + 10.0 * (t - 4.0) - 10.0 + 1e-6


def test_yield_reads_the_lag_from_the_planner_limits() -> None:
    from carma.plugins.yield_ import response_lag_s

    from carma.core.vehicle import VehicleCharacteristics

    assert response_lag_s(VehicleLimits(actuator_lag_s=0.8)) == pytest.approx(0.8)
    assert response_lag_s(VehicleLimits()) == VehicleCharacteristics().actuator_lag_s  # the reference car's
    with pytest.raises(PluginError):
        plan_yield(0.0, 0.0, 25.0, 100.0, 4.0, 8.0, 10.0, max_decel_mps2=3.0, response_lag_s=-1.0)


def test_no_take_over_for_the_leader_the_acc_already_follows() -> None:
    from carma.guidance.plugins import RoadwayObject

    leader = RoadwayObject(id=3, downtrack_m=30.0, crosstrack_m=0.0, speed_mps=0.0, lane_index=0, static_id="OTHER")
    alerts, ui = Alerts(), Ui()
    svc = services("Yield", route=FakeRoute(), state=VehicleState(valid=True, speed_mps=30.0, lane_index=0),
                   objects=(leader,), conflict_detector=Detector(), alerts=alerts, ui=ui,
                   limits=VehicleLimits(max_decel_mps2=2.0))
    plugin = YieldPlugin(svc)
    plugin.initialize()
    plugin.on_conflicts([Conflict(30.0, 40.0, 0.0, 10.0, 0.0)])
    trajectory = Trajectory(0.0, 300.0)
    plugin.plan_trajectory(trajectory, 30.0)
    assert not plugin.last_plan.sufficient and trajectory.longitudinal[0].kind == "SlowDown"  # still slows
    assert alerts.raised == [] and ui.shown == []
