"""Maneuvers: profiles, commands, the planner and the ACC override."""

from __future__ import annotations

import math

import pytest

from carma.guidance.errors import ManeuverError
from carma.guidance.acc import AccController, AccParams
from carma.guidance.maneuvers import (
    LaneChange,
    LaneKeeping,
    LateralAction,
    LongitudinalCommand,
    ManeuverInputs,
    SlowDown,
    SpeedUp,
    SteadySpeed,
)
from carma.guidance.planner import ManeuverPlanner, VehicleLimits


def _inputs(d: float, v: float, t: float = 0.0, gap: float | None = None, lead: float | None = None,
            lookahead_s: float = 0.0) -> ManeuverInputs:
    return ManeuverInputs(downtrack_m=d, speed_mps=v, now_s=t, leader_gap_m=gap, leader_speed_mps=lead,
                          lookahead_s=lookahead_s)


def test_speed_up_profile_is_constant_acceleration() -> None:
    m = SpeedUp(100.0, 175.0, start_speed_mps=10.0, end_speed_mps=20.0, max_accel_mps2=2.0)
    assert m.accel_mps2 == pytest.approx(2.0)
    assert m.planned_speed_at(100.0) == pytest.approx(10.0)
    assert m.planned_speed_at(137.5) == pytest.approx(math.sqrt(100 + 2 * 2.0 * 37.5))
    assert m.planned_speed_at(175.0) == pytest.approx(20.0)
    assert m.planned_speed_at(500.0) == pytest.approx(20.0)  # clamped past the end
    assert m.duration_s == pytest.approx(5.0)


def test_slow_down_to_stop_has_infinite_duration_only_at_zero_mean() -> None:
    m = SlowDown(0.0, 25.0, start_speed_mps=10.0, end_speed_mps=0.0, max_accel_mps2=2.0)
    assert m.accel_mps2 == pytest.approx(-2.0)
    assert m.planned_speed_at(25.0) == pytest.approx(0.0)
    assert m.duration_s == pytest.approx(5.0)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: SpeedUp(0.0, 10.0, start_speed_mps=10.0, end_speed_mps=5.0), "must exceed"),
        (lambda: SlowDown(0.0, 10.0, start_speed_mps=5.0, end_speed_mps=10.0), "must be below"),
        (lambda: SteadySpeed(0.0, 10.0, start_speed_mps=5.0, end_speed_mps=6.0), "differ"),
        (lambda: SteadySpeed(10.0, 10.0, start_speed_mps=5.0), "must be after"),
        (lambda: SteadySpeed(0.0, math.inf, start_speed_mps=5.0), "finite"),
        (lambda: SteadySpeed(0.0, 10.0, start_speed_mps=-1.0), ">= 0"),
        (lambda: SpeedUp(0.0, 10.0, start_speed_mps=0.0, end_speed_mps=10.0, max_accel_mps2=2.0), "exceeds its limit"),
        (lambda: LaneChange(0.0, 10.0, from_lane=0, to_lane=2), "adjacent"),
        (lambda: LaneKeeping(0.0, 10.0, lane_index=-1), ">= 0"),
    ],
    ids=["speedup-down", "slowdown-up", "steady-differs", "zero-length", "infinite", "negative-speed",
         "over-limit", "lane-skip", "negative-lane"],
)
def test_bad_maneuvers_are_refused(build, match: str) -> None:
    with pytest.raises(ManeuverError, match=match):
        build()


def test_command_uses_lookahead_and_the_maneuver_limit() -> None:
    m = SpeedUp(0.0, 75.0, start_speed_mps=10.0, end_speed_mps=20.0, max_accel_mps2=2.0)
    now = m.command_at(_inputs(0.0, 10.0))
    ahead = m.command_at(_inputs(0.0, 10.0, lookahead_s=1.0))
    near_end = m.command_at(_inputs(74.0, 19.9, lookahead_s=1.0))
    assert now == LongitudinalCommand(pytest.approx(10.0), 2.0)
    assert ahead.speed_mps == pytest.approx(12.0)  # 1 s later at 2 m/s^2
    assert near_end.speed_mps == pytest.approx(20.0)  # never beyond the end speed


