"""Trajectory executor and tracking."""

from __future__ import annotations

import pytest

from carma.guidance.errors import GuidanceConfigError
from carma.guidance.executor import TrajectoryExecutor
from carma.guidance.maneuvers import (
    LaneChange,
    LaneKeeping,
    LateralAction,
    ManeuverInputs,
    SpeedUp,
    SteadySpeed,
)
from carma.guidance.tracking import TrackingEvent, TrackingParams, TrajectoryTracker
from carma.guidance.trajectory import Trajectory
from guidance_fakes import HoldComplex


def plan(start: float = 0.0, end: float = 175.0) -> Trajectory:
    t = Trajectory(start, end)
    t.add_maneuver(SpeedUp(start, start + 75.0, start_speed_mps=10.0, end_speed_mps=20.0, max_accel_mps2=2.0))
    t.add_maneuver(SteadySpeed(start + 75.0, end, start_speed_mps=20.0))
    split = start + 0.5 * (end - start)
    t.add_maneuver(LaneKeeping(start, split, lane_index=0))
    t.add_maneuver(LaneChange(split, end, from_lane=0, to_lane=1))
    return t


def at(d: float, v: float, t: float = 0.0, **kw) -> ManeuverInputs:
    return ManeuverInputs(downtrack_m=d, speed_mps=v, now_s=t, **kw)


def test_executor_commands_follow_the_maneuvers() -> None:
    ex = TrajectoryExecutor()
    ex.run(plan())
    first = ex.step(at(0.0, 10.0))
    assert first.longitudinal.speed_mps == pytest.approx(10.0)
    assert first.longitudinal_maneuver == "SpeedUp" and first.lateral.action is LateralAction.KEEP_LANE
    later = ex.step(at(120.0, 20.0))
    assert later.longitudinal.speed_mps == pytest.approx(20.0)
    assert later.lateral.action is LateralAction.CHANGE_LANE_LEFT and later.lateral.target_lane == 1


@pytest.mark.parametrize("speed_now", [12.0, 30.0])
def test_executor_gives_the_controller_its_full_authority(speed_now) -> None:
    """Plans use part of the limits; commands carry the configured accel and decel limits
    separately so that a lagging vehicle can catch up either way."""
    ex = TrajectoryExecutor(command_limits=(3.0, 4.0))
    ex.run(plan())
    command = ex.step(at(40.0, speed_now)).longitudinal
    assert (command.max_accel_mps2, command.max_decel_mps2) == (3.0, 4.0) and not command.acc_active


def test_executor_without_command_limits_keeps_the_maneuver_limit() -> None:
    ex = TrajectoryExecutor()
    ex.run(plan())
    assert ex.step(at(40.0, 12.0)).longitudinal.max_accel_mps2 == 2.0


def test_executor_switches_to_queued_trajectory_at_its_start() -> None:
    ex = TrajectoryExecutor()
    first, second = plan(0.0, 175.0), Trajectory(175.0, 300.0)
    second.add_maneuver(SteadySpeed(175.0, 300.0, start_speed_mps=20.0))
    ex.run(first)
    ex.queue(second)
    assert not ex.step(at(170.0, 20.0)).switched_trajectory
    out = ex.step(at(175.5, 20.0))
    assert out.switched_trajectory and ex.current is second and ex.queued is None


def test_executor_holds_last_speed_and_lane_past_the_end() -> None:
    ex = TrajectoryExecutor()
    ex.run(plan())
    ex.step(at(150.0, 20.0))
    out = ex.step(at(200.0, 20.0))
    assert out.past_end and out.longitudinal_maneuver == "Hold"
    assert out.longitudinal.speed_mps == pytest.approx(20.0)
    assert out.lateral.target_lane == 1


def test_executor_applies_acc_behind_slow_leader() -> None:
    ex = TrajectoryExecutor()
    ex.run(plan())
    out = ex.step(at(120.0, 20.0, leader_gap_m=10.0, leader_speed_mps=12.0))
    assert out.longitudinal.acc_active and out.longitudinal.speed_mps < 12.0