def test_lookahead_starts_a_stopped_vehicle() -> None:
    m = SpeedUp(0.0, 100.0, start_speed_mps=0.0, end_speed_mps=20.0, max_accel_mps2=2.0)
    assert m.command_at(_inputs(0.0, 0.0)).speed_mps == 0.0
    assert m.command_at(_inputs(0.0, 0.0, lookahead_s=0.5)).speed_mps == pytest.approx(1.0)


@pytest.mark.parametrize(
    "maneuver, action, lane",
    [
        (LaneKeeping(0.0, 50.0, lane_index=1), LateralAction.KEEP_LANE, 1),
        (LaneChange(0.0, 50.0, from_lane=0, to_lane=1), LateralAction.CHANGE_LANE_LEFT, 1),
        (LaneChange(0.0, 50.0, from_lane=2, to_lane=1), LateralAction.CHANGE_LANE_RIGHT, 1),
    ],
    ids=["keep", "left", "right"],
)
def test_lateral_commands(maneuver, action: LateralAction, lane: int) -> None:
    command = maneuver.command_at(10.0)
    assert (command.action, command.target_lane, command.end_downtrack_m) == (action, lane, 50.0)


def test_planner_speed_change_length_follows_from_entry_speed() -> None:
    planner = ManeuverPlanner(VehicleLimits(max_accel_mps2=2.0, max_decel_mps2=4.0))
    up = planner.speed_change(10.0, 0.0, 20.0)
    down = planner.speed_change(10.0, 20.0, 0.0)
    assert isinstance(up, SpeedUp) and up.end_dist_m == pytest.approx(110.0)
    assert isinstance(down, SlowDown) and down.end_dist_m == pytest.approx(60.0)


def test_planner_speed_change_within_truncates_to_reachable_speed() -> None:
    planner = ManeuverPlanner(VehicleLimits(max_accel_mps2=2.0))
    m = planner.speed_change_within(0.0, 20.0, 10.0, 20.0)
    assert m.end_dist_m == pytest.approx(20.0)
    assert m.end_speed_mps == pytest.approx(math.sqrt(100 + 80))


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda p: p.speed_change(0.0, 10.0, 40.0), "exceeds the cap"),
        (lambda p: p.speed_change(0.0, 10.0, 10.0), "both"),
        (lambda p: p.speed_change(0.0, 10.0, 20.0, accel_mps2=5.0), "must be in"),
        (lambda p: p.speed_change_over(0.0, 10.0, 0.0, 20.0), "exceeds its limit"),
        (lambda p: p.steady_speed(0.0, 10.0, math.nan), "finite"),
    ],
    ids=["over-cap", "no-change", "accel-over-limit", "too-short", "nan"],
)
def test_planner_refuses(call, match: str) -> None:
    with pytest.raises(ManeuverError, match=match):
        call(ManeuverPlanner())


def test_lane_change_length_from_duration() -> None:
    planner = ManeuverPlanner(VehicleLimits(lane_change_duration_s=5.0, min_lane_change_length_m=30.0))
    assert planner.lane_change(0.0, 20.0, 0, 1).end_dist_m == pytest.approx(100.0)
    assert planner.lane_change(0.0, 2.0, 0, 1).end_dist_m == pytest.approx(30.0)


# ----------------------------------------------------------------- ACC


def test_acc_leaves_command_alone_without_leader() -> None:
    acc = AccController()
    command = LongitudinalCommand(20.0, 2.0)
    assert acc.apply(command, _inputs(0.0, 20.0)) is command
    assert not acc.active


def test_acc_ignores_distant_slower_leader() -> None:
    acc = AccController()
    command = LongitudinalCommand(20.0, 2.0)
    assert acc.apply(command, _inputs(0.0, 20.0, gap=200.0, lead=15.0)) is command


def test_acc_slows_behind_close_slower_leader() -> None:
    acc = AccController(AccParams(time_gap_s=0.5, min_gap_m=5.0))
    out = acc.apply(LongitudinalCommand(20.0, 2.0), _inputs(0.0, 20.0, gap=12.0, lead=15.0))
    assert out.acc_active and acc.active
    assert out.speed_mps < 15.0  # too close (desired 15 m): below the leader's speed to open the gap


def test_acc_never_commands_above_the_maneuver() -> None:
    acc = AccController()
    out = acc.apply(LongitudinalCommand(10.0, 2.0), _inputs(0.0, 10.0, gap=6.0, lead=25.0))
    assert out.speed_mps <= 10.0


@pytest.mark.parametrize("kp", [0.5, 2.0], ids=["small", "large"])
def test_acc_refuses_positive_kp(kp: float) -> None:
    with pytest.raises(ManeuverError, match="kp must be <= 0"):
        AccParams(kp=kp)


def _close_on_leader(lead_speed: float, start_gap: float, steps: int = 1200) -> tuple[float, float, float]:
    """Point mass with 0.5 s first-order speed lag and accel limits, following via ACC at 10 Hz."""
    acc = AccController(AccParams())
    maneuver = SteadySpeed(0.0, 1e6, start_speed_mps=25.0, max_accel_mps2=2.0)
    dt, tau = 0.1, 0.5
    x, v, lead_x = 0.0, 25.0, start_gap
    min_gap = math.inf
    for k in range(steps):
        cmd = maneuver.command_at(_inputs(x, v, k * dt, gap=lead_x - x, lead=lead_speed), acc)
        a = (cmd.speed_mps - v) / tau
        a = max(-cmd.decel_limit_mps2, min(cmd.max_accel_mps2, a))
        v = max(v + a * dt, 0.0)
        x += v * dt
        lead_x += lead_speed * dt
        min_gap = min(min_gap, lead_x - x)
    return lead_x - x, v, min_gap


def test_acc_closed_loop_settles_at_desired_gap() -> None:
    gap, speed, min_gap = _close_on_leader(lead_speed=15.0, start_gap=120.0)
    desired = 5.0 + AccParams().time_gap_s * 15.0
    assert speed == pytest.approx(15.0, abs=0.3)
    assert gap == pytest.approx(desired, abs=1.5)
    assert min_gap > 5.0  # never inside the minimum gap


def test_acc_defaults_come_from_the_reference_vehicle_and_keep_a_1_2_s_gap() -> None:
    p = AccParams()
    assert (p.time_gap_s, p.min_gap_m) == (1.2, 5.0)
    assert (p.max_accel_mps2, p.max_decel_mps2) == (2.5, 3.0)  # the car's max accel and comfort decel


def test_acc_command_carries_separate_accel_and_decel_limits() -> None:
    acc = AccController(AccParams(max_accel_mps2=1.5, max_decel_mps2=3.5))
    out = acc.apply(LongitudinalCommand(20.0, 2.0), _inputs(0.0, 20.0, gap=12.0, lead=15.0))
    assert out.acc_active
    assert (out.max_accel_mps2, out.max_decel_mps2, out.decel_limit_mps2) == (1.5, 3.5, 3.5)


def test_one_limit_command_brakes_with_its_acceleration_limit() -> None:
    assert LongitudinalCommand(10.0, 2.0).decel_limit_mps2 == 2.0


def test_acc_closed_loop_releases_behind_faster_leader() -> None:
    gap, speed, _ = _close_on_leader(lead_speed=30.0, start_gap=20.0, steps=300)
    assert speed == pytest.approx(25.0, abs=0.1)