def test_executor_runs_complex_maneuver() -> None:
    t = Trajectory(0.0, 100.0)
    t.add_maneuver(SteadySpeed(0.0, 50.0, start_speed_mps=10.0))
    t.add_maneuver(LaneKeeping(0.0, 50.0, lane_index=0))
    t.set_complex_maneuver(HoldComplex(50.0, 400.0, 10.0, 0.0, 12.0, 0, command_mps=15.0))
    ex = TrajectoryExecutor()
    ex.run(t)
    out = ex.step(at(60.0, 10.0))
    assert out.longitudinal_maneuver == "HoldComplex"
    assert out.longitudinal.speed_mps == pytest.approx(12.0)  # limited to the expected speeds


def test_executor_without_trajectory_commands_nothing() -> None:
    out = TrajectoryExecutor().step(at(0.0, 0.0))
    assert out.longitudinal is None and out.lateral is None


def test_tracker_asks_for_replan_at_75_percent_once() -> None:
    tracker = TrajectoryTracker()
    t = plan(0.0, 150.0)
    tracker.track(t)
    assert tracker.update(0.0, 111.0, t.planned_speed_at(111.0)) is None
    assert tracker.update(0.1, 112.5, t.planned_speed_at(112.5)) is TrackingEvent.COMPLETION
    assert tracker.update(0.2, 120.0, 20.0) is None


def test_tracker_reports_completion_at_the_end_when_nothing_is_queued() -> None:
    tracker = TrajectoryTracker(TrackingParams(replan_fraction=0.75))
    tracker.track(plan(0.0, 150.0))
    tracker.update(0.0, 140.0, 20.0)
    assert tracker.update(0.1, 150.0, 20.0, next_queued=False) is TrackingEvent.COMPLETION


def test_tracker_reports_complex_completion() -> None:
    t = Trajectory(0.0, 100.0)
    t.set_complex_maneuver(HoldComplex(0.0, 100.0, 10.0, 0.0, 12.0, 0))
    tracker = TrajectoryTracker()
    tracker.track(t)
    assert tracker.update(0.0, 80.0, 10.0) is TrackingEvent.COMPLEX_COMPLETION


def test_tracker_fails_on_persistent_speed_error() -> None:
    tracker = TrajectoryTracker(TrackingParams(max_speed_error_mps=2.0, error_duration_s=1.0))
    tracker.track(plan())
    assert tracker.update(0.0, 100.0, 15.0) is None  # planned 20: error 5
    assert tracker.update(0.5, 105.0, 15.0) is None
    assert tracker.update(1.0, 110.0, 15.0) is TrackingEvent.FAILED


def test_tracker_ignores_speed_error_while_acc_follows() -> None:
    tracker = TrajectoryTracker(TrackingParams(max_speed_error_mps=2.0, error_duration_s=1.0))
    tracker.track(plan())
    for k in range(20):
        assert tracker.update(0.1 * k, 100.0 + k, 10.0, acc_active=True) is None


def test_tracker_fails_when_far_behind_start() -> None:
    tracker = TrajectoryTracker(TrackingParams(max_behind_m=20.0))
    tracker.track(plan(100.0, 275.0))
    assert tracker.update(0.0, 70.0, 10.0) is TrackingEvent.FAILED


def test_tracker_rms_speed_error() -> None:
    tracker = TrajectoryTracker()
    tracker.track(plan())
    tracker.update(0.0, 100.0, 19.0)
    tracker.update(0.1, 101.0, 21.0)
    assert tracker.rms_speed_error_mps == pytest.approx(1.0)


@pytest.mark.parametrize("kwargs", [{"replan_fraction": 0.0}, {"replan_fraction": 1.5},
                                    {"max_speed_error_mps": -1.0}], ids=["zero", "above-one", "negative"])
def test_tracking_params_validated(kwargs: dict) -> None:
    with pytest.raises(GuidanceConfigError):
        TrackingParams(**kwargs)
